"""``rf-stats`` baseline: a random forest on per-channel summary statistics of the prefix (issue 11).

It asks whether TTSNet's spiking machinery beats a plain, strong learner that sees the same
thing: the same preprocessed events, the same partial-observation regime (trained on every
training event's first ``tau`` for each of ``train_taus``), the same decision rule (a threshold
per training tau chosen for give-F1 on inner folds grouped by subject, :mod:`ttsnet.heads`).

Statistics of each of the M channels over the observed frames x[0..k-1] (k = ceil(tau L)):

    MEAN, STD, MIN, MAX, LAST (x[k-1]), DELTA (x[k-1] - x[0]), SLOPE (least-squares slope, per frame)

so 7 M features. The inner folds' forests (one per fold, pooled over the training taus) are
kept as an ensemble (:class:`ttsnet.heads.InnerEnsemble`). A forest: ``n_estimators`` trees, each on a bootstrap of
:data:`MAX_SAMPLES` of the rows, ``min_samples_leaf`` chosen on the inner folds from
:data:`LEAF_GRID`, balanced class weights; its give score is its p(give).
"""

from __future__ import annotations

from numbers import Integral
from typing import Sequence

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted

from ttsnet.baselines.inputs import check_events, observed_prefixes
from ttsnet.classifiers import FixedOrderForest
from ttsnet.encoding import prefix_length
from ttsnet.heads import check_fractions, select_head, threshold_for
from ttsnet.model import DEFAULT_TRAIN_TAUS, OBJECTIVE_TAUS
from ttsnet.sklearn_api import encode_labels, event_list_tags, give_labels, positive_score

STATISTICS = ("MEAN", "STD", "MIN", "MAX", "LAST", "DELTA", "SLOPE")
LEAF_GRID = (5, 20)  # min_samples_leaf: a deep forest and a smoother one
MAX_SAMPLES = 0.25  # bootstrap rows per tree, as a fraction of the training rows


def summary_statistics(x: np.ndarray) -> np.ndarray:
    """(M x 7) statistics of one (k x M) prefix, columns in :data:`STATISTICS` order."""
    k = x.shape[0]
    t = np.arange(k) - (k - 1) / 2.0
    denominator = float(np.sum(t * t))
    slope = (t @ (x - x.mean(axis=0))) / denominator if denominator > 0 else np.zeros(x.shape[1])
    return np.stack([x.mean(axis=0), x.std(axis=0), x.min(axis=0), x.max(axis=0), x[-1],
                     x[-1] - x[0], slope], axis=1)


class RFStatsClassifier(ClassifierMixin, BaseEstimator):
    """Random forest on :func:`summary_statistics` of the observed prefix.

    Parameters:
        n_estimators: trees in the forest.
        train_taus: fractions of every training event it is trained on.
        objective_taus: fractions whose mean inner-fold give-F1 selects ``min_samples_leaf``.
        cv: inner folds (GroupKFold by subject when ``groups`` are given).
        random_state: seed of the forest and the inner folds.
        n_jobs: joblib workers of the forest.
    """

    _parameter_constraints: dict = {
        "n_estimators": [Interval(Integral, 1, None, closed="left")],
        "train_taus": ["array-like"],
        "objective_taus": ["array-like"],
        "cv": [Interval(Integral, 2, None, closed="left")],
        "random_state": [Interval(Integral, 0, None, closed="left")],
        "n_jobs": [Integral, None],
    }

    def __init__(self, n_estimators: int = 60, train_taus: Sequence[float] = DEFAULT_TRAIN_TAUS,
                 objective_taus: Sequence[float] = OBJECTIVE_TAUS, cv: int = 3,
                 random_state: int = 0, n_jobs: int = 1):
        self.n_estimators = n_estimators
        self.train_taus = train_taus
        self.objective_taus = objective_taus
        self.cv = cv
        self.random_state = random_state
        self.n_jobs = n_jobs

    def __sklearn_tags__(self):
        return event_list_tags(super().__sklearn_tags__())

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: Sequence[np.ndarray], y, groups=None) -> "RFStatsClassifier":
        """Choose the leaf size and thresholds on inner folds; keep the inner forests."""
        taus = sorted(set(check_fractions("train_taus", self.train_taus)))
        check_fractions("objective_taus", self.objective_taus)
        X = check_events(X, None)
        self.classes_, y = encode_labels(y, len(X))
        self.n_features_in_ = X[0].shape[1]
        features = {t: self._features(X, t) for t in taus}
        self.choice_, self.forest_ = select_head(
            self._build, [{"min_samples_leaf": n} for n in LEAF_GRID], [({}, features)], y,
            None if groups is None else np.asarray(groups), [float(t) for t in self.objective_taus],
            self.cv, self.random_state, layouts=("pooled",))
        return self

    def _build(self, params: dict, n_columns: int, n_rows: int) -> FixedOrderForest:
        # each tree sees a quarter of the rows: the rows are ~6 prefixes of each event, so a
        # quarter still covers most events, and the cost stays linear in the corpus
        return FixedOrderForest(n_estimators=self.n_estimators, max_features="sqrt",
                                      max_samples=MAX_SAMPLES, class_weight="balanced",
                                      random_state=self.random_state, n_jobs=self.n_jobs, **params)

    def _features(self, X: list[np.ndarray], tau: float) -> np.ndarray:
        return np.stack([summary_statistics(x).ravel() for x in observed_prefixes(X, tau)])

    def decision_function(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """Score of ``classes_[1]`` from the first ``tau`` of each event: the give score of
        :meth:`scores_at`, negated when ``classes_[1]`` is keep (labels "give" / "keep")."""
        score = self.scores_at(X, tau)  # checks the fit first
        return positive_score(self.classes_, score)

    def predict(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """Give iff the score reaches the threshold chosen on the inner folds."""
        give = self.scores_at(X, tau) >= 0  # checks the fit first
        return give_labels(self.classes_, give)

    def predict_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray:
        """The evaluation protocol's entry point: :meth:`predict` on the first ``tau``."""
        return self.predict(events, tau)

    def scores_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray:
        """Give score of the first ``tau`` of each event (the evaluation protocol's ranking, for
        ROC AUC): p(give) minus the tau's threshold."""
        check_is_fitted(self, "forest_")
        X = check_events(events, self.n_features_in_)
        prefix_length(1, tau)  # before float(): tau=None is a clear error
        tau = float(tau)
        return self.forest_.score(self._features(X, tau), tau) - threshold_for(self.choice_.thresholds, tau)

    def fit_report(self) -> dict:
        check_is_fitted(self, "forest_")
        return {"min_samples_leaf": self.choice_.params["min_samples_leaf"],
                "inner_f1": self.choice_.inner_f1}


def rf_stats_method(context) -> RFStatsClassifier:
    """Factory for :data:`ttsnet.evaluate.METHODS`."""
    data = context.data
    return RFStatsClassifier(random_state=context.config.seed).fit(
        data.train_events, data.train_labels, groups=data.train_subjects)
