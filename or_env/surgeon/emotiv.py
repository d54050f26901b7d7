"""The Emotiv Epoc headset: 14 EEG electrodes and the head gyroscope."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from or_env.channels import CHANNEL_NAMES, CHANNELS
from or_env.surgeon.behaviour import Latents
from or_env.surgeon.kernels import pink
from or_env.surgeon.style import SubjectStyle
from ttsnet.checks import config_numbers
from ttsnet.errors import ConfigError

_CH = {name: i for i, name in enumerate(CHANNEL_NAMES)}
EEG = [i for i, ch in enumerate(CHANNELS) if ch.name.startswith("Epoc.") and "gyro" not in ch.name]
_SITES = tuple(CHANNELS[i].name.split(".", 1)[1] for i in EEG)


@dataclass(frozen=True)
class EpocConfig:
    """EEG: 1/f background, drift, a weak request negativity, movement artefacts; gyro counts."""

    eeg_trial_sd: float = 20.0  # uV, each electrode's offset from trial to trial
    eeg_drift: float = 0.3  # uV per unit of the trial's random-walk drift
    frontal_sites: tuple[str, ...] = ("AF3", "AF4", "F7", "F8", "F3", "F4")  # the ERP and artefacts' sites
    other_site_share: float = 0.3  # ... and the share the other sites get
    movement_artefact: float = 6.0  # uV per rad/s of head yaw rate
    gyro_per_rad_s: float = 300.0  # counts per rad/s of head rotation
    gyro_bias_sd: float = 5.0  # counts, per trial
    gyro_noise: float = 4.0  # counts (x noise_scale)

    def __post_init__(self) -> None:
        config_numbers(self, non_negative=("other_site_share",))
        unknown = sorted(set(self.frontal_sites) - set(_SITES))
        if unknown:  # an unknown site was silently no site
            raise ConfigError(f"EpocConfig.frontal_sites names no Epoc electrode: {unknown}; "
                              f"the sites are {list(_SITES)}")


def epoc(rng: np.random.Generator, c: EpocConfig, st: SubjectStyle, lat: Latents, ns: float,
         tv: float, drift: np.ndarray, pitch: np.ndarray, rate_hz: float, x: np.ndarray) -> None:
    """The headset's channels into ``x``; ``pitch`` is the head's pitch (n,), rad, ``drift`` the
    (n, 1) random walk of the electrodes' offsets."""
    n = lat.n
    yaw_rate = np.gradient(lat.yaw) * rate_hz
    pitch_rate = np.gradient(pitch) * rate_hz
    frontal = np.array([1.0 if s in c.frontal_sites else c.other_site_share for s in _SITES])
    eeg = st.eeg_offset + tv * rng.normal(0, c.eeg_trial_sd, len(EEG)) \
        + st.eeg_noise * ns * pink(rng, n, len(EEG)) + c.eeg_drift * drift \
        - st.erp_amp * lat.request[:, None] * frontal \
        + c.movement_artefact * np.abs(yaw_rate)[:, None] * frontal * rng.standard_normal((n, len(EEG)))
    x[:, EEG] = eeg
    x[:, _CH["Epoc.gyro_x"]] = c.gyro_per_rad_s * yaw_rate + tv * rng.normal(0, c.gyro_bias_sd) \
        + c.gyro_noise * ns * rng.standard_normal(n)
    x[:, _CH["Epoc.gyro_y"]] = c.gyro_per_rad_s * pitch_rate + tv * rng.normal(0, c.gyro_bias_sd) \
        + c.gyro_noise * ns * rng.standard_normal(n)
