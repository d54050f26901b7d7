"""The five Table 3 baselines on the trigram observation: Naive Bayes, linear and RBF SVMs,
decision tree, random forest (section V.D), each grid-searched on the training subjects only."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import sparse
from sklearn.base import BaseEstimator, clone
from sklearn.calibration import CalibratedClassifierCV
from sklearn.ensemble import RandomForestClassifier
from sklearn.frozen import FrozenEstimator
from sklearn.model_selection import GridSearchCV, GroupKFold, StratifiedKFold
from sklearn.naive_bayes import CategoricalNB
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import OneHotEncoder
from sklearn.svm import SVC
from sklearn.tree import DecisionTreeClassifier

from ttsnet.errors import InputError
from ttsnet.next_instrument.sequences import ORDER, random_oversample, validate_observations

BASELINES = ("naive_bayes", "linear_svm", "rbf_svm", "decision_tree", "random_forest")


class RowCountSVC(SVC):
    """:class:`~sklearn.svm.SVC` that hands libsvm each distinct (row, label) pair once,
    weighted by how often it occurs.

    The SVM's objective sums ``C * sample_weight * hinge`` over rows, so k copies of a row and
    one row of weight k have the same optimum. A trigram observation takes few distinct values
    and random over-sampling only repeats rows, so libsvm's cost (worse than quadratic in its
    rows) follows the distinct pairs instead of the requests.
    """

    def fit(self, X, y, sample_weight=None) -> "RowCountSVC":
        X = X if sparse.issparse(X) else np.asarray(X)
        y = np.asarray(y)
        if X.ndim != 2 or y.shape != (X.shape[0],):
            raise InputError(f"RowCountSVC.fit: X must be 2-D with one label per row, got X "
                             f"{X.shape} and y {y.shape}")
        weight = (np.ones(y.size) if sample_weight is None
                  else np.asarray(sample_weight, dtype=np.float64))
        _, row = np.unique(row_keys(X), axis=0, return_inverse=True)
        _, label = np.unique(y, return_inverse=True)
        pair, first, inverse = np.unique(row.ravel() * (label.max() + 1) + label.ravel(),
                                         return_index=True, return_inverse=True)
        return super().fit(X[first], y[first], sample_weight=np.bincount(
            inverse.ravel(), weights=weight, minlength=pair.size))


def row_keys(X) -> np.ndarray:
    """A dense array whose equal rows are exactly the equal rows of ``X`` (dense or sparse): a
    sparse row becomes its sorted column indices then its values, padded with -1 and 0 to the
    longest row, so a one-hot matrix costs its non-zeros, not its width."""
    if not sparse.issparse(X):
        return np.asarray(X)
    X = sparse.csr_array(X, copy=True)
    X.sum_duplicates()
    X.eliminate_zeros()
    nnz = np.diff(X.indptr)
    width = int(nnz.max(initial=0))
    rows = np.repeat(np.arange(X.shape[0]), nnz)
    column = np.arange(X.nnz) - np.repeat(X.indptr[:-1], nnz)
    keys = np.full((X.shape[0], 2 * width), -1.0)
    keys[:, width:] = 0.0
    keys[rows, column] = X.indices
    keys[rows, width + column] = X.data
    return keys


def make_baseline(name: str, n_symbols: int, random_state: int
                  ) -> tuple[BaseEstimator, dict[str, list[Any]]]:
    """A fresh baseline on the trigram and its log-linear parameter grid, by name.

    Naive Bayes sees the ids as categories; the others see them one-hot encoded (an id is a
    name, not a quantity), over the full alphabet of ``n_symbols`` ids.
    """
    def one_hot(estimator: BaseEstimator) -> BaseEstimator:
        encoder = OneHotEncoder(categories=[list(range(n_symbols))] * ORDER, dtype=np.float64)
        return make_pipeline(encoder, estimator)

    if name == "naive_bayes":
        return CategoricalNB(min_categories=n_symbols), {"alpha": list(np.logspace(-3, 1, 5))}
    if name == "linear_svm":
        return one_hot(RowCountSVC(kernel="linear")), {
            "rowcountsvc__C": list(np.logspace(-3, 2, 6))}
    if name == "rbf_svm":
        return one_hot(RowCountSVC(kernel="rbf")), {
            "rowcountsvc__C": list(np.logspace(-1, 3, 5)),
            "rowcountsvc__gamma": list(np.logspace(-2, 1, 4))}
    if name == "decision_tree":
        return one_hot(DecisionTreeClassifier(random_state=random_state)), {
            "decisiontreeclassifier__max_depth": [2, 4, 8, 16, 32],
            "decisiontreeclassifier__min_samples_leaf": [1, 2, 4, 8]}
    if name == "random_forest":
        return one_hot(RandomForestClassifier(n_estimators=100, random_state=random_state)), {
            "randomforestclassifier__max_depth": [4, 8, 16, 32]}
    raise InputError(f"unknown baseline {name!r}; expected one of {', '.join(BASELINES)}")


def inner_groups(groups: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Inner-CV groups: the subject when the training split has two or more, else the original
    row (so over-sampled repeats of a row never sit on both sides of an inner split)."""
    return groups[rows] if np.unique(groups).size >= 2 else rows


def fit_baseline(name: str, X: np.ndarray, y: np.ndarray, groups: np.ndarray, n_symbols: int,
                 random_state: int, oversample: bool = True) -> BaseEstimator:
    """Grid-search a baseline on the training split only (group-aware inner CV, weighted F1);
    the refitted best estimator, with ``predict_proba``. ``oversample``: the paper's random
    over-sampling of the training rows (section V.D)."""
    X, y, groups = validate_observations(X, y, groups)
    if groups is None or np.unique(y).size < 2:
        raise InputError(f"{name}: needs subject groups and at least two instruments in the "
                         f"training split, got instruments {np.unique(y).tolist()}")
    rng = np.random.default_rng(random_state)
    rows = random_oversample(y, rng) if oversample else np.arange(y.size)
    estimator, grid = make_baseline(name, n_symbols, random_state)
    inner = inner_groups(groups, rows)
    search = GridSearchCV(estimator, grid, scoring="f1_weighted",
                          cv=GroupKFold(min(5, np.unique(inner).size)))
    search.fit(X[rows], y[rows], groups=inner)
    if name not in ("linear_svm", "rbf_svm"):
        return search.best_estimator_
    # An SVM has no probabilities of its own: Platt scaling on (up to) 5-fold out-of-fold
    # decisions, the SVM itself refitted on every row (ensemble=False), so its predictions stay
    # the fit's; with a class of one row, on the fitted SVM's own training decisions
    folds = min(5, int(np.unique(y[rows], return_counts=True)[1].min()))
    if folds >= 2:
        calibrated = CalibratedClassifierCV(clone(search.best_estimator_), method="sigmoid",
                                            ensemble=False, cv=StratifiedKFold(folds))
    else:
        own = np.arange(rows.size)  # one "fold" whose test rows are the training rows
        calibrated = CalibratedClassifierCV(FrozenEstimator(search.best_estimator_),
                                            method="sigmoid", cv=[(own, own)])
    return calibrated.fit(X[rows], y[rows])


def predicted_ids(model: BaseEstimator, X: np.ndarray) -> np.ndarray:
    """The instrument ids ``model`` predicts (for a Platt-scaled SVM, the SVM's own decision,
    which Table 3 scores, not the argmax of its calibrated probabilities)."""
    if isinstance(model, CalibratedClassifierCV):
        estimator = model.calibrated_classifiers_[0].estimator
        return getattr(estimator, "estimator", estimator).predict(X)  # unwrap FrozenEstimator
    return model.predict(X)


