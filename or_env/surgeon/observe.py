"""The observation model: latents -> every sensor's channels, quantised, clipped, with dropouts."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from or_env.channels import CHANNEL_NAMES, CHANNELS
from or_env.surgeon.behaviour import Latents, WorkRhythm, work_phase
from or_env.surgeon.emotiv import EEG, EpocConfig, epoc
from or_env.surgeon.kernels import walk
from or_env.surgeon.kinect import KinectConfig, kinect_audio, kinect_hands, kinect_head
from or_env.surgeon.myo import MyoConfig, myo
from or_env.surgeon.style import SubjectStyle
from ttsnet.checks import config_numbers, config_parts, is_int
from ttsnet.errors import ConfigError

_KINECT_BODY = [i for i, c in enumerate(CHANNELS) if c.name.startswith("kinect.")
                and "audio" not in c.name]
_MYO = [i for i, c in enumerate(CHANNELS) if c.sensor == "myo"]
_LOW = np.array([c.low for c in CHANNELS])
_HIGH = np.array([c.high for c in CHANNELS])


@dataclass(frozen=True)
class Resolution:
    """Quantisation step of each sensor's channels (documented in docs/CORPUS.md)."""

    emg: float = 1.0  # counts (int8)
    epoc_gyro: float = 1.0  # counts
    myo_orientation: float = 1e-4  # quaternion component
    myo_acceleration: float = 1e-3  # g
    myo_gyro: float = 0.1  # deg/s
    eeg: float = 0.1  # uV
    kinect: float = 1e-3  # m, rad, probability

    def __post_init__(self) -> None:
        # a zero step divided the signals by zero: every sample became a NaN "dropout"
        config_numbers(self, positive=[f.name for f in fields(self)])

    def steps(self) -> np.ndarray:
        """(channels,) the step of every channel of ``or_env.channels``."""
        res = np.empty(len(CHANNELS))
        for i, c in enumerate(CHANNELS):
            n = c.name
            if n.startswith("myo.emg"):
                res[i] = self.emg
            elif n.startswith("Epoc.gyro"):
                res[i] = self.epoc_gyro
            elif n.startswith("myo.orientation"):
                res[i] = self.myo_orientation
            elif n.startswith("myo.acceleration"):
                res[i] = self.myo_acceleration
            elif n.startswith("myo.gyro"):
                res[i] = self.myo_gyro
            elif n.startswith("Epoc."):
                res[i] = self.eeg
            else:  # kinect positions (m), angles (rad), states/confidence (probability)
                res[i] = self.kinect
        return res


@dataclass(frozen=True)
class Dropouts:
    """NaN runs: rates per minute of recording (x ``Difficulty.dropout_scale``), lengths in frames."""

    kinect_per_min: float = 1.0  # tracking loss of the whole body
    kinect_frames: tuple[int, int] = (3, 30)
    myo_per_min: float = 2.0  # Bluetooth packet loss of the whole band
    myo_frames: tuple[int, int] = (1, 5)
    eeg_per_min: float = 1.0  # one electrode loses contact
    eeg_frames: tuple[int, int] = (5, 40)

    def __post_init__(self) -> None:
        config_numbers(self, non_negative=("kinect_per_min", "myo_per_min", "eeg_per_min"))
        for name in ("kinect_frames", "myo_frames", "eeg_frames"):
            lo_hi = getattr(self, name)
            if not (len(lo_hi) == 2 and all(is_int(v, low=1) for v in lo_hi)):
                raise ConfigError(f"Dropouts.{name} must be a (lo, hi) range of whole frames >= 1, "
                                  f"got {lo_hi!r}")


@dataclass(frozen=True)
class Sensors:
    """Every sensor's settings (the synthetic surgeon's observation model)."""

    kinect: KinectConfig = field(default_factory=KinectConfig)
    myo: MyoConfig = field(default_factory=MyoConfig)
    epoc: EpocConfig = field(default_factory=EpocConfig)
    work: WorkRhythm = field(default_factory=WorkRhythm)
    resolution: Resolution = field(default_factory=Resolution)
    dropouts: Dropouts = field(default_factory=Dropouts)
    drift_step: float = 1.0  # sd per frame of the unit random walks the sensors' drifts scale

    def __post_init__(self) -> None:
        config_parts(self, {"kinect": KinectConfig, "myo": MyoConfig, "epoc": EpocConfig,
                            "work": WorkRhythm, "resolution": Resolution, "dropouts": Dropouts})
        config_numbers(self, non_negative=("drift_step",))


def observe(rng: np.random.Generator, s: Sensors, st: SubjectStyle, lat: Latents,
            noise_scale: float, dropout_scale: float, trial_variation: bool,
            rate_hz: float) -> np.ndarray:
    """(n x 50) quantised, clipped signals with NaN dropout runs.

    ``trial_variation`` False leaves out every per-trial offset and drift (the subject's mean
    pose, as while waiting for an instrument). The sensors draw in a fixed order: Kinect head,
    hand work rhythm, Kinect hands, Kinect audio, Myo, Epoc, dropouts.
    """
    n, ns = lat.n, noise_scale
    x = np.zeros((n, len(CHANNEL_NAMES)))
    tv = 1.0 if trial_variation else 0.0
    drift = tv * walk(rng, n, 6, s.drift_step)  # unit random walks: head xyz, Myo yaw, EEG, spare
    head, pitch = kinect_head(rng, s.kinect, st, lat, ns, tv, drift[:, :3], x)
    phase = work_phase(rng, st, s.work, n, rate_hz)
    right = kinect_hands(rng, s.kinect, st, lat, ns, head, phase, x)
    kinect_audio(rng, s.kinect, st, lat, ns, tv, head, x)
    myo(rng, s.myo, st, lat, ns, tv, drift[:, 3], phase, right, rate_hz, x)
    epoc(rng, s.epoc, st, lat, ns, tv, drift[:, 4:5], pitch, rate_hz, x)
    res = s.resolution.steps()
    x = np.clip(np.round(x / res) * res, _LOW, _HIGH)
    drop(rng, s.dropouts, dropout_scale, rate_hz, x)
    return x


def drop(rng: np.random.Generator, d: Dropouts, scale: float, rate_hz: float, x: np.ndarray) -> None:
    """Set NaN runs in ``x`` in place: Kinect tracking loss, Myo packet loss, Epoc contact loss."""
    n = x.shape[0]
    minutes = n / (60 * rate_hz)
    for cols, per_min, (lo, hi) in ((_KINECT_BODY, d.kinect_per_min, d.kinect_frames),
                                    (_MYO, d.myo_per_min, d.myo_frames)):
        k = rng.poisson(per_min * scale * minutes)
        starts = rng.integers(0, n, k)
        lens = rng.integers(lo, hi + 1, k)
        for s, length in zip(starts, lens):
            x[s:s + length, cols] = np.nan
    k = rng.poisson(d.eeg_per_min * scale * minutes)
    for s, length, c in zip(rng.integers(0, n, k), rng.integers(d.eeg_frames[0], d.eeg_frames[1] + 1, k),
                            rng.choice(EEG, k)):
        x[s:s + length, c] = np.nan
