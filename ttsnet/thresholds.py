"""Decision thresholds chosen for give-class F1 (issue 11, defect 6).

A score ranks events from keep (low) to give (high); the decision is "give iff score >= t".
The threshold is the one that maximises the F1 of the give class on held-out (inner-fold)
scores, so the decision rule is the same in model selection and in prediction, and no
probability calibration (Platt) is needed.
"""

from __future__ import annotations

import numpy as np
from ttsnet.errors import InputError


def best_threshold(scores: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """``(threshold, F1)``: the threshold on ``scores`` maximising the give-class F1 of
    ``labels`` (1 = give). Candidates are midpoints between consecutive distinct scores and one
    below the lowest (predict all give); ties go to the higher threshold (fewer false gives)."""
    scores, labels = np.asarray(scores, float), np.asarray(labels)
    if scores.shape != labels.shape or scores.ndim != 1 or scores.size == 0:
        raise InputError(f"best_threshold: scores {scores.shape} and labels {labels.shape} must be "
                         "equal-length, non-empty 1-D arrays")
    order = np.argsort(-scores, kind="stable")
    s, y = scores[order], (labels[order] == 1).astype(np.int64)
    n_pos = int(y.sum())
    if n_pos == 0:
        return float(s[0]) + 1.0, 0.0  # no give to find: predict none
    last = np.r_[np.flatnonzero(s[1:] != s[:-1]), s.size - 1]  # last index of each distinct score
    tp = np.cumsum(y)[last]
    predicted = last + 1
    f1 = 2.0 * tp / (predicted + n_pos)
    k = int(np.argmax(f1[::-1]))  # the last maximum from the top is the highest threshold
    k = f1.size - 1 - k
    below = s[last[k] + 1] if last[k] + 1 < s.size else s[last[k]] - 1.0
    return float(0.5 * (s[last[k]] + below)), float(f1[k])


def f1_at(scores: np.ndarray, labels: np.ndarray, threshold: float) -> float:
    """Give-class F1 of the decision ``scores >= threshold``."""
    predicted = np.asarray(scores) >= threshold
    actual = np.asarray(labels) == 1
    tp = int(np.sum(predicted & actual))
    denominator = int(predicted.sum() + actual.sum())
    return 2.0 * tp / denominator if denominator else 0.0
