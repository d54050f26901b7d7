"""Scores of next-instrument predictions: weighted F1 median/MAD (equation 16), accuracy, log
loss, Brier score and calibration (reliability table, expected calibration error).

Every function takes ``proba`` (n, V): row i the predicted distribution over the V instruments
(column j = instrument id j + 1), and ``y`` (n,) the requested ids (1..V).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.metrics import f1_score

from ttsnet.checks import is_int
from ttsnet.errors import InputError
from ttsnet.next_instrument.sequences import request_ids

LOG_LOSS_FLOOR = 1e-15  # a probability of 0 for the request counts as this (as sklearn clips)
N_BINS = 10  # reliability bins of equal width over the top-1 probability
COMMIT_P = 0.9  # the policy commits to a staged instrument above this probability (issue 12)
ROW_SUM_TOLERANCE = 1e-6  # a row of proba may miss 1 by this (round-off of the models' sums)


def median_mad(values: Sequence[float]) -> tuple[float, float]:
    """Median and median absolute deviation from it (equation 16), unscaled."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise InputError(f"median/MAD needs finite values, got {values.tolist()}")
    median = float(np.median(values))
    return median, float(np.median(np.abs(values - median)))


def _check(proba: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    try:
        proba = np.asarray(proba, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"proba must be an (n, V) array of probabilities, {error}") from None
    y = np.asarray(y)
    if proba.ndim != 2 or y.shape != (proba.shape[0],) or y.size == 0:
        raise InputError(f"proba must be (n, V) and y (n,), got {proba.shape} and {y.shape}")
    bad = ~np.all(np.isfinite(proba) & (proba >= 0), axis=1) \
        | (np.abs(proba.sum(axis=1) - 1.0) > ROW_SUM_TOLERANCE)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"proba row {row} is not a probability distribution (finite, >= 0, "
                         f"summing to 1): {proba[row].tolist()}")
    return proba, request_ids(y, proba.shape[1], "y (requested instrument ids)") - 1


def _positive_int(value, name: str) -> int:
    if not is_int(value, low=1):
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def top_k_accuracy(proba: np.ndarray, y: np.ndarray, k: int) -> float:
    """Fraction of requests among the k most probable instruments (ties broken by id order)."""
    proba, index = _check(proba, y)
    ranked = np.argsort(-proba, axis=1, kind="stable")[:, :_positive_int(k, "k")]
    return float(np.mean(np.any(ranked == index[:, None], axis=1)))


def log_loss(proba: np.ndarray, y: np.ndarray) -> float:
    """Mean negative log probability of the request, nats (0 floored at ``LOG_LOSS_FLOOR``)."""
    proba, index = _check(proba, y)
    return float(-np.mean(np.log(np.maximum(proba[np.arange(index.size), index],
                                            LOG_LOSS_FLOOR))))


def brier(proba: np.ndarray, y: np.ndarray) -> float:
    """Mean squared distance to the one-hot request, summed over instruments (0..2)."""
    proba, index = _check(proba, y)
    onehot = np.zeros_like(proba)
    onehot[np.arange(index.size), index] = 1.0
    return float(np.mean(np.sum((proba - onehot) ** 2, axis=1)))


def reliability_table(proba: np.ndarray, y: np.ndarray, n_bins: int = N_BINS) -> list[dict]:
    """Top-1 probability bins [lo, hi) (the last one closed) against how often the top-1
    instrument was the request: ``[{"lo", "hi", "n", "confidence", "accuracy"}]``, empty bins
    with ``None`` confidence and accuracy."""
    proba, index = _check(proba, y)
    n_bins = _positive_int(n_bins, "n_bins")
    confidence = proba.max(axis=1)
    correct = proba.argmax(axis=1) == index
    which = np.minimum((confidence * n_bins).astype(np.int64), n_bins - 1)
    table = []
    for b in range(n_bins):
        inside = which == b
        n = int(inside.sum())
        table.append({"lo": b / n_bins, "hi": (b + 1) / n_bins, "n": n,
                      "confidence": float(confidence[inside].mean()) if n else None,
                      "accuracy": float(correct[inside].mean()) if n else None})
    return table


def expected_calibration_error(proba: np.ndarray, y: np.ndarray, n_bins: int = N_BINS) -> float:
    """Sum over reliability bins of (share of requests) x |accuracy - mean top-1 probability|."""
    table = reliability_table(proba, y, n_bins)
    total = sum(row["n"] for row in table)
    return float(sum(row["n"] / total * abs(row["accuracy"] - row["confidence"])
                     for row in table if row["n"]))


def commit_rate(proba: np.ndarray, y: np.ndarray, threshold: float = COMMIT_P) -> dict:
    """Share of requests whose top-1 probability is >= ``threshold`` and how often the top-1
    instrument was right on those (``None`` when none reaches it)."""
    proba, index = _check(proba, y)
    if not 0.0 <= threshold <= 1.0:
        raise InputError(f"threshold must be a probability in [0, 1], got {threshold!r}")
    sure = proba.max(axis=1) >= threshold
    right = proba.argmax(axis=1) == index
    return {"threshold": threshold, "coverage": float(sure.mean()),
            "accuracy": float(right[sure].mean()) if sure.any() else None}


def weighted_f1(proba: np.ndarray, y: np.ndarray) -> float:
    """Weighted F1 of the top-1 prediction (Table 3's score)."""
    proba, index = _check(proba, y)
    return float(f1_score(index, proba.argmax(axis=1), average="weighted", zero_division=0.0))


def score_predictions(proba: np.ndarray, y: np.ndarray, groups: np.ndarray,
                      subjects: Sequence[str]) -> dict:
    """Every score of one method: weighted F1 per subject (``folds``) with its median and MAD,
    and, over all requests pooled, top-1/top-2 accuracy, log loss, Brier score, ECE, the
    reliability table and the rate of right commitments at p >= ``COMMIT_P``."""
    proba, y, groups = np.asarray(proba), np.asarray(y), np.asarray(groups)
    folds = []
    for subject in subjects:
        mine = groups == subject
        folds.append({"subject": subject, "f1": weighted_f1(proba[mine], y[mine]),
                      "top1": top_k_accuracy(proba[mine], y[mine], 1),
                      "log_loss": log_loss(proba[mine], y[mine])})
    median, mad = median_mad([fold["f1"] for fold in folds])
    return {"median": median, "mad": mad, "top1": top_k_accuracy(proba, y, 1),
            "top2": top_k_accuracy(proba, y, 2), "log_loss": log_loss(proba, y),
            "brier": brier(proba, y), "ece": expected_calibration_error(proba, y),
            "f1_pooled": weighted_f1(proba, y), "commit": commit_rate(proba, y),
            "reliability": reliability_table(proba, y), "folds": folds}
