"""Next-instrument prediction: trigram observations, per-instrument HMMs, baselines, the
leave-one-subject-out harness, online use of the HMMs and the ``objects`` command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hmmlearn.hmm import CategoricalHMM
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import sparse
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.svm import SVC

from ornurse.cli import main
from ttsnet.corpus import Corpus, Event
from ttsnet.errors import InputError
from ttsnet.next_instrument import (
    METHODS,
    BatchedCategoricalHMM,
    InstrumentHMM,
    NextInstrumentPredictor,
    evaluate_next_instrument,
    hmm_log_likelihood,
    median_mad,
    random_oversample,
    trigram_dataset,
)
from ttsnet.next_instrument.baselines import RowCountSVC, row_keys

TOOLS = ["scalpel", "forceps", "scissors", "needle"]
# One pass of a fixed procedure; every trigram of it determines the next instrument.
PROCEDURE = ["scalpel", "forceps", "scissors", "needle", "forceps", "needle", "scissors"]
FAST = {"n_restarts": 2, "n_iter": 30}


def make_corpus(sequences: dict[tuple[str, int], list[str]], instruments=TOOLS) -> Corpus:
    """Give events in the order listed (each followed by a keep), one recording per trial."""
    events = []
    for (subject, trial), names in sequences.items():
        for k, name in enumerate(names):
            events.append(Event(subject, trial, 40 * k, 40 * k + 20, "give", name))
            events.append(Event(subject, trial, 40 * k + 20, 40 * k + 40, "keep", None))
    return Corpus(20.0, ["c0"], list(instruments), events)


def procedure_corpus(n_subjects: int = 3, n_trials: int = 2) -> Corpus:
    return make_corpus({(f"S{s}", t): PROCEDURE for s in range(n_subjects)
                        for t in range(n_trials)})


@pytest.fixture(scope="module")
def fitted() -> InstrumentHMM:
    X, y, groups = trigram_dataset(procedure_corpus().instrument_sequences(), TOOLS)
    return InstrumentHMM(n_symbols=len(TOOLS) + 1, random_state=0, **FAST).fit(X, y, groups)


# ------------------------------------------------------------------------------- observations

def test_trigram_rows_are_the_three_previous_ids_zero_padded_at_trial_start():
    X, y, groups = trigram_dataset({("A", 0): ["forceps", "needle", "scalpel", "forceps"],
                                    ("B", 3): ["scissors"]}, TOOLS)
    assert X.tolist() == [[0, 0, 0], [0, 0, 2], [0, 2, 4], [2, 4, 1], [0, 0, 0]]
    assert y.tolist() == [2, 4, 1, 2, 3]
    assert groups.tolist() == ["A", "A", "A", "A", "B"]


def test_a_trial_with_one_request_gives_one_all_zero_observation():
    X, y, _ = trigram_dataset({("A", 0): ["needle"]}, TOOLS)
    assert X.tolist() == [[0, 0, 0]] and y.tolist() == [4]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.sampled_from(TOOLS), max_size=8), min_size=1, max_size=5))
def test_every_request_becomes_one_row_whose_history_is_the_previous_three(trials):
    if not any(trials):
        return
    X, y, _ = trigram_dataset({("S", t): names for t, names in enumerate(trials)}, TOOLS)
    expected_rows = []
    for names in trials:
        ids = [TOOLS.index(n) + 1 for n in names]
        expected_rows += [([0, 0, 0] + ids[:k])[-3:] + [ids[k]] for k in range(len(ids))]
    assert np.column_stack([X, y]).tolist() == expected_rows


def test_an_unknown_instrument_name_is_a_value_error_naming_subject_and_trial():
    with pytest.raises(ValueError, match=r"subject 'B' trial 7 request 1: instrument 'clamp'"):
        trigram_dataset({("B", 7): ["forceps", "clamp"]}, TOOLS)


def test_sequences_without_any_request_are_a_value_error():
    with pytest.raises(ValueError, match="no instrument requests"):
        trigram_dataset({("A", 0): []}, TOOLS)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(1, 5), min_size=1, max_size=60), st.integers(0, 2**32 - 1))
def test_oversampling_keeps_every_row_and_equalises_the_classes(labels, seed):
    y = np.asarray(labels)
    rows = random_oversample(y, np.random.default_rng(seed))
    _, counts = np.unique(y[rows], return_counts=True)
    assert np.all(counts == np.bincount(y).max())
    assert set(range(y.size)) <= set(rows.tolist())


def test_median_mad_is_the_median_absolute_deviation_from_the_median():
    assert median_mad([0.9, 0.1, 0.95, 0.92, 0.93]) == pytest.approx((0.92, 0.02))


# ----------------------------------------------------------------------------------------- HMM

def test_forward_log_likelihood_matches_hmmlearn_score(fitted):
    model = fitted.hmms_[0]
    X = np.array([[0, 0, 0], [1, 2, 3], [4, 4, 4]])
    ours = hmm_log_likelihood(model.startprob_, model.transmat_, model.emissionprob_, X)
    theirs = [model.score(row.reshape(-1, 1)) for row in X]
    assert ours == pytest.approx(theirs, rel=1e-10)


def test_batched_e_step_fits_exactly_what_hmmlearn_fits():
    rng = np.random.default_rng(0)
    X = rng.integers(0, 5, size=(40, 3))
    X = np.vstack([X, X[:15]])  # repeated sequences are weighted by their count
    init = {"startprob_": rng.dirichlet(np.ones(4)), "transmat_": rng.dirichlet(np.ones(4), 4),
            "emissionprob_": rng.dirichlet(np.ones(6), 4)}
    fits = []
    for cls in (CategoricalHMM, BatchedCategoricalHMM):
        hmm = cls(n_components=4, n_features=6, startprob_prior=1.01, transmat_prior=1.01,
                  emissionprob_prior=1.01, n_iter=25, tol=1e-9, init_params="",
                  implementation="scaling")
        for name, value in init.items():
            setattr(hmm, name, value.copy())
        fits.append(hmm.fit(X.reshape(-1, 1), lengths=np.full(len(X), 3)))
    plain, batched = fits
    for name in init:
        assert getattr(batched, name) == pytest.approx(getattr(plain, name), abs=1e-12)
    assert list(batched.monitor_.history) == pytest.approx(list(plain.monitor_.history), rel=1e-12)


def test_probabilities_are_the_softmax_of_log_likelihoods_and_sum_to_one(fitted):
    X = np.array([[0, 0, 0], [1, 2, 3], [2, 3, 4]])
    proba = fitted.predict_proba(X)
    ll = fitted.log_likelihoods(X)
    expected = np.exp(ll - ll.max(axis=1, keepdims=True))
    assert proba == pytest.approx(expected / expected.sum(axis=1, keepdims=True))
    assert proba.sum(axis=1) == pytest.approx(np.ones(3))
    assert fitted.predict(X).tolist() == fitted.classes_[proba.argmax(axis=1)].tolist()


def test_a_symbol_never_seen_in_training_gets_finite_probabilities():
    X = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 2]] * 4)
    y = np.array([1, 2, 3] * 4)
    model = InstrumentHMM(n_symbols=6, random_state=1, **FAST).fit(X, y)
    proba = model.predict_proba([[5, 5, 4]])  # ids 4 and 5 never occur in training
    assert np.all(np.isfinite(proba)) and proba.sum() == pytest.approx(1.0)


def test_a_symbol_outside_the_alphabet_is_a_value_error(fitted):
    with pytest.raises(ValueError, match="outside the alphabet 0..4"):
        fitted.predict([[0, 0, 5]])


def test_the_hmm_predicts_a_deterministic_procedure_perfectly():
    result = evaluate_next_instrument(procedure_corpus(), methods=["hmm"], hmm_params=FAST)
    hmm = result["methods"]["hmm"]
    assert [f["f1"] for f in hmm["folds"]] == [1.0, 1.0, 1.0]
    assert (hmm["median"], hmm["mad"]) == (1.0, 0.0)


def test_oversampling_gives_every_hmm_as_many_training_rows_as_the_largest_class():
    X = np.array([[0, 0, 0]] * 6 + [[0, 0, 1]] * 2)
    y = np.array([1] * 6 + [2] * 2)
    balanced = InstrumentHMM(n_symbols=3, random_state=0, n_restarts=1, n_iter=5).fit(X, y)
    assert balanced.class_counts_.tolist() == [6, 6]
    plain = InstrumentHMM(n_symbols=3, n_restarts=1, n_iter=5, oversample=False).fit(X, y)
    assert plain.class_counts_.tolist() == [6, 2]


def test_the_same_seed_gives_the_same_model_and_another_seed_another(fitted):
    X, y, groups = trigram_dataset(procedure_corpus().instrument_sequences(), TOOLS)
    again = InstrumentHMM(n_symbols=5, random_state=0, **FAST).fit(X, y, groups)
    other = InstrumentHMM(n_symbols=5, random_state=1, **FAST).fit(X, y, groups)
    assert np.array_equal(again.log_likelihoods(X), fitted.log_likelihoods(X))
    assert not np.allclose(other.log_likelihoods(X), fitted.log_likelihoods(X))


def test_validation_uses_a_held_out_subject_or_falls_back_to_training_likelihood(fitted):
    assert all(rule.startswith("validation subject S") for rule in fitted.selection_)
    X, y, _ = trigram_dataset({("S0", 0): PROCEDURE}, TOOLS)
    alone = InstrumentHMM(n_symbols=5, random_state=0, **FAST).fit(X, y, np.full(y.size, "S0"))
    assert all(rule.startswith("training log-likelihood") for rule in alone.selection_)


def test_convergence_is_reported_per_instrument():
    X, y, _ = trigram_dataset(procedure_corpus().instrument_sequences(), TOOLS)
    capped = InstrumentHMM(n_symbols=5, random_state=0, n_restarts=1, n_iter=1).fit(X, y)
    assert capped.converged_.tolist() == [False] * 4
    free = InstrumentHMM(n_symbols=5, random_state=0, n_restarts=1, n_iter=500).fit(X, y)
    assert free.converged_.tolist() == [True] * 4


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.integers(-2, 7), min_size=3, max_size=3), min_size=1, max_size=6))
def test_any_id_array_gives_probabilities_or_a_clear_value_error(fitted, rows):
    X = np.asarray(rows)
    if X.min() < 0:
        with pytest.raises(ValueError, match="negative instrument id"):
            fitted.predict_proba(X)
    elif X.max() >= 5:
        with pytest.raises(ValueError, match="outside the alphabet"):
            fitted.predict_proba(X)
    else:
        assert fitted.predict_proba(X).sum(axis=1) == pytest.approx(np.ones(len(X)))


def test_non_integer_or_nan_ids_are_value_errors(fitted):
    for bad in ([[0, 0, 1.5]], [[0, np.nan, 1]], [["a", "b", "c"]], [0, 1, 2]):
        with pytest.raises(ValueError, match="X must|X contains NaN|Expected 2D array|strings"):
            fitted.predict(bad)


def test_save_and_load_give_the_same_predictions(fitted, tmp_path):
    loaded = InstrumentHMM.load(fitted.save(tmp_path / "hmm"))
    X = np.array([[0, 0, 0], [1, 2, 3], [4, 2, 4], [3, 3, 3]])
    assert np.array_equal(loaded.predict_proba(X), fitted.predict_proba(X))
    assert loaded.get_params() == fitted.get_params()
    assert not list(tmp_path.glob("**/*.pkl"))


def edit_json(path, change):
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def edit_arrays(path, change):
    with np.load(path) as data:
        arrays = dict(data)
    change(arrays)
    np.savez(path, **arrays)


def set_first(name, value):
    def change(arrays):
        arrays[name].flat[0] = value
    return change


@pytest.mark.parametrize("change, message", [
    pytest.param(lambda m: m.pop("params"),
                 r"instrument_hmm.json: missing field 'params'", id="no params"),
    pytest.param(lambda m: m["params"].update(foo=1),
                 r"instrument_hmm.json: field 'params': .*unexpected keyword argument 'foo'",
                 id="params key"),
    pytest.param(lambda m: m["params"].update(n_states=0),
                 r"instrument_hmm.json: field 'params': The 'n_states' parameter", id="n_states"),
    pytest.param(lambda m: m.update(classes="abcd"),
                 r"instrument_hmm.json: field 'classes' must be a non-empty list of distinct",
                 id="classes str"),
    pytest.param(lambda m: m.update(classes=[1, 2, 3]),
                 r"field 'class_counts' must be a list of 3 integers >= 0 \(one per class\)",
                 id="classes short"),
    pytest.param(lambda m: m.update(class_counts=[-1, 2, 3, 4]),
                 r"field 'class_counts' must be a list of 4 integers >= 0", id="negative count"),
    pytest.param(lambda m: m.update(n_symbols="5"),
                 r"field 'n_symbols' must be an integer >= 2, got '5'", id="n_symbols str"),
    pytest.param(lambda m: m.pop("n_features_in"),
                 r"instrument_hmm.json: missing field 'n_features_in'", id="no n_features_in"),
    pytest.param(lambda m: m["params"].pop("n_states"),  # before: today's default, silently
                 r"instrument_hmm.json: field 'params': missing \['n_states'\]", id="no param"),
])
def test_a_damaged_saved_hmm_json_is_an_input_error_naming_the_file_and_field(
        fitted, tmp_path, change, message):
    # before: KeyError/TypeError on load, or an IndexError at predict time
    directory = fitted.save(tmp_path / "hmm")
    edit_json(directory / "instrument_hmm.json", change)
    with pytest.raises(InputError, match=message):
        InstrumentHMM.load(directory)


@pytest.mark.parametrize("change, message", [
    pytest.param(lambda a: a.pop("transmat"), r"instrument_hmm.npz: missing arrays \['transmat'\]",
                 id="no transmat"),
    pytest.param(set_first("startprob", np.nan),
                 r"instrument_hmm.npz: startprob must be a \(4x5\) array of finite numbers >= 0, "
                 r"got nan at \[0, 0\]", id="NaN"),
    pytest.param(set_first("emissionprob", -0.5), r"emissionprob .* got -0.5 at \[0, 0, 0\]",
                 id="negative"),
    pytest.param(lambda a: a.update(transmat=3 * a["transmat"]),
                 r"instrument_hmm.npz: transmat\[0, 0\] sums to 3; each row must be a "
                 r"distribution", id="not a distribution"),
    pytest.param(lambda a: a.update(emissionprob=np.eye(5)[np.zeros(a["emissionprob"].shape[:2], int)]),
                 r"instrument_hmm.npz: emissionprob\[0, 0, 1\] is 0; a fitted model's Dirichlet",
                 id="degenerate emissions"),  # before: loaded, then predicted NaN
    pytest.param(lambda a: a.update(transmat=a["transmat"][:, :3, :3]),
                 r"transmat must be a \(4x5x5\) array .* got shape \(4, 3, 3\)", id="states"),
])
def test_damaged_saved_hmm_arrays_are_an_input_error_naming_the_array(fitted, tmp_path, change,
                                                                        message):
    # before: a model that predicted NaN, or a numpy IndexError / matmul error
    directory = fitted.save(tmp_path / "hmm")
    edit_arrays(directory / "instrument_hmm.npz", change)
    with pytest.raises(InputError, match=message):
        InstrumentHMM.load(directory)


def test_saved_hmm_files_that_are_not_json_or_npz_name_the_file(fitted, tmp_path):
    directory = fitted.save(tmp_path / "hmm")
    for junk in (b"not an archive", b""):  # b"": numpy's EOFError
        (directory / "instrument_hmm.npz").write_bytes(junk)
        with pytest.raises(InputError, match="instrument_hmm.npz: not a readable .npz file"):
            InstrumentHMM.load(directory)
    (directory / "instrument_hmm.json").write_text('{"params": {')
    with pytest.raises(InputError, match="instrument_hmm.json: not valid JSON"):
        InstrumentHMM.load(directory)



def test_an_hmm_fitted_on_bool_labels_saves_and_loads(tmp_path):
    rng = np.random.default_rng(0)
    X = rng.integers(0, 4, size=(60, 3))
    y = rng.integers(1, 4, size=60) % 2 == 0
    model = InstrumentHMM(random_state=0, n_restarts=2, n_iter=20).fit(X, y)
    loaded = InstrumentHMM.load(model.save(tmp_path / "hmm"))
    assert loaded.classes_.tolist() == [False, True]
    assert np.array_equal(loaded.predict(X), model.predict(X))


def test_an_hmm_fitted_with_a_random_state_object_says_why_it_cannot_be_saved(tmp_path):
    rng = np.random.default_rng(0)
    X, y = rng.integers(0, 4, size=(40, 3)), rng.integers(1, 3, size=40)
    model = InstrumentHMM(random_state=np.random.RandomState(0), n_restarts=1, n_iter=5).fit(X, y)
    with pytest.raises(InputError, match="parameter random_state=RandomState.* cannot be saved"):
        model.save(tmp_path / "hmm")
    assert not (tmp_path / "hmm").exists()

def test_clone_copies_parameters_and_an_unfitted_model_refuses_to_predict():
    model = InstrumentHMM(n_symbols=7, n_states=3, random_state=4)
    copy = clone(model)
    assert copy.get_params() == model.get_params()
    assert copy.set_params(n_restarts=2).n_restarts == 2
    with pytest.raises(NotFittedError):
        copy.predict([[0, 0, 0]])


@pytest.mark.parametrize("param", [{"n_states": 0}, {"n_restarts": 0}, {"tol": -1.0},
                                   {"pseudocount": 0.0}, {"n_symbols": 1}])
def test_an_invalid_parameter_is_a_value_error_naming_it(param):
    with pytest.raises(ValueError, match=next(iter(param))):
        InstrumentHMM(**param).fit([[0, 0, 0], [0, 0, 1]], [1, 2])


def test_mismatched_or_negative_observations_are_value_errors():
    with pytest.raises(ValueError, match=r"inconsistent numbers of samples: \[2, 1\]"):
        InstrumentHMM().fit([[0, 0, 0], [0, 0, 1]], [1])
    with pytest.raises(ValueError, match="negative"):
        InstrumentHMM().fit([[0, -1, 0]], [1])


# ------------------------------------------------------------------------------- online use

@pytest.fixture(scope="module")
def predictor(fitted) -> NextInstrumentPredictor:
    return NextInstrumentPredictor(fitted, TOOLS)


def test_at_trial_start_the_predictor_scores_the_all_zero_observation(predictor, fitted):
    probabilities = predictor.probabilities([])
    assert list(probabilities) == TOOLS
    assert sum(probabilities.values()) == pytest.approx(1.0)
    assert list(probabilities.values()) == pytest.approx(fitted.predict_proba([[0, 0, 0]])[0])
    assert predictor.most_likely([]) == "scalpel"


def test_the_predictor_follows_the_procedure_from_its_last_three_instruments(predictor):
    assert predictor.most_likely(["scalpel", "forceps"]) == "scissors"
    long = ["needle", "needle", "scalpel", "forceps", "scissors", "needle"]
    assert predictor.probabilities(long) == predictor.probabilities(long[-3:])
    assert predictor.most_likely(long[-3:]) == "forceps"


def test_the_predictor_rejects_unknown_instrument_names(predictor):
    with pytest.raises(ValueError, match="unknown instrument name.*'clamp'"):
        predictor.probabilities(["scalpel", "clamp"])
    with pytest.raises(ValueError, match="single string"):
        predictor.most_likely("scalpel")


def test_an_instrument_never_requested_in_training_gets_probability_zero():
    corpus = procedure_corpus(n_subjects=2, n_trials=1)
    corpus.instruments = TOOLS + ["retractor"]
    predictor = NextInstrumentPredictor.from_corpus(corpus, method="hmm", random_state=0, **FAST)
    assert predictor.method == "hmm"
    assert predictor.probabilities(["scalpel"])["retractor"] == 0.0
    assert predictor.probabilities(["retractor"])["forceps"] > 0.0  # unseen history: no crash


def test_a_saved_predictor_loads_with_its_instrument_list(predictor, tmp_path):
    loaded = NextInstrumentPredictor.load(predictor.save(tmp_path / "p"))
    assert loaded.instruments == TOOLS
    assert loaded.probabilities(["forceps"]) == predictor.probabilities(["forceps"])


@pytest.mark.parametrize("file, change, message", [
    pytest.param("instrument_hmm.json", lambda m: m.update(classes=[1, 2, 3, 9]),
                 r"next_instrument.json and .*instrument_hmm.json: the model's classes must be "
                 r"instrument ids in 1..4",
                 id="class not an id"),
    pytest.param("instrument_hmm.json", lambda m: m.update(n_features_in=4),
                 r"instrument_hmm.json: the model reads sequences of 4 ids; the predictor asks "
                 r"it about trigrams", id="not trigrams"),
    pytest.param("next_instrument.json", lambda m: m.pop("instruments"),
                 r"next_instrument.json: missing field 'instruments'", id="no instruments"),
])
def test_a_saved_hmm_predictor_that_disagrees_with_itself_is_an_input_error(
        predictor, tmp_path, file, change, message):
    # before: IndexError or scikit-learn's feature-count error at predict time, or a KeyError
    directory = predictor.save(tmp_path / "p")
    edit_json(directory / file, change)
    with pytest.raises(InputError, match=message):
        NextInstrumentPredictor.load(directory)


# ---------------------------------------------------------------------- evaluation, bad input

def test_a_corpus_where_one_instrument_is_ever_requested_is_a_value_error():
    corpus = make_corpus({("A", 0): ["needle"] * 3, ("B", 0): ["needle"] * 2}, ["needle"])
    with pytest.raises(ValueError, match="every request is for 'needle'"):
        evaluate_next_instrument(corpus)


def test_fewer_than_two_subjects_is_a_value_error():
    corpus = make_corpus({("A", 0): PROCEDURE, ("A", 1): PROCEDURE})
    with pytest.raises(ValueError, match=r"at least two subjects.*\['A'\]"):
        evaluate_next_instrument(corpus)


def test_an_unknown_method_is_a_value_error():
    with pytest.raises(ValueError, match="unknown method.*'lstm'"):
        evaluate_next_instrument(procedure_corpus(), methods=["lstm"])


def test_an_empty_method_list_is_an_error_not_every_method(tmp_path, capsys):
    with pytest.raises(ValueError, match="no method; expected some of hmm"):
        evaluate_next_instrument(procedure_corpus(), methods=[])
    corpus_dir = tmp_path / "corpus"
    write_corpus_files(corpus_dir, {(f"P{s}", 0): PROCEDURE for s in range(2)})
    assert main(["objects", str(corpus_dir), "--methods", "", "--out",
                 str(tmp_path / "o.json")]) == 2
    assert "no method" in capsys.readouterr().err


def test_a_fold_whose_training_subjects_request_one_instrument_is_a_value_error():
    corpus = make_corpus({("A", 0): ["scalpel", "needle"], ("B", 0): ["scalpel", "scalpel"]})
    with pytest.raises(ValueError, match="without subject 'A' every request is for 'scalpel'"):
        evaluate_next_instrument(corpus)


@pytest.mark.parametrize("bad, message", [
    ({"n_jobs": 0}, "n_jobs must be"), ({"seed": -1}, "seed must be"),
    ({"hmm_params": {"n_statez": 3}}, "unknown hmm_params.*n_statez"),
    ({"methods": ["hmm", "hmm"]}, "listed twice")])
def test_bad_evaluation_arguments_are_value_errors(bad, message):
    with pytest.raises(ValueError, match=message):
        evaluate_next_instrument(procedure_corpus(), **bad)


def test_two_subjects_train_each_fold_on_one_subject_with_defined_fallbacks():
    corpus = procedure_corpus(n_subjects=2, n_trials=2)
    result = evaluate_next_instrument(corpus, methods=["hmm", "rbf_svm"], hmm_params=FAST)
    for method in ("hmm", "rbf_svm"):
        assert [f["subject"] for f in result["methods"][method]["folds"]] == ["S0", "S1"]
        assert result["methods"][method]["median"] == 1.0


@pytest.mark.parametrize("method", ["linear_svm", "rbf_svm"])
def test_an_svm_whose_training_fold_has_a_one_request_class_is_platt_scaled_on_its_own_rows(
        method):
    # holding out A leaves B's 4 x scissors + 1 x scalpel: too few for any calibration folds
    corpus = make_corpus({("A", 0): ["scalpel", "forceps"] * 3,
                          ("B", 0): ["scissors", "scissors", "scalpel", "scissors", "scissors"]})
    result = evaluate_next_instrument(corpus, methods=[method], oversample=False,
                                      return_proba=True)
    proba = result["methods"][method]["proba"]
    assert proba.shape == (11, len(TOOLS))
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert [f["subject"] for f in result["methods"][method]["folds"]] == ["A", "B"]


@pytest.mark.parametrize("kernel", ["linear", "rbf"])
@pytest.mark.parametrize("as_sparse", [False, True])
def test_a_row_count_svc_fits_each_distinct_row_once_with_the_same_decisions_as_an_svc(
        kernel, as_sparse):
    rng = np.random.default_rng(0)
    distinct = rng.integers(0, 2, (30, 8)).astype(np.float64)
    X = distinct[rng.integers(0, 30, 2000)]
    y = (X[:, 0] + X[:, 3] + rng.random(2000) > 1.2).astype(int) + (X[:, 5] > 0)
    fit_on = sparse.csr_array(X) if as_sparse else X
    plain = SVC(kernel=kernel, C=10).fit(fit_on, y)
    counted = RowCountSVC(kernel=kernel, C=10).fit(fit_on, y)
    pairs = np.unique(np.column_stack([X, y]), axis=0).shape[0]
    assert counted.shape_fit_[0] == pairs < 2000 / 10
    query = sparse.csr_array(distinct) if as_sparse else distinct
    np.testing.assert_array_equal(counted.predict(query), plain.predict(query))
    # libsvm stops at a tolerance of 1e-3 on its optimality conditions, not at the optimum
    np.testing.assert_allclose(counted.decision_function(query),
                               plain.decision_function(query), atol=1e-2)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.integers(-2, 2), min_size=4, max_size=4), min_size=1, max_size=12))
def test_row_keys_of_a_sparse_matrix_are_equal_exactly_where_its_rows_are(rows):
    dense = np.asarray(rows, dtype=np.float64)
    # a COO matrix with every entry stored twice at half value, zeros included: the same rows
    coo = sparse.coo_array((np.tile(dense.ravel() / 2, 2),
                            (np.tile(np.repeat(np.arange(dense.shape[0]), 4), 2),
                             np.tile(np.tile(np.arange(4), dense.shape[0]), 2))),
                           shape=dense.shape)
    _, expected = np.unique(dense, axis=0, return_inverse=True)
    _, got = np.unique(row_keys(coo), axis=0, return_inverse=True)
    same = expected.ravel()[:, None] == expected.ravel()[None, :]
    np.testing.assert_array_equal(got.ravel()[:, None] == got.ravel()[None, :], same)


def test_results_do_not_depend_on_the_number_of_jobs():
    corpus = make_corpus({(f"S{s}", t): list(np.random.default_rng(10 * s + t).choice(TOOLS, 9))
                          for s in range(3) for t in range(2)})
    args = dict(methods=["hmm", "decision_tree", "robot"], seed=3, hmm_params=FAST)
    one = evaluate_next_instrument(corpus, n_jobs=1, **args)
    two = evaluate_next_instrument(corpus, n_jobs=2, **args)

    def scores(result):  # CPU time is a measurement, not a result
        return {m: {k: v for k, v in entry.items() if k != "cpu_s"}
                for m, entry in result["methods"].items()}
    assert scores(one) == scores(two)


# ----------------------------------------------------------------------------------------- CLI

def write_corpus_files(directory, sequences, instruments=TOOLS, channels=("a", "b")) -> None:
    directory.mkdir()
    (directory / "meta.json").write_text(json.dumps(
        {"rate_hz": 20, "channels": list(channels), "instruments": instruments}))
    lines = ["subject,trial,start_frame,end_frame,label,instrument"]
    for (subject, trial), names in sequences.items():
        for k, name in enumerate(names):
            lines += [f"{subject},{trial},{30 * k},{30 * k + 10},give,{name}",
                      f"{subject},{trial},{30 * k + 10},{30 * k + 30},keep,"]
    (directory / "events.csv").write_text("\n".join(lines) + "\n")


def test_objects_command_writes_every_method_from_meta_and_events_only(tmp_path, capsys):
    corpus_dir = tmp_path / "corpus"
    write_corpus_files(corpus_dir, {(f"P{s}", t): PROCEDURE for s in range(3) for t in range(2)})
    out = tmp_path / "objects.json"
    assert main(["objects", str(corpus_dir), "--out", str(out), "--seed", "1"]) == 0
    results = json.loads(out.read_text())
    assert list(results["methods"]) == list(METHODS)
    assert results["oversample"] is False and "without over-sampling" in results["protocol"]
    for entry in results["methods"].values():
        assert {"median", "mad", "top1", "top2", "log_loss", "brier", "ece", "folds"} <= set(entry)
        assert [set(f) for f in entry["folds"]] == [{"subject", "f1", "top1", "log_loss"}] * 3
        assert [f["subject"] for f in entry["folds"]] == ["P0", "P1", "P2"]
    assert results["methods"]["hmm"]["median"] == 1.0
    assert results["methods"]["robot"]["top1"] == 1.0
    out = capsys.readouterr().out
    assert "protocol: Table 3 methods trained without over-sampling" in out
    assert "| HMM (per instrument) | 1.000 +- 0.000 | 1.000 | 1.000 |" in out


def test_objects_command_paper_flag_over_samples_the_table3_methods(tmp_path):
    corpus_dir = tmp_path / "corpus"
    write_corpus_files(corpus_dir, {(f"P{s}", t): PROCEDURE for s in range(2) for t in range(2)},
                       channels=[])
    out = tmp_path / "objects.json"
    assert main(["objects", str(corpus_dir), "--out", str(out), "--paper",
                 "--methods", "naive_bayes,robot"]) == 0
    results = json.loads(out.read_text())
    assert results["oversample"] is True and results["protocol"].startswith("paper")
    assert list(results["methods"]) == ["naive_bayes", "robot"]


@pytest.mark.parametrize("sequences, message", [
    ({("P0", 0): PROCEDURE}, "leave-one-subject-out needs at least two subjects"),
    ({("P0", 0): PROCEDURE, ("P1", 0): ["scalpel", "clamp"]}, "unknown instrument 'clamp'")])
def test_objects_command_reports_bad_input_as_one_error_line(tmp_path, capsys, sequences,
                                                             message):
    corpus_dir = tmp_path / "corpus"
    write_corpus_files(corpus_dir, sequences)
    assert main(["objects", str(corpus_dir), "--out", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ornurse objects: error:") and message in err[0]
    assert not (tmp_path / "o.json").exists()


def test_return_proba_gives_the_held_out_probabilities_the_scores_were_computed_from():
    corpus = make_corpus({(f"S{s}", t): list(np.random.default_rng(10 * s + t).choice(TOOLS, 9))
                          for s in range(3) for t in range(2)})
    plain = evaluate_next_instrument(corpus, methods=["counts"])
    result = evaluate_next_instrument(corpus, methods=["counts"], return_proba=True)
    proba = result["methods"]["counts"].pop("proba")
    ids = {name: i + 1 for i, name in enumerate(TOOLS)}
    y = np.asarray([ids[n] for names in corpus.instrument_sequences().values() for n in names])
    assert proba.shape == (54, len(TOOLS)) and np.allclose(proba.sum(axis=1), 1.0)
    assert np.mean(proba.argmax(axis=1) + 1 == y) == result["methods"]["counts"]["top1"]
    assert "proba" not in plain["methods"]["counts"]
    assert {k: v for k, v in result["methods"]["counts"].items() if k != "cpu_s"} == \
        {k: v for k, v in plain["methods"]["counts"].items() if k != "cpu_s"}
