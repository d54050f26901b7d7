"""TTSNetClassifier: the scikit-learn contract, early prediction modes, persistence, bad input."""

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.metrics import f1_score
from sklearn.pipeline import Pipeline

from ttsnet.model import TTSNetClassifier
from ttsnet.preprocess import make_preprocessor

FAST = dict(n_features=2, n_presentations=40, n_bins=10, cv=3, random_state=0)


def toy_events(n=40, seed=0):
    """Give events: channel 0 ramps up; keep events: channel 0 stays low. Channel 1, 2: noise."""
    rng = np.random.default_rng(seed)
    events, labels = [], []
    for k in range(n):
        length = int(rng.integers(10, 30))
        x = rng.normal(0.0, 0.3, size=(length, 3))
        give = k % 2
        if give:
            x[:, 0] += np.linspace(0.0, 3.0, length)
        events.append(x)
        labels.append(give)
    return events, np.array(labels)


@pytest.fixture(scope="module")
def fitted():
    X, y = toy_events()
    return TTSNetClassifier(**FAST).fit(X, y), X, y


def test_learns_a_separable_toy_problem(fitted):
    model, _, _ = fitted
    X, y = toy_events(seed=1)
    assert f1_score(y, model.predict(X)) >= 0.9


def test_predict_proba_rows_are_probabilities(fitted):
    model, X, _ = fitted
    p = model.predict_proba(X[:5])
    assert p.shape == (5, 2) and np.allclose(p.sum(axis=1), 1.0)


def test_string_labels_are_returned_as_given():
    X, y = toy_events(20)
    labels = np.where(y == 1, "give", "keep")
    model = TTSNetClassifier(**FAST).fit(X, labels)
    assert set(model.predict(X)) <= {"give", "keep"}
    assert model.classes_.tolist() == ["give", "keep"]


def test_get_params_and_clone_round_trip():
    model = TTSNetClassifier(n_bins=7, classifier="random_forest")
    copy = clone(model)
    assert copy.get_params() == model.get_params()
    assert copy.set_params(n_bins=3).n_bins == 3


def test_sits_in_a_pipeline_with_the_preprocessing():
    X, y = toy_events()
    X = [x.copy() for x in X]
    X[0][3, 1] = np.nan  # a dropout, filled by the pipeline
    pipe = Pipeline([("pre", make_preprocessor()), ("ttsnet", TTSNetClassifier(**FAST))]).fit(X, y)
    assert f1_score(y, pipe.predict(X)) >= 0.9


def test_same_seed_gives_same_predictions_and_weights():
    X, y = toy_events(20)
    a = TTSNetClassifier(**FAST).fit(X, y)
    b = TTSNetClassifier(**FAST).fit(X, y)
    assert np.array_equal(a.networks_[0].weights, b.networks_[0].weights)
    assert np.array_equal(a.predict_proba(X), b.predict_proba(X))
    c = TTSNetClassifier(**dict(FAST, random_state=1)).fit(X, y)
    assert not np.array_equal(a.networks_[0].weights, c.networks_[0].weights)


def test_save_and_load_give_identical_predictions(fitted, tmp_path):
    model, X, _ = fitted
    model.save(tmp_path / "m")
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert np.array_equal(model.predict_proba(X, tau=0.3), loaded.predict_proba(X, tau=0.3))
    assert not list((tmp_path / "m").glob("*.pkl"))


def test_prefix_mode_normalises_each_network_over_the_prefix_window(fitted):
    model, X, _ = fitted
    d = model.descriptors(X[:4], tau=0.2, mode="prefix").reshape(4, model.n_features, model.n_bins)
    sums = d.sum(axis=2)
    assert np.all(np.isclose(sums, 1.0) | np.isclose(sums, 0.0))


def test_continue_mode_at_tau_equals_feeding_the_truncated_event(fitted):
    model, X, _ = fitted
    event = X[3]
    k = int(np.ceil(0.4 * len(event)))
    assert np.array_equal(model.descriptors([event], tau=0.4, mode="continue")[:, :],
                          model.descriptors([event[:k]], tau=1.0, mode="continue"))


def test_train_taus_adds_partial_events_to_the_training_set():
    X, y = toy_events(20)
    model = TTSNetClassifier(**FAST, train_taus=(0.3, 0.6)).fit(X, y)
    assert model.train_descriptors_.shape[0] == 3 * len(X)


def test_wrong_channel_count_between_fit_and_predict(fitted):
    model, _, _ = fitted
    with pytest.raises(ValueError, match="event 0: has 4 channels, expected 3"):
        model.predict([np.zeros((10, 4))])


@pytest.mark.parametrize("bad,message", [
    ([np.zeros((0, 3))], "event 0: expected a non-empty"),
    ([np.full((5, 3), np.nan)], "event 0: contains NaN"),
])
def test_bad_events_are_rejected(fitted, bad, message):
    model, _, _ = fitted
    with pytest.raises(ValueError, match=message):
        model.predict(bad)


def test_one_class_training_set_is_rejected():
    X, _ = toy_events(10)
    with pytest.raises(ValueError, match="exactly two classes"):
        TTSNetClassifier(**FAST).fit(X, np.ones(10, int))


@pytest.mark.parametrize("tau", [0.0, 1.5, -1.0])
def test_tau_outside_unit_interval_is_rejected(fitted, tau):
    model, X, _ = fitted
    with pytest.raises(ValueError, match="tau must lie in"):
        model.predict(X[:2], tau=tau)


@pytest.mark.parametrize("param,value,message", [
    ("classifier", "knn", "classifier must be one of"),
    ("partial_mode", "middle", "partial_mode must be one of"),
    ("n_bins", 0, "n_bins must be a positive integer"),
])
def test_bad_parameters_are_rejected_at_fit(param, value, message):
    X, y = toy_events(10)
    with pytest.raises(ValueError, match=message):
        TTSNetClassifier(**dict(FAST, **{param: value})).fit(X, y)
