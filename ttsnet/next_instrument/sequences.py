"""Request sequences as model inputs: instrument ids, trigram observations, over-sampling.

An instrument's id is its index in the corpus instrument list + 1; id 0 means "none" (before the
start of a trial). The Table 3 observation for a request is the trigram of the three instruments
requested before it in the same trial, oldest first, zero-padded at the start of the trial
(paper section V.D); the target is the id of the requested instrument.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence

import numpy as np

from ttsnet.checks import whole_numbers
from ttsnet.errors import InputError

ORDER = 3  # previously requested instruments in one Table 3 observation (section V.D)


def instrument_ids(instruments: Sequence[str]) -> dict[str, int]:
    """Instrument name -> id (index + 1); the list must be non-empty without duplicates."""
    names = list(instruments)
    if not names:
        raise InputError("the instrument list is empty")
    if len(set(names)) != len(names):
        raise InputError(f"the instrument list has duplicate names: {names}")
    return {name: index + 1 for index, name in enumerate(names)}


def id_sequences(sequences: Mapping[tuple[str, int], Sequence[str]], instruments: Sequence[str]
                 ) -> dict[tuple[str, int], list[int]]:
    """The same trials with each name replaced by its id; unknown names are an error naming the
    subject, trial and request."""
    ids = instrument_ids(instruments)
    out: dict[tuple[str, int], list[int]] = {}
    for (subject, trial), names in sequences.items():
        row = []
        for position, name in enumerate(names):
            if name not in ids:
                raise InputError(
                    f"subject {subject!r} trial {trial} request {position}: instrument {name!r} "
                    f"is not in the corpus instrument list {list(instruments)}")
            row.append(ids[name])
        out[(subject, trial)] = row
    return out


def trigram_dataset(
    sequences: Mapping[tuple[str, int], Sequence[str]], instruments: Sequence[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Observations and targets for every request of every trial.

    ``sequences`` maps (subject, trial) to the requested instrument names in time order (as
    :meth:`Corpus.instrument_sequences` gives them); ``instruments`` is the corpus list, whose
    index + 1 is an instrument's id. Returns ``X`` (n, 3) int64 ids of the three previous
    requests, oldest first, 0 before the start of the trial; ``y`` (n,) int64 id of the request;
    ``groups`` (n,) the subject of each row (object array of str). A trial with one request
    gives one row, ``[0, 0, 0] -> id``. Rows follow the order of ``sequences``.
    """
    rows: list[list[int]] = []
    subjects: list[str] = []
    for (subject, _), ids in id_sequences(sequences, instruments).items():
        padded = [0] * ORDER + ids
        rows += [padded[k:k + ORDER + 1] for k in range(len(ids))]
        subjects += [str(subject)] * len(ids)
    if not rows:
        raise InputError("no instrument requests: next-instrument prediction needs give events "
                         "that name an instrument")
    table = np.asarray(rows, dtype=np.int64)
    return table[:, :ORDER], table[:, ORDER], np.asarray(subjects, dtype=object)


def history_names(handed_so_far: Sequence[str]) -> list[str]:
    """``handed_so_far`` (instrument names, oldest first) as a new list; a single string is an
    error (it would read as one name per character)."""
    if isinstance(handed_so_far, str):
        raise InputError(f"handed_so_far must be a sequence of instrument names, "
                         f"got the single string {handed_so_far!r}")
    try:
        return list(handed_so_far)
    except TypeError:
        raise InputError(f"handed_so_far must be a sequence of instrument names, got "
                         f"{type(handed_so_far).__name__}") from None


def history_ids(handed_so_far: Sequence[str], instruments: Sequence[str]) -> list[int]:
    """The ids of ``handed_so_far`` (names, oldest first); unknown names are an error."""
    ids = instrument_ids(instruments)
    handed_so_far = history_names(handed_so_far)
    unknown = [name for name in handed_so_far if not isinstance(name, Hashable) or name not in ids]
    if unknown:
        raise InputError(f"unknown instrument name(s) {unknown}; expected names from "
                         f"{list(instruments)}")
    return [ids[name] for name in handed_so_far]


def history_trigram(handed_so_far: Sequence[str], instruments: Sequence[str]) -> np.ndarray:
    """The (1, 3) observation after ``handed_so_far`` (names, oldest first) in the current trial."""
    recent = [0] * ORDER + history_ids(handed_so_far, instruments)
    return np.asarray([recent[-ORDER:]], dtype=np.int64)


def random_oversample(y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Row indices that keep every row and add random repeats until each class is as large as
    the largest one (random over-sampling, section V.D). Sorted, so rows keep their order."""
    y = np.asarray(y)
    if y.ndim != 1 or y.size == 0:
        raise InputError(f"y must be a non-empty 1-D array, got shape {y.shape}")
    classes, counts = np.unique(y, return_counts=True)
    extra = [rng.choice(np.flatnonzero(y == c), size=counts.max() - n, replace=True)
             for c, n in zip(classes, counts)]
    return np.sort(np.concatenate([np.arange(y.size), *extra]))


def validate_observations(X, y=None, groups=None
                          ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """``X`` as (n, L) int64 ids >= 0, ``y`` as (n,) int64 ids >= 1, ``groups`` as (n,)."""
    X = np.asarray(X)
    if X.ndim != 2 or X.shape[0] == 0 or X.shape[1] == 0:
        raise InputError(f"X must be a non-empty 2-D array (observations x symbols), "
                         f"got shape {X.shape}")
    X = integer_ids(X, "X")
    if y is not None:
        y = np.asarray(y)
        if y.shape != (X.shape[0],):
            raise InputError(f"y must have shape ({X.shape[0]},) to match X, got {y.shape}")
        if not np.issubdtype(y.dtype, np.integer) or y.min() < 1:
            raise InputError("y must hold integer instrument ids >= 1")
        y = y.astype(np.int64)
    if groups is not None:
        groups = np.asarray(groups)
        if groups.shape != (X.shape[0],):
            raise InputError(f"groups must have shape ({X.shape[0]},) to match X, "
                             f"got {groups.shape}")
    return X, y, groups


def request_ids(ids: Sequence[int], n_instruments: int, what: str = "request ids") -> np.ndarray:
    """``ids`` (one trial's or history's instrument ids) as an int64 array, when each is a whole
    number in 1..``n_instruments``; else a clear error naming ``what``."""
    return np.array(request_id_list(ids, n_instruments, what), dtype=np.int64)


def request_id_list(ids: Sequence[int], n_instruments: int, what: str = "request ids") -> list[int]:
    """:func:`request_ids` as a list of Python ints (what the per-request loops read)."""
    if type(ids) is list and all(type(i) is int for i in ids):  # the common case, per request
        if ids and (min(ids) < 1 or max(ids) > n_instruments):
            raise InputError(f"{what} must lie in 1..{n_instruments}, got {min(ids)}..{max(ids)}")
        return ids
    try:
        a = np.asarray(ids)
    except ValueError as error:  # ragged
        raise InputError(f"{what} must be a flat sequence of instrument ids, {error}") from None
    if a.ndim != 1:
        raise InputError(f"{what} must be a flat sequence of instrument ids, got shape {a.shape}")
    if a.size == 0:
        return []
    if not whole_numbers(a):
        raise InputError(f"{what} must be whole numbers (instrument ids 1..{n_instruments}), got "
                         f"{a.dtype} values such as {a[:3].tolist()}")
    if a.min() < 1 or a.max() > n_instruments:
        raise InputError(f"{what} must lie in 1..{n_instruments}, got {a.min()}..{a.max()}")
    return a.astype(np.int64).tolist()


def integer_ids(X: np.ndarray, name: str) -> np.ndarray:
    """``X`` as int64 when every value is a whole number >= 0, else a clear error."""
    if not whole_numbers(X):
        raise InputError(f"{name} must hold integer instrument ids (0 = none); found "
                         f"non-integer or non-finite values")
    X = X.astype(np.int64)
    if X.size and X.min() < 0:
        raise InputError(f"Negative values in data: {name} holds a negative instrument id "
                         f"({X.min()}); ids are >= 0")
    return X
