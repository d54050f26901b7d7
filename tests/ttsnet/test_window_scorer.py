"""WindowScorer: one window's p(give), equal to the fitted model's predict_proba."""

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from ttsnet.errors import ConfigError, InputError
from ttsnet.model import PAPER_PARAMS, TTSNetClassifier
from ttsnet.sklearn_api import give_column
from ttsnet.window_scorer import WindowScorer

pytestmark = pytest.mark.filterwarnings("ignore::ttsnet.encoding.EventTooLongWarning")

PAPER = dict(PAPER_PARAMS, n_features=2, n_presentations=40, n_bins=10, cv=3, random_state=0)


def toy_events(n=30, seed=0):
    """Give events: channel 0 ramps up; keep events: channel 0 stays low. Channel 1, 2: noise."""
    rng = np.random.default_rng(seed)
    events, labels = [], []
    for k in range(n):
        length = int(rng.integers(8, 60))  # some longer than the 50 frames a window holds
        x = rng.normal(0.0, 0.3, size=(length, 3))
        if k % 2:
            x[:, 0] += np.linspace(0.0, 3.0, length)
        events.append(x)
        labels.append(k % 2)
    return events, np.array(labels)


def proba_of_give(model, X):
    return model.predict_proba(X)[:, give_column(model.classes_)]


@pytest.mark.parametrize("options", [
    {},  # the streaming predictor's model: continue mode, RS-FS, random mapping, RBF SVM + Platt
    {"partial_mode": "prefix", "nhnf_norm": "window", "mapping": "contiguous"},
    {"nhnf_axis": "time", "kernels": ("RS", "LTS")},
    {"use_network": False},
    {"classifier": "random_forest"},  # a head scikit-learn scores
    {"filter_mode": "causal", "lead_in": 3},
])
def test_a_window_scores_exactly_what_predict_proba_gives_it(options):
    X, y = toy_events()
    model = TTSNetClassifier(**dict(PAPER, **options)).fit(X, y)
    scorer = WindowScorer(model)
    test, _ = toy_events(12, seed=1)
    assert [scorer(x) for x in test] == proba_of_give(model, test).tolist()


def test_with_named_labels_the_score_is_the_give_column():
    X, y = toy_events()
    model = TTSNetClassifier(**PAPER).fit(X, np.where(y == 1, "give", "keep"))
    assert model.classes_.tolist() == ["give", "keep"]
    scores = [WindowScorer(model)(x) for x in X[:6]]
    assert scores == model.predict_proba(X[:6])[:, 0].tolist()


def test_the_descriptor_is_the_one_the_head_reads():
    X, y = toy_events()
    model = TTSNetClassifier(**PAPER).fit(X, y)
    np.testing.assert_array_equal(WindowScorer(model).descriptor(X[3]), model.descriptors(X[3:4])[0])


def test_only_a_fitted_model_with_probabilities_can_be_scored():
    with pytest.raises(NotFittedError):
        WindowScorer(TTSNetClassifier(**PAPER))
    X, y = toy_events(12)
    thresholded = TTSNetClassifier(n_features=2, n_presentations=10, cv=2).fit(X, y)
    with pytest.raises(ConfigError, match="head='paper'"):
        WindowScorer(thresholded)


@pytest.mark.parametrize("window, message", [
    (np.zeros((10, 4)), "window: has 4 channels, expected 3"),
    (np.zeros(10), r"window: expected a non-empty \(frames x channels\) array"),
    (np.zeros((0, 3)), r"got shape \(0, 3\)"),
    (np.full((10, 3), np.nan), "window: contains NaN or infinite values"),
    (np.full((10, 3), 1 + 1j), "window: complex values are not supported"),
    ([["a", "b", "c"]], "window: expected a .* array of numbers"),
])
def test_a_bad_window_is_a_clear_error(window, message):
    X, y = toy_events(12)
    scorer = WindowScorer(TTSNetClassifier(**dict(PAPER, n_presentations=10)).fit(X, y))
    with pytest.raises(InputError, match=message):
        scorer(window)


@pytest.mark.parametrize("classifier", ["svm", "naive_bayes"])  # compiled; scikit-learn's
def test_a_scorer_keeps_scoring_the_model_as_it_was_when_the_model_is_refitted(classifier):
    X, y = toy_events()
    model = TTSNetClassifier(**dict(PAPER, classifier=classifier)).fit(X, y)
    scorer = WindowScorer(model)
    test, _ = toy_events(6, seed=1)
    before = proba_of_give(model, test).tolist()
    model.set_params(t_ms=200, partial_mode="prefix").fit(*toy_events(30, seed=2))
    assert [scorer(x) for x in test] == before != proba_of_give(model, test).tolist()


def test_the_descriptor_window_is_the_prefix_seen_in_prefix_mode_and_t_in_continue_mode():
    model = TTSNetClassifier(t_ms=250, neurons_per_level=5, partial_mode="prefix")
    assert model.max_frames == 50
    assert [model.descriptor_window_ms(n) for n in (1, 20, 50, 80)] == [5, 100, 250, 250]
    assert model.descriptor_window_ms(20, tau=0.1) == 10  # ceil(0.1 x 20) = 2 frames
    assert model.descriptor_window_ms(20, mode="continue") == 250
    assert model.set_params(partial_mode="continue").descriptor_window_ms(3, tau=0.5) == 250
