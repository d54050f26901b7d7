"""Preprocessing of cue streams (paper section VI.B), scikit-learn style, fit on training data only.

Three steps, each a transformer over a list of (L x M) arrays (recordings or events; a single 2-D
array also works) and each causal, so the same fitted statistics run frame by frame
(:class:`CausalPreprocessor`):

1. :class:`DropoutFiller`: a NaN (dropout) takes the channel's last valid value; frames before
   the first valid value take the training mean of that channel (the only value known without
   looking ahead).
2. :class:`EWMASmoother`: exponentially weighted moving average, weight ``alpha = 0.2`` on the new
   sample (paper section VI.B): ``y[t] = alpha x[t] + (1 - alpha) y[t-1]``, ``y[0] = x[0]``.
3. :class:`ZNormalizer`: ``mode="global"`` uses the grand mean and pooled within-recording
   variance of the training data; ``mode="recording"`` each recording's own mean and standard
   deviation (offline: it looks at the whole recording); ``mode="causal"`` running per-recording
   statistics up to and including the current frame, pooled with the training statistics as a
   prior worth ``prior_frames`` frames.

Apply the steps to whole recordings and cut events afterwards (``Corpus.with_signals`` then
``Corpus.event_segments``), so an event's first frames see the stream before it.
The numerical kernels are plain ``@njit`` functions carrying their state explicitly; the batch
transforms and the streaming step call the same kernels, so both give identical numbers.
"""

from __future__ import annotations

import math
import warnings
from numbers import Real

import numpy as np
from numba import njit
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.pipeline import Pipeline
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted
from ttsnet.checks import is_real
from ttsnet.errors import InputError
from ttsnet.sklearn_api import check_frames

ZNORM_MODES = ("global", "recording", "causal")


# --------------------------------------------------------------------------- kernels
@njit(cache=True)
def _fill_kernel(x, last):  # pragma: no cover - compiled
    """Forward fill NaNs of x (L, M) in place of a copy; ``last`` (M,) carries the state."""
    out = np.empty_like(x)
    for t in range(x.shape[0]):
        for j in range(x.shape[1]):
            v = x[t, j]
            if np.isnan(v):
                out[t, j] = last[j]
            else:
                out[t, j] = v
                last[j] = v
    return out


@njit(cache=True)
def _ewma_kernel(x, alpha, state, started):  # pragma: no cover - compiled
    """EWMA of x (L, M); ``state`` (M,) is y[t-1], ``started[0]`` whether it holds a value."""
    out = np.empty_like(x)
    for t in range(x.shape[0]):
        if not started[0]:
            for j in range(x.shape[1]):
                state[j] = x[t, j]
            started[0] = True
        else:
            for j in range(x.shape[1]):
                state[j] = alpha * x[t, j] + (1.0 - alpha) * state[j]
        for j in range(x.shape[1]):
            out[t, j] = state[j]
    return out


@njit(cache=True)
def _running_z_kernel(x, prior, count, mean, m2, min_var):  # pragma: no cover - compiled
    """Causal z-score of x (L, M).

    The recording's own running mean/sum of squares (Welford: ``count``, ``mean``, ``m2``,
    carried) are pooled with the prior ``prior = (n0, mean0 (M,), var0 (M,))``: mean =
    (n0 mean0 + n mean) / (n0 + n), var = (n0 var0 + m2) / (n0 + n). The offset between the prior
    mean and this recording does not inflate the variance (pooled, as in the global mode).
    """
    n0, mean0, var0 = prior
    out = np.empty_like(x)
    for t in range(x.shape[0]):
        count[0] += 1.0
        n = count[0]
        for j in range(x.shape[1]):
            delta = x[t, j] - mean[j]
            mean[j] += delta / n
            m2[j] += delta * (x[t, j] - mean[j])
            mu = (n0 * mean0[j] + n * mean[j]) / (n0 + n)
            var = (n0 * var0[j] + m2[j]) / (n0 + n)
            if var < min_var[j]:
                var = min_var[j]
            out[t, j] = (x[t, j] - mu) / np.sqrt(var)
    return out


# --------------------------------------------------------------------------- plain functions
def _as_2d(x, name: str, finite: bool) -> tuple[np.ndarray, bool]:
    a = np.asarray(x)
    if a.dtype.kind not in "fiub":
        raise InputError(f"{name}: expected a numeric array, got dtype {a.dtype}")
    a = a.astype(np.float64)
    was_1d = a.ndim == 1
    if was_1d:
        a = a[:, None]
    if a.ndim != 2:
        raise InputError(f"{name}: expected an (L,) or (L, M) array, got shape {a.shape}")
    if finite and not np.isfinite(a).all():
        raise InputError(f"{name}: input contains NaN or inf (fill dropouts first, e.g. with "
                         "DropoutFiller)")
    if not finite and np.isinf(a).any():
        raise InputError(f"{name}: input contains inf")
    return np.ascontiguousarray(a), was_1d


def fill_last(x: np.ndarray, initial) -> np.ndarray:
    """Causal dropout fill: each NaN takes the last valid value of its channel; before any
    valid value, ``initial`` (scalar or (M,)). Never looks ahead. Same shape as ``x``."""
    a, was_1d = _as_2d(x, "fill_last", finite=False)
    init = _per_channel(initial, a.shape[1], "fill_last: initial")
    if not np.isfinite(init).all():
        raise InputError("fill_last: initial values must be finite")
    out = _fill_kernel(a, init)
    return out[:, 0] if was_1d else out


def ewma(x: np.ndarray, alpha: float = 0.2) -> np.ndarray:
    """Causal EWMA along axis 0, ``y[t] = alpha x[t] + (1 - alpha) y[t-1]``, ``y[0] = x[0]``."""
    _check_alpha(alpha)
    a, was_1d = _as_2d(x, "ewma", finite=True)
    out = _ewma_kernel(a, float(alpha), np.zeros(a.shape[1]), np.zeros(1, dtype=np.bool_))
    return out[:, 0] if was_1d else out


def running_zscore(x: np.ndarray, prior_mean, prior_var, prior_frames: float = 20.0,
                   min_var: float = 1e-12) -> np.ndarray:
    """Causal per-recording z-score: running mean/variance up to and including frame t,
    pooled with (prior_mean, prior_var) counted as ``prior_frames`` frames (see the kernel)."""
    a, was_1d = _as_2d(x, "running_zscore", finite=True)
    m = a.shape[1]
    mean, var = (_per_channel(v, m, f"running_zscore: {name}")
                 for v, name in ((prior_mean, "prior_mean"), (prior_var, "prior_var")))
    if not (0 <= prior_frames < math.inf) or not np.isfinite(mean).all() \
            or not (np.isfinite(var) & (var >= 0)).all() or not 0 <= min_var < math.inf:
        raise InputError("running_zscore: prior_frames and min_var must be finite and >= 0, the "
                         "prior mean finite and the prior variance finite and >= 0")
    floor = np.maximum(np.full(m, float(min_var)), 1e-12)
    out = _running_z_kernel(a, (float(prior_frames), mean, var), np.zeros(1), np.zeros(m),
                            np.zeros(m), floor)
    return out[:, 0] if was_1d else out


def _per_channel(value, m: int, what: str) -> np.ndarray:
    """``value`` (one number, or one per channel) as an (m,) float64 array, else a clear error."""
    a = np.asarray(value, dtype=np.float64)
    if a.ndim > 1 or (a.ndim == 1 and a.size != m):
        raise InputError(f"{what}: expected one value or one per channel ({m}), got shape {a.shape}")
    return np.broadcast_to(a, (m,)).copy()


def _check_alpha(alpha) -> None:
    if not is_real(alpha) or not 0.0 < alpha <= 1.0:
        raise InputError(f"EWMA weight alpha must lie in (0, 1], got {alpha!r}")


# --------------------------------------------------------------------------- transformers
def _result(items: list[np.ndarray], single: bool):
    return items[0] if single else items


class EmptyChannelWarning(UserWarning):
    """A channel had no valid training frame (recorded by none of the training subjects)."""


class DropoutFiller(TransformerMixin, BaseEstimator):
    """Fill NaN dropouts causally by the last valid value; before it, the training mean.

    A channel without any valid training frame has no mean to start from: its fill value is 0,
    with an :class:`EmptyChannelWarning`. Nothing could be learnt from it, and the z-score maps
    it to 0 as a channel constant in training (:class:`ZNormalizer`).

    Attributes after fit: ``fill_value_`` (M,) per-channel mean of the valid training frames,
    ``empty_`` (M,) bool, the channels without one.
    """

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = True  # NaN is a dropout, the input this step exists for
        return tags

    def fit(self, X, y=None):
        items, _ = check_frames(self, X, reset=True, allow_nan=True)
        allx = np.concatenate(items)
        self.empty_ = np.isnan(allx).all(axis=0)
        if self.empty_.any():
            warnings.warn(f"DropoutFiller.fit: channels {np.flatnonzero(self.empty_).tolist()} "
                          f"have no valid training frame; their fill value is 0",
                          EmptyChannelWarning, stacklevel=2)
        self.fill_value_ = np.zeros(allx.shape[1])
        self.fill_value_[~self.empty_] = np.nanmean(allx[:, ~self.empty_], axis=0)
        return self

    def transform(self, X):
        check_is_fitted(self)
        items, single = check_frames(self, X, reset=False, allow_nan=True)
        return _result([_fill_kernel(a, self.fill_value_.copy()) for a in items], single)


class EWMASmoother(TransformerMixin, BaseEstimator):
    """Causal EWMA smoothing, weight ``alpha`` on the new sample (paper VI.B: 0.2)."""

    _parameter_constraints: dict = {"alpha": [Interval(Real, 0, 1, closed="right")]}

    def __init__(self, alpha: float = 0.2):
        self.alpha = alpha

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        check_frames(self, X, reset=True, allow_nan=False)
        return self

    def transform(self, X):
        check_is_fitted(self)
        items, single = check_frames(self, X, reset=False, allow_nan=False)
        return _result([ewma(a, self.alpha) for a in items], single)


class ZNormalizer(TransformerMixin, BaseEstimator):
    """z-normalisation (paper VI.B) from training statistics.

    ``mode``: ``"global"`` (grand mean, pooled within-recording variance of the training data),
    ``"recording"`` (each recording's own mean/std, offline: sees the whole recording) or
    ``"causal"`` (running per-recording mean/variance up to frame t, pooled with the training
    statistics weighted as ``prior_frames`` frames; 20 frames = 1 s at 20 Hz).
    A channel whose variance is below ``min_std**2`` is scaled by ``min_std`` instead of
    dividing by zero. A channel constant within every training recording (up to round-off:
    the EWMA turns a constant 1.5 into 1.5000000000000002) carries nothing a model could learn;
    it maps to exactly 0 in every mode, whatever its value, rather than to round-off noise
    blown up by ``1 / min_std``.

    Attributes after fit: ``mean_`` (M,), ``var_`` (M,), ``scale_`` (M,) =
    sqrt(max(var_, min_std^2)), ``constant_`` (M,) bool.
    """

    _parameter_constraints: dict = {
        "mode": [StrOptions(set(ZNORM_MODES))],
        "prior_frames": [Interval(Real, 0, None, closed="left")],
        "min_std": [Interval(Real, 0, None, closed="neither")],
    }

    def __init__(self, mode: str = "global", prior_frames: float = 20.0, min_std: float = 1e-6):
        self.mode = mode
        self.prior_frames = prior_frames
        self.min_std = min_std

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        # global and per-recording statistics skip NaN; the running kernel needs every frame
        tags.input_tags.allow_nan = self.mode != "causal"
        return tags

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        items, _ = check_frames(self, X, reset=True, allow_nan=self.mode != "causal")
        allx = np.concatenate(items)
        if np.isnan(allx).all(axis=0).any():
            raise InputError("ZNormalizer.fit: a channel has no valid training frame")
        self.mean_ = np.nanmean(allx, axis=0)
        # pooled within-recording variance: sum_r sum_t (x - mean_r)^2 / (N - R)
        ss = np.zeros(allx.shape[1])
        dof = np.zeros(allx.shape[1])
        for a in items:
            n_valid = (~np.isnan(a)).sum(axis=0)
            has = n_valid > 0
            mu = np.where(has, np.nanmean(np.where(has, a, 0.0), axis=0), 0.0)
            ss += np.nansum((a - mu) ** 2, axis=0)
            dof += np.maximum(n_valid - 1, 0)
        self.var_ = np.where(dof > 0, ss / np.maximum(dof, 1), np.nanvar(allx, axis=0))
        self.scale_ = np.sqrt(np.maximum(self.var_, self.min_std ** 2))
        # round-off of a few operations on the largest magnitude: below it nothing varies
        round_off = 64.0 * np.finfo(np.float64).eps * np.nanmax(np.abs(allx), axis=0)
        self.constant_ = np.sqrt(self.var_) <= round_off
        return self

    def transform(self, X):
        check_is_fitted(self)
        items, single = check_frames(self, X, reset=False, allow_nan=self.mode != "causal")
        if self.mode == "global":
            out = [(a - self.mean_) / self.scale_ for a in items]
        elif self.mode == "recording":
            out = []
            for a in items:
                mu = np.nanmean(a, axis=0) if np.isfinite(a).any() else self.mean_
                sd = np.nanstd(a, axis=0)
                sd = np.where(np.isfinite(sd) & (sd >= self.min_std), sd, self.scale_)
                out.append((a - np.where(np.isfinite(mu), mu, self.mean_)) / sd)
        else:
            out = [running_zscore(a, self.mean_, self.var_, self.prior_frames, self.min_std ** 2)
                   for a in items]
        for z in out:
            z[:, self.constant_] = np.where(np.isnan(z[:, self.constant_]), np.nan, 0.0)
        return _result(out, single)


def make_preprocessor(alpha: float = 0.2, mode: str = "global", prior_frames: float = 20.0) -> Pipeline:
    """The paper's preprocessing as an (unfitted) sklearn Pipeline: fill -> EWMA -> z-score."""
    return Pipeline([("fill", DropoutFiller()), ("ewma", EWMASmoother(alpha)),
                     ("znorm", ZNormalizer(mode=mode, prior_frames=prior_frames))])


class CausalPreprocessor:
    """Frame-by-frame version of a fitted fill -> EWMA -> z-score pipeline (same statistics).

    ``step(frame)`` maps one (M,) frame to one (M,) frame; ``reset()`` starts a new recording.
    Feeding a recording frame by frame gives exactly the batch transform of the pipeline.
    ``mode="recording"`` is offline and cannot run frame by frame (ValueError).
    """

    def __init__(self, pipeline: Pipeline):
        steps = dict(pipeline.named_steps) if isinstance(pipeline, Pipeline) else None
        if not steps or [type(s) for s in steps.values()] != [DropoutFiller, EWMASmoother, ZNormalizer]:
            raise InputError("CausalPreprocessor needs a Pipeline of DropoutFiller, EWMASmoother "
                             "and ZNormalizer (see make_preprocessor)")
        self.filler, self.smoother, self.normalizer = steps.values()
        for s in (self.filler, self.smoother, self.normalizer):
            check_is_fitted(s)
        if self.normalizer.mode == "recording":
            raise InputError("CausalPreprocessor: ZNormalizer mode 'recording' looks at the whole "
                             "recording; use 'global' or 'causal' for streaming")
        self.n_features = int(self.filler.n_features_in_)
        # found once here, not every frame: the step is on the streaming hot path
        self._constant = np.flatnonzero(self.normalizer.constant_)
        # frames no larger than this cannot overflow: |z| <= 2e100 and the running sums of
        # squares grow by at most 4e200 a frame (the smallest scale divides)
        smallest = (float(np.min(self.normalizer.scale_)) if self.normalizer.mode == "global"
                    else max(self.normalizer.min_std, 1e-6))
        self._safe = 1e100 * min(1.0, smallest)
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next frame is the first frame of a recording."""
        z = self.normalizer
        self._last = self.filler.fill_value_.copy()
        self._ewma = np.zeros(self.n_features)
        self._started = np.zeros(1, dtype=np.bool_)
        self._prior = (float(z.prior_frames), z.mean_.copy(), z.var_.copy())
        self._count = np.zeros(1)
        self._mean = np.zeros(self.n_features)
        self._m2 = np.zeros(self.n_features)
        self._floor = np.full(self.n_features, max(z.min_std ** 2, 1e-12))

    def step(self, frame) -> np.ndarray:
        """Preprocess one (M,) frame (NaN = dropout); returns the (M,) preprocessed frame."""
        try:
            x = np.asarray(frame)
            complex_frame = x.dtype.kind == "c"  # a float cast would drop the imaginary part
            x = x.astype(np.float64, copy=False)
        except (TypeError, ValueError) as error:
            raise InputError(f"CausalPreprocessor.step: expected a frame of numbers, {error}") from None
        if complex_frame:
            raise InputError("CausalPreprocessor.step: complex values are not supported")
        if x.shape != (self.n_features,):
            raise InputError(f"CausalPreprocessor.step: expected a ({self.n_features},) frame, "
                             f"got shape {x.shape}")
        if np.fmax.reduce(np.abs(x)) <= self._safe:  # NaN-blind; an all-NaN frame is guarded
            return self._advance(x)
        if np.isinf(x).any():
            raise InputError("CausalPreprocessor.step: frame contains inf")
        # a frame this large may overflow the statistics: keep the state to restore it
        state = (self._last, self._ewma, self._started, self._count, self._mean, self._m2)
        before = [a.copy() for a in state]  # the kernels update the stream state in place
        with np.errstate(over="ignore", invalid="ignore"):
            z = self._advance(x)
        # the running statistics overflow too (a causal z-score pools the frame into them)
        overflow = ~np.isfinite(z) | ~np.isfinite(self._ewma) | ~np.isfinite(self._m2)
        if overflow.any():
            for a, b in zip(state, before):
                a[...] = b
            raise InputError(f"CausalPreprocessor.step: channels {np.flatnonzero(overflow).tolist()} "
                             f"of this frame are too large to normalise (their statistics "
                             f"overflow); the frame was not taken into the stream")
        return z

    def _advance(self, x: np.ndarray) -> np.ndarray:
        x = _fill_kernel(x[None, :], self._last)
        x = _ewma_kernel(x, float(self.smoother.alpha), self._ewma, self._started)
        if self.normalizer.mode == "global":
            z = (x[0] - self.normalizer.mean_) / self.normalizer.scale_
        else:
            z = _running_z_kernel(x, self._prior, self._count, self._mean, self._m2, self._floor)[0]
        if self._constant.size:
            z[self._constant] = 0.0
        return z
