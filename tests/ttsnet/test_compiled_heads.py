"""Compiled heads: one row's p(class 1), as the fitted scikit-learn head gives it."""

import numpy as np
import pytest
from sklearn.calibration import CalibratedClassifierCV
from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier
from sklearn.naive_bayes import GaussianNB
from sklearn.svm import SVC

from ttsnet.compiled_heads import CompiledForest, PlattSVM, compile_head


def data(seed=0, n=300, m=7):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, m))
    y = (X[:, 0] + 0.5 * X[:, 3] + rng.normal(scale=0.5, size=n) > 0).astype(int)
    return X, y, rng.normal(size=(50, m))


@pytest.mark.parametrize("gamma", ["scale", 0.1])
def test_the_platt_scaled_rbf_svm_gives_scikit_learns_probability_to_the_last_bit(gamma):
    X, y, Z = data()
    svm = CalibratedClassifierCV(SVC(kernel="rbf", C=10.0, gamma=gamma), method="sigmoid",
                                 ensemble=False, cv=3).fit(X, y)
    head = compile_head(svm)
    assert isinstance(head, PlattSVM)
    assert [head(z) for z in Z] == svm.predict_proba(Z)[:, 1].tolist()


@pytest.mark.parametrize("forest", [RandomForestClassifier, ExtraTreesClassifier])
def test_a_compiled_forest_gives_the_forests_own_probabilities(forest):
    X, y, Z = data()
    fitted = forest(n_estimators=25, max_depth=6, random_state=0).fit(X, y)
    head = compile_head(fitted)
    assert isinstance(head, CompiledForest)
    np.testing.assert_allclose([head(z) for z in Z], fitted.predict_proba(Z)[:, 1], atol=1e-12)


def test_heads_it_cannot_compile_are_left_to_scikit_learn():
    X, y, _ = data()
    assert compile_head(GaussianNB().fit(X, y)) is None
    ensemble = CalibratedClassifierCV(SVC(kernel="rbf"), ensemble=True, cv=3).fit(X, y)
    assert compile_head(ensemble) is None  # three calibrated SVMs averaged
    linear = CalibratedClassifierCV(SVC(kernel="linear"), ensemble=False, cv=3).fit(X, y)
    assert compile_head(linear) is None
    three = np.arange(len(y)) % 3
    assert compile_head(RandomForestClassifier(n_estimators=5).fit(X, three)) is None
