"""scikit-learn plumbing shared by TTSNet's estimators: input tags and frame validation.

Two kinds of input:

- a turn-taking classifier takes ``X`` as a list of (L_k frames x M channels) arrays, one per
  event, L_k differing between events (equal-length events may also come as one
  (n_events x L x M) array). It takes no 2-D (samples x features) matrix, so scikit-learn's
  data-driven checks (which build 2-D matrices) do not apply; :func:`event_list_tags` says so.
- a preprocessing step or the quantiser takes one 2-D (frames x channels) array, validated by
  scikit-learn's ``validate_data`` (so it passes the full check suite), or a list of such arrays
  (recordings or events), each validated the same way; :func:`check_frames`.
"""

from __future__ import annotations

import math

import numpy as np
from sklearn.utils import Tags
from sklearn.utils.validation import check_array, validate_data

from ttsnet.errors import InputError


def event_list_tags(tags: Tags) -> Tags:
    """Mark ``tags`` (from ``super().__sklearn_tags__()``) as taking lists of events."""
    tags.input_tags.two_d_array = False
    tags.input_tags.three_d_array = True
    tags.input_tags.allow_nan = False
    return tags


def check_frames(estimator, X, *, reset: bool, allow_nan: bool) -> tuple[list[np.ndarray], bool]:
    """Validate ``X`` (one (L, M) array-like, a list/tuple of (L, M) arrays, or an (n, L, M)
    array of equal-length ones, as the turn-taking classifiers take) as float64 frames.

    Returns ``(arrays, single)``, ``single`` telling whether ``X`` was one array (so the
    transform returns one; else a list). With ``reset`` the channel count is stored as
    ``estimator.n_features_in_``; without it, it must match. NaN is allowed only with
    ``allow_nan`` (a dropout); inf never."""
    name = type(estimator).__name__
    if isinstance(X, np.ndarray) and X.ndim == 3:
        X = list(X)
    # a list of rows (numbers) is one 2-D array-like; a list of 2-D arrays is many recordings
    if not isinstance(X, (list, tuple)) or (X and np.ndim(X[0]) != 2):
        try:
            a = validate_data(estimator, X, reset=reset, dtype=np.float64,
                              ensure_all_finite="allow-nan")
        except ValueError as err:
            if isinstance(X, (list, tuple)) and X and np.ndim(X[0]) == 1:
                raise InputError(f"{name}: {err} (a list of 1-D arrays reads as one (frames x "
                                 f"channels) array; pass each event or recording as an (L, M) "
                                 f"array, x[:, None] for one channel)") from None
            raise
        _check_nan(a, allow_nan, f"{name}: input")
        return [np.ascontiguousarray(a)], True
    if not X:
        raise InputError(f"{name}: got an empty list")
    items = []
    for i, x in enumerate(X):
        try:
            a = check_array(x, dtype=np.float64, ensure_all_finite="allow-nan",
                            input_name=f"item {i}")
        except ValueError as err:
            raise InputError(f"{name}: item {i}: {err}") from None
        _check_nan(a, allow_nan, f"{name}: item {i}")
        expected = (items[0].shape[1] if items else None) if reset else estimator.n_features_in_
        if expected is not None and a.shape[1] != expected:
            raise InputError(f"{name}: item {i} has {a.shape[1]} channels, "
                             f"{'item 0 has' if reset else 'fitted with'} {expected}")
        items.append(np.ascontiguousarray(a))
    if reset:
        estimator.n_features_in_ = items[0].shape[1]
    return items, False


def _check_nan(a: np.ndarray, allow_nan: bool, where: str) -> None:
    if not allow_nan and np.isnan(a).any():
        raise InputError(f"{where} contains NaN (fill dropouts first, e.g. with DropoutFiller)")


def encode_labels(y, n_events: int) -> tuple[np.ndarray, np.ndarray]:
    """``(classes_, y as 0 = keep / 1 = give)`` for a turn-taking classifier: exactly two
    classes, one label per event. ``classes_`` is sorted, as scikit-learn's scorers assume
    (``np.unique(y)``); which of the two is give is :func:`give_column`."""
    y = np.asarray(y)
    if y.shape != (n_events,):
        raise InputError(f"y must hold one label per event ({n_events}), got shape {y.shape}")
    missing = [i for i, v in enumerate(y.tolist())
               if v is None or (isinstance(v, float) and math.isnan(v))]
    if missing:  # np.unique would count NaN as a class of its own
        raise InputError(f"y contains a missing label (None or NaN) at event {missing[0]}: every "
                         f"event needs its label")
    try:
        classes = np.unique(y)
    except TypeError as error:  # e.g. None beside strings: no order
        raise InputError(f"y must hold labels of one comparable type, got {error}") from None
    if classes.size != 2:
        raise InputError(f"training needs exactly two classes (keep and give), got {classes.tolist()}")
    return classes, (y == classes[give_column(classes)]).astype(np.int64)


def give_column(classes: np.ndarray) -> int:
    """Where the give class sits in the sorted ``classes_``: ``"give"`` of the corpus's own
    ``"give"`` / ``"keep"`` (column 0), else the later label (1 of 0 / 1)."""
    names = classes.tolist()
    return names.index("give") if set(names) == {"give", "keep"} else 1


def give_labels(classes: np.ndarray, give: np.ndarray) -> np.ndarray:
    """The labels of ``classes`` for a boolean give decision per event."""
    column = give_column(classes)
    return classes[np.where(give, column, 1 - column)]


def positive_score(classes: np.ndarray, give_score: np.ndarray) -> np.ndarray:
    """``decision_function``'s value from a give score: scikit-learn scores ``classes_[1]``,
    which is keep for ``"give"`` / ``"keep"`` labels, so there the sign flips."""
    return give_score if give_column(classes) == 1 else -give_score
