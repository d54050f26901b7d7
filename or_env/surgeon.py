"""The synthetic surgeon: 50-channel multimodal cue streams with annotated turn events.

A stand-in for the paper's (non-public) recordings of 12 surgeons (Zhou & Wachs, section VI.A).
Each trial is one continuous stream at ``RATE_HZ`` of the channels in ``or_env.channels``:

    operating (keep events inside) -> request (give event) -> handover -> operating -> ...

The generator works in two stages, both vectorised over the whole trial:

1. *Latent behaviour* (one value a frame, mostly in [0, 1]): head turn towards the nurse, arm
   extension and forearm rotation, hand opening, hand work (gripping rhythm), the spoken request,
   non-request talk, glances and hand repositioning. Each is a sum/max of smooth bumps (episodes)
   whose onsets, durations and amplitudes come from the subject's style and the trial's timeline.
2. *Observation model*: the latents drive every sensor (Kinect pose and audio, Myo EMG/IMU, Epoc
   EEG/gyro) with per-subject gains and offsets, per-trial variation, sensor noise, slow drift,
   quantisation to the sensor's resolution and NaN dropout runs.

See docs/CORPUS.md for the cue model, the difficulty settings and their calibration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import functools

import numpy as np

from or_env.channels import CHANNEL_NAMES, CHANNELS, INSTRUMENTS, RATE_HZ
from or_env.procedure import ProcedureGrammar, sample_preferences, sample_requests
from ttsnet.corpus import Corpus, Event, Recording
from ttsnet.errors import ConfigError, InputError

_CH = {name: i for i, name in enumerate(CHANNEL_NAMES)}
_EMG = [_CH[f"myo.emg_{i}"] for i in range(1, 9)]
_EEG = [i for i, c in enumerate(CHANNELS) if c.name.startswith("Epoc.") and "gyro" not in c.name]
_KINECT_BODY = [i for i, c in enumerate(CHANNELS) if c.name.startswith("kinect.")
                and "audio" not in c.name]
_MYO = [i for i, c in enumerate(CHANNELS) if c.sensor == "myo"]
_LOW = np.array([c.low for c in CHANNELS])
_HIGH = np.array([c.high for c in CHANNELS])


def _resolution() -> np.ndarray:
    """Quantisation step of each channel (the sensor's resolution, documented in CORPUS.md)."""
    res = np.empty(len(CHANNELS))
    for i, c in enumerate(CHANNELS):
        n = c.name
        if n.startswith("myo.emg") or n.startswith("Epoc.gyro"):
            res[i] = 1.0
        elif n.startswith("myo.orientation"):
            res[i] = 1e-4
        elif n.startswith("myo.acceleration"):
            res[i] = 1e-3
        elif n.startswith("myo.gyro") or n.startswith("Epoc."):
            res[i] = 0.1
        else:  # kinect positions (m), angles (rad), states/confidence (probability)
            res[i] = 1e-3
    return res


_RES = _resolution()
# What a surgeon does inside a keep event instead of asking (issue 3: glances, talk that is no
# request; also repositioning the hand, pausing, and handing a used instrument back to the nurse).
_KEEP_DISTRACTORS = ("glance", "talk", "reach", "pause", "hand_back")
_KEEP_DISTRACTOR_PROBS = (0.25, 0.35, 0.1, 0.1, 0.2)
# Frames between a keep event and the ends of its operating period, so a keep event does not
# contain the first cues of the next request (they may start up to 8 frames before it).
_KEEP_MARGIN = 8


@dataclass(frozen=True)
class Difficulty:
    """How clear the cues are. Named presets: ``DIFFICULTIES``; calibrated in docs/CORPUS.md."""

    implicit_cue_prob: tuple[float, float]  # per-subject P(cue used in a request) ~ U(lo, hi)
    speech_prob: tuple[float, float]  # per-subject P(the instrument is named) ~ U(lo, hi)
    latency_scale: float  # multiplies cue latency means and spreads (frames)
    noise_scale: float  # multiplies every sensor noise level
    keep_distractor_prob: float  # P(a keep event contains a glance/talk/reach/pause)
    distractor_rate_per_min: float  # background glances + talk while operating
    amplitude_spread: float  # relative between-subject spread of cue amplitudes
    dropout_scale: float  # multiplies dropout run rates
    work_stop_prob: tuple[float, float]  # per-subject P(hand work pauses during a request)
    request_amplitude_sd: float  # log-normal spread of cue amplitudes between requests
    keep_second_distractor_prob: float  # P(a distracted keep event has a second distractor)
    verbal_only_prob: tuple[float, float]  # per-subject P(a request is only spoken, eyes down)


DIFFICULTIES: dict[str, Difficulty] = {
    "easy": Difficulty(implicit_cue_prob=(0.85, 1.0), speech_prob=(0.85, 1.0), latency_scale=0.7,
                       noise_scale=0.6, keep_distractor_prob=0.3, distractor_rate_per_min=2.0,
                       amplitude_spread=0.15, dropout_scale=0.5, work_stop_prob=(0.9, 1.0),
                       request_amplitude_sd=0.1, keep_second_distractor_prob=0.2,
                       verbal_only_prob=(0.0, 0.1)),
    "default": Difficulty(implicit_cue_prob=(0.45, 0.85), speech_prob=(0.5, 0.85),
                          latency_scale=1.0, noise_scale=1.0, keep_distractor_prob=0.9,
                          distractor_rate_per_min=4.0, amplitude_spread=0.3, dropout_scale=1.0,
                          work_stop_prob=(0.4, 0.8), request_amplitude_sd=0.35,
                          keep_second_distractor_prob=0.6, verbal_only_prob=(0.25, 0.5)),
    "hard": Difficulty(implicit_cue_prob=(0.3, 0.7), speech_prob=(0.35, 0.7), latency_scale=1.3,
                       noise_scale=1.5, keep_distractor_prob=0.95, distractor_rate_per_min=6.0,
                       amplitude_spread=0.45, dropout_scale=2.0, work_stop_prob=(0.2, 0.6),
                       request_amplitude_sd=0.5, keep_second_distractor_prob=0.7,
                       verbal_only_prob=(0.3, 0.6)),
}


@dataclass(frozen=True)
class SurgeonConfig:
    """The synthetic corpus: subjects x trials, a difficulty preset and the seed.

    Defaults give the paper's corpus size (section VI.A: 12 surgeons, 5 trials each, 846 give and
    1305 keep events).
    """

    n_subjects: int = 12
    n_trials: int = 5
    difficulty: str = "default"  # "easy", "default" or "hard" (see DIFFICULTIES)
    seed: int = 0
    event_frames: tuple[int, int] = (20, 39)  # event length range, frames (< 40 = 2 s, paper)
    operating_frames: tuple[int, int] = (105, 175)  # operating period between requests, frames
    handover_frames: tuple[int, int] = (18, 32)  # from the end of a request to work resuming
    p_second_keep: float = 0.44  # P(two keep events in one operating period, else one)
    grammar: ProcedureGrammar = field(default_factory=ProcedureGrammar)

    def __post_init__(self) -> None:
        if not isinstance(self.n_subjects, int) or self.n_subjects < 1:
            raise ConfigError(f"SurgeonConfig.n_subjects must be a positive integer, got {self.n_subjects!r}")
        if not isinstance(self.n_trials, int) or self.n_trials < 1:
            raise ConfigError(f"SurgeonConfig.n_trials must be a positive integer, got {self.n_trials!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ConfigError(f"SurgeonConfig.seed must be a non-negative integer, got {self.seed!r}")
        if self.difficulty not in DIFFICULTIES:
            raise ConfigError(f"SurgeonConfig.difficulty must be one of {sorted(DIFFICULTIES)}, "
                             f"got {self.difficulty!r}")
        lo, hi = self.event_frames
        if not 4 <= lo <= hi:
            raise ConfigError(f"SurgeonConfig.event_frames must satisfy 4 <= lo <= hi, got {self.event_frames}")
        olo, ohi = self.operating_frames
        if olo < 2 * hi + 3 * _KEEP_MARGIN or ohi < olo:
            raise ConfigError("SurgeonConfig.operating_frames must fit two keep events with margins "
                             f"(lo >= {2 * hi + 3 * _KEEP_MARGIN}), got {self.operating_frames}")
        if not 8 <= self.handover_frames[0] <= self.handover_frames[1]:
            raise ConfigError(f"SurgeonConfig.handover_frames must satisfy 8 <= lo <= hi, "
                             f"got {self.handover_frames}")
        if not 0.0 <= self.p_second_keep <= 1.0:
            raise ConfigError("SurgeonConfig.p_second_keep must lie in [0, 1]")


@dataclass(frozen=True)
class SubjectStyle:
    """One surgeon's habits and body; drawn once per subject from the seed."""

    p_head: float
    p_arm: float
    p_open: float
    p_speech: float
    p_work_stop: float
    p_verbal_only: float
    lat_head: tuple[float, float]  # mean, sd of the cue onset after the request start (frames)
    lat_arm: tuple[float, float]
    lat_open: tuple[float, float]
    lat_speech: tuple[float, float]
    yaw_amp: float  # rad, head turn towards the nurse
    pitch_down: float  # rad, looking at the patient
    reach: float  # m, arm extension towards the nurse
    supination: float  # rad, forearm rotation when holding the hand out
    speech_conf: float  # peak Kinect audio confidence of the surgeon's speech
    work_freq: float  # Hz, rhythm of hand work
    work_amp: float  # m, amplitude of hand work motion
    grip: float  # EMG envelope while gripping (counts)
    emg_gains: np.ndarray  # (8,) per-pod gain
    talk_rate: float  # non-request utterances per minute while operating
    glance_rate: float  # glances towards the nurse per minute while operating
    head_pos: np.ndarray  # (3,) m
    eeg_offset: np.ndarray  # (14,) uV
    eeg_noise: float  # uV
    erp_amp: float  # uV, weak event-related negativity during a request


def _pick(rng, lo_hi):
    return float(rng.uniform(*lo_hi))


def _style(rng: np.random.Generator, d: Difficulty) -> SubjectStyle:
    spread = d.amplitude_spread

    def amp(mean):
        return float(mean * np.exp(spread * rng.standard_normal()))

    ls = d.latency_scale
    lat_head = (ls * rng.uniform(-4.0, 4.0), ls * 2.0)  # implicit cues start before and during
    lat_arm = (lat_head[0] + ls * rng.uniform(2.0, 7.0), ls * 2.5)
    return SubjectStyle(
        p_head=_pick(rng, d.implicit_cue_prob), p_arm=_pick(rng, d.implicit_cue_prob),
        p_open=_pick(rng, d.implicit_cue_prob), p_speech=_pick(rng, d.speech_prob),
        p_work_stop=_pick(rng, d.work_stop_prob), p_verbal_only=_pick(rng, d.verbal_only_prob),
        lat_head=lat_head, lat_arm=lat_arm,
        lat_open=(lat_arm[0] + ls * rng.uniform(1.0, 5.0), ls * 2.5),
        lat_speech=(ls * rng.uniform(5.0, 20.0), ls * 3.5),
        yaw_amp=amp(0.55), pitch_down=-float(rng.uniform(0.35, 0.6)), reach=amp(0.25),
        supination=amp(0.6), speech_conf=float(np.clip(rng.uniform(0.55, 0.95), 0, 1)),
        work_freq=float(rng.uniform(1.0, 3.0)), work_amp=amp(0.012), grip=amp(35.0),
        emg_gains=rng.uniform(0.3, 1.0, 8), talk_rate=float(rng.uniform(0.3, 1.0)) * d.distractor_rate_per_min,
        glance_rate=float(rng.uniform(0.3, 1.0)) * d.distractor_rate_per_min,
        head_pos=np.array([rng.normal(0.0, 0.1), rng.uniform(1.55, 1.85), rng.uniform(1.8, 2.4)]),
        eeg_offset=rng.normal(4200.0, 120.0, 14), eeg_noise=float(rng.uniform(8.0, 20.0)),
        erp_amp=float(rng.uniform(1.0, 4.0)),
    )


# ----------------------------------------------------------------------------- latent kernels
def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _bumps(n: int, on, rise, off, fall, amp) -> np.ndarray:
    """Max over episodes of amp * rise-from(on) * fall-from(off); (n,) frames, 0 if no episode."""
    on = np.atleast_1d(np.asarray(on, dtype=float))
    if on.size == 0:
        return np.zeros(n)
    t = np.arange(n, dtype=float)[None, :]
    rise, off, fall, amp = (np.broadcast_to(np.asarray(v, dtype=float), on.shape)[:, None]
                            for v in (rise, off, fall, amp))
    up = _smoothstep((t - on[:, None]) / np.maximum(rise, 1.0))
    down = _smoothstep((t - off) / np.maximum(fall, 1.0))
    return (amp * up * (1.0 - down)).max(axis=0)


def _ar1(rng, n: int, k: int, rho: float) -> np.ndarray:
    """(n, k) unit-variance AR(1) noise with lag-one correlation rho (vectorised via lfilter)."""
    from scipy.signal import lfilter

    white = rng.standard_normal((n, k)) * np.sqrt(1.0 - rho * rho)
    return lfilter([1.0], [1.0, -rho], white, axis=0)


def _pink(rng, n: int, k: int) -> np.ndarray:
    """(n, k) unit-variance 1/f noise (spectral shaping of white noise)."""
    spec = np.fft.rfft(rng.standard_normal((max(n, 2), k)), axis=0)
    f = np.fft.rfftfreq(max(n, 2))
    f[0] = f[1] if f.size > 1 else 1.0
    x = np.fft.irfft(spec / np.sqrt(f)[:, None], n=max(n, 2), axis=0)[:n]
    return (x - x.mean(axis=0)) / (x.std(axis=0) + 1e-12)


def _walk(rng, n: int, k: int, step_sd: float) -> np.ndarray:
    """(n, k) slow random-walk drift starting at 0."""
    return np.cumsum(rng.standard_normal((n, k)) * step_sd, axis=0)


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _qaxis(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., 1 + axis] = np.sin(angle / 2)
    return q


def _qrotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate world vectors v (n, 3) into the sensor frame of orientations q (n, 4)."""
    qc = q * np.array([1.0, -1.0, -1.0, -1.0])
    vq = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    return _qmul(_qmul(qc, vq), q)[..., 1:]


# ----------------------------------------------------------------------------- latents
@dataclass
class _Latents:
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


class SyntheticSurgeon:
    """Deterministic generator of the synthetic corpus (see the module docstring)."""

    def __init__(self, config: SurgeonConfig = SurgeonConfig()):
        if not isinstance(config, SurgeonConfig):
            raise InputError(f"SyntheticSurgeon needs a SurgeonConfig, got {type(config).__name__}")
        self.config = config
        self.difficulty = DIFFICULTIES[config.difficulty]
        width = max(2, len(str(config.n_subjects)))
        self._ids = [f"S{i:0{width}d}" for i in range(1, config.n_subjects + 1)]
        self._styles: dict[str, tuple[SubjectStyle, object]] = {}

    # ------------------------------------------------------------------ public API
    @property
    def subject_ids(self) -> list[str]:
        """Subject ids ``S01``..``Snn`` in order."""
        return list(self._ids)

    @property
    def channels(self) -> list[str]:
        return list(CHANNEL_NAMES)

    @property
    def instruments(self) -> list[str]:
        return list(INSTRUMENTS)

    def style(self, subject: str) -> SubjectStyle:
        """The subject's style (deterministic from the seed and the subject)."""
        return self._subject(subject)[0]

    def trial(self, subject: str, trial: int) -> tuple[Recording, list[Event]]:
        """One trial's stream and its events (time order); depends only on seed, subject, trial.

        ``trial`` counts from 1; :meth:`corpus` uses trials 1..n_trials, later ones also work.
        """
        recording, events, _ = self.trial_with_speech(subject, trial)
        return recording, events

    def trial_with_speech(self, subject: str, trial: int) -> tuple[Recording, list[Event], dict[int, int]]:
        """:meth:`trial` and which requests the surgeon names aloud, and when.

        The third item maps the first frame of each give event whose instrument is said aloud
        to the frames after that first frame at which the name has been said (the utterance's
        end; it may lie past the event's end). Requests missing from it are not named.
        """
        if isinstance(trial, bool) or not isinstance(trial, (int, np.integer)) or trial < 1:
            raise InputError(f"trial must be an integer >= 1, got {trial!r}")
        style, prefs = self._subject(subject)
        rng = np.random.default_rng([self.config.seed, self._ids.index(subject) + 1, int(trial), 1])
        requests = sample_requests(rng, prefs, self.config.grammar)
        lat, events, said = self._timeline(rng, style, subject, int(trial), requests)
        signals = self._observe(rng, style, lat, trial_variation=True)
        return Recording(subject, int(trial), signals), events, said

    def corpus(self) -> Corpus:
        """All subjects x trials 1..n_trials as a :class:`Corpus`."""
        events, recordings = [], {}
        for s in self._ids:
            for t in range(1, self.config.n_trials + 1):
                rec, evs = self.trial(s, t)
                recordings[(s, t)] = rec
                events.extend(evs)
        return Corpus(RATE_HZ, list(CHANNEL_NAMES), list(INSTRUMENTS), events, recordings)

    def waiting_frames(self, subject: str, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n x 50) frames of the surgeon waiting, hand held out, for a requested instrument.

        Head turned to the nurse, arm extended and supinated, hand open, no hand work; the
        surgeon repeats the request now and then (about every 2 s). Uses the subject's mean pose
        (no trial offset, no drift), so the first frame can differ slightly from the recording's.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise InputError(f"waiting_frames: n must be a non-negative integer, got {n!r}")
        if not isinstance(rng, np.random.Generator):
            raise InputError("waiting_frames: rng must be a numpy.random.Generator")
        style, _ = self._subject(subject)
        n = int(n)
        if n == 0:
            return np.empty((0, len(CHANNEL_NAMES)))
        ones = np.ones(n)
        repeats = np.arange(int(rng.uniform(25, 45)), n, int(rng.uniform(35, 50)))
        speech = _bumps(n, repeats, 2.0, repeats + rng.uniform(5, 10, repeats.size), 2.0, 1.0)
        lat = _Latents(yaw=ones * style.yaw_amp, lift=ones, ext=ones, rot=ones, open=ones,
                       work=np.zeros(n), reach_other=np.zeros(n), own_speech=speech,
                       other_speech=np.zeros(n), request=ones)
        return self._observe(rng, style, lat, trial_variation=False)

    # ------------------------------------------------------------------ internals
    def _subject(self, subject: str):
        if subject not in self._ids:
            raise InputError(f"unknown subject {subject!r}; this surgeon has {self._ids[0]}.."
                             f"{self._ids[-1]}")
        if subject not in self._styles:
            rng = np.random.default_rng([self.config.seed, self._ids.index(subject) + 1, 0, 0])
            self._styles[subject] = (_style(rng, self.difficulty),
                                     sample_preferences(rng, self.config.grammar))
        return self._styles[subject]

    def _timeline(self, rng, st: SubjectStyle, subject: str, trial: int, requests: list[str]):
        """Lay out operating periods, requests and handovers; build the latents and events."""
        cfg, d = self.config, self.difficulty
        elo, ehi = cfg.event_frames
        n_req = len(requests)
        op_len = rng.integers(cfg.operating_frames[0], cfg.operating_frames[1] + 1, n_req + 1)
        give_len = rng.integers(elo, ehi + 1, n_req)
        hand_len = rng.integers(cfg.handover_frames[0], cfg.handover_frames[1] + 1, n_req)
        op_start = np.concatenate([[0], np.cumsum(op_len[:-1] + give_len + hand_len)])
        give_start = op_start[:-1] + op_len[:-1]
        n = int(op_start[-1] + op_len[-1])

        events: list[Event] = []
        keep_s, keep_l = [], []
        margin = _KEEP_MARGIN
        for a, length in zip(op_start, op_len):
            k = 1 + int(rng.random() < cfg.p_second_keep)
            lens = rng.integers(elo, ehi + 1, k)
            slack = int(length) - 2 * margin - int(lens.sum()) - (k - 1) * margin
            cuts = np.sort(rng.integers(0, slack + 1, k))
            s = int(a) + margin
            prev = 0
            for j in range(k):
                s += int(cuts[j] - prev)
                prev = cuts[j]
                keep_s.append(s)
                keep_l.append(int(lens[j]))
                s += int(lens[j]) + margin
        for s, length in zip(keep_s, keep_l):
            events.append(Event(subject, trial, s, s + length, "keep", None))
        for s, length, name in zip(give_start, give_len, requests):
            events.append(Event(subject, trial, int(s), int(s + length), "give", name))
        events.sort(key=lambda e: e.start)

        # -- requests: which cues, when (frames relative to the request start)
        gs = give_start.astype(float)
        ge = gs + give_len
        recv = ge + rng.uniform(4, 0.6 * hand_len)  # the instrument reaches the hand
        use = {c: rng.random(n_req) < p for c, p in
               (("head", st.p_head), ("arm", st.p_arm), ("open", st.p_open), ("speech", st.p_speech))}
        verbal = rng.random(n_req) < st.p_verbal_only  # asks without looking up or reaching
        for cue in ("head", "arm", "open"):
            use[cue] &= ~verbal
        use["speech"] |= verbal
        none = ~(use["head"] | use["arm"] | use["open"] | use["speech"])
        use["head"] |= none  # a request always shows at least one cue

        def onset(mean_sd, lo, hi):
            return gs + np.clip(rng.normal(mean_sd[0], mean_sd[1], n_req), lo, hi)

        t_head = onset(st.lat_head, -8, 12)
        t_arm = onset(st.lat_arm, 0, 20)
        t_open = np.maximum(onset(st.lat_open, 0, 24), t_arm)
        t_speech = onset(st.lat_speech, 4, 30)
        speech_len = rng.uniform(6, 14, n_req)
        var = np.exp(d.request_amplitude_sd * rng.standard_normal((4, n_req)))  # per-request amplitude variation

        # -- distractors while operating: background (Poisson) and inside keep events
        ops = [(int(a), int(a + b)) for a, b in zip(op_start, op_len)]
        n_glance = rng.poisson(st.glance_rate * op_len / (60 * RATE_HZ))
        n_talk = rng.poisson(st.talk_rate * op_len / (60 * RATE_HZ))
        glance_on = np.concatenate([rng.uniform(a, b - 20, k) for (a, b), k in zip(ops, n_glance)])
        talk_on = np.concatenate([rng.uniform(a, b - 20, k) for (a, b), k in zip(ops, n_talk)])
        ks, kl = np.asarray(keep_s, float), np.asarray(keep_l, float)
        # distractors inside keep events: one of _KEEP_DISTRACTORS, sometimes a second one
        has = rng.random(ks.size) < d.keep_distractor_prob
        kinds = rng.choice(len(_KEEP_DISTRACTORS), (2, ks.size), p=_KEEP_DISTRACTOR_PROBS)
        second = has & (rng.random(ks.size) < d.keep_second_distractor_prob) & (kinds[1] != kinds[0])
        at = ks + rng.uniform(-0.3, 0.7, ks.size) * kl  # distractor onset relative to the event
        at2 = at + rng.uniform(0, 12, ks.size)
        onsets = {name: np.concatenate([at[has & (kinds[0] == j)], at2[second & (kinds[1] == j)]])
                  for j, name in enumerate(_KEEP_DISTRACTORS)}
        glance_on = np.concatenate([glance_on, onsets["glance"]])
        talk_on = np.concatenate([talk_on, onsets["talk"]])
        reach_on, pause_on, back_on = onsets["reach"], onsets["pause"], onsets["hand_back"]
        g_len = rng.uniform(8, 24, glance_on.size)
        t_len = rng.uniform(8, 30, talk_on.size)
        r_len = rng.uniform(12, 30, reach_on.size)
        p_len = rng.uniform(10, 30, pause_on.size)
        b_len = rng.uniform(12, 28, back_on.size)  # handing a used instrument back to the nurse
        talk_self = rng.random(talk_on.size) < 0.6  # else another member of the team speaks
        back_look = rng.random(back_on.size) < 0.6

        head_back = recv - rng.uniform(0, 4, n_req)
        yaw = np.maximum.reduce([
            _bumps(n, t_head[use["head"]], rng.uniform(4, 9, use["head"].sum()),
                   head_back[use["head"]], rng.uniform(5, 10, use["head"].sum()),
                   st.yaw_amp * var[0][use["head"]]),
            _bumps(n, glance_on, rng.uniform(3, 6, glance_on.size), glance_on + g_len, 5.0,
                   st.yaw_amp * rng.uniform(0.4, 1.0, glance_on.size)),
            _bumps(n, back_on[back_look], 5.0, (back_on + b_len - 4)[back_look], 6.0,
                   st.yaw_amp * rng.uniform(0.3, 0.9, back_look.sum())),
        ])
        ext_req = np.maximum(
            _bumps(n, t_arm[use["arm"]], rng.uniform(7, 12, use["arm"].sum()),
                   recv[use["arm"]] + 2, rng.uniform(10, 15, use["arm"].sum()), var[1][use["arm"]]),
            _bumps(n, back_on, 6.0, back_on + b_len - 8, 8.0, rng.uniform(0.4, 0.9, back_on.size)))
        rot = np.maximum(
            _bumps(n, t_arm[use["arm"]] + 2, rng.uniform(6, 10, use["arm"].sum()),
                   recv[use["arm"]], 10.0, var[2][use["arm"]]),
            _bumps(n, np.concatenate([back_on, reach_on]), 6.0,
                   np.concatenate([back_on + b_len - 8, reach_on + r_len]), 8.0,
                   rng.uniform(0.0, 0.7, back_on.size + reach_on.size)))
        reach_other = _bumps(n, reach_on, 6.0, reach_on + r_len, 8.0,
                             rng.uniform(0.5, 1.0, reach_on.size))
        open_ = np.maximum.reduce([
            _bumps(n, t_open[use["open"]], 4.0, recv[use["open"]], 3.0, 1.0),
            _bumps(n, reach_on + 4, 3.0, reach_on + r_len - 4, 3.0,
                   rng.uniform(0.0, 0.8, reach_on.size)),
            _bumps(n, back_on + 8, 3.0, back_on + b_len - 4, 3.0, 1.0),  # releases the instrument
        ])
        # hand work stops as the request starts (before the explicit cue) and after it resumes
        stops = (rng.random(n_req) < st.p_work_stop) & ~verbal
        stop = gs + np.clip(rng.normal(0.0, 2.0 * d.latency_scale, n_req), -6, 10)
        # without a full stop the surgeon slows down only once the arm moves or the hand opens
        stop = np.where(stops, stop, np.maximum(t_arm, t_open) + 4)
        resume = ge + hand_len
        idle = np.maximum.reduce([
            _bumps(n, stop, 4.0, resume, 6.0, np.where(stops, 1.0, 0.5 * (use["arm"] | use["open"]))),
            _bumps(n, pause_on, 4.0, pause_on + p_len, 4.0, 1.0),
            _bumps(n, reach_on, 3.0, reach_on + r_len, 4.0, 1.0),
            _bumps(n, back_on, 3.0, back_on + b_len, 4.0, 1.0),
        ])
        request_speech = _bumps(n, t_speech[use["speech"]], 2.0,
                                t_speech[use["speech"]] + speech_len[use["speech"]], 2.0, 1.0)
        # the name has been said once the speech bump has fallen (2 frames after its offset)
        said = {int(g): int(np.ceil(t + length + 2.0 - g)) for g, t, length, spoken
                in zip(gs, t_speech, speech_len, use["speech"]) if spoken}
        own_talk = _bumps(n, talk_on[talk_self], 2.0, (talk_on + t_len)[talk_self], 2.0, 1.0)
        other_talk = _bumps(n, talk_on[~talk_self], 2.0, (talk_on + t_len)[~talk_self], 2.0, 1.0)
        request = _bumps(n, gs, 6.0, recv, 6.0, 1.0)
        lift = np.clip(yaw / max(st.yaw_amp, 1e-6), 0.0, 1.0)
        lat = _Latents(yaw=yaw, lift=lift, ext=np.maximum(ext_req, 0.0), rot=rot, open=open_,
                       work=1.0 - idle, reach_other=reach_other,
                       own_speech=np.maximum(request_speech, own_talk), other_speech=other_talk,
                       request=request)
        return lat, events, said

    def _observe(self, rng, st: SubjectStyle, lat: _Latents, trial_variation: bool) -> np.ndarray:
        """Sensor model: (n x 50) quantised, clipped signals with NaN dropout runs."""
        n = lat.n
        d = self.difficulty
        ns = d.noise_scale
        rate = RATE_HZ
        x = np.zeros((n, len(CHANNEL_NAMES)))
        tv = 1.0 if trial_variation else 0.0
        drift = tv * _walk(rng, n, 6, 1.0)  # unit random walks, scaled per use below

        # -- head (Kinect): position, orientation
        head = st.head_pos + tv * rng.normal(0, 0.04, 3) + 0.0015 * drift[:, :3] \
            + 0.004 * ns * _ar1(rng, n, 3, 0.9)
        head[:, 0] -= 0.04 * lat.yaw  # turning to the right moves the head slightly right
        head[:, 1] += 0.04 * lat.lift
        yaw = lat.yaw + 0.03 * ns * _ar1(rng, n, 1, 0.8)[:, 0]
        pitch = st.pitch_down * (1.0 - 0.7 * lat.lift) + 0.03 * ns * _ar1(rng, n, 1, 0.8)[:, 0]
        roll = 0.1 * lat.yaw + 0.02 * ns * _ar1(rng, n, 1, 0.8)[:, 0]
        x[:, _CH["kinect.head_x"]:_CH["kinect.head_z"] + 1] = head
        x[:, _CH["kinect.head_yaw"]] = yaw
        x[:, _CH["kinect.head_pitch"]] = pitch
        x[:, _CH["kinect.head_roll"]] = roll

        # -- hand work rhythm: phase advances at the subject's frequency with slow wander
        f = st.work_freq * (1.0 + 0.15 * _ar1(rng, n, 1, 0.98)[:, 0])
        phase = 2 * np.pi * np.cumsum(f) / rate + rng.uniform(0, 2 * np.pi)
        work_motion = st.work_amp * lat.work[:, None] * np.stack(
            [np.sin(phase), np.sin(phase + 1.3), 0.6 * np.sin(2 * phase)], axis=1)
        hand_home = head[:, :] + np.array([-0.2, -0.45, -0.35])
        reach_vec = st.reach * np.array([-1.0, 0.35, -0.3])  # to the right, up, forward
        other_vec = np.array([0.15, 0.2, -0.05])  # repositioning: towards the far side, up
        right = hand_home + work_motion + lat.ext[:, None] * reach_vec \
            + lat.reach_other[:, None] * other_vec + 0.006 * ns * _ar1(rng, n, 3, 0.7)
        left = head + np.array([0.2, -0.45, -0.35]) + 0.5 * work_motion[:, ::-1] \
            + 0.006 * ns * _ar1(rng, n, 3, 0.7)
        x[:, _CH["kinect.handRight_x"]:_CH["kinect.handRight_z"] + 1] = right
        x[:, _CH["kinect.handLeft_x"]:_CH["kinect.handLeft_z"] + 1] = left
        flicker = rng.random((n, 2)) < 0.08 * ns  # Kinect hand-state misclassifications
        r_state = 0.1 + 0.8 * lat.open + 0.05 * ns * rng.standard_normal(n)
        l_state = 0.15 + 0.05 * ns * rng.standard_normal(n)
        x[:, _CH["kinect.handRight_state"]] = np.where(flicker[:, 0], rng.random(n), r_state)
        x[:, _CH["kinect.handLeft_state"]] = np.where(flicker[:, 1], rng.random(n), l_state)

        # -- audio: confidence and beam angle towards the loudest speaker
        own_angle = np.arctan2(head[:, 0], head[:, 2])
        other_angle = rng.choice([-0.6, 0.5]) + tv * rng.normal(0, 0.05)
        floor = np.clip(0.08 + 0.05 * ns * _ar1(rng, n, 1, 0.6)[:, 0], 0, None)
        own = lat.own_speech * st.speech_conf * (0.85 + 0.15 * rng.random(n))
        other = lat.other_speech * rng.uniform(0.4, 0.8) * (0.85 + 0.15 * rng.random(n))
        x[:, _CH["kinect.audioConfidence"]] = np.maximum.reduce([floor, own, other])
        ambient = np.clip(0.3 * _ar1(rng, n, 1, 0.95)[:, 0], -0.87, 0.87)
        beam = np.where(own > np.maximum(other, 0.25), own_angle,
                        np.where(other > 0.25, other_angle, ambient))
        x[:, _CH["kinect.audioBeamAngle"]] = beam + 0.02 * ns * rng.standard_normal(n)

        # -- Myo on the right forearm: orientation, acceleration, gyro, EMG
        base = _qmul(_qaxis(2, np.full(n, rng.normal(0.3, 0.1)) + 0.002 * drift[:, 3]),
                     _qaxis(0, np.full(n, rng.normal(-0.4, 0.1))))
        q = _qmul(base, _qaxis(1, 0.35 * lat.ext + 0.08 * lat.work * np.sin(phase + 0.5)))
        q = _qmul(q, _qaxis(0, st.supination * lat.rot))
        q += 0.002 * ns * rng.standard_normal(q.shape)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        q *= np.sign(q[:, :1] + 1e-12)
        x[:, _CH["myo.orientation_w"]:_CH["myo.orientation_z"] + 1] = q
        vel = np.gradient(right, axis=0) * rate
        acc_world = np.gradient(vel, axis=0) * rate / 9.81 + np.array([0.0, 1.0, 0.0])
        acc = _qrotate_inv(q, acc_world) + 0.02 * ns * rng.standard_normal((n, 3))
        x[:, _CH["myo.acceleration_x"]:_CH["myo.acceleration_z"] + 1] = acc
        dq = np.gradient(q, axis=0) * rate
        omega = 2.0 * _qmul(q * np.array([1.0, -1.0, -1.0, -1.0]), dq)[:, 1:]
        gyro = np.degrees(omega) + tv * rng.normal(0, 1.0, 3) + 2.0 * ns * rng.standard_normal((n, 3))
        x[:, _CH["myo.gyro_x"]:_CH["myo.gyro_z"] + 1] = gyro
        burst = np.maximum(0.0, np.sin(phase)) ** 2
        grip = st.grip * lat.work * (0.4 + 0.6 * burst)
        tone = 12.0 * (lat.ext + 0.5 * lat.reach_other)  # holding the arm up / out
        env = 3.0 + st.emg_gains[None, :] * grip[:, None] \
            + (1.0 - st.emg_gains[None, :]) * tone[:, None]
        x[:, _EMG] = env * (0.8 + 0.2 * ns) * rng.standard_normal((n, 8))

        # -- Epoc: EEG (1/f noise, drift, weak request negativity, movement artefacts), gyro
        yaw_rate = np.gradient(lat.yaw) * rate
        pitch_rate = np.gradient(pitch) * rate
        frontal = np.array([1.0 if s in ("AF3", "AF4", "F7", "F8", "F3", "F4") else 0.3
                            for s in ("AF3", "F7", "F3", "FC5", "T7", "P7", "O1", "O2", "P8",
                                      "T8", "FC6", "F4", "F8", "AF4")])
        eeg = st.eeg_offset + tv * rng.normal(0, 20.0, 14) \
            + st.eeg_noise * ns * _pink(rng, n, 14) + 0.3 * drift[:, 4:5] \
            - st.erp_amp * lat.request[:, None] * frontal \
            + 6.0 * np.abs(yaw_rate)[:, None] * frontal * rng.standard_normal((n, 14))
        x[:, _EEG] = eeg
        x[:, _CH["Epoc.gyro_x"]] = 300.0 * yaw_rate + tv * rng.normal(0, 5) \
            + 4.0 * ns * rng.standard_normal(n)
        x[:, _CH["Epoc.gyro_y"]] = 300.0 * pitch_rate + tv * rng.normal(0, 5) \
            + 4.0 * ns * rng.standard_normal(n)

        x = np.clip(np.round(x / _RES) * _RES, _LOW, _HIGH)
        self._dropouts(rng, x)
        return x

    def _dropouts(self, rng, x: np.ndarray) -> None:
        """NaN runs: Kinect tracking loss, Myo packet loss, Epoc electrode contact loss."""
        n = x.shape[0]
        scale = self.difficulty.dropout_scale
        minutes = n / (60 * RATE_HZ)
        for cols, per_min, lo, hi in ((_KINECT_BODY, 1.0, 3, 30), (_MYO, 2.0, 1, 5)):
            k = rng.poisson(per_min * scale * minutes)
            starts = rng.integers(0, n, k)
            lens = rng.integers(lo, hi + 1, k)
            for s, length in zip(starts, lens):
                x[s:s + length, cols] = np.nan
        k = rng.poisson(1.0 * scale * minutes)
        for s, length, c in zip(rng.integers(0, n, k), rng.integers(5, 41, k),
                                rng.choice(_EEG, k)):
            x[s:s + length, c] = np.nan


@functools.lru_cache(maxsize=4)
def default_corpus(seed: int = 0) -> Corpus:
    """The default synthetic corpus (12 subjects x 5 trials, default difficulty) for ``seed``.

    Every experiment, benchmark and the demo take their corpus from here, so there is one
    definition of "the default corpus"; it is cached per process (the result is deterministic).
    Treat it as read-only.
    """
    return SyntheticSurgeon(SurgeonConfig(seed=seed)).corpus()
