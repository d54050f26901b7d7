"""The surgeon's latent behaviour: one value a frame for each thing the sensors see.

Each latent is a max of smooth episodes (:func:`or_env.surgeon.kernels.bumps`) whose onsets,
durations and amplitudes come from the subject's style, the trial's layout, the request cues
(:class:`RequestCues`) and the distractors while operating (:class:`Distractors`). All frames;
onsets of request cues are relative to the request's first frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from or_env.surgeon.difficulty import Difficulty
from or_env.surgeon.kernels import ar1, bumps
from or_env.surgeon.layout import Layout
from or_env.surgeon.style import SubjectStyle
from ttsnet.checks import config_numbers
from ttsnet.errors import ConfigError


@dataclass(frozen=True)
class RequestCues:
    """How a request shows (frames; ``(lo, hi)`` uniform ranges or clip bounds)."""

    receive_after_end: float = 4.0  # earliest the instrument reaches the hand after the request
    receive_handover_share: float = 0.6  # ... latest, as a share of the handover period
    head_onset_clip: tuple[float, float] = (-8.0, 12.0)  # the head may turn before the request
    arm_onset_clip: tuple[float, float] = (0.0, 20.0)
    open_onset_clip: tuple[float, float] = (0.0, 24.0)  # and never before the arm moves
    speech_onset_clip: tuple[float, float] = (4.0, 30.0)
    speech_frames: tuple[float, float] = (6.0, 14.0)  # the spoken name's length
    speech_edge: float = 2.0  # rise and fall of speech
    head_rise: tuple[float, float] = (4.0, 9.0)
    head_back_before_receive: tuple[float, float] = (0.0, 4.0)  # the head turns back this early
    head_fall: tuple[float, float] = (5.0, 10.0)
    arm_rise: tuple[float, float] = (7.0, 12.0)
    arm_hold_after_receive: float = 2.0  # the arm stays out this long after receiving
    arm_fall: tuple[float, float] = (10.0, 15.0)
    rotation_delay: float = 2.0  # the forearm supinates this long after the arm starts moving
    rotation_rise: tuple[float, float] = (6.0, 10.0)
    rotation_fall: float = 10.0
    open_rise: float = 4.0
    open_fall: float = 3.0
    work_stop_sd: float = 2.0  # spread of the stop around the request start (x latency_scale)
    work_stop_clip: tuple[float, float] = (-6.0, 10.0)
    slow_down_delay: float = 4.0  # without a full stop, work slows this long after arm/hand cues
    slow_down_depth: float = 0.5  # ... by this share
    work_stop_rise: float = 4.0
    work_resume_fall: float = 6.0
    request_edge: float = 6.0  # rise and fall of the request latent (the weak EEG change)

    def __post_init__(self) -> None:
        config_numbers(self)


@dataclass(frozen=True)
class Distractors:
    """What looks like a request but is none (issue 3): inside keep events and while operating."""

    # What a surgeon does inside a keep event instead of asking: glances, talk that is no request,
    # repositioning the hand, pausing, handing a used instrument back to the nurse.
    keep_kinds: tuple[str, ...] = ("glance", "talk", "reach", "pause", "hand_back")
    keep_kind_probs: tuple[float, ...] = (0.25, 0.35, 0.1, 0.1, 0.2)
    keep_onset_share: tuple[float, float] = (-0.3, 0.7)  # onset after the keep event's start, x length
    second_delay: tuple[float, float] = (0.0, 12.0)  # frames from the first distractor to the second
    background_end_margin: float = 20.0  # background ones start this many frames before a period ends
    glance_frames: tuple[float, float] = (8.0, 24.0)
    talk_frames: tuple[float, float] = (8.0, 30.0)
    reach_frames: tuple[float, float] = (12.0, 30.0)
    pause_frames: tuple[float, float] = (10.0, 30.0)
    hand_back_frames: tuple[float, float] = (12.0, 28.0)
    p_talk_self: float = 0.6  # else another member of the team speaks
    p_hand_back_look: float = 0.6  # the surgeon looks at the nurse while handing back
    glance_rise: tuple[float, float] = (3.0, 6.0)
    glance_fall: float = 5.0
    glance_amp: tuple[float, float] = (0.4, 1.0)  # x the subject's head turn
    hand_back_yaw_rise: float = 5.0
    hand_back_yaw_early: float = 4.0  # the head turns back this many frames before the end
    hand_back_yaw_fall: float = 6.0
    hand_back_yaw_amp: tuple[float, float] = (0.3, 0.9)  # x the subject's head turn
    hand_back_arm_rise: float = 6.0
    hand_back_arm_early: float = 8.0  # arm and forearm return this many frames before the end
    hand_back_arm_fall: float = 8.0
    hand_back_arm_amp: tuple[float, float] = (0.4, 0.9)  # arm extension
    move_rotation_rise: float = 6.0  # forearm rotation while handing back or repositioning
    move_rotation_fall: float = 8.0
    move_rotation_amp: tuple[float, float] = (0.0, 0.7)
    reach_rise: float = 6.0
    reach_fall: float = 8.0
    reach_amp: tuple[float, float] = (0.5, 1.0)
    reach_open_delay: float = 4.0  # the hand opens this long into a reach
    reach_open_edge: float = 3.0
    reach_open_early: float = 4.0  # ... and closes this long before its end
    reach_open_amp: tuple[float, float] = (0.0, 0.8)
    hand_back_open_delay: float = 8.0  # the hand releases the instrument this long into it
    hand_back_open_edge: float = 3.0
    hand_back_open_early: float = 4.0
    pause_edge: float = 4.0  # hand work stops and resumes over this many frames
    move_idle_rise: float = 3.0  # hand work stops while reaching or handing back
    move_idle_fall: float = 4.0
    talk_edge: float = 2.0  # rise and fall of talk

    def __post_init__(self) -> None:
        config_numbers(self)
        known = {"glance", "talk", "reach", "pause", "hand_back"}
        if set(self.keep_kinds) != known or len(self.keep_kinds) != len(self.keep_kind_probs) \
                or abs(sum(self.keep_kind_probs) - 1.0) > 1e-9 or min(self.keep_kind_probs) < 0:
            raise ConfigError(f"Distractors: keep_kinds must be {sorted(known)} in some order and "
                              f"keep_kind_probs a probability vector of the same length, got "
                              f"{self.keep_kinds}, {self.keep_kind_probs}")


@dataclass(frozen=True)
class WorkRhythm:
    """The phase of hand work (gripping, cutting): the subject's frequency with slow wander."""

    wander: float = 0.15  # relative frequency wander
    wander_rho: float = 0.98  # lag-one correlation of the wander

    def __post_init__(self) -> None:
        config_numbers(self)


@dataclass
class Latents:
    """Per-frame behaviour of one stream; every array has shape (n,)."""

    yaw: np.ndarray  # head turn towards the nurse, rad
    lift: np.ndarray  # head lifted from the patient, [0, 1]
    ext: np.ndarray  # arm extended towards the nurse, [0, 1]
    rot: np.ndarray  # forearm supinated, [0, 1]
    open: np.ndarray  # right hand open, [0, 1]
    work: np.ndarray  # hand work intensity, [0, 1]
    reach_other: np.ndarray  # hand repositioning elsewhere (not to the nurse), [0, 1]
    own_speech: np.ndarray  # surgeon speaking (request or talk), [0, 1]
    other_speech: np.ndarray  # somebody else speaking, [0, 1]
    request: np.ndarray  # inside a request (drives the weak EEG change), [0, 1]

    @property
    def n(self) -> int:
        return self.yaw.size


def behave(rng: np.random.Generator, st: SubjectStyle, d: Difficulty, c: RequestCues,
           x: Distractors, lay: Layout, rate_hz: float) -> tuple[Latents, dict[int, int]]:
    """The latents of one trial and, per named request (its first frame), the frames after its
    start at which the name has been said."""
    n, n_req = lay.n, lay.give_start.size
    gs = lay.give_start.astype(float)
    ge = gs + lay.give_len
    hand_len = lay.hand_len

    # -- requests: which cues, when
    recv = ge + rng.uniform(c.receive_after_end, c.receive_handover_share * hand_len)
    use = {cue: rng.random(n_req) < p for cue, p in
           (("head", st.p_head), ("arm", st.p_arm), ("open", st.p_open), ("speech", st.p_speech))}
    verbal = rng.random(n_req) < st.p_verbal_only  # asks without looking up or reaching
    for cue in ("head", "arm", "open"):
        use[cue] &= ~verbal
    use["speech"] |= verbal
    none = ~(use["head"] | use["arm"] | use["open"] | use["speech"])
    use["head"] |= none  # a request always shows at least one cue

    def onset(mean_sd, lo_hi):
        return gs + np.clip(rng.normal(mean_sd[0], mean_sd[1], n_req), *lo_hi)

    t_head = onset(st.lat_head, c.head_onset_clip)
    t_arm = onset(st.lat_arm, c.arm_onset_clip)
    t_open = np.maximum(onset(st.lat_open, c.open_onset_clip), t_arm)
    t_speech = onset(st.lat_speech, c.speech_onset_clip)
    speech_len = rng.uniform(*c.speech_frames, n_req)
    var = np.exp(d.request_amplitude_sd * rng.standard_normal((4, n_req)))  # per-request amplitude

    # -- distractors while operating: background (Poisson) and inside keep events
    ops = [(int(a), int(a + b)) for a, b in zip(lay.op_start, lay.op_len)]
    n_glance = rng.poisson(st.glance_rate * lay.op_len / (60 * rate_hz))
    n_talk = rng.poisson(st.talk_rate * lay.op_len / (60 * rate_hz))
    end = x.background_end_margin
    glance_on = np.concatenate([rng.uniform(a, b - end, k) for (a, b), k in zip(ops, n_glance)])
    talk_on = np.concatenate([rng.uniform(a, b - end, k) for (a, b), k in zip(ops, n_talk)])
    ks, kl = lay.keep_start, lay.keep_len
    has = rng.random(ks.size) < d.keep_distractor_prob
    kinds = rng.choice(len(x.keep_kinds), (2, ks.size), p=x.keep_kind_probs)
    second = has & (rng.random(ks.size) < d.keep_second_distractor_prob) & (kinds[1] != kinds[0])
    at = ks + rng.uniform(*x.keep_onset_share, ks.size) * kl
    at2 = at + rng.uniform(*x.second_delay, ks.size)
    onsets = {name: np.concatenate([at[has & (kinds[0] == j)], at2[second & (kinds[1] == j)]])
              for j, name in enumerate(x.keep_kinds)}
    glance_on = np.concatenate([glance_on, onsets["glance"]])
    talk_on = np.concatenate([talk_on, onsets["talk"]])
    reach_on, pause_on, back_on = onsets["reach"], onsets["pause"], onsets["hand_back"]
    g_len = rng.uniform(*x.glance_frames, glance_on.size)
    t_len = rng.uniform(*x.talk_frames, talk_on.size)
    r_len = rng.uniform(*x.reach_frames, reach_on.size)
    p_len = rng.uniform(*x.pause_frames, pause_on.size)
    b_len = rng.uniform(*x.hand_back_frames, back_on.size)
    talk_self = rng.random(talk_on.size) < x.p_talk_self
    back_look = rng.random(back_on.size) < x.p_hand_back_look

    # -- latents (the draws inside keep their order: the stream must not change)
    head_back = recv - rng.uniform(*c.head_back_before_receive, n_req)
    uh, ua, uo, us = use["head"], use["arm"], use["open"], use["speech"]
    yaw = np.maximum.reduce([
        bumps(n, t_head[uh], rng.uniform(*c.head_rise, uh.sum()),
              head_back[uh], rng.uniform(*c.head_fall, uh.sum()), st.yaw_amp * var[0][uh]),
        bumps(n, glance_on, rng.uniform(*x.glance_rise, glance_on.size), glance_on + g_len,
              x.glance_fall, st.yaw_amp * rng.uniform(*x.glance_amp, glance_on.size)),
        bumps(n, back_on[back_look], x.hand_back_yaw_rise,
              (back_on + b_len - x.hand_back_yaw_early)[back_look], x.hand_back_yaw_fall,
              st.yaw_amp * rng.uniform(*x.hand_back_yaw_amp, back_look.sum())),
    ])
    ext_req = np.maximum(
        bumps(n, t_arm[ua], rng.uniform(*c.arm_rise, ua.sum()),
              recv[ua] + c.arm_hold_after_receive, rng.uniform(*c.arm_fall, ua.sum()), var[1][ua]),
        bumps(n, back_on, x.hand_back_arm_rise, back_on + b_len - x.hand_back_arm_early,
              x.hand_back_arm_fall, rng.uniform(*x.hand_back_arm_amp, back_on.size)))
    rot = np.maximum(
        bumps(n, t_arm[ua] + c.rotation_delay, rng.uniform(*c.rotation_rise, ua.sum()),
              recv[ua], c.rotation_fall, var[2][ua]),
        bumps(n, np.concatenate([back_on, reach_on]), x.move_rotation_rise,
              np.concatenate([back_on + b_len - x.hand_back_arm_early, reach_on + r_len]),
              x.move_rotation_fall, rng.uniform(*x.move_rotation_amp, back_on.size + reach_on.size)))
    reach_other = bumps(n, reach_on, x.reach_rise, reach_on + r_len, x.reach_fall,
                        rng.uniform(*x.reach_amp, reach_on.size))
    open_ = np.maximum.reduce([
        bumps(n, t_open[uo], c.open_rise, recv[uo], c.open_fall, 1.0),
        bumps(n, reach_on + x.reach_open_delay, x.reach_open_edge, reach_on + r_len - x.reach_open_early,
              x.reach_open_edge, rng.uniform(*x.reach_open_amp, reach_on.size)),
        bumps(n, back_on + x.hand_back_open_delay, x.hand_back_open_edge,  # releases the instrument
              back_on + b_len - x.hand_back_open_early, x.hand_back_open_edge, 1.0),
    ])
    # hand work stops as the request starts (before the explicit cue) and after it resumes
    stops = (rng.random(n_req) < st.p_work_stop) & ~verbal
    stop = gs + np.clip(rng.normal(0.0, c.work_stop_sd * d.latency_scale, n_req), *c.work_stop_clip)
    # without a full stop the surgeon slows down only once the arm moves or the hand opens
    stop = np.where(stops, stop, np.maximum(t_arm, t_open) + c.slow_down_delay)
    resume = ge + hand_len
    idle = np.maximum.reduce([
        bumps(n, stop, c.work_stop_rise, resume, c.work_resume_fall,
              np.where(stops, 1.0, c.slow_down_depth * (ua | uo))),
        bumps(n, pause_on, x.pause_edge, pause_on + p_len, x.pause_edge, 1.0),
        bumps(n, reach_on, x.move_idle_rise, reach_on + r_len, x.move_idle_fall, 1.0),
        bumps(n, back_on, x.move_idle_rise, back_on + b_len, x.move_idle_fall, 1.0),
    ])
    request_speech = bumps(n, t_speech[us], c.speech_edge, t_speech[us] + speech_len[us],
                           c.speech_edge, 1.0)
    # the name has been said once the speech has fallen
    said = {int(g): int(np.ceil(t + length + c.speech_edge - g)) for g, t, length, spoken
            in zip(gs, t_speech, speech_len, us) if spoken}
    own_talk = bumps(n, talk_on[talk_self], x.talk_edge, (talk_on + t_len)[talk_self], x.talk_edge, 1.0)
    other_talk = bumps(n, talk_on[~talk_self], x.talk_edge, (talk_on + t_len)[~talk_self],
                       x.talk_edge, 1.0)
    request = bumps(n, gs, c.request_edge, recv, c.request_edge, 1.0)
    lift = np.clip(yaw / max(st.yaw_amp, 1e-6), 0.0, 1.0)
    lat = Latents(yaw=yaw, lift=lift, ext=np.maximum(ext_req, 0.0), rot=rot, open=open_,
                  work=1.0 - idle, reach_other=reach_other,
                  own_speech=np.maximum(request_speech, own_talk), other_speech=other_talk,
                  request=request)
    return lat, said


def work_phase(rng: np.random.Generator, st: SubjectStyle, w: WorkRhythm, n: int,
               rate_hz: float) -> np.ndarray:
    """(n,) phase (rad) of the hand work rhythm; drives the hands' motion and the EMG bursts."""
    f = st.work_freq * (1.0 + w.wander * ar1(rng, n, 1, w.wander_rho)[:, 0])
    return 2 * np.pi * np.cumsum(f) / rate_hz + rng.uniform(0, 2 * np.pi)
