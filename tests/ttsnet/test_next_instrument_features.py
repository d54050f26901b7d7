"""The robot's feature regression (counts so far, position, run length, trial cache), its mixture
with the n-gram chosen on inner folds, and the predictor's optional inputs (tray, position)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ttsnet.corpus import requests_corpus
from ttsnet.errors import InputError
from ttsnet.next_instrument import (
    FeatureModel,
    NextInstrumentPredictor,
    NgramModel,
    RobotModel,
    fit_robot,
    trial_features,
)
from ttsnet.next_instrument.features import (
    COUNT_CAP,
    RECENT,
    TrialState,
    n_features,
    trial_state,
)
from ttsnet.next_instrument.ngram import RUN_CAP, NgramConfig

TOOLS = ["scalpel", "forceps", "scissors", "needle"]


def counted_trials(n_subjects=4, n_trials=5, seed=0):
    """A grammar no short context tells apart: a run of 1s of random length, then 2, then as
    many 3s as there were 1s; only the count of 1s so far says when the 3s stop (then 4)."""
    rng = np.random.default_rng(seed)
    out = {}
    for s in range(n_subjects):
        for t in range(n_trials):
            k = int(rng.integers(1, 6))
            out[(f"S{s}", t)] = [1] * k + [2] + [3] * k + [4]
    return out


def test_feature_rows_encode_recent_ids_counts_run_length_position_and_the_trial_cache():
    V = 3
    rows = trial_features([1, 2, 1, 1], V, final=True)
    assert rows.shape == (5, n_features(V))
    last = rows[-1]  # after 1, 2, 1, 1
    recent = last[:RECENT * (V + 1)].reshape(RECENT, V + 1)
    assert recent.argmax(axis=1).tolist() == [1, 1, 2]  # newest first: 1, 1, 2
    o = RECENT * (V + 1)
    counts = last[o:o + V * (COUNT_CAP + 1)].reshape(V, COUNT_CAP + 1).argmax(axis=1)
    assert counts.tolist() == [3, 1, 0]
    o += V * (COUNT_CAP + 1)
    assert last[o:o + RUN_CAP + 1].argmax() == 2  # the last instrument twice in a row
    o += RUN_CAP + 1
    assert last[o] == pytest.approx(np.log1p(4))
    # after 1 the trial went on with 2 once and with 1 once: cache (1/3, 1/3, 0)
    assert last[o + 2:] == pytest.approx([1 / 3, 1 / 3, 0])
    assert trial_features([1, 2], V, position=9, final=True)[-1, o] == pytest.approx(np.log1p(9))


def test_the_regression_fits_and_predicts_the_same_from_dense_and_sparse_rows():
    from scipy import sparse

    trials = list(counted_trials().values())
    X = np.vstack([trial_features(ids, 4) for ids in trials])
    y = np.concatenate(trials)
    dense = FeatureModel(4, C=1.0).fit_features(X, y)
    packed = FeatureModel(4, C=1.0).fit_features(sparse.csr_matrix(X), y)
    np.testing.assert_allclose(packed.coef_, dense.coef_)
    np.testing.assert_allclose(packed.proba_features(sparse.csr_matrix(X)),
                               dense.proba_features(X))
    assert dense.proba_features(X).argmax(axis=1).tolist() != [0] * len(y)


def test_a_trial_state_pushed_one_request_at_a_time_writes_the_rows_of_trial_features():
    ids = [1, 2, 2, 3, 1, 1, 1, 4, 2]
    every = trial_features(ids, 4, final=True)
    state = TrialState(4)
    for t, instrument in enumerate(ids):
        np.testing.assert_array_equal(state.row(), every[t:t + 1])
        state.push(instrument)
    np.testing.assert_array_equal(state.row(), every[-1:])
    np.testing.assert_array_equal(state.row(20), trial_features(ids, 4, 20, final=True)[-1:])
    assert state.length == len(ids) and state.recent_ids == [1, 4, 2]
    assert trial_state(ids, 4, keep=5).recent_ids == [1, 1, 1, 4, 2]
    assert TrialState(4, keep=5).recent_ids == []
    state.push(np.int64(3))  # a numpy integer is an id too
    assert state.recent_ids == [4, 2, 3]
    for bad in (0, 5, 2.5, "1", True):
        with pytest.raises(InputError, match="expected an instrument id in 1..4"):
            state.push(bad)
    assert state.length == len(ids) + 1  # a refused id changed nothing


def test_the_first_row_of_a_trial_sees_only_the_start_of_the_trial():
    row = trial_features([2, 3], 3)[0]
    recent = row[:RECENT * 4].reshape(RECENT, 4)
    assert recent.argmax(axis=1).tolist() == [0, 0, 0] and row.shape == (n_features(3),)


def test_the_feature_regression_learns_what_only_the_counts_so_far_tell():
    trials = counted_trials()
    model = FeatureModel(4, C=10.0).fit(trials.values())
    # three 1s, a 2, three 3s: the 3s are done, a short context cannot know it
    assert model.proba([1, 1, 1, 2, 3, 3, 3]).argmax() == 3
    assert model.proba([1, 1, 1, 1, 2, 3, 3, 3]).argmax() == 2
    rows = model.proba_rows([[1, 2, 3, 4]])
    assert rows.shape == (4, 4) and rows.sum(axis=1) == pytest.approx(np.ones(4))


def test_the_mixture_weight_and_strength_are_chosen_on_inner_folds_and_beat_the_ngram_there():
    trials = counted_trials(5, 6, seed=2)
    robot, selection = fit_robot(trials, 4)
    assert selection["rule"].startswith("leave-one-subject-out log loss over 5")
    mixed = selection["weight_log_loss"]
    assert float(min(mixed, key=mixed.get)) == robot.weight < 1.0
    assert mixed[str(robot.weight)] < mixed["1.0"]  # the n-gram alone loses on the inner folds
    assert robot.features is not None and str(robot.features.C) in selection["feature_log_loss"]


def test_a_robot_that_keeps_the_ngram_alone_equals_the_ngram():
    ngram = NgramModel(3, 3).fit([[1, 2, 3], [1, 3, 2]])
    robot = RobotModel(ngram, NgramConfig())
    assert robot.proba([1]) == pytest.approx(ngram.proba([1], NgramConfig()))
    with pytest.raises(ValueError, match="weight"):
        RobotModel(ngram, NgramConfig(), None, 0.5)


def test_one_instrument_or_bad_settings_of_the_feature_model():
    model = FeatureModel(3).fit([[2, 2, 2]])
    assert model.proba([2]) == pytest.approx([0, 1, 0])
    with pytest.raises(ValueError, match="C must be a finite number > 0"):
        FeatureModel(3, C=0.0)
    with pytest.raises(ValueError, match="ids must lie in 1..3"):
        FeatureModel(3).fit([[1, 4]])


@pytest.fixture(scope="module")
def mixed_robot() -> NextInstrumentPredictor:
    names = dict(enumerate(TOOLS, start=1))
    return NextInstrumentPredictor.from_corpus(requests_corpus(
        {k: [names[i] for i in ids] for k, ids in counted_trials(5, 6, seed=2).items()}, TOOLS))


def test_a_saved_mixed_robot_loads_with_the_same_probabilities(mixed_robot, tmp_path):
    assert mixed_robot.model.weight < 1.0
    loaded = NextInstrumentPredictor.load(mixed_robot.save(tmp_path / "robot"))
    history = ["scalpel", "scalpel", "forceps", "scissors"]
    # bit for bit: the fitted coefficients were F-ordered, the loaded ones C-ordered, and the
    # matrix product's last bit differed
    assert np.array_equal(loaded.probability_vector(history), mixed_robot.probability_vector(history))


def set_entry(rows, value):
    rows[0][0] = value


@pytest.mark.parametrize("change, message", [
    pytest.param(lambda m: m.pop("coef"), r"features.json: missing field 'coef'", id="no coef"),
    pytest.param(lambda m: m.update(C="10"), r"features.json: field 'C' must be a number > 0",
                 id="C str"),
    pytest.param(lambda m: set_entry(m["coef"], float("nan")),
                 r"features.json: field 'coef' must be a \(4x50\) array of finite numbers, "
                 r"got nan at \[0, 0\]", id="coef NaN"),
    pytest.param(lambda m: m.update(coef=[row[:-3] for row in m["coef"]]),
                 r"field 'coef' .* got shape \(4, 47\)", id="coef narrow"),
    pytest.param(lambda m: m.update(coef=m["coef"][:3]), r"field 'coef' .* got shape \(3, 50\)",
                 id="coef rows"),
    pytest.param(lambda m: m.update(coef="abc"), r"field 'coef' .* got 'abc'", id="coef str"),
    pytest.param(lambda m: m.update(intercept=m["intercept"][:2]),
                 r"field 'intercept' must be a \(4\) array .* got shape \(2,\)",
                 id="intercept short"),
    pytest.param(lambda m: m.update(classes=[1, 2, 3, 9]),
                 r"field 'classes' must be distinct instrument ids in 1..4", id="class range"),
    pytest.param(lambda m: m.update(classes=[1, 1, 3, 4]),
                 r"field 'classes' must be distinct instrument ids in 1..4", id="class twice"),
])
def test_a_damaged_saved_feature_model_is_an_input_error_naming_the_file_and_field(
        mixed_robot, tmp_path, change, message):
    # before: KeyError/TypeError on load, a numpy broadcast or index error at predict time, or
    # NaN probabilities from a NaN coefficient
    path = mixed_robot.save(tmp_path / "robot") / "features.json"
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=message):
        NextInstrumentPredictor.load(path.parent)


def test_a_feature_file_that_is_not_json_names_the_file(mixed_robot, tmp_path):
    path = mixed_robot.save(tmp_path / "robot") / "features.json"
    path.write_text(path.read_text()[:100])
    with pytest.raises(InputError, match="features.json: not valid JSON"):
        NextInstrumentPredictor.load(path.parent)
    with pytest.raises(InputError, match="feature-model JSON: expected a JSON object"):
        FeatureModel.from_json("3")


def test_an_instrument_the_tray_has_run_out_of_gets_probability_zero(mixed_robot):
    history = ["scalpel", "forceps"]
    plain = mixed_robot.probability_vector(history)
    tray = np.array([True, True, False, True])
    p = mixed_robot.probability_vector(history, available=tray)
    assert p[2] == 0 and p.sum() == pytest.approx(1.0)
    assert p[tray] == pytest.approx(plain[tray] / plain[tray].sum())
    with pytest.raises(ValueError, match="available must be 4 booleans"):
        mixed_robot.probability_vector(history, available=[1, 0, 1, 1])
    with pytest.raises(ValueError, match="no instrument is available"):
        mixed_robot.probability_vector(history, available=np.zeros(4, dtype=bool))


def test_the_trial_position_reaches_the_feature_regression_and_is_validated(mixed_robot):
    history = ["forceps", "scissors"]
    assert mixed_robot.probability_vector(history, position=2) == pytest.approx(
        mixed_robot.probability_vector(history))
    assert not np.allclose(mixed_robot.probability_vector(history, position=12),
                           mixed_robot.probability_vector(history))
    with pytest.raises(ValueError, match="position must be an integer >= len"):
        mixed_robot.probability_vector(history, position=1)


@pytest.mark.parametrize("make, message", [
    (lambda: FeatureModel(0), "integer n_instruments >= 1"),
    (lambda: FeatureModel("3"), "integer n_instruments >= 1"),
    (lambda: FeatureModel(True), "integer n_instruments >= 1"),
    (lambda: FeatureModel(3, C=np.nan), "C must be a finite number > 0"),
    (lambda: FeatureModel(3, C="1"), "C must be a finite number > 0"),
    (lambda: NgramModel(3, -1), "integers n_instruments >= 1 and max_context >= 0"),
    (lambda: NgramModel(3, 1.5), "integers n_instruments >= 1 and max_context >= 0"),
    (lambda: NgramModel("3", 2), "integers n_instruments >= 1 and max_context >= 0"),
])
def test_the_models_refuse_counts_and_costs_that_are_not_numbers_of_their_range(make, message):
    with pytest.raises(InputError, match=message):
        make()


def test_the_models_take_numpy_counts():
    assert FeatureModel(np.int64(3), C=np.float32(2)).n_instruments == 3
    assert NgramModel(np.int32(3), np.int64(2)).max_context == 2


def _mixed_robot():
    trials = counted_trials(4, 5, seed=1)
    ngram = NgramModel(4, 3).fit(trials.values())
    features = FeatureModel(4, C=1.0).fit(trials.values())
    return RobotModel(ngram, NgramConfig(run_length=True), features, 0.6)


def test_a_predictor_asked_about_a_growing_trial_counts_each_request_once(monkeypatch):
    robot = _mixed_robot()
    pushes = []
    push = TrialState.push
    monkeypatch.setattr(TrialState, "push", lambda self, i: (pushes.append(i), push(self, i)))
    predictor = NextInstrumentPredictor(robot, TOOLS)
    history = [TOOLS[i - 1] for i in [1, 1, 1, 2, 3, 3, 3, 4] * 5]
    got = [predictor.probability_vector(history[:n]) for n in range(len(history) + 1)]
    assert len(pushes) == len(history)  # not 1 + 2 + ... + 40: the state goes on
    pushes.clear()
    fresh = [robot.proba([TOOLS.index(name) + 1 for name in history[:n]])
             for n in range(len(history) + 1)]
    np.testing.assert_array_equal(np.array(got), np.array(fresh))


def test_a_predictor_asked_about_another_trial_or_a_changed_history_starts_again():
    robot = _mixed_robot()
    predictor = NextInstrumentPredictor(robot, TOOLS)

    def expected(names):
        return robot.proba([TOOLS.index(name) + 1 for name in names])

    history = ["scalpel", "forceps", "forceps"]
    predictor.probability_vector(history)
    history.append("needle")  # the caller's list changed after the call: not the cached copy
    for names in (history, ["scalpel", "needle"], [], ["scalpel", "needle", "scissors"],
                  ("scalpel", "needle", "scissors", "scissors")):
        np.testing.assert_array_equal(predictor.probability_vector(names), expected(names))
    with pytest.raises(ValueError, match="unknown instrument"):
        predictor.probability_vector(["scalpel", "needle", "scissors", "spoon"])
    # the failed call left the trial as it was
    np.testing.assert_array_equal(predictor.probability_vector(["scalpel", "needle", "scissors",
                                                                "scissors", "needle"]),
                                  expected(["scalpel", "needle", "scissors", "scissors",
                                            "needle"]))


@pytest.mark.parametrize("bad, message", [
    ("scalpel", "single string"), (5, "sequence of instrument names, got int"),
    ([["scalpel"]], "unknown instrument"), (["Scalpel"], "unknown instrument")])
def test_a_history_that_is_not_a_list_of_known_names_is_an_input_error(bad, message):
    predictor = NextInstrumentPredictor(_mixed_robot(), TOOLS)
    with pytest.raises(InputError, match=message):
        predictor.probability_vector(bad)


def test_a_trial_state_of_another_model_is_an_input_error():
    robot = _mixed_robot()
    assert robot.new_trial().keep == robot.ngram.window
    np.testing.assert_array_equal(robot.proba(trial_state([1, 2, 3], 4, keep=RUN_CAP)),
                                  robot.proba([1, 2, 3]))
    for state in (TrialState(4), TrialState(3, keep=RUN_CAP)):
        with pytest.raises(InputError, match="not one of this model's"):
            robot.proba(state)
    with pytest.raises(InputError, match="knows 3 instruments"):
        robot.features.proba(TrialState(3))


def test_a_history_holding_something_other_than_names_is_refused_whatever_came_before():
    predictor = NextInstrumentPredictor(_mixed_robot(), TOOLS)
    for before in ([], ["scalpel"]):
        if before:
            predictor.probability_vector(before)
        with pytest.raises(InputError, match="unknown instrument"):
            predictor.probability_vector([np.array(["scalpel"])])
        with pytest.raises(InputError, match="unknown instrument"):
            predictor.probability_vector(np.array([["scalpel", "forceps"]]))
    names = np.array(["scalpel", "forceps"])  # numpy strings are names
    np.testing.assert_array_equal(predictor.probability_vector(names),
                                  predictor.model.proba([1, 2]))
