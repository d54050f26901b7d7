"""The base classifiers TTSNet puts on its NHNF descriptors, each with its grid (section VI.C.1).

Each grid is searched by 5-fold cross-validation on the training split only; the grids are
log-linear where the parameter is a scale (C, gamma, smoothing).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.calibration import CalibratedClassifierCV
from sklearn.ensemble import AdaBoostClassifier, ExtraTreesClassifier, RandomForestClassifier
from sklearn.model_selection import GridSearchCV, StratifiedKFold
from sklearn.naive_bayes import GaussianNB
from sklearn.svm import SVC
from sklearn.tree import DecisionTreeClassifier
from ttsnet.errors import InputError

CLASSIFIERS = ("naive_bayes", "svm", "decision_tree", "random_forest", "extra_trees", "adaboost")


class FixedOrderForest(RandomForestClassifier):
    """A random forest that grows its trees on ``n_jobs`` workers but sums their probabilities
    on one: scikit-learn adds the trees' votes in threads in whatever order they finish, so two
    predictions of one fitted forest differed in the last bit (and a threshold chosen on them)."""

    def predict_proba(self, X):
        n_jobs, self.n_jobs = self.n_jobs, 1
        try:
            return super().predict_proba(X)
        finally:
            self.n_jobs = n_jobs


def make_classifier(name: str, random_state: int) -> tuple[BaseEstimator, dict[str, list[Any]]]:
    """A fresh estimator and its parameter grid, by name (one of :data:`CLASSIFIERS`)."""
    if name == "naive_bayes":
        return GaussianNB(), {"var_smoothing": list(np.logspace(-9, -3, 4))}
    if name == "svm":
        return SVC(kernel="rbf", random_state=random_state), {
            "C": [1.0, 10.0, 100.0],
            "gamma": ["scale", 0.01, 0.1],
        }
    if name == "decision_tree":
        return DecisionTreeClassifier(random_state=random_state), {
            "max_depth": [3, 6, 12, None],
            "min_samples_leaf": [1, 5],
        }
    if name == "random_forest":
        return RandomForestClassifier(n_estimators=100, random_state=random_state), {
            "max_depth": [8, None],
            "max_features": ["sqrt", 0.3],
        }
    if name == "extra_trees":
        return ExtraTreesClassifier(n_estimators=100, random_state=random_state), {
            "max_depth": [8, None],
            "max_features": ["sqrt", 0.3],
        }
    if name == "adaboost":
        return AdaBoostClassifier(random_state=random_state), {
            "n_estimators": [50, 100],
            "learning_rate": [0.3, 1.0],
        }
    raise InputError(f"unknown classifier {name!r}; expected one of {', '.join(CLASSIFIERS)}")


def best_params(name: str, X: np.ndarray, y: np.ndarray, random_state: int, cv: int = 5,
                n_jobs: int = 1) -> dict[str, Any]:
    """Grid-search ``name`` on (X, y) with stratified ``cv``-fold CV scored by F1 of class 1."""
    estimator, grid = make_classifier(name, random_state)
    n_splits = int(min(cv, np.bincount(y).min()))
    if n_splits < 2:
        return {}  # too few examples of a class to cross-validate: keep the defaults
    search = GridSearchCV(
        estimator, grid, scoring="f1",
        cv=StratifiedKFold(n_splits, shuffle=True, random_state=random_state),
        n_jobs=n_jobs, refit=False,
    )
    search.fit(X, y)
    return dict(search.best_params_)


def fit_classifier(name: str, params: dict[str, Any], X: np.ndarray, y: np.ndarray,
                   random_state: int) -> BaseEstimator:
    """Fit the final estimator with the chosen parameters.

    An SVM has no probabilities of its own: it is wrapped in a sigmoid (Platt) calibration on
    internal cross-validated decision values, fitted once on all the data (``ensemble=False``),
    so its predictions are those of one SVM trained on everything."""
    estimator, _ = make_classifier(name, random_state)
    estimator.set_params(**params)
    if name == "svm":
        folds = int(min(5, np.bincount(y).min()))
        if folds >= 2:
            estimator = CalibratedClassifierCV(estimator, method="sigmoid", ensemble=False,
                                               cv=StratifiedKFold(folds, shuffle=True, random_state=random_state))
    return estimator.fit(X, y)
