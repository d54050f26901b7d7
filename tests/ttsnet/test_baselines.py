"""The turn-taking baselines of section VI.C.3: HMM (eq. (12)), Ishii's features + RBF SVM, and
SNN-PNG (polychronous groups, Jaccard, LCS, eqs. (13)-(15))."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics import f1_score

from ttsnet.baselines.hmm import (FlooredGaussianHMM, HMMConvergenceWarning, HMMTurnClassifier,
                                  _repair_probabilities)
from ttsnet.baselines.ishii import FEATURE_NAMES, IshiiClassifier, ishii_features
from ttsnet.baselines.snn_png import (GroupSequences, SNNPNGClassifier, SNNPNGMethod,
                                      draw_templates, jaccard_match, lcs_length,
                                      similarity_matrix)
from ttsnet.evaluate import METHODS, EvalConfig


def toy_events(n, n_channels=4, seed=0, shift=1.5):
    """Separable toy turns: give events (label 1) sit ``shift`` higher on channels 0 and 1 and
    rise on channel 0; keep events are noise. Lengths 20..39 frames, subjects s0..s4."""
    rng = np.random.default_rng(seed)
    events, labels, subjects = [], [], []
    for i in range(n):
        length = int(rng.integers(20, 40))
        give = i % 2
        x = rng.normal(size=(length, n_channels))
        if give:
            x[:, :2] += shift
            x[:, 0] += np.linspace(0.0, 2.0, length)
        events.append(x)
        labels.append(give)
        subjects.append(f"s{i % 5}")
    return events, np.array(labels), np.array(subjects)


@pytest.fixture(scope="module")
def toy():
    train = toy_events(80, seed=1)
    test = toy_events(40, seed=2)
    return train, test


# ---------------------------------------------------------------------------- HMM
@pytest.fixture(scope="module")
def hmm(toy):
    (X, y, groups), _ = toy
    return HMMTurnClassifier(n_iter=30, random_state=0).fit(X, y, groups=groups)


def test_hmm_learns_separable_toy_turns_from_full_and_half_events(hmm, toy):
    _, (Xt, yt, _) = toy
    assert f1_score(yt, hmm.predict(Xt, tau=1.0)) >= 0.95
    assert f1_score(yt, hmm.predict(Xt, tau=0.5)) >= 0.9


def test_hmm_predicts_the_class_of_larger_prefix_log_likelihood(hmm, toy):
    _, (Xt, _, _) = toy
    ll = hmm.log_likelihoods(Xt, tau=0.3)
    assert ll.shape == (len(Xt), 2) and np.all(np.isfinite(ll))
    assert hmm.predict(Xt, tau=0.3).tolist() == (ll[:, 1] > ll[:, 0]).astype(int).tolist()


def test_hmm_reports_convergence_of_each_class(hmm):
    assert [r["class"] for r in hmm.convergence_] == [0, 1]
    for report in hmm.convergence_:
        assert report["converged"] is True and 1 <= report["n_iter"] <= 30
        assert report["restarts_failed"] == 0 and len(report["validation_scores"]) == 5
        # the restart kept is the one best on the held-out subjects
        assert report["validation_log_likelihood"] == max(report["validation_scores"])


def test_hmm_that_runs_out_of_iterations_is_reported_not_converged(toy):
    (X, y, _), _ = toy
    with pytest.warns(HMMConvergenceWarning, match="did not converge in 2 iterations"):
        model = HMMTurnClassifier(n_iter=2, n_restarts=1, tol=0.0).fit(X, y)
    assert [r["converged"] for r in model.convergence_] == [False, False]


def test_hmm_with_a_constant_channel_fits_with_floored_variances(toy):
    (X, y, groups), (Xt, yt, _) = toy
    X = [np.column_stack([x, np.full(len(x), 3.0)]) for x in X]
    Xt = [np.column_stack([x, np.full(len(x), 3.0)]) for x in Xt]
    model = HMMTurnClassifier(n_iter=20, min_covar=1e-3).fit(X, y, groups=groups)
    variances = np.stack([np.diagonal(m.covars_, axis1=1, axis2=2) for m in model.models_])
    assert variances[:, :, -1].min() >= 1e-3
    assert f1_score(yt, model.predict(Xt)) >= 0.9


@pytest.mark.filterwarnings("ignore::ttsnet.baselines.hmm.HMMConvergenceWarning")
def test_hmm_restarts_are_seeded(toy):
    (X, y, _), (Xt, _, _) = toy
    a = HMMTurnClassifier(n_iter=10, n_restarts=2, random_state=3).fit(X, y).log_likelihoods(Xt[:5])
    b = HMMTurnClassifier(n_iter=10, n_restarts=2, random_state=3).fit(X, y).log_likelihoods(Xt[:5])
    assert np.array_equal(a, b)


def test_numba_e_step_gives_hmmlearns_sufficient_statistics():
    from hmmlearn.hmm import GaussianHMM

    rng = np.random.default_rng(0)
    X, lengths = rng.normal(size=(200, 3)), [30, 1, 69, 100]  # a one-frame sequence included
    models = [GaussianHMM(3, "diag", implementation="log"), FlooredGaussianHMM(3, "diag")]
    for model in models:
        params = np.random.default_rng(1)
        model.n_features = 3
        model.startprob_ = params.dirichlet(np.ones(3))
        model.transmat_ = params.dirichlet(np.ones(3), 3)
        model.means_ = params.normal(size=(3, 3))
        model.covars_ = params.uniform(0.5, 2.0, size=(3, 3))
    (expected, log_expected), (mine, log_mine) = (m._do_estep(X, lengths) for m in models)
    assert log_mine == pytest.approx(log_expected, rel=1e-12)
    for key in ("nobs", "start", "trans", "post", "obs", "obs**2"):
        assert np.allclose(mine[key], expected[key], rtol=1e-9, atol=1e-9), key


def test_nan_start_probabilities_and_dead_transition_rows_become_uniform():
    from hmmlearn.hmm import GaussianHMM

    model = GaussianHMM(n_components=3)
    model.startprob_ = np.array([np.nan, 0.5, 0.5])
    model.transmat_ = np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 0.0], [np.nan, 1.0, 0.0]])
    _repair_probabilities(model)
    assert np.allclose(model.startprob_, 1 / 3)
    assert np.allclose(model.transmat_, [[0.5, 0.5, 0.0], [1 / 3] * 3, [1 / 3] * 3])


def test_hmm_needs_more_frames_than_states():
    X = [np.zeros((1, 2)), np.ones((1, 2)), np.zeros((1, 2)) + 2, np.ones((1, 2)) + 3]
    with pytest.raises(ValueError, match=r"class 0: \d training frames cannot fit 5 HMM states"):
        HMMTurnClassifier().fit(X, [0, 1, 0, 1])


# -------------------------------------------------------------------------- Ishii
def test_ishii_features_of_a_hand_computed_rising_event():
    f = dict(zip(FEATURE_NAMES, ishii_features(np.array([[0.0], [2.0], [1.0], [3.0]]))[0]))
    assert f["MO"] == pytest.approx(5 / 3)  # |2| + |-1| + |2| over 3 steps
    assert f["AM"] == pytest.approx(np.sqrt(1.25))  # RMS around the mean 1.5
    assert f["FQ"] == pytest.approx(2 / 6)  # up, down, up: 2 reversals over 2 x 3 steps
    assert (f["MIN"], f["MAX"], f["AMP"]) == (0.0, 3.0, 3.0)
    assert (f["DUR"], f["SLO"], f["INT1"], f["INT2"]) == (3.0, 1.0, 0.0, 3.0)
    assert f["MEAN"] == pytest.approx(1.5)


def test_ishii_features_skip_flat_steps_and_sign_a_falling_phase():
    flat = dict(zip(FEATURE_NAMES, ishii_features(np.array([[0.0], [1], [1], [0], [0], [2]]))[0]))
    assert flat["FQ"] == pytest.approx(2 / 10)  # +, 0, -, 0, +: two reversals
    assert flat["MO"] == pytest.approx(4 / 5)
    assert (flat["DUR"], flat["SLO"], flat["INT2"]) == (5.0, pytest.approx(0.4), 5.0)
    falling = dict(zip(FEATURE_NAMES, ishii_features(np.array([[3.0], [1], [2], [0]]))[0]))
    assert (falling["INT1"], falling["INT2"], falling["DUR"]) == (3.0, 0.0, 3.0)
    assert falling["SLO"] == pytest.approx(-1.0)


def test_ishii_features_of_one_frame_are_finite_and_motionless():
    f = ishii_features(np.array([[2.0, -1.0]]))
    assert f.shape == (2, 11) and np.all(np.isfinite(f))
    assert f[:, [0, 1, 2, 6, 7]].tolist() == [[0.0] * 5] * 2
    assert f[0, 3] == f[0, 4] == f[0, 10] == 2.0


def test_ishii_normalises_mu_minus_sigma_to_0_and_mu_plus_sigma_to_1(toy):
    (X, y, _), _ = toy
    X = [np.column_stack([x, np.full(len(x), 7.0)]) for x in X]
    model = IshiiClassifier().fit(X, y)
    frames = np.concatenate(X)
    mu, sigma = frames.mean(axis=0), frames.std(axis=0)
    probe = np.stack([mu - sigma, mu + sigma])
    out = model.normalise(probe)
    assert np.allclose(out[:, :-1], [[0.0], [1.0]]) and np.all(out[:, -1] == 0.5)


def test_ishii_learns_separable_toy_turns_and_grid_searches_the_papers_grid(toy):
    (X, y, _), (Xt, yt, _) = toy
    model = IshiiClassifier().fit(X, y)
    assert model.best_params_["C"] in (1.0, 10.0, 100.0)
    assert model.best_params_["gamma"] in (0.1, 0.01, 0.001)
    assert model.features(Xt).shape == (len(Xt), 4 * 11)
    assert f1_score(yt, model.predict(Xt, tau=1.0)) >= 0.95


def test_ishii_grid_cells_run_on_a_dask_cluster_with_the_same_result(toy):
    import joblib
    from dask.distributed import Client, LocalCluster, get_task_stream

    (X, y, _), _ = toy
    local = IshiiClassifier().fit(X, y)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        with get_task_stream(client) as stream, joblib.parallel_backend("dask"):
            remote = IshiiClassifier(n_jobs=-1).fit(X, y)
    assert len(stream.data) > 0  # the cells went through the scheduler
    assert remote.cv_results_ == local.cv_results_ and remote.best_params_ == local.best_params_


# ------------------------------------------------------------------------ SNN-PNG
def seqs(*sequences):
    return GroupSequences.from_groups(sequences)


def test_jaccard_match_is_the_binarised_jaccard_index():
    a, b = np.array([1, 2, 3], np.int32), np.array([2, 3, 4], np.int32)  # J = 2 / 4
    assert [jaccard_match(a, 0, 3, b, 0, 3, j) for j in (0.1, 0.5, 0.9)] == [True, True, False]
    assert jaccard_match(a, 0, 3, a, 0, 3, 1.0)
    assert not jaccard_match(a, 0, 0, a, 0, 0, 0.1)  # empty groups never match


def test_lcs_of_hand_made_group_sequences():
    s = seqs([[1], [2], [3], [4]], [[1], [3], [5], [4]], [[4], [3], [2], [1]])
    assert lcs_length(s.neurons, s.groups[0:5], s.neurons, s.groups[4:9], 0.9) == 3  # 1, 3, 4
    assert lcs_length(s.neurons, s.groups[0:5], s.neurons, s.groups[8:13], 0.9) == 1  # reversed
    sim = similarity_matrix(s, s, 0.9)
    assert sim[0].tolist() == [1.0, 0.75, 0.25]
    assert np.array_equal(sim, sim.T)


def test_similarity_uses_the_jaccard_threshold_and_the_longer_sequence():
    a = seqs([[1, 2], [5, 6, 7]])
    b = seqs([[1, 2, 3], [5, 6, 7], [9]])  # first groups: J = 2 / 3
    assert similarity_matrix(a, b, 0.9).item() == pytest.approx(1 / 3)
    assert similarity_matrix(a, b, 0.5).item() == pytest.approx(2 / 3)


group_lists = st.lists(st.lists(st.sets(st.integers(0, 7), min_size=1, max_size=4), max_size=12),
                       min_size=1, max_size=4)


@settings(max_examples=60, deadline=None)
@given(group_lists, group_lists, st.sampled_from([0.1, 0.5, 0.9, 1.0]))
def test_sparse_similarity_equals_the_reference_lcs_dynamic_programme(a, b, threshold):
    qa, tb = seqs(*a), seqs(*b)
    expected = np.zeros((len(a), len(b)))
    for i in range(len(a)):
        for j in range(len(b)):
            longest = max(len(a[i]), len(b[j]))
            if longest:
                lcs = lcs_length(qa.neurons, qa.groups[qa.seqs[i]:qa.seqs[i + 1] + 1],
                                 tb.neurons, tb.groups[tb.seqs[j]:tb.seqs[j + 1] + 1], threshold)
                expected[i, j] = lcs / longest
    assert np.array_equal(similarity_matrix(qa, tb, threshold), expected)


def test_silent_responses_have_similarity_zero():
    s = seqs([], [[1]])
    assert similarity_matrix(s, s, 0.9).tolist() == [[0.0, 0.0], [0.0, 1.0]]


def test_group_sequences_from_spikes_group_by_millisecond_before_the_window_end():
    offsets = np.array([0, 5, 7])
    times = np.array([3, 3, 4, 9, 12, 0, 0])
    neurons = np.array([7, 2, 5, 1, 1, 4, 3])
    s = GroupSequences.from_spikes(offsets, times, neurons, t_end=[10, 250])
    assert s.lengths().tolist() == [3, 1]  # ms 3, 4, 9 (ms 12 is past the window); ms 0
    assert [s.neurons[s.groups[g]:s.groups[g + 1]].tolist() for g in range(4)] == [[2, 7], [5], [1], [3, 4]]


def test_templates_are_drawn_per_class_and_seeded():
    y = np.array([0] * 30 + [1] * 7)
    a, b = draw_templates(y, 20, seed=4), draw_templates(y, 20, seed=4)
    assert np.array_equal(a, b)
    assert np.bincount(y[a]).tolist() == [20, 7]  # a class with fewer events gives all of them
    assert len(set(a.tolist())) == 27
    assert not np.array_equal(a, draw_templates(y, 20, seed=5))


@pytest.fixture(scope="module")
def snn_model(toy):
    from ttsnet.filters import FeatureSpec
    from ttsnet.model import TTSNetClassifier

    (X, y, _), _ = toy
    specs = [FeatureSpec(0, "identity"), FeatureSpec(1, "identity")]  # the informative channels
    return TTSNetClassifier(n_features=2, n_presentations=20, classifier="naive_bayes",
                            feature_specs=specs, random_state=0).fit(X, y)


def test_snn_png_picks_the_class_of_larger_mean_similarity(snn_model, toy):
    (X, y, _), (Xt, yt, _) = toy
    model = SNNPNGClassifier(snn_model, n_templates=5, random_state=0).fit(X, y)
    sim = model.similarities(Xt, tau=1.0)
    assert sim.shape == (len(Xt), 2) and np.all((sim >= 0) & (sim <= 1))
    assert model.predict(Xt).tolist() == (sim[:, 1] > sim[:, 0]).astype(int).tolist()
    # A template is its own best match: eq. (15) must be an argmax over similarities.
    give_template = model.template_indices_[model.template_labels_ == 1][0]
    assert model.similarities([X[give_template]])[0, 1] > model.similarities([X[give_template]])[0, 0]
    assert model.predict([X[give_template]]).tolist() == [1]
    assert f1_score(yt, model.predict(Xt, tau=1.0)) >= 0.7


def test_snn_png_prefix_windows_of_one_simulation_equal_the_models_prefix_responses(snn_model, toy):
    (X, y, _), (Xt, _, _) = toy
    model = SNNPNGClassifier(snn_model, n_templates=3, partial_mode="prefix").fit(X, y)
    windows = model._sequences(Xt[:6], (0.3, 1.0))
    for k, tau in enumerate((0.3, 1.0)):
        spikes, t_end = snn_model.responses(Xt[:6], tau, "prefix")
        for mine, batch in zip(windows[k], spikes):
            direct = GroupSequences.from_spikes(batch.offsets, batch.times, batch.neurons, t_end)
            assert np.array_equal(mine.neurons, direct.neurons) and np.array_equal(mine.seqs, direct.seqs)


def test_snn_png_method_answers_every_tau_from_one_call(snn_model, toy):
    (X, y, _), (Xt, _, _) = toy
    model = SNNPNGClassifier(snn_model, n_templates=3).fit(X, y)
    method = SNNPNGMethod(model, taus=(0.2, 0.6, 1.0))
    for tau in (0.2, 0.6, 1.0, 0.4):  # 0.4 is not a protocol tau: predicted on demand
        assert np.array_equal(method.predict_at(Xt, tau), model.predict(Xt, tau))


def test_snn_png_templates_depend_on_the_seed_only(snn_model, toy):
    (X, y, _), _ = toy
    a = SNNPNGClassifier(snn_model, n_templates=4, random_state=1).fit(X, y).template_indices_
    b = SNNPNGClassifier(snn_model, n_templates=4, random_state=1).fit(X, y).template_indices_
    assert np.array_equal(a, b) and np.bincount(y[a]).tolist() == [4, 4]


# ---------------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def fitted(toy, hmm, snn_model):
    (X, y, _), _ = toy
    return {"hmm": hmm, "ishii": IshiiClassifier().fit(X, y),
            "snn-png": SNNPNGClassifier(snn_model, n_templates=3).fit(X, y)}


def unfitted(name, snn_model):
    return {"hmm": HMMTurnClassifier(n_iter=5, n_restarts=1), "ishii": IshiiClassifier(),
            "snn-png": SNNPNGClassifier(snn_model, n_templates=3)}[name]


@pytest.mark.parametrize("name", ["hmm", "ishii", "snn-png"])
def test_bad_training_input_is_a_clear_value_error(name, toy, snn_model):
    (X, y, _), _ = toy
    bad_nan = [x.copy() for x in X]
    bad_nan[3][2, 1] = np.nan
    with pytest.raises(ValueError, match="event 3: contains NaN"):
        unfitted(name, snn_model).fit(bad_nan, y)
    with pytest.raises(ValueError, match=r"event 1: expected a non-empty .* shape \(0, 4\)"):
        unfitted(name, snn_model).fit([X[0], np.zeros((0, 4))] + X[2:], y)
    with pytest.raises(ValueError, match="exactly two classes"):
        unfitted(name, snn_model).fit(X, np.zeros(len(X), int))
    with pytest.raises(ValueError, match="one label per event"):
        unfitted(name, snn_model).fit(X, y[:-1])


@pytest.mark.parametrize("name", ["hmm", "ishii", "snn-png"])
def test_bad_prediction_input_is_a_clear_value_error(name, fitted, toy):
    _, (Xt, _, _) = toy
    model = fitted[name]
    with pytest.raises(ValueError, match="event 0: has 3 channels, expected 4"):
        model.predict([x[:, :3] for x in Xt[:2]])
    for tau in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match=r"tau must lie in \(0, 1\]"):
            model.predict(Xt[:2], tau=tau)
    with pytest.raises(ValueError, match="X holds no events"):
        model.predict([])


def test_bad_parameters_are_clear_value_errors(toy, snn_model):
    (X, y, _), _ = toy
    with pytest.raises(ValueError, match=r"'n_states' parameter of HMMTurnClassifier must be an int in the range \[1, inf\)"):
        HMMTurnClassifier(n_states=0).fit(X, y)
    with pytest.raises(ValueError, match=r"'threshold' parameter of SNNPNGClassifier must be a float in the range \(0.0, 1.0\]"):
        SNNPNGClassifier(snn_model, threshold=1.5).fit(X, y)
    with pytest.raises(ValueError, match="snn_model: a fitted TTSNetClassifier is needed"):
        SNNPNGClassifier().fit(X, y)
    with pytest.raises(ValueError, match="groups must hold one subject id per event"):
        HMMTurnClassifier().fit(X, y, groups=["a", "b"])


def test_baselines_are_registered_for_the_evaluation():
    assert {"hmm", "ishii", "snn-png"} <= set(METHODS)
    assert EvalConfig(methods=("ttsnet", "hmm", "ishii", "snn-png")).methods[-1] == "snn-png"


def test_estimators_expose_their_parameters():
    assert HMMTurnClassifier().get_params()["n_states"] == 5
    assert IshiiClassifier().get_params()["C_grid"] == (1.0, 10.0, 100.0)
    assert SNNPNGClassifier().get_params()["threshold"] == 0.9


@pytest.mark.filterwarnings("ignore::ttsnet.baselines.hmm.HMMConvergenceWarning")
def test_baselines_run_in_the_leave_one_subject_out_protocol():
    from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
    from ttsnet.evaluate import evaluate

    corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=2, n_trials=1, seed=3)).corpus()
    config = EvalConfig(methods=("hmm", "ishii", "snn-png"), taus=(0.5, 1.0), n_features=2,
                        n_presentations=10, max_folds=1)
    results = evaluate(corpus, config)
    assert list(results["methods"]) == ["hmm", "ishii", "snn-png"]
    for scores in results["methods"].values():
        assert list(scores["f1"]) == ["0.5", "1.0"] and len(scores["folds"]) == 1
        assert all(0.0 <= f <= 1.0 for f in scores["f1"].values())
    # the HMM's convergence is reported with its fold, one entry per class, and is JSON-able
    import json
    convergence = results["methods"]["hmm"]["folds"][0]["fit"]["convergence"]
    assert [c["class"] for c in convergence] == [0, 1] and json.dumps(convergence)


def test_snn_png_in_cross_validation_names_frozen_estimator_as_the_way_to_keep_its_network(
        snn_model, toy):
    from sklearn.frozen import FrozenEstimator
    from sklearn.model_selection import GroupKFold, cross_val_score

    (X, y, groups), _ = toy
    with pytest.raises(ValueError, match="FrozenEstimator"):
        cross_val_score(SNNPNGClassifier(snn_model, n_templates=2), X, y, groups=groups,
                        cv=GroupKFold(2), error_score="raise")
    scores = cross_val_score(SNNPNGClassifier(FrozenEstimator(snn_model), n_templates=2), X, y,
                             groups=groups, cv=GroupKFold(2))
    assert scores.shape == (2,) and np.all(scores > 0.5)
