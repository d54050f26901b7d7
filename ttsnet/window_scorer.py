"""One window at a time: a fitted TTSNet's p(give) for a robot's control loop.

``TTSNetClassifier.predict_proba`` is built for batches: it validates its input, runs each of
the m networks in its own numba call and goes through scikit-learn's checks in the scaler and
the head. On one window every frame (the streaming predictor) that per-call machinery costs more
than the networks themselves. :class:`WindowScorer` reads the fitted arrays once and scores a
window with one numba call for all networks (stimulus, frozen-weight run, NHNF: the kernels the
batch path runs, on the same arrays) and the head compiled by
:func:`ttsnet.compiled_heads.compile_head`, so that its answer is
``predict_proba([window])[0, give]`` (to the last bit for the paper's RBF SVM with Platt
scaling). A head that cannot be compiled keeps scikit-learn's ``predict_proba``.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from sklearn.utils.validation import check_is_fitted

from ttsnet import filters
from ttsnet import snn_kernels as K
from ttsnet.compiled_heads import compile_head
from ttsnet.encoding import fit_length, stimulus_rows
from ttsnet.errors import ConfigError, InputError
from ttsnet.model import TTSNetClassifier, check_events
from ttsnet.nhnf import nhnf_csr
from ttsnet.quantize import quantize


@njit(cache=True)
def window_descriptor(levels, groups, v0, u0, a, b, c, d, post, delays, w, in_ptr, in_syn,
                      in_pre, in_delay, n_exc, max_delay, t_ms, i_stim, v_peak, use_network,
                      t_end, n_bins, by_time, by_window):
    """The NHNF descriptor (m * n_bins,) of one window's levels ``(L, m)``: network ``j``
    (row ``j`` of the stacked arrays, ``groups (m, V, P)``) is stimulated with column ``j`` and
    run with frozen weights for ``t_ms`` steps; without a network (``use_network`` False) the
    stimulus itself is binned. ``t_end``: the descriptor window in ms."""
    n_frames, n_nets = levels.shape
    n = v0.shape[1]
    n_stim = n_frames * groups.shape[2]
    stim_t = np.empty(n_stim, np.int32)
    stim_n = np.empty(n_stim, np.int32)
    v, u, cur, fired_ring, fired_cnt, queue, queue_cnt, rec_t, rec_n = K.frozen_work(
        n, max_delay, post.shape[1], t_ms)
    offsets = np.zeros(2, np.int64)
    ends = np.full(1, t_end, np.int64)
    out = np.empty(n_nets * n_bins)
    for j in range(n_nets):
        stimulus_rows(levels[:, j], groups[j], stim_t, stim_n)
        if use_network:
            offsets[1] = K.frozen_response(v0[j], u0[j], a[j], b[j], c[j], d[j], post[j],
                                           delays[j], w[j], in_ptr[j], in_syn[j], in_pre[j],
                                           in_delay[j], n_exc, max_delay, stim_t, stim_n, 0,
                                           n_stim, t_ms, i_stim, v_peak, v, u, cur, fired_ring,
                                           fired_cnt, queue, queue_cnt, rec_t, rec_n, 0)
            row = nhnf_csr(offsets, rec_t, rec_n, ends, n_bins, n, by_time, by_window, 1)
        else:
            offsets[1] = n_stim
            row = nhnf_csr(offsets, stim_t, stim_n, ends, n_bins, n, by_time, by_window, 1)
        out[j * n_bins:(j + 1) * n_bins] = row[0]
    return out


def _stacked_networks(model: TTSNetClassifier, n_neurons: int) -> tuple:
    """The model's networks as the stacked arrays :func:`window_descriptor` reads (row j:
    network j): ``v0, u0, a, b, c, d, post, delays, weights, in_ptr, in_syn, in_pre,
    in_delay``; one-row placeholders when the model has no network (the stimulus is binned)."""
    if not model.use_network:
        ints, reals = np.zeros((1, 1), np.int32), np.zeros((1, 1), np.float32)
        state = np.zeros((1, n_neurons), np.float32)
        return (state, state, reals, reals, reals, reals, ints, ints, reals, ints, ints, ints, ints)
    nets = model.networks_
    states = [net.initial_state() for net in nets]
    rows = [(*states[j], *net.neuron_parameters(), *net.kernel_arrays())
            for j, net in enumerate(nets)]
    return tuple(np.stack([row[k] for row in rows]) for k in range(len(rows[0])))


class WindowScorer:
    """p(give) of one (frames x channels) window, equal to
    ``model.predict_proba([window])[0, give]`` of the fitted ``model`` (``head="paper"``).

    The model's fitted arrays are read once, here: refitting the model later does not change
    the scorer (make a new one)."""

    def __init__(self, model: TTSNetClassifier):
        check_is_fitted(model, "classifier_")
        if model.head != "paper":
            raise ConfigError(f"a WindowScorer needs a model with probabilities (head='paper'), "
                              f"got head={model.head!r}")
        self.n_channels = int(model.n_features_in_)
        self._specs = list(model.feature_specs_)
        self._causal = model.filter_mode == "causal"
        self._lead_in = int(model.lead_in)
        self._low, self._high = model.quantizer_.low_, model.quantizer_.high_
        self._n_levels = int(model.quantizer_.n_levels)
        self._max_frames = model.max_frames
        self._groups = np.ascontiguousarray(np.stack(model.groups_), np.int32)
        self._mean, self._scale = model.scaler_.mean_, model.scaler_.scale_
        self._classifier = model.classifier_  # what a head compile_head cannot compile runs
        self._head = compile_head(self._classifier)
        config = model.snn_config()
        self._network = (*_stacked_networks(model, config.n_neurons), config.n_exc,
                         config.max_delay_ms, config.t_ms, np.float32(config.i_stim),
                         np.float32(config.v_peak), bool(model.use_network))
        self._nhnf = (int(model.n_bins), model.nhnf_axis == "time", model.nhnf_norm == "window")
        # the NHNF span of a window of n frames (TTSNetClassifier.descriptor_window_ms at tau 1)
        self._window_ms = np.array([model.descriptor_window_ms(n)
                                    for n in range(model.max_frames + 1)], np.int64)
        # compile (or load from numba's cache) the kernels now: a robot's first frame must not
        # wait seconds for the compiler
        self(np.zeros((self._lead_in + 1, self.n_channels)))

    def descriptor(self, window: np.ndarray) -> np.ndarray:
        """The NHNF descriptor (m * n_bins,) the head reads for ``window`` (frames x channels,
        finite, more than ``lead_in`` frames)."""
        try:
            window = check_events([window], self.n_channels, self._lead_in)[0]
        except InputError as error:  # the batch check names "event 0": here it is the window
            raise InputError(f"window: {str(error).removeprefix('event 0: ')}") from None
        features = filters.extract(window, self._specs, self._causal)[self._lead_in:]
        levels = fit_length(quantize(features, self._low, self._high, self._n_levels),
                            self._max_frames)
        return window_descriptor(levels, self._groups, *self._network,
                                 self._window_ms[levels.shape[0]], *self._nhnf)

    def __call__(self, window: np.ndarray) -> float:
        """p(give) for ``window`` (frames x channels)."""
        z = (self.descriptor(window) - self._mean) / self._scale
        if self._head is None:
            return float(self._classifier.predict_proba(z[None, :])[0, 1])
        return self._head(z)
