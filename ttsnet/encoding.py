"""Neuron mapping: turning a quantised feature sequence into SNN stimulation (paper section V.A).

Each of the V levels owns ``neurons_per_level`` excitatory neurons (V x 5 = 200 covers the
excitatory population exactly at the paper's defaults), by ``mapping``:

- ``"contiguous"`` (issue 11): level q owns neurons ``[q P, (q + 1) P)``, so a block of
  consecutive neurons (one NHNF bin over the neuron axis) holds neighbouring levels;
- ``"random"`` (this project's earlier reading): disjoint groups of a random permutation, so an
  NHNF bin mixes unrelated levels.
 Frame ``t`` of an event occupies milliseconds ``[5t, 5t + 5)``: its level's
neurons are stimulated one after another, one per millisecond, with I = 20 (the stimulus current
is applied by the network). At 20 Hz one frame is 50 ms of real time; the network sees it
compressed into 5 ms, so an event of up to ``t_ms / 5`` frames (50 at T = 250 ms) fits.

Events longer than that are resampled to ``t_ms // neurons_per_level`` frames by nearest-frame
decimation (first and last frames kept), with a :class:`EventTooLongWarning`.
"""

from __future__ import annotations

import warnings

import numpy as np
from numba import njit
from ttsnet.checks import is_int, is_real
from ttsnet.errors import ConfigError, InputError


class EventTooLongWarning(UserWarning):
    """An event had more frames than fit into the simulation window and was resampled."""


MAPPINGS = ("contiguous", "random")


def level_neurons(n_levels: int, neurons_per_level: int, n_exc: int, seed: int,
                  mapping: str = "random") -> np.ndarray:
    """The neuron groups: (n_levels x neurons_per_level) int32 excitatory indices."""
    for name, value in (("n_levels", n_levels), ("neurons_per_level", neurons_per_level),
                        ("n_exc", n_exc)):
        if not is_int(value, low=1):
            raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    if n_levels * neurons_per_level > n_exc:
        raise InputError(
            f"{n_levels} levels x {neurons_per_level} neurons need {n_levels * neurons_per_level} "
            f"distinct excitatory neurons, the network has {n_exc}"
        )
    if mapping not in MAPPINGS:
        raise InputError(f"mapping must be one of {MAPPINGS}, got {mapping!r}")
    if mapping == "contiguous":
        return np.arange(n_levels * neurons_per_level, dtype=np.int32).reshape(n_levels, neurons_per_level)
    perm = np.random.default_rng(seed).permutation(n_exc)
    return perm[: n_levels * neurons_per_level].reshape(n_levels, neurons_per_level).astype(np.int32)


def frames_that_fit(t_ms: int, neurons_per_level: int) -> int:
    """The number of frames that fit into a ``t_ms`` window (5 ms each at the defaults); at
    least one, else a ConfigError (the window could not hold any input)."""
    if t_ms < neurons_per_level:
        raise ConfigError(f"a t_ms = {t_ms} ms window holds no frame of {neurons_per_level} ms "
                          f"(one per neuron of a level group): t_ms must be >= neurons_per_level")
    return t_ms // neurons_per_level


def fit_length(levels: np.ndarray, max_frames: int) -> np.ndarray:
    """Resample a level sequence longer than ``max_frames`` by nearest-frame decimation."""
    n = levels.shape[0]
    if n <= max_frames:
        return levels
    # one message for every length, so Python's warning filter shows it once, not per event
    warnings.warn(
        f"events longer than the {max_frames} frames that fit into the simulation window are "
        f"resampled to {max_frames} frames (nearest-frame decimation)",
        EventTooLongWarning,
        stacklevel=3,
    )
    idx = np.round(np.linspace(0, n - 1, max_frames)).astype(np.int64)
    return levels[idx]


def encode(levels: np.ndarray, groups: np.ndarray, t_ms: int) -> np.ndarray:
    """Stimulus for one feature's level sequence: (K x 2) int32 rows of (time_ms, neuron).

    ``levels`` is a 1-D int array (one level per frame); ``groups`` comes from
    :func:`level_neurons`. Frame t, level q stimulates ``groups[q, k]`` at ms ``t * P + k``.
    """
    levels = np.asarray(levels)
    if levels.ndim != 1 or levels.size == 0:
        raise InputError(f"levels must be a non-empty 1-D sequence, got shape {levels.shape}")
    if not np.issubdtype(levels.dtype, np.integer):
        raise InputError(f"levels must be integers (quantised levels), got dtype {levels.dtype}")
    n_levels, per = groups.shape
    if levels.min() < 0 or levels.max() >= n_levels:
        raise InputError(f"levels must lie in [0, {n_levels}), got [{levels.min()}, {levels.max()}]")
    levels = fit_length(levels, frames_that_fit(t_ms, per))
    rows = np.empty((levels.size * per, 2), np.int32)
    stimulus_rows(levels, groups, rows[:, 0], rows[:, 1])
    return rows


@njit(cache=True)
def stimulus_rows(levels, groups, times, neurons):
    """Kernel of :func:`encode` (inputs checked): frame t, level q writes ``groups[q, k]`` at ms
    ``t * P + k`` into ``times``/``neurons`` (``len(levels) * P`` each), in time order."""
    per = groups.shape[1]
    for t in range(levels.shape[0]):
        for k in range(per):
            times[t * per + k] = t * per + k
            neurons[t * per + k] = groups[levels[t], k]


def prefix_length(n_frames: int, tau: float) -> int:
    """Frames observed at fraction ``tau`` of an event: ceil(tau * L), at least one."""
    if isinstance(tau, np.ndarray) and tau.ndim == 0:
        tau = tau.item()
    if not is_real(tau) or not 0.0 < tau <= 1.0:
        raise InputError(f"tau must lie in (0, 1], got {tau!r}")
    return max(1, int(np.ceil(tau * n_frames - 1e-9)))
