"""Decision thresholds for give-F1 and the inner-fold head selection (issue 11, defects 5-6)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics import f1_score

from ttsnet.heads import GRIDS, Blend, head_builder, inner_splits, nearest, refit_ensemble, select_head
from ttsnet.thresholds import best_threshold, f1_at


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 1)), min_size=1, max_size=40))
def test_best_threshold_reaches_the_best_f1_of_any_cut(pairs):
    scores = np.array([p[0] for p in pairs], float)
    labels = np.array([p[1] for p in pairs])
    threshold, f1 = best_threshold(scores, labels)
    cuts = np.r_[np.unique(scores), scores.max() + 1]
    best = max(f1_score(labels, (scores >= c).astype(int), zero_division=0) for c in cuts)
    assert f1 == pytest.approx(best)
    assert f1_at(scores, labels, threshold) == pytest.approx(f1)


def test_a_perfect_ranking_is_cut_between_the_classes():
    threshold, f1 = best_threshold(np.array([0.1, 0.2, 0.8, 0.9]), np.array([0, 0, 1, 1]))
    assert f1 == 1.0 and 0.2 < threshold < 0.8


def test_inner_folds_hold_out_whole_subjects():
    labels = np.arange(40) % 2
    groups = np.repeat(list("abcdefgh"), 5)
    for train, test in inner_splits(labels, groups, 3, 0):
        assert not set(groups[train]) & set(groups[test])


def test_selection_prefers_the_informative_view_and_thresholds_every_tau():
    rng = np.random.default_rng(0)
    y = np.arange(120) % 2
    groups = np.arange(120) % 6
    useful = {t: rng.normal(size=(120, 3)) + y[:, None] * t for t in (0.5, 1.0)}
    noise = {t: rng.normal(size=(120, 3)) for t in (0.5, 1.0)}
    choice, ensemble = select_head(head_builder("linear", 0), GRIDS["linear"],
                                   [({"name": "noise"}, noise), ({"name": "useful"}, useful)],
                                   y, groups, (0.5, 1.0), 3, 0)
    assert choice.view["name"] == "useful" and sorted(choice.thresholds) == [0.5, 1.0]
    assert len(ensemble.models) == 3 and ensemble.score(useful[1.0], 1.0).shape == (120,)
    assert {r["layout"] for r in choice.table} == {"pooled", "per-tau"}


def test_the_nearest_training_tau_answers_for_an_untrained_one():
    assert nearest({0.1: 0, 0.3: 0, 1.0: 0}, 0.2) == 0.3
    assert nearest({0.1: 0, 0.3: 0, 1.0: 0}, 0.7) == 1.0


def test_a_per_tau_challenger_takes_the_fraction_whose_signal_the_chosen_head_cannot_read():
    rng = np.random.default_rng(0)
    y = np.arange(200) % 2
    groups = np.arange(200) % 5
    early = rng.normal(size=(200, 2)) + 2.0 * y[:, None]  # linear: the ridge reads it
    signs = np.where(rng.random(200) < 0.5, 1.0, -1.0)
    late = np.stack([signs, signs * np.where(y == 1, 1.0, -1.0)], axis=1) + rng.normal(0, 0.2, (200, 2))
    choice, ensemble = select_head(head_builder("linear", 0), GRIDS["linear"],
                                   [({}, {0.5: early, 1.0: late})], y, groups, (0.5,), 5, 0,
                                   layouts=("per-tau",),
                                   challengers=[("trees", head_builder("trees", 0), GRIDS["trees"])])
    assert list(choice.per_tau) == [1.0] and choice.per_tau[1.0]["head"] == "trees"
    late_rows = [r for r in choice.table if r.get("tau") == 1.0]
    assert late_rows[0]["inner_f1_at_tau"] > 0.9 > late_rows[0]["best_f1_before"]
    give = ensemble.score(late, 1.0) >= choice.thresholds[1.0]
    assert np.mean(give == (y == 1)) > 0.9


def test_a_blend_of_both_heads_answers_where_it_beats_each_alone_and_is_rebuilt_exactly():
    rng = np.random.default_rng(2)  # a weak signal in every column: the two heads err apart
    y = np.arange(200) % 2
    groups = np.arange(200) % 5
    descriptors = {t: rng.normal(size=(200, 6)) + 0.6 * y[:, None] for t in (0.5, 1.0)}
    trees = [("trees", head_builder("trees", 0), GRIDS["trees"])]
    choice, ensemble = select_head(head_builder("linear", 0), GRIDS["linear"], [({}, descriptors)],
                                   y, groups, (0.5,), 5, 0, layouts=("per-tau",), challengers=trees)
    assert choice.per_tau[0.5]["head"] == "trees" and len(choice.per_tau[0.5]["blend"]) == 2
    rows = [r for r in choice.table if r.get("tau") == 0.5]
    alone, blend = (next(r for r in rows if r["blend"] is b) for b in (False, True))
    assert blend["inner_f1_at_tau"] > max(alone["inner_f1_at_tau"], alone["best_f1_before"])
    assert all(isinstance(fold[0.5], Blend) for fold in ensemble.models)
    rebuilt = refit_ensemble(head_builder("linear", 0), choice, descriptors, y, groups, 5, 0,
                             {"trees": head_builder("trees", 0)})
    assert np.array_equal(rebuilt.score(descriptors[0.5], 0.5), ensemble.score(descriptors[0.5], 0.5))
    fold = ensemble.models[0][0.5]
    w = choice.per_tau[0.5]["blend"]
    expected = w[0] * fold.models[0].decision_function(descriptors[1.0]) + \
        w[1] * fold.models[1].predict_proba(descriptors[1.0])[:, 1]
    assert np.allclose(fold.decision_function(descriptors[1.0]), expected)
