"""Ishii et al.'s turn-taking features with an RBF SVM (paper section VI.C.3).

Normalisation: every channel is min-max normalised with the range [mu - sigma, mu + sigma]
taken from the training frames (mean and standard deviation of the channel), i.e.
x' = (x - (mu - sigma)) / (2 sigma), so mu - sigma maps to 0 and mu + sigma to 1. Using
mu +- sigma instead of the raw minimum and maximum keeps one outlier frame from squashing the
range; values beyond it are kept (not clipped), so no information is lost. A constant training
channel (sigma = 0) maps to 0.5.

Features: eleven per channel (M channels give 11 M features), computed on the normalised
signal x'_1..x'_L of the observed frames. Ishii et al. describe head movement by its amount
(MO), amplitude (AM) and frequency (FQ) and respiration by the descriptive statistics of its
inhalation phase (MIN, MAX, AMP, DUR, SLO) and the phase's start and end times (INT1, INT2);
that gives ten. The eleventh is the mean level (MEAN), the simplest descriptive statistic,
which none of the others carries (MIN / MAX fix only the extremes). The paper does not list
its eleven, so this is our reading:

    MO    mean |x'_{t+1} - x'_t|                      amount of movement a frame
    AM    standard deviation of x'                    oscillation amplitude (RMS)
    FQ    reversals of sign(x'_{t+1} - x'_t) / (2 (L - 1))   oscillation, cycles a frame
    MIN   min x'            MAX   max x'               extremes
    AMP   MAX - MIN                                   range
    DUR   |t_max - t_min|                             frames between the extremes (the phase)
    SLO   (MAX - MIN) / (t_max - t_min), signed       slope of the phase (+ rising), 0 if DUR = 0
    INT1  t_min             INT2  t_max                frames from the event start to each extreme
    MEAN  mean x'

(t_min, t_max: first frame index of the minimum and the maximum, from 0; flat runs, where
sign(0) is no direction, are skipped when counting reversals). Frames are 1/20 s at the paper's
20 Hz. Features are standardised on the training events before the SVM: an RBF kernel with
gamma in {0.1, 0.01, 0.001} assumes features of comparable scale.

Classifier: RBF SVM, C in {1, 10, 100} x gamma in {0.1, 0.01, 0.001}, chosen by stratified
five-fold cross-validation on the training split (mean F1 of the positive class), refitted on
the whole split. The feature standardisation is fitted once on the whole training split (it
uses no labels) and the kernel matrix is shared by the cells of one gamma
(:func:`grid_search_rbf_svm`). Grid cells run through joblib (``n_jobs``), so an enclosing
``joblib.parallel_backend("dask")`` spreads them over a Dask cluster. As in the paper the
model is trained on full events and evaluated on the first ``tau`` of each event.
"""

from __future__ import annotations

from numbers import Integral
from typing import Sequence

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.metrics import f1_score
from sklearn.metrics.pairwise import rbf_kernel
from sklearn.model_selection import StratifiedKFold
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted

from ttsnet.baselines.inputs import check_events, observed_prefixes
from ttsnet.sklearn_api import encode_labels, event_list_tags, give_labels, positive_score
from ttsnet.errors import InputError

FEATURE_NAMES = ("MO", "AM", "FQ", "MIN", "MAX", "AMP", "DUR", "SLO", "INT1", "INT2", "MEAN")
C_GRID = (1.0, 10.0, 100.0)  # section VI.C.3
GAMMA_GRID = (0.1, 0.01, 0.001)  # section VI.C.3


def ishii_features(x: np.ndarray) -> np.ndarray:
    """The eleven features of each channel of one (L x M) event: (M x 11), columns in
    :data:`FEATURE_NAMES` order (see the module docstring for definitions and units)."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise InputError(f"expected a non-empty (frames x channels) array, got shape {x.shape}")
    n = x.shape[0]
    cols = np.arange(x.shape[1])
    t_min, t_max = np.argmin(x, axis=0), np.argmax(x, axis=0)
    lo, hi = x[t_min, cols], x[t_max, cols]
    step = np.diff(x, axis=0)
    mo = np.abs(step).mean(axis=0) if n > 1 else np.zeros(x.shape[1])
    fq = _reversals(np.sign(step)) / (2.0 * (n - 1)) if n > 1 else np.zeros(x.shape[1])
    dt = (t_max - t_min).astype(np.float64)
    slo = np.divide(hi - lo, dt, out=np.zeros_like(dt), where=dt != 0)  # < 0: the maximum came first
    return np.stack([mo, x.std(axis=0), fq, lo, hi, hi - lo, np.abs(dt), slo,
                     t_min.astype(np.float64), t_max.astype(np.float64), x.mean(axis=0)], axis=1)


def _reversals(signs: np.ndarray) -> np.ndarray:
    """Per column, how often the sign of the non-zero steps changes (flat steps skipped:
    each zero takes the sign of the last non-zero step before it)."""
    rows = np.arange(signs.shape[0])[:, None]
    last = np.maximum.accumulate(np.where(signs != 0, rows, 0), axis=0)
    filled = np.take_along_axis(signs, last, axis=0)
    return np.count_nonzero((filled[1:] != filled[:-1]) & (filled[:-1] != 0), axis=0).astype(np.float64)


class IshiiClassifier(ClassifierMixin, BaseEstimator):
    """Ishii's features (eleven per channel) + grid-searched RBF SVM.

    Parameters (section VI.C.3):
        C_grid, gamma_grid: the SVM grid ({1, 10, 100} x {0.1, 0.01, 0.001}).
        cv: folds of the grid search on the training split (5).
        random_state: seed of the fold shuffling.
        n_jobs: joblib workers for the grid cells.
    """

    _parameter_constraints: dict = {
        "C_grid": ["array-like"],
        "gamma_grid": ["array-like"],
        "cv": [Interval(Integral, 2, None, closed="left")],
        "random_state": [Interval(Integral, 0, None, closed="left")],
        "n_jobs": [Integral, None],
    }

    def __init__(self, C_grid: Sequence[float] = C_GRID, gamma_grid: Sequence[float] = GAMMA_GRID,
                 cv: int = 5, random_state: int = 0, n_jobs: int = 1):
        self.C_grid = C_grid
        self.gamma_grid = gamma_grid
        self.cv = cv
        self.random_state = random_state
        self.n_jobs = n_jobs

    def __sklearn_tags__(self):
        return event_list_tags(super().__sklearn_tags__())

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: Sequence[np.ndarray], y) -> "IshiiClassifier":
        """Normalisation range and SVM from full training events."""
        if not len(self.C_grid) or not len(self.gamma_grid):
            raise InputError("C_grid and gamma_grid need at least one value each")
        X = check_events(X, None)
        self.classes_, y = encode_labels(y, len(X))
        self.n_features_in_ = X[0].shape[1]
        frames = np.concatenate(X)
        mu, sigma = frames.mean(axis=0), frames.std(axis=0)
        self.low_, self.span_ = mu - sigma, 2.0 * sigma
        features = self._features(X)
        self.scaler_ = StandardScaler().fit(features)
        z = self.scaler_.transform(features)
        n_splits = int(min(self.cv, np.bincount(y).min()))
        if n_splits >= 2:
            folds = list(StratifiedKFold(n_splits, shuffle=True, random_state=self.random_state).split(z, y))
            self.cv_results_ = grid_search_rbf_svm(z, y, self.C_grid, self.gamma_grid, folds, self.n_jobs)
            best = max(self.cv_results_, key=lambda r: r["f1"])  # first of equals, in grid order
            self.best_params_ = {"C": best["C"], "gamma": best["gamma"]}
        else:  # a class with a single event cannot be cross-validated: middle of the grid
            self.cv_results_ = []
            self.best_params_ = {"C": sorted(self.C_grid)[len(self.C_grid) // 2],
                                 "gamma": sorted(self.gamma_grid)[len(self.gamma_grid) // 2]}
        self.svm_ = SVC(kernel="rbf", **self.best_params_).fit(z, y)
        return self

    def normalise(self, x: np.ndarray) -> np.ndarray:
        """Min-max normalisation of one event onto the training [mu - sigma, mu + sigma]."""
        check_is_fitted(self, "low_")
        safe = np.where(self.span_ > 0, self.span_, 1.0)
        return np.where(self.span_ > 0, (x - self.low_) / safe, 0.5)

    def features(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """(n_events x 11 M) features of the first ``tau`` of each event."""
        check_is_fitted(self, "svm_")
        return self._features(observed_prefixes(check_events(X, self.n_features_in_), tau))

    def predict(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """Predicted labels from the first ``tau`` of each event (trained on full events)."""
        check_is_fitted(self, "svm_")
        return give_labels(self.classes_,
                           self.svm_.predict(self.scaler_.transform(self.features(X, tau))) == 1)

    def decision_function(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """Score of ``classes_[1]`` from the first ``tau`` of each event: the SVM's give
        decision value, negated when ``classes_[1]`` is keep (labels "give" / "keep")."""
        score = self.scores_at(X, tau)  # checks the fit first
        return positive_score(self.classes_, score)

    def predict_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray:
        """The evaluation protocol's entry point: :meth:`predict` on the first ``tau``."""
        return self.predict(events, tau)

    def scores_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray:
        """Give score for the ROC AUC: the SVM's decision value."""
        check_is_fitted(self, "svm_")
        return self.svm_.decision_function(self.scaler_.transform(self.features(events, tau)))

    def _features(self, X: list[np.ndarray]) -> np.ndarray:
        return np.stack([ishii_features(self.normalise(x)).ravel() for x in X])


def grid_search_rbf_svm(z: np.ndarray, y: np.ndarray, C_grid: Sequence[float],
                        gamma_grid: Sequence[float], folds: list, n_jobs: int = 1) -> list[dict]:
    """Mean cross-validated F1 (class 1) of an RBF SVM for every (C, gamma), C outer.

    The RBF kernel matrix is computed once per gamma and every (C, fold) cell fits a
    precomputed-kernel SVM on its rows and columns: the same SVMs as ``kernel="rbf"``, without
    recomputing 11 M-dimensional distances in every fit (about ten times faster here)."""
    from joblib import Parallel, delayed

    cells = []
    for gamma in gamma_grid:
        kernel = rbf_kernel(z, gamma=float(gamma))
        cells += [(C, gamma, kernel, train, test) for C in C_grid for train, test in folds]
    scores = Parallel(n_jobs=n_jobs)(delayed(_cell_f1)(kernel, y, train, test, C)
                                     for C, gamma, kernel, train, test in cells)
    results = []
    for C in C_grid:
        for gamma in gamma_grid:
            mine = [f for (c, g, *_), f in zip(cells, scores) if c == C and g == gamma]
            results.append({"C": float(C), "gamma": float(gamma), "f1": float(np.mean(mine))})
    return results


def _cell_f1(kernel: np.ndarray, y: np.ndarray, train: np.ndarray, test: np.ndarray, C: float) -> float:
    svm = SVC(kernel="precomputed", C=float(C)).fit(kernel[np.ix_(train, train)], y[train])
    return f1_score(y[test], svm.predict(kernel[np.ix_(test, train)]), zero_division=0)


def ishii_method(context) -> IshiiClassifier:
    """Factory for :data:`ttsnet.evaluate.METHODS`."""
    data = context.data
    return IshiiClassifier(random_state=context.config.seed).fit(data.train_events, data.train_labels)
