"""One surgeon's habits and body (:class:`SubjectStyle`), drawn once per subject from the seed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from or_env.surgeon.difficulty import Difficulty
from ttsnet.checks import config_numbers


@dataclass(frozen=True)
class StyleConfig:
    """The population the subjects are drawn from: ranges are uniform ``(lo, hi)``, amplitudes
    are ``mean * exp(Difficulty.amplitude_spread * N(0, 1))``. Latencies in frames after the
    request's first frame, before ``Difficulty.latency_scale``."""

    head_onset: tuple[float, float] = (-4.0, 4.0)  # frames; implicit cues start before and during
    head_onset_sd: float = 2.0  # frames, between requests
    arm_after_head: tuple[float, float] = (2.0, 7.0)  # frames
    arm_onset_sd: float = 2.5  # frames
    open_after_arm: tuple[float, float] = (1.0, 5.0)  # frames
    open_onset_sd: float = 2.5  # frames
    speech_onset: tuple[float, float] = (5.0, 20.0)  # frames
    speech_onset_sd: float = 3.5  # frames
    yaw_amp: float = 0.55  # rad, mean head turn towards the nurse
    pitch_down: tuple[float, float] = (0.35, 0.6)  # rad, looking down at the patient
    reach: float = 0.25  # m, mean arm extension towards the nurse
    supination: float = 0.6  # rad, mean forearm rotation holding the hand out
    speech_conf: tuple[float, float] = (0.55, 0.95)  # peak Kinect audio confidence
    work_freq: tuple[float, float] = (1.0, 3.0)  # Hz, rhythm of hand work
    work_amp: float = 0.012  # m, mean amplitude of hand work motion
    grip: float = 35.0  # EMG counts, mean envelope while gripping
    emg_gain: tuple[float, float] = (0.3, 1.0)  # per pod: grip share of the envelope
    distractor_rate: tuple[float, float] = (0.3, 1.0)  # x Difficulty.distractor_rate_per_min
    head_x_sd: float = 0.1  # m, head position across the camera
    head_height: tuple[float, float] = (1.55, 1.85)  # m, Kinect y
    head_depth: tuple[float, float] = (1.8, 2.4)  # m, Kinect z
    eeg_offset: float = 4200.0  # uV, electrode DC offset (Epoc)
    eeg_offset_sd: float = 120.0  # uV, between electrodes and subjects
    eeg_noise: tuple[float, float] = (8.0, 20.0)  # uV, background EEG
    erp_amp: tuple[float, float] = (1.0, 4.0)  # uV, request-related negativity

    def __post_init__(self) -> None:
        config_numbers(self)  # a NaN amplitude turned half the signals into "dropouts"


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


def _pick(rng: np.random.Generator, lo_hi) -> float:
    return float(rng.uniform(*lo_hi))


def draw_style(rng: np.random.Generator, d: Difficulty, c: StyleConfig) -> SubjectStyle:
    """A subject of difficulty ``d`` from the population ``c``."""
    spread = d.amplitude_spread

    def amp(mean):
        return float(mean * np.exp(spread * rng.standard_normal()))

    ls = d.latency_scale
    lat_head = (ls * rng.uniform(*c.head_onset), ls * c.head_onset_sd)
    lat_arm = (lat_head[0] + ls * rng.uniform(*c.arm_after_head), ls * c.arm_onset_sd)
    return SubjectStyle(
        p_head=_pick(rng, d.implicit_cue_prob), p_arm=_pick(rng, d.implicit_cue_prob),
        p_open=_pick(rng, d.implicit_cue_prob), p_speech=_pick(rng, d.speech_prob),
        p_work_stop=_pick(rng, d.work_stop_prob), p_verbal_only=_pick(rng, d.verbal_only_prob),
        lat_head=lat_head, lat_arm=lat_arm,
        lat_open=(lat_arm[0] + ls * rng.uniform(*c.open_after_arm), ls * c.open_onset_sd),
        lat_speech=(ls * rng.uniform(*c.speech_onset), ls * c.speech_onset_sd),
        yaw_amp=amp(c.yaw_amp), pitch_down=-float(rng.uniform(*c.pitch_down)), reach=amp(c.reach),
        supination=amp(c.supination), speech_conf=float(np.clip(rng.uniform(*c.speech_conf), 0, 1)),
        work_freq=float(rng.uniform(*c.work_freq)), work_amp=amp(c.work_amp), grip=amp(c.grip),
        emg_gains=rng.uniform(*c.emg_gain, 8),
        talk_rate=float(rng.uniform(*c.distractor_rate)) * d.distractor_rate_per_min,
        glance_rate=float(rng.uniform(*c.distractor_rate)) * d.distractor_rate_per_min,
        head_pos=np.array([rng.normal(0.0, c.head_x_sd), rng.uniform(*c.head_height),
                           rng.uniform(*c.head_depth)]),
        eeg_offset=rng.normal(c.eeg_offset, c.eeg_offset_sd, 14),
        eeg_noise=float(rng.uniform(*c.eeg_noise)), erp_amp=float(rng.uniform(*c.erp_amp)),
    )
