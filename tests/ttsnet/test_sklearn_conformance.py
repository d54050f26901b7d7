"""scikit-learn conformance of TTSNet's estimators (issue 10, item 4).

The preprocessing transformers and the quantiser take 2-D (frames x channels) arrays as well as
lists of them, so scikit-learn's full check suite runs on them. The turn-taking classifiers take
lists of variable-length events (tags ``two_d_array=False``, ``three_d_array=True``); the suite's
data-driven checks build 2-D matrices and skip them, so the checks that need no data run on
them directly, and the fitted-state contract is pinned down on real event lists.
"""

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError
from sklearn.metrics import get_scorer
from sklearn.utils import estimator_checks as ec
from sklearn.utils._param_validation import InvalidParameterError
from sklearn.utils.estimator_checks import parametrize_with_checks

from ttsnet.baselines.hmm import HMMTurnClassifier
from ttsnet.baselines.ishii import IshiiClassifier
from ttsnet.baselines.rf_stats import RFStatsClassifier
from ttsnet.baselines.snn_png import SNNPNGClassifier
from ttsnet.model import TTSNetClassifier
from ttsnet.preprocess import DropoutFiller, EWMASmoother, ZNormalizer
from ttsnet.quantize import PercentileQuantizer

# Rows of a 2-D input are consecutive frames of one recording: these steps carry state from
# frame to frame, so reordering or splitting the rows changes the output by design. (The
# dropout filler carries state too, but only through NaN, which these checks never feed it.)
_TIME_ORDERED = {
    "check_methods_sample_order_invariance": "rows are time-ordered frames; the step is causal "
                                             "and carries state from one frame to the next",
    "check_methods_subset_invariance": "a subset of rows is a different (shorter) recording; the "
                                       "step carries state from one frame to the next",
}


def _expected_failures(estimator):
    if isinstance(estimator, EWMASmoother) or (
            isinstance(estimator, ZNormalizer) and estimator.mode == "causal"):
        return _TIME_ORDERED
    if isinstance(estimator, ZNormalizer) and estimator.mode == "recording":
        return {"check_methods_subset_invariance": "a subset of rows is a different recording, "
                                                   "normalised by its own mean and deviation"}
    return {}


TRANSFORMERS = [DropoutFiller(), EWMASmoother(), ZNormalizer(), ZNormalizer(mode="recording"),
                ZNormalizer(mode="causal"), PercentileQuantizer(n_levels=8)]


@parametrize_with_checks(TRANSFORMERS, expected_failed_checks=_expected_failures)
def test_transformers_pass_scikit_learn_checks(estimator, check):
    check(estimator)


def _classifiers():
    small = dict(n_features=2, n_presentations=5, cv=2)
    return [TTSNetClassifier(**small), HMMTurnClassifier(n_restarts=1, n_iter=5),
            IshiiClassifier(cv=2), SNNPNGClassifier(n_templates=2),
            RFStatsClassifier(n_estimators=5, cv=2)]


# every check of scikit-learn's API suite that does not build a 2-D data matrix
DATA_FREE_CHECKS = [ec.check_estimator_cloneable, ec.check_estimator_repr,
                    ec.check_no_attributes_set_in_init, ec.check_estimator_tags_renamed,
                    ec.check_valid_tag_types, ec.check_mixin_order,
                    ec.check_parameters_default_constructible, ec.check_get_params_invariance,
                    ec.check_set_params, ec.check_do_not_raise_errors_in_init_or_set_params,
                    ec.check_param_validation]


@pytest.mark.parametrize("estimator", _classifiers(), ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("check", DATA_FREE_CHECKS, ids=lambda c: c.__name__)
def test_event_classifiers_pass_the_data_free_checks(estimator, check):
    check(type(estimator).__name__, estimator)


@pytest.mark.parametrize("estimator", _classifiers(), ids=lambda e: type(e).__name__)
def test_event_classifiers_declare_event_list_input(estimator):
    tags = estimator.__sklearn_tags__()
    assert (tags.input_tags.two_d_array, tags.input_tags.three_d_array) == (False, True)
    assert tags.estimator_type == "classifier" and not tags.input_tags.allow_nan


def _events(n=12, seed=0):
    rng = np.random.default_rng(seed)
    X = [rng.normal(size=(int(rng.integers(8, 14)), 3)) + (k % 2) for k in range(n)]
    return X, np.arange(n) % 2


@pytest.mark.parametrize("estimator", _classifiers(), ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("method", ["predict", "decision_function"])
def test_event_classifiers_raise_not_fitted_before_fit(estimator, method):
    X, _ = _events()
    with pytest.raises(NotFittedError):  # decision_function read classes_ first: AttributeError
        getattr(estimator, method)(X)


@pytest.mark.parametrize("estimator", _classifiers(), ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("label", [np.nan, None])
def test_a_missing_label_is_an_input_error_not_a_class(estimator, label, fitted_ttsnet):
    X, y = _events()
    if isinstance(estimator, SNNPNGClassifier):
        estimator.set_params(snn_model=fitted_ttsnet)
    y = y.astype(object if label is None else float)
    y[3] = label
    with pytest.raises(ValueError, match="missing label .* at event 3"):
        estimator.fit(X, y)


@pytest.mark.parametrize("estimator", _classifiers(), ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("tau", [None, "0.5", 0.0, 1.5])
def test_a_fitted_classifier_refuses_a_tau_that_is_not_a_fraction_in_0_1(estimator, tau,
                                                                         fitted_ttsnet):
    X, y = _events()
    if isinstance(estimator, SNNPNGClassifier):
        estimator.set_params(snn_model=fitted_ttsnet)
    estimator.fit(X, y)
    with pytest.raises(ValueError, match="tau must lie in"):  # "0.5" was read as 0.5
        estimator.predict(X, tau=tau)


@pytest.fixture(scope="module")
def fitted_ttsnet():
    X, y = _events()
    return TTSNetClassifier(n_features=2, n_presentations=5, cv=2).fit(X, y)


@pytest.mark.parametrize("estimator", _classifiers(), ids=lambda e: type(e).__name__)
def test_event_classifiers_fit_returns_self_and_records_the_input(estimator, fitted_ttsnet):
    X, y = _events()
    if isinstance(estimator, SNNPNGClassifier):
        estimator.set_params(snn_model=fitted_ttsnet)
    assert estimator.fit(X, y) is estimator
    assert estimator.n_features_in_ == 3 and estimator.classes_.tolist() == [0, 1]
    assert estimator.predict(X).shape == (len(X),)


@pytest.mark.parametrize("estimator", _classifiers(), ids=lambda e: type(e).__name__)
def test_equal_length_events_may_come_as_one_3d_array(estimator, fitted_ttsnet):
    rng = np.random.default_rng(1)
    X = rng.normal(size=(12, 10, 3)) + (np.arange(12) % 2)[:, None, None]
    y = np.arange(12) % 2
    if isinstance(estimator, SNNPNGClassifier):
        estimator.set_params(snn_model=fitted_ttsnet)
    assert np.array_equal(estimator.fit(X, y).predict(X), estimator.fit(list(X), y).predict(list(X)))


def test_a_bad_parameter_is_named_in_the_error():
    X, y = _events()
    with pytest.raises(InvalidParameterError, match="'n_bins' parameter of TTSNetClassifier"):
        TTSNetClassifier(n_bins=0).fit(X, y)


@pytest.mark.parametrize("estimator", _classifiers(), ids=lambda e: type(e).__name__)
def test_give_and_keep_labels_keep_classes_sorted_and_score_classes_1_as_scikit_learn_does(
        estimator, fitted_ttsnet):
    X, y = _events()
    if isinstance(estimator, SNNPNGClassifier):
        estimator.set_params(snn_model=fitted_ttsnet)
    numeric = estimator.fit(X, y)
    score, predicted = numeric.decision_function(X, tau=0.5), numeric.predict(X, tau=0.5)
    auc = get_scorer("roc_auc")(numeric, X, y)
    named = estimator.fit(X, np.where(y == 1, "give", "keep"))
    assert named.classes_.tolist() == ["give", "keep"]  # np.unique order: classes_[1] is keep
    np.testing.assert_allclose(named.decision_function(X, tau=0.5), -score)
    assert named.predict(X, tau=0.5).tolist() == np.where(predicted == 1, "give", "keep").tolist()
    assert get_scorer("roc_auc")(named, X, np.where(y == 1, "give", "keep")) == pytest.approx(auc)
