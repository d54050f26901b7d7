"""Fitted scikit-learn heads as flat arrays, for one descriptor row at a time.

scikit-learn's ``predict_proba`` validates its input and dispatches per call (and per tree in a
forest): tens of microseconds to ~35 ms for one row, more than TTSNet's networks take. A robot
scores one window a frame, so :func:`compile_head` reads a fitted head's arrays once and returns
a numba-backed function of one row with the head's own p(class 1):

- an RBF SVM with one sigmoid (Platt) calibration (:func:`ttsnet.classifiers.fit_classifier`'s
  SVM): libsvm's decision value to the last bit (:func:`rbf_decision`), then scikit-learn's
  sigmoid;
- a random forest or extra-trees forest: the same splits on the float32 input and the same leaf
  fractions averaged over the trees (:func:`forest_proba`; equal to scikit-learn's to ~1e-15).

Any other head returns None: the caller keeps scikit-learn's ``predict_proba``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numba import njit
from scipy.special import expit
from sklearn.calibration import CalibratedClassifierCV
from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier
from sklearn.svm import SVC


@njit(cache=True)
def rbf_decision(z, support, dual, intercept, gamma):
    """An RBF SVM's decision value for one row ``z`` as scikit-learn's libsvm computes it: each
    squared distance by the BLAS dot of the difference with itself, the kernel values summed in
    the support vectors' stored order (so the value is libsvm's to the last bit)."""
    diff = np.empty_like(z)
    total = 0.0
    for i in range(support.shape[0]):
        for k in range(z.shape[0]):
            diff[k] = z[k] - support[i, k]
        total += dual[i] * np.exp(-gamma * np.dot(diff, diff))
    return total + intercept


@njit(cache=True)
def forest_proba(x: np.ndarray, left: np.ndarray, right: np.ndarray, feature: np.ndarray,
                 threshold: np.ndarray, value: np.ndarray, roots: np.ndarray) -> np.ndarray:
    """Mean leaf class fractions over the trees for one sample ``x`` (n_features,).

    ``left``/``right``/``feature``/``threshold``/``value`` are the trees' node arrays
    concatenated, child indices global (-1 at a leaf); ``roots`` the first node of each tree.
    """
    out = np.zeros(value.shape[1])
    for r in roots:
        node = r
        while left[node] >= 0:
            node = left[node] if x[feature[node]] <= threshold[node] else right[node]
        out += value[node]
    return out / roots.size


class PlattSVM:
    """p(class 1) of one row for a binary RBF SVM wrapped in one sigmoid calibration."""

    def __init__(self, classifier: CalibratedClassifierCV):
        calibrated = classifier.calibrated_classifiers_[0]
        svm, calibrator = calibrated.estimator, calibrated.calibrators[0]
        self._svm = (np.ascontiguousarray(svm.support_vectors_, np.float64),
                     np.ascontiguousarray(svm.dual_coef_[0], np.float64),
                     float(svm.intercept_[0]), float(svm._gamma))  # _gamma: "scale" resolved
        self._a, self._b = float(calibrator.a_), float(calibrator.b_)

    @staticmethod
    def fits(classifier) -> bool:
        if not (isinstance(classifier, CalibratedClassifierCV)
                and len(classifier.calibrated_classifiers_) == 1):
            return False
        calibrated = classifier.calibrated_classifiers_[0]
        svm, calibrators = calibrated.estimator, calibrated.calibrators
        return (isinstance(svm, SVC) and svm.kernel == "rbf" and len(svm.classes_) == 2
                and len(calibrators) == 1 and hasattr(calibrators[0], "a_")
                and hasattr(svm, "_gamma"))

    def __call__(self, z: np.ndarray) -> float:
        return float(expit(-(self._a * rbf_decision(z, *self._svm) + self._b)))


class CompiledForest:
    """p(class 1) of one row for a fitted binary random or extra-trees forest."""

    def __init__(self, classifier):
        lefts, rights, features, thresholds, values, roots = [], [], [], [], [], []
        offset = 0
        for est in classifier.estimators_:
            t = est.tree_
            left, right = t.children_left.astype(np.int64), t.children_right.astype(np.int64)
            lefts.append(np.where(left >= 0, left + offset, -1))
            rights.append(np.where(right >= 0, right + offset, -1))
            features.append(t.feature.astype(np.int64))
            thresholds.append(t.threshold.astype(np.float64))
            v = t.value[:, 0, :].astype(np.float64)
            values.append(v / np.maximum(v.sum(axis=1, keepdims=True), 1e-300))
            roots.append(offset)
            offset += t.node_count
        self._arrays = (np.concatenate(lefts), np.concatenate(rights), np.concatenate(features),
                        np.concatenate(thresholds), np.concatenate(values),
                        np.array(roots, np.int64))

    @staticmethod
    def fits(classifier) -> bool:
        return (isinstance(classifier, (RandomForestClassifier, ExtraTreesClassifier))
                and len(classifier.classes_) == 2)

    def __call__(self, z: np.ndarray) -> float:
        # the trees split the input cast to float32, as scikit-learn's do
        return float(forest_proba(z.astype(np.float32).astype(np.float64), *self._arrays)[1])


def compile_head(classifier) -> Callable[[np.ndarray], float] | None:
    """The compiled head of ``classifier`` (a callable: p(class 1) of one (n_features,) float64
    row), else None."""
    for head in (PlattSVM, CompiledForest):
        if head.fits(classifier):
            return head(classifier)
    return None
