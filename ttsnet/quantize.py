"""Percentile quantisation of feature values onto discrete levels (paper eq. (6), section V.A).

Each selected feature is mapped from its training range [r1, r99] (percentiles 1 and 99) onto
``n_levels`` integer levels; values outside the range are clipped to the end levels.
"""

from __future__ import annotations

from numbers import Integral

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted
from ttsnet.checks import is_int
from ttsnet.errors import InputError
from ttsnet.sklearn_api import check_frames

N_LEVELS = 40  # paper section V.A: V = 40 levels per feature
PERCENTILES = (1.0, 99.0)  # paper eq. (6)
MAX_LEVELS = int(np.iinfo(np.int16).max)  # levels are int16


def quantize(x: np.ndarray, low: np.ndarray, high: np.ndarray, n_levels: int) -> np.ndarray:
    """Map ``x`` (L x m) onto integer levels ``0..n_levels-1`` column by column.

    ``level = floor((x - low) / (high - low) * n_levels)``, clipped to the level range. A
    constant feature (``high == low``) has no spread to divide by: every value maps to the
    middle level, so the feature carries no information instead of raising or dividing by zero.
    """
    if not is_int(n_levels, low=2, high=MAX_LEVELS):
        raise InputError(f"n_levels must be an integer in [2, {MAX_LEVELS}] (int16 levels), "
                         f"got {n_levels!r}")
    x, low, high = (np.asarray(a, dtype=np.float64) for a in (x, low, high))
    if not (np.isfinite(x).all() and np.isfinite(low).all() and np.isfinite(high).all()):
        raise InputError("quantize: x, low and high must be finite (fill dropouts first)")
    span = high - low
    constant = span <= 0.0
    safe_span = np.where(constant, 1.0, span)
    levels = np.floor((x - low) / safe_span * n_levels)
    levels = np.where(constant, n_levels // 2, levels)
    return np.clip(levels, 0, n_levels - 1).astype(np.int16)


class PercentileQuantizer(TransformerMixin, BaseEstimator):
    """Fit percentiles 1 and 99 of each column on training frames; transform to levels.

    ``fit`` and ``transform`` take a list of (L_k x m) arrays (one per event) or a single 2-D
    array of frames; ``transform`` returns the same structure with int16 levels.
    """

    _parameter_constraints: dict = {
        "n_levels": [Interval(Integral, 2, MAX_LEVELS, closed="both")],
        "percentiles": [tuple, list],
    }

    def __init__(self, n_levels: int = N_LEVELS, percentiles: tuple[float, float] = PERCENTILES):
        self.n_levels = n_levels
        self.percentiles = percentiles

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.transformer_tags.preserves_dtype = []  # the output is integer levels
        return tags

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        if len(self.percentiles) != 2:
            raise InputError(f"percentiles must be (low, high), got {self.percentiles!r}")
        lo, hi = self.percentiles
        if not 0.0 <= lo < hi <= 100.0:
            raise InputError(f"percentiles must satisfy 0 <= low < high <= 100, got {self.percentiles!r}")
        items, _ = check_frames(self, X, reset=True, allow_nan=False)
        self.low_, self.high_ = np.percentile(np.concatenate(items), [lo, hi], axis=0)
        return self

    def transform(self, X):
        check_is_fitted(self, ["low_", "high_"])
        items, single = check_frames(self, X, reset=False, allow_nan=False)
        out = [quantize(x, self.low_, self.high_, self.n_levels) for x in items]
        return out[0] if single else out
