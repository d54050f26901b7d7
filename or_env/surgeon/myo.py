"""The Myo armband on the surgeon's right forearm: orientation, acceleration, gyro, 8 EMG pods."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from or_env.channels import CHANNEL_NAMES
from or_env.surgeon.behaviour import Latents
from or_env.surgeon.kernels import qaxis, qmul, qrotate_inv
from or_env.surgeon.style import SubjectStyle
from ttsnet.checks import config_numbers
from ttsnet.errors import ConfigError

_CH = {name: i for i, name in enumerate(CHANNEL_NAMES)}
EMG = [_CH[f"myo.emg_{i}"] for i in range(1, 9)]


@dataclass(frozen=True)
class MyoConfig:
    """Forearm kinematics and muscle activity (noise levels x ``noise_scale``)."""

    wear_yaw: tuple[float, float] = (0.3, 0.1)  # rad, mean and sd of how the band sits, per trial
    wear_roll: tuple[float, float] = (-0.4, 0.1)  # rad
    yaw_drift: float = 0.002  # rad per unit of the trial's random-walk drift
    pitch_per_reach: float = 0.35  # rad, forearm raised when the arm is extended
    work_pitch: float = 0.08  # rad, forearm pitch of the hand work rhythm
    work_pitch_phase: float = 0.5  # rad
    orientation_noise: float = 0.002  # per quaternion component
    gravity: float = 9.81  # m/s^2 per g
    acceleration_noise: float = 0.02  # g
    gyro_bias_sd: float = 1.0  # deg/s, per trial
    gyro_noise: float = 2.0  # deg/s
    grip_floor: float = 0.4  # share of the grip envelope between bursts ...
    grip_burst: float = 0.6  # ... plus this at a burst of the work rhythm
    tone: float = 12.0  # counts: holding the arm out (full reach)
    tone_reposition: float = 0.5  # share of that when repositioning the hand
    emg_rest: float = 3.0  # counts, the envelope at rest
    emg_noise_floor: float = 0.8  # the envelope's noise multiplier at noise_scale 0 ...
    emg_noise_gain: float = 0.2  # ... plus this per unit of noise_scale

    def __post_init__(self) -> None:
        config_numbers(self, ranges=False, positive=("gravity",))  # wear_*: (mean, sd), no range
        for name in ("wear_yaw", "wear_roll"):
            if len(getattr(self, name)) != 2 or getattr(self, name)[1] < 0:
                raise ConfigError(f"MyoConfig.{name} must be a (mean, sd) pair with sd >= 0, "
                                  f"got {getattr(self, name)!r}")


def myo(rng: np.random.Generator, c: MyoConfig, st: SubjectStyle, lat: Latents, ns: float,
        tv: float, drift: np.ndarray, phase: np.ndarray, right: np.ndarray, rate_hz: float,
        x: np.ndarray) -> None:
    """The band's channels into ``x``; ``right`` is the hand's true path (n, 3), m, ``drift``
    the (n,) random walk of the band's yaw, ``phase`` the hand work rhythm (rad)."""
    n = lat.n
    base = qmul(qaxis(2, np.full(n, rng.normal(*c.wear_yaw)) + c.yaw_drift * drift),
                qaxis(0, np.full(n, rng.normal(*c.wear_roll))))
    q = qmul(base, qaxis(1, c.pitch_per_reach * lat.ext
                         + c.work_pitch * lat.work * np.sin(phase + c.work_pitch_phase)))
    q = qmul(q, qaxis(0, st.supination * lat.rot))
    q += c.orientation_noise * ns * rng.standard_normal(q.shape)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, :1] + 1e-12)
    x[:, _CH["myo.orientation_w"]:_CH["myo.orientation_z"] + 1] = q
    vel = np.gradient(right, axis=0) * rate_hz
    acc_world = np.gradient(vel, axis=0) * rate_hz / c.gravity + np.array([0.0, 1.0, 0.0])
    acc = qrotate_inv(q, acc_world) + c.acceleration_noise * ns * rng.standard_normal((n, 3))
    x[:, _CH["myo.acceleration_x"]:_CH["myo.acceleration_z"] + 1] = acc
    dq = np.gradient(q, axis=0) * rate_hz
    omega = 2.0 * qmul(q * np.array([1.0, -1.0, -1.0, -1.0]), dq)[:, 1:]
    gyro = np.degrees(omega) + tv * rng.normal(0, c.gyro_bias_sd, 3) \
        + c.gyro_noise * ns * rng.standard_normal((n, 3))
    x[:, _CH["myo.gyro_x"]:_CH["myo.gyro_z"] + 1] = gyro
    burst = np.maximum(0.0, np.sin(phase)) ** 2
    grip = st.grip * lat.work * (c.grip_floor + c.grip_burst * burst)
    tone = c.tone * (lat.ext + c.tone_reposition * lat.reach_other)
    env = c.emg_rest + st.emg_gains[None, :] * grip[:, None] \
        + (1.0 - st.emg_gains[None, :]) * tone[:, None]
    x[:, EMG] = env * (c.emg_noise_floor + c.emg_noise_gain * ns) * rng.standard_normal((n, 8))
