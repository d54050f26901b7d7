"""The robot's next-instrument model: smoothed n-grams, selection on training subjects only,
the online predictor, and the scores (accuracy, log loss, Brier, reliability, ECE)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ttsnet.corpus import Event, requests_corpus
from ttsnet.errors import InputError
from ttsnet.next_instrument import (
    COUNTS,
    FeatureModel,
    NextInstrumentPredictor,
    NgramConfig,
    NgramModel,
    brier,
    candidate_grid,
    check_requests,
    commit_rate,
    evaluate_next_instrument,
    expected_calibration_error,
    fit_robot,
    log_loss,
    reliability_table,
    select_ngram,
    top_k_accuracy,
)
from ttsnet.next_instrument.sequences import request_ids

TOOLS = ["scalpel", "forceps", "scissors", "needle"]


# ------------------------------------------------------------------------------------ n-grams

def test_witten_bell_mixes_each_context_with_the_level_below_by_its_distinct_followers():
    model = NgramModel(3, 1).fit([[1, 2], [1, 3]])
    # level 0: counts (2, 1, 1), N 4, T 3 over uniform 1/3; level 1 after id 1: (0, 1, 1)
    level0 = (np.array([2, 1, 1]) + 3 / 3) / (4 + 3)
    expected = (np.array([0, 1, 1]) + 2 * level0) / (2 + 2)
    got = model.proba([1], NgramConfig(context=1, smoothing="witten_bell"))
    assert got == pytest.approx(expected)


def test_the_backoff_table_uses_the_longest_seen_context_alone():
    model = NgramModel(3, 3).fit([[1, 2, 3], [1, 2, 2]])
    table = model.proba([1, 2], COUNTS)  # context (0, 1, 2) seen twice: next 3 and 2
    assert table == pytest.approx((np.array([0, 1, 1]) + 0.5) / (2 + 1.5))
    unseen = model.proba([3, 3, 3], COUNTS)  # only the empty context was seen
    assert unseen == pytest.approx((np.array([2, 3, 1]) + 0.5) / (6 + 1.5))


def test_kneser_ney_lower_levels_count_distinct_left_extensions():
    model = NgramModel(2, 1).fit([[1, 1, 1, 1, 2]])
    # after (1): 1 three times and 2 once; unigram continuation counts: 1 follows {0, 1}, 2 {1}
    low = np.maximum(np.array([2, 1]) - 0.5, 0) / 3 + 0.5 * 2 / 3 * np.full(2, 0.5)
    expected = np.maximum(np.array([3, 1]) - 0.5, 0) / 4 + 0.5 * 2 / 4 * low
    got = model.proba([1], NgramConfig(context=1, smoothing="kneser_ney", discount=0.5))
    assert got == pytest.approx(expected)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.integers(1, 5), max_size=12), min_size=1, max_size=6),
       st.lists(st.integers(1, 5), max_size=8), st.sampled_from(candidate_grid(4)))
def test_every_candidate_gives_a_positive_distribution_for_any_history(trials, history, config):
    p = NgramModel(5, 4).fit(trials).proba(history, config)
    assert p.shape == (5,) and p.sum() == pytest.approx(1.0) and np.all(p > 0)


def test_temperature_sharpens_below_one_and_flattens_above():
    model = NgramModel(3, 1).fit([[1, 2], [1, 2], [1, 3]])
    plain = model.proba([1], NgramConfig(context=1))
    sharp = model.proba([1], NgramConfig(context=1, temperature=0.5))
    flat = model.proba([1], NgramConfig(context=1, temperature=2.0))
    assert sharp.max() > plain.max() > flat.max()
    assert sharp == pytest.approx(plain ** 2 / (plain ** 2).sum())


def test_a_trial_of_thousands_of_requests_is_counted_and_predicted_quickly():
    rng = np.random.default_rng(0)
    long = rng.integers(1, 7, size=3000).tolist()
    started = time.perf_counter()
    model = NgramModel(6, 6).fit([long])
    rows = model.proba_rows([long], NgramConfig(context=4))
    assert rows.shape == (3000, 6) and time.perf_counter() - started < 5.0


def test_predictions_along_a_long_trial_equal_those_from_each_whole_history():
    # proba_rows looks only at a window of the latest ids (linear cost in the trial's length);
    # long runs of one instrument check that the window keeps the capped run length
    rng = np.random.default_rng(3)
    trial = np.repeat(rng.integers(1, 5, size=60), rng.integers(1, 12, size=60)).tolist()
    model = NgramModel(4, 5).fit([trial, trial[::-1]])
    configs = [NgramConfig(context=k, run_length=run) for k in (0, 2, 5) for run in (False, True)]
    whole = model.proba_histories([trial[:t] for t in range(len(trial))], configs)
    assert len(trial) > 100
    np.testing.assert_array_equal(model.proba_rows_many([trial], configs), whole)


def test_bad_ngram_settings_are_value_errors_naming_the_field():
    for bad, field in (({"context": -1}, "context"), ({"smoothing": "laplace"}, "smoothing"),
                       ({"discount": 1.0}, "discount"), ({"temperature": 0.0}, "temperature")):
        with pytest.raises(ValueError, match=field):
            NgramConfig(**bad)
    with pytest.raises(ValueError, match="ids must lie in 1..3"):
        NgramModel(3, 2).fit([[1, 4]])


@pytest.mark.parametrize("bad,message", [
    ([1, 2, 9], r"history ids must lie in 1..4, got 1..9"),
    ([1, 2.7], r"history ids must be whole numbers .* such as \[1.0, 2.7\]"),
    ([True, True], r"whole numbers"), (["1", "2"], r"whole numbers"), ([[1, 2]], r"flat sequence")])
def test_a_history_of_bad_ids_is_an_error_not_another_context(bad, message):
    model = NgramModel(4, 3).fit([[1, 2, 3, 1, 2, 3, 1, 2], [2, 3, 1, 2, 3]])
    with pytest.raises(ValueError, match=message):
        model.proba(bad, NgramConfig())


def test_training_ids_that_are_not_whole_numbers_are_an_error_not_truncated():
    with pytest.raises(ValueError, match="request ids must be whole numbers"):
        NgramModel(4, 1).fit([[1.7, 2.2, 3.9]])
    with pytest.raises(ValueError, match="request ids must be whole numbers"):
        FeatureModel(4).fit([[1.7, 2.2, 3.9]])
    with pytest.raises(ValueError, match=r"request ids must lie in 1..3, got 1..5"):
        fit_robot({("a", 1): [1, 5], ("b", 1): [2, 1]}, 3)
    assert NgramModel(4, 1).fit([[1.0, 2.0]]).counts[0][()].tolist() == [1, 1, 0, 0]


@settings(max_examples=80, deadline=None)
@given(st.lists(st.one_of(st.integers(-3, 8), st.floats(allow_nan=True, allow_infinity=True)),
                max_size=6))
def test_request_ids_accepts_exactly_whole_numbers_in_range(ids):
    valid = all(float(i).is_integer() and 1 <= i <= 5 for i in ids if np.isfinite(i)) \
        and all(np.isfinite(i) for i in ids)
    if valid:
        assert request_ids(ids, 5).tolist() == [int(i) for i in ids]
    else:
        with pytest.raises(ValueError, match="request ids"):
            request_ids(ids, 5)


# ------------------------------------------------------------------------------- selection

def grammar_trials(n_subjects=4, n_trials=4, seed=0):
    """A toy grammar: a, then b or c at random, then the other, then d."""
    rng = np.random.default_rng(seed)
    return {(f"S{s}", t): [1] + ([2, 3] if rng.random() < 0.5 else [3, 2]) + [4]
            for s in range(n_subjects) for t in range(n_trials)}


def test_selection_keeps_the_candidate_of_least_held_out_log_loss():
    config, selection = select_ngram(grammar_trials(), 4)
    losses = selection["log_loss"]
    best = min(losses, key=losses.get)
    assert best == (f"{config.smoothing}/context {config.context}/D {config.discount:g}"
                    + ("/run length" if config.run_length else ""))
    assert selection["rule"].startswith("leave-one-subject-out log loss over 4")


def test_the_count_table_of_the_comparison_is_one_of_the_candidates():
    assert COUNTS in candidate_grid()


def test_one_training_subject_falls_back_to_the_default_model():
    config, selection = select_ngram({("A", 0): [1, 2], ("A", 1): [1, 2]}, 2)
    assert config == NgramConfig() and selection["rule"].startswith("default")


# ---------------------------------------------------------------------------------- predictor

@pytest.fixture(scope="module")
def robot() -> NextInstrumentPredictor:
    names = {1: "scalpel", 2: "forceps", 3: "scissors", 4: "needle"}
    return NextInstrumentPredictor.from_corpus(requests_corpus(
        {k: [names[i] for i in ids] for k, ids in grammar_trials().items()}, TOOLS))


def test_the_default_predictor_is_the_robot_model_and_follows_the_grammar(robot):
    assert robot.method == "robot" and robot.instruments == TOOLS
    assert robot.most_likely([]) == "scalpel"
    p = robot.probabilities(["scalpel"])
    assert p["forceps"] + p["scissors"] > 0.9 and sum(p.values()) == pytest.approx(1.0)
    assert robot.most_likely(["scalpel", "forceps"]) == "scissors"
    assert robot.most_likely(["scalpel", "scissors", "forceps"]) == "needle"


def test_an_unseen_history_and_a_never_requested_instrument_keep_finite_probabilities():
    corpus = requests_corpus({("A", 0): ["scalpel", "forceps"], ("B", 0): ["scalpel", "forceps"]},
                             TOOLS + ["retractor"])
    predictor = NextInstrumentPredictor.from_corpus(corpus)
    p = predictor.probability_vector(["needle", "needle"])
    assert p.sum() == pytest.approx(1.0) and np.all(p > 0)
    assert 0 < predictor.probabilities(["scalpel"])["retractor"] < 0.1


def test_the_robot_keeps_an_n_gram_share_so_a_never_requested_instrument_stays_possible():
    # on these trials the feature regression alone has the least inner log loss; it knows
    # only the instruments requested in training and gives "spare clamp" exactly 0
    names = ["scalpel", "forceps", "scissors", "retractor", "needle", "spare clamp"]
    ids = {("S0", 0): [1, 2, 3, 1, 4, 3, 2, 3, 4, 1, 5, 2], ("S0", 1): [1, 2, 3, 1, 4, 2, 2, 5, 4, 1, 5, 2],
           ("S0", 2): [1, 2, 3, 5, 4, 5, 2, 4, 4, 4, 5, 2], ("S1", 0): [1, 1, 3, 1, 4, 5, 2, 4, 1, 1, 5, 2],
           ("S1", 1): [3, 2, 3, 1, 4, 5, 2, 2, 4, 1, 5, 2], ("S1", 2): [1, 2, 3, 5, 4, 5, 3, 3, 4, 4, 5, 2],
           ("S2", 0): [1, 2, 3, 1, 4, 5, 2, 3, 4, 1, 5, 2], ("S2", 1): [1, 2, 3, 3, 4, 5, 2, 2, 5, 5, 5, 2],
           ("S2", 2): [1, 5, 3, 1, 4, 5, 2, 3, 4, 1, 5, 2], ("S3", 0): [1, 3, 3, 2, 4, 5, 2, 3, 4, 1, 5, 2],
           ("S3", 1): [1, 2, 3, 1, 3, 5, 2, 2, 4, 1, 5, 2], ("S3", 2): [1, 2, 2, 1, 4, 5, 2, 3, 4, 1, 5, 1]}
    predictor = NextInstrumentPredictor.from_corpus(requests_corpus(
        {key: [names[i - 1] for i in trial] for key, trial in ids.items()}, names))
    assert 0 < predictor.model.chosen()["ngram_weight"] < 1  # the regression is mixed in
    assert predictor.probabilities(["scalpel", "forceps", "scissors"])["spare clamp"] > 1e-4


def test_a_very_low_temperature_sharpens_to_the_largest_entry_without_nan():
    model = NgramModel(3, 1).fit([[1, 2], [1, 2], [1, 3]])
    assert model.proba([1], NgramConfig(context=1, temperature=1e-4)).tolist() == [0.0, 1.0, 0.0]


def test_a_saved_robot_predictor_loads_with_the_same_probabilities(robot, tmp_path):
    loaded = NextInstrumentPredictor.load(robot.save(tmp_path / "robot"))
    assert loaded.method == "robot" and loaded.config == robot.config
    history = ["scalpel", "scissors"]
    assert loaded.probability_vector(history) == pytest.approx(robot.probability_vector(history))


def edit_json(path, change):
    """Rewrite the JSON file ``path`` after ``change(data)`` edited it in place."""
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def first_context(level: dict) -> str:
    return next(iter(level))


@pytest.mark.parametrize("file, change, message", [
    pytest.param("next_instrument.json", None, r"next_instrument.json: not valid JSON",
                 id="truncated"),
    pytest.param("next_instrument.json", lambda m: m.pop("instruments"),
                 r"next_instrument.json: missing field 'instruments'", id="no instruments"),
    pytest.param("next_instrument.json", lambda m: m.update(instruments="scalpel"),
                 r"field 'instruments' must be a list of instrument names", id="instruments str"),
    pytest.param("next_instrument.json", lambda m: m.update(instruments=TOOLS[:3]),
                 r"next_instrument.json: the robot model knows 4 instruments, the list has 3",
                 id="instruments short"),
    pytest.param("next_instrument.json", lambda m: m.update(method="lstm"),
                 r"field 'method' must be one of \('robot', 'hmm'\)", id="method"),
    pytest.param("next_instrument.json", lambda m: m["config"].update(foo=1),
                 r"field 'config': .*unexpected keyword argument 'foo'", id="config key"),
    pytest.param("next_instrument.json", lambda m: m["config"].update(discount="0.5"),
                 r"field 'config': NgramConfig.discount must be > 0", id="discount str"),
    pytest.param("next_instrument.json", lambda m: m["config"].update(run_length="no"),
                 r"NgramConfig.run_length must be True or False, got 'no'", id="run_length str"),
    pytest.param("next_instrument.json", lambda m: m["config"].update(context=99),
                 r"config.context 99 exceeds the n-gram's fitted max_context", id="context"),
    pytest.param("next_instrument.json", lambda m: m.update(ngram_weight="x"),
                 r"field 'ngram_weight' must be a number in \(0, 1\], got 'x'", id="weight str"),
    # before: a missing field became today's default (weight 1, temperature 1, method "hmm")
    pytest.param("next_instrument.json", lambda m: m.pop("ngram_weight"),
                 r"next_instrument.json: missing field 'ngram_weight'", id="no weight"),
    pytest.param("next_instrument.json", lambda m: m["config"].pop("temperature"),
                 r"next_instrument.json: field 'config': missing \['temperature'\]", id="no temperature"),
    pytest.param("next_instrument.json", lambda m: m.pop("method"),
                 r"next_instrument.json: missing field 'method'", id="no method"),
    pytest.param("ngram.json", None, r"ngram.json: not valid JSON", id="ngram truncated"),
    pytest.param("ngram.json", lambda m: m.pop("max_context"),
                 r"ngram.json: missing field 'max_context'", id="no max_context"),
    pytest.param("ngram.json", lambda m: m.update(n_instruments="4"),
                 r"ngram.json: field 'n_instruments' must be an integer >= 1", id="V str"),
    pytest.param("ngram.json", lambda m: m.update(counts=m["counts"][:2]),
                 r"ngram.json: field 'counts' must be a list of max_context \+ 1 = 7 levels",
                 id="levels short"),
    pytest.param("ngram.json", lambda m: m["counts"][1].update({first_context(m["counts"][1]):
                                                                [float("nan"), 1, 1, 1]}),
                 r"ngram.json: counts\[1\]\['0'\] must be a \(4\) array of finite numbers "
                 r">= 0, got nan at \[0\]", id="count NaN"),
    pytest.param("ngram.json", lambda m: m["counts"][1].update({"1": [-5, 1, 1, 1]}),
                 r"counts\[1\]\['1'\] .* got -5.0", id="count negative"),
    pytest.param("ngram.json", lambda m: m["counts"][1].update({"1": [1, 2]}),
                 r"counts\[1\]\['1'\] .* got shape \(2,\)", id="count row short"),
    pytest.param("ngram.json", lambda m: m["counts"][1].update({"9": [1, 1, 1, 1]}),
                 r"ngram.json: a context of counts\[1\] must be 1 comma-joined ids in 0..4, "
                 r"got '9'", id="context id"),
    pytest.param("ngram.json", lambda m: m["continuation"][0].clear(),
                 r"ngram.json: continuation\[0\] lacks context '' of counts\[0\]",
                 id="continuation missing"),
])
def test_a_damaged_saved_robot_predictor_is_an_input_error_naming_the_file_and_field(
        robot, tmp_path, file, change, message):
    # before: KeyError, TypeError, JSONDecodeError or numpy errors, some only at predict time,
    # and NaN or negative counts loaded silently into NaN or skewed probabilities
    path = robot.save(tmp_path / "robot") / file
    if change is None:
        path.write_text(path.read_text()[:40])
    else:
        edit_json(path, change)
    with pytest.raises(InputError, match=message):
        NextInstrumentPredictor.load(path.parent)


def test_a_saved_count_file_that_is_not_utf8_names_the_file(robot, tmp_path):
    path = robot.save(tmp_path / "robot") / "ngram.json"
    path.write_bytes(b'{"n_instruments": "\xff"}')  # before: a bare UnicodeDecodeError
    with pytest.raises(InputError, match=r"ngram.json: not UTF-8 text"):
        NextInstrumentPredictor.load(path.parent)


def test_ngram_from_json_names_its_source_in_errors():
    with pytest.raises(InputError, match="n-gram JSON: expected a JSON object, got list"):
        NgramModel.from_json("[]")
    with pytest.raises(InputError, match="counts.json: missing field 'n_instruments'"):
        NgramModel.from_json("{}", "counts.json")


def test_unknown_names_methods_and_misplaced_parameters_are_value_errors(robot):
    with pytest.raises(ValueError, match="unknown instrument name.*'clamp'"):
        robot.probabilities(["clamp"])
    corpus = requests_corpus({("A", 0): ["scalpel", "forceps"]}, TOOLS)
    with pytest.raises(ValueError, match="method must be one of"):
        NextInstrumentPredictor.from_corpus(corpus, method="lstm")
    with pytest.raises(ValueError, match="apply to method 'hmm' only"):
        NextInstrumentPredictor.from_corpus(corpus, n_states=3)


def test_the_robot_is_at_least_as_good_as_the_count_table_on_a_random_grammar():
    names = {1: "scalpel", 2: "forceps", 3: "scissors", 4: "needle"}
    corpus = requests_corpus({k: [names[i] for i in ids]
                              for k, ids in grammar_trials(5, 6, seed=3).items()}, TOOLS)
    result = evaluate_next_instrument(corpus, methods=["counts", "robot"])
    robot, counts = result["methods"]["robot"], result["methods"]["counts"]
    assert robot["log_loss"] <= counts["log_loss"] and robot["top1"] >= counts["top1"]
    assert [f["subject"] for f in result["robot_selection"]] == [f"S{s}" for s in range(5)]


def test_a_subject_without_requests_is_a_clear_error():
    corpus = requests_corpus({("A", 0): ["scalpel", "forceps"], ("B", 0): ["forceps", "scalpel"]}, TOOLS)
    corpus.events.append(Event("C", 0, 0, 10, "keep", None))
    with pytest.raises(ValueError, match="subject 'C' has no instrument requests"):
        check_requests(corpus)


# --------------------------------------------------------------------------------------- scores

def test_scores_of_a_hand_computed_example():
    proba = np.array([[0.7, 0.2, 0.1], [0.3, 0.6, 0.1]])
    y = np.array([1, 3])
    assert top_k_accuracy(proba, y, 1) == 0.5 and top_k_accuracy(proba, y, 2) == 0.5
    assert log_loss(proba, y) == pytest.approx(-(np.log(0.7) + np.log(0.1)) / 2)
    assert brier(proba, y) == pytest.approx(((0.09 + 0.04 + 0.01) + (0.09 + 0.36 + 0.81)) / 2)
    table = reliability_table(proba, y)
    assert [(r["lo"], r["n"]) for r in table if r["n"]] == [(0.6, 1), (0.7, 1)]
    assert expected_calibration_error(proba, y) == pytest.approx((0.6 + 0.3) / 2)
    assert commit_rate(proba, y, 0.65) == {"threshold": 0.65, "coverage": 0.5, "accuracy": 1.0}


GOOD = np.array([[0.7, 0.2, 0.1], [0.3, 0.6, 0.1]])


@pytest.mark.parametrize("score,args,message", [
    (expected_calibration_error, (np.vstack([GOOD, [np.nan] * 3]), [1, 3, 2]), "proba row 2 is not"),
    (expected_calibration_error, (GOOD * 10, [1, 3]), "proba row 0 is not a probability"),
    (log_loss, (GOOD - 0.2, [1, 3]), "proba row 0"),
    (log_loss, (GOOD, [1.9, 3]), "y .* whole numbers"),
    (log_loss, (GOOD, ["a", "b"]), "y .* whole numbers"),
    (log_loss, (GOOD, [1, 4]), r"y .* must lie in 1..3"),
    (top_k_accuracy, (GOOD, [1, 3], 0), "k must be an integer >= 1"),
    (reliability_table, (GOOD, [1, 3], 0), "n_bins must be an integer >= 1"),
    (commit_rate, (GOOD, [1, 3], 1.5), r"threshold must be a probability in \[0, 1\]")])
def test_scores_reject_what_is_not_a_forecast_or_a_request(score, args, message):
    with pytest.raises(ValueError, match=message):
        score(*args)


def test_a_calibrated_forecaster_has_an_ece_near_zero():
    rng = np.random.default_rng(1)
    confidence = rng.uniform(0.5, 1.0, size=20000)
    right = rng.random(20000) < confidence
    proba = np.column_stack([confidence, 1 - confidence])
    y = np.where(right, 1, 2)
    assert expected_calibration_error(proba, y) < 0.01
