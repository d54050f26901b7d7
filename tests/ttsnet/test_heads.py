"""Decision heads: the same scores whatever joblib backend is active around them."""

from __future__ import annotations

import joblib
import numpy as np

from ttsnet.classifiers import FixedOrderForest
from ttsnet.heads import build_head, score


def toy_rows(n=900, m=60, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.random((n, m))
    return X, (X[:, 0] + 0.3 * rng.random(n) > 0.6).astype(int)


def test_the_nystroem_head_scores_the_same_inside_a_parallel_joblib_backend():
    # before: Nystroem inherited the active backend (a Dask worker's) and summed its kernel
    # in chunks; scores moved by 5e-15 and the inner folds' thresholds with them
    X, y = toy_rows()

    def scores():
        return score(build_head("nystroem", {"C": 1.0, "g": 1.0}, X.shape[1], len(X), 0).fit(X, y), X)

    alone = scores()
    with joblib.parallel_config(backend="threading", n_jobs=2):
        assert np.array_equal(scores(), alone)


def test_a_forest_grown_on_two_workers_sums_its_trees_in_their_order():
    X, y = toy_rows(n=600, m=10)
    forest = FixedOrderForest(n_estimators=40, n_jobs=2, random_state=0).fit(X, y)
    total = np.zeros((len(X), 2))
    for tree in forest.estimators_:  # scikit-learn's own accumulation, one tree after another
        total += tree.predict_proba(X)
    assert np.array_equal(forest.predict_proba(X), total / len(forest.estimators_))
    assert forest.n_jobs == 2  # the setting survives the prediction
