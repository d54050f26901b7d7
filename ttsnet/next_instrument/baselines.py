"""The five Table 3 baselines on the trigram observation: Naive Bayes, linear and RBF SVMs,
decision tree, random forest (section V.D), each grid-searched on the training subjects only."""

from __future__ import annotations

from typing import Any

import numpy as np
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
        return one_hot(SVC(kernel="linear")), {"svc__C": list(np.logspace(-3, 2, 6))}
    if name == "rbf_svm":
        return one_hot(SVC(kernel="rbf")), {"svc__C": list(np.logspace(-1, 3, 5)),
                                             "svc__gamma": list(np.logspace(-2, 1, 4))}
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


