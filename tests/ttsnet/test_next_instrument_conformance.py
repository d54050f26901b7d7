"""InstrumentHMM passes scikit-learn's estimator checks (categorical integer inputs)."""

from __future__ import annotations

import pytest
from sklearn.exceptions import NotFittedError
from sklearn.utils import get_tags
from sklearn.utils.estimator_checks import parametrize_with_checks

from ttsnet.next_instrument import InstrumentHMM

# Small settings so the whole battery runs in seconds.
SMALL = dict(n_states=2, n_restarts=1, n_iter=10)


@parametrize_with_checks([InstrumentHMM(random_state=0, **SMALL)])
def test_instrument_hmm_passes_the_sklearn_estimator_checks(estimator, check):
    check(estimator)


def test_instrument_hmm_declares_categorical_non_negative_inputs():
    tags = get_tags(InstrumentHMM())
    assert tags.input_tags.categorical and tags.input_tags.positive_only
    assert tags.estimator_type == "classifier"


def test_an_unfitted_instrument_hmm_raises_not_fitted_before_validating_input():
    with pytest.raises(NotFittedError):
        InstrumentHMM().predict_proba([[0, 0, 0]])
