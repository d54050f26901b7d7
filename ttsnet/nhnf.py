"""NHNF: the normalised histogram of neuron firing (paper eq. (8)).

A network's response to one input is its firing map F (N neurons x T ms, eq. (7)). The NHNF
cuts one axis of F into B equal bins and counts the window's spikes in each bin, normalised
(``norm``):

- ``norm="window"`` (eq. (8) as the paper writes it; issue 11): each count divided by the
  window length T_end in ms, i.e. spikes per ms. Firing intensity is kept, and windows of
  different length (prefixes) are comparable.
- ``norm="total"`` (this project's earlier reading): divided by the window's total spike count,
  so a descriptor sums to 1 (all zeros when the network stayed silent) and intensity is lost.

Axes:

- ``axis="neuron"`` (default): bin b holds neurons ``[b N / B, (b + 1) N / B)``;
  ``h_b = sum_{n in bin b} sum_{t < T_end} F[n, t] / sum_n sum_{t < T_end} F[n, t]``.
  This keeps *which* part of the population responded, and so which quantisation levels the
  input visited and which recurrent assemblies STDP built around them.
- ``axis="time"``: bin b holds milliseconds ``[b T_end / B, (b + 1) T_end / B)``;
  this keeps *when* the population responded and discards which neuron fired.

(The formulas above show ``norm="total"``; with ``norm="window"`` the denominator is T_end.)

``time_bins`` > 1 (neuron axis only) cuts the window into that many equal spans as well and bins
the neurons within each, so the descriptor also keeps the order in which the levels were
visited (a rising cue and a falling one visit the same levels); with ``norm="window"`` each span's
counts are divided by the span's length. One span is the paper's eq. (8).

The paper names the descriptor without fixing the axis in the text we follow; both are offered
and compared by ``benchmarks/ttsnet_experiments.py`` (``--only bins``). Descriptors of the M
networks are concatenated into one feature vector.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from ttsnet.checks import is_int, whole_numbers
from ttsnet.errors import InputError

AXES = ("neuron", "time")
NORMS = ("window", "total")


@njit(cache=True)
def nhnf_csr(offsets: np.ndarray, times: np.ndarray, neurons: np.ndarray, t_end: np.ndarray,
             n_bins: int, n_neurons: int, by_time: bool, by_window: bool = False,
             time_bins: int = 1) -> np.ndarray:
    """Descriptors of a batch in compressed form: spikes of input i are
    ``times[offsets[i]:offsets[i+1]]`` (ms) and ``neurons[...]``; ``t_end[i]`` is its window (ms).
    ``by_window``: divide by the window length (per span), else by the window's spike count.
    ``time_bins`` spans of the window, each with ``n_bins`` neuron bins (neuron axis only)."""
    n_inputs = offsets.shape[0] - 1
    out = np.zeros((n_inputs, time_bins * n_bins))
    for i in range(n_inputs):
        end = t_end[i]
        total = 0
        for s in range(offsets[i], offsets[i + 1]):
            t = times[s]
            if t < end:
                if by_time:
                    out[i, (t * n_bins) // end] += 1.0
                else:
                    span = (t * time_bins) // end
                    out[i, span * n_bins + (neurons[s] * n_bins) // n_neurons] += 1.0
                total += 1
        if by_window:
            out[i] *= time_bins / end
        elif total > 0:
            out[i] /= total
    return out


def nhnf(batch, t_end, n_bins: int, axis: str = "neuron", norm: str = "total",
         time_bins: int = 1) -> np.ndarray:
    """NHNF descriptors (n_inputs x time_bins * n_bins) of a :class:`ttsnet.snn.SpikeBatch`.

    ``t_end`` is one window length in ms or one per input: spikes at or after it are ignored.
    ``norm``: "window" (spikes per ms of the window) or "total" (fractions of the window's spikes).
    ``time_bins``: equal spans of the window, each binned over the neurons (span-major columns).
    """
    if not is_int(n_bins, low=1):
        raise InputError(f"n_bins must be a positive integer, got {n_bins!r}")
    if not is_int(time_bins, low=1):
        raise InputError(f"time_bins must be a positive integer, got {time_bins!r}")
    if time_bins > 1 and axis != "neuron":
        raise InputError(f"time_bins > 1 needs axis='neuron' (the time axis is binned already), "
                         f"got axis={axis!r}")
    if axis not in AXES:
        raise InputError(f"axis must be one of {AXES}, got {axis!r}")
    if norm not in NORMS:
        raise InputError(f"norm must be one of {NORMS}, got {norm!r}")
    n_inputs = len(batch)
    given = np.asarray(t_end)
    if given.ndim > 1 or (given.ndim == 1 and given.size != n_inputs):
        raise InputError(f"t_end must be one window length (ms) or one per input ({n_inputs}), "
                         f"got shape {given.shape}")
    if not whole_numbers(given) or not np.all(np.abs(given) < 2**53):
        raise InputError(f"t_end must be whole ms, got {given.tolist()!r}")
    t_end = np.broadcast_to(given.astype(np.int64), (n_inputs,)).copy()
    if np.any(t_end < 1):
        raise InputError("every window length t_end must be at least 1 ms")
    return nhnf_csr(np.asarray(batch.offsets, np.int64), np.asarray(batch.times, np.int64),
                    np.asarray(batch.neurons, np.int64), t_end, int(n_bins), int(batch.n_neurons),
                    axis == "time", norm == "window", int(time_bins))
