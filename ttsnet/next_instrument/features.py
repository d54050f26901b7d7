"""A multinomial logistic regression over generic features of the whole trial so far: the
robot's candidate that sees what an n-gram of a few requests cannot (issue 12).

Features of a history (the trial's ids so far, oldest first; any instrument count V):

- one-hot of each of the last ``RECENT`` ids (0 before the start of the trial);
- for every instrument, how many times it was requested so far, one-hot, capped at ``COUNT_CAP``;
- run length of the last instrument, one-hot, capped at ``RUN_CAP``;
- position: log(1 + requests so far) and min(requests so far, ``POSITION_CAP``) / cap;
- a trial cache: for every instrument j, how often j followed the current last instrument
  earlier in this trial (min(count, 3) / 3).

The width is linear in V, so a long instrument list stays cheap. Fitted with scikit-learn's
``LogisticRegression`` (L2, inverse strength ``C``); the coefficients are kept as arrays, so a
saved model predicts without scikit-learn's pickles.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable, Sequence

import numpy as np
from scipy import sparse
from scipy.special import softmax
from sklearn.exceptions import ConvergenceWarning
from sklearn.linear_model import LogisticRegression
from threadpoolctl import threadpool_limits

from ttsnet.checks import is_int, is_real
from ttsnet.errors import InputError
from ttsnet.next_instrument.ngram import RUN_CAP
from ttsnet.next_instrument.sequences import request_id_list, request_ids
from ttsnet.saved import field, json_object, real_array

RECENT = 3  # last requests one-hot encoded (the Table 3 trigram, section V.D)
COUNT_CAP = 4  # counts so far above this count as this many
POSITION_CAP = 32  # requests so far above this count as this many in the linear position feature
CACHE_CAP = 3  # trial-cache transition counts above this count as this many


def n_features(n_instruments: int) -> int:
    """Width of one feature row for V instruments."""
    V = n_instruments
    return RECENT * (V + 1) + V * (COUNT_CAP + 1) + RUN_CAP + 1 + 2 + V


class TrialState:
    """The trial so far as the feature regression reads it, updated one request at a time: a
    row costs O(V) however long the trial is (the robot asks once per request, and a trial may
    run to thousands of requests).

    ``keep``: how many of the latest ids :attr:`recent_ids` holds (at least ``RECENT``; the
    robot's n-gram reads that many).
    """

    def __init__(self, n_instruments: int, keep: int = RECENT):
        if not is_int(n_instruments, low=1) or not is_int(keep, low=1):
            raise InputError(f"TrialState needs integers n_instruments >= 1 and keep >= 1, got "
                             f"{n_instruments!r}, {keep!r}")
        V = self.n_instruments = int(n_instruments)
        self.keep = max(int(keep), RECENT)
        self.length = 0  # requests so far
        self.counts = np.zeros(V, dtype=np.int64)
        self.cache = np.zeros((V + 1, V))  # cache[a, j]: j followed a earlier in the trial
        self.run, self.last = 0, 0
        self._recent = [0] * self.keep  # 0 before the start of the trial
        self._offsets = (RECENT * (V + 1), np.arange(V) * (COUNT_CAP + 1))

    @property
    def recent_ids(self) -> list[int]:
        """The latest min(length, keep) ids, oldest first."""
        return self._recent[self.keep - min(self.length, self.keep):]

    def push(self, instrument: int) -> None:
        """Add one request (instrument id 1..V)."""
        if type(instrument) is not int or not 1 <= instrument <= self.n_instruments:
            if not is_int(instrument, 1, self.n_instruments):
                raise InputError(f"TrialState.push: expected an instrument id in "
                                 f"1..{self.n_instruments}, got {instrument!r}")
            instrument = int(instrument)
        self.cache[self.last, instrument - 1] += 1
        self.run = self.run + 1 if instrument == self.last else 1
        self.counts[instrument - 1] += 1
        self.last = instrument
        self._recent = self._recent[1:] + [instrument]
        self.length += 1

    def _write(self, row: np.ndarray, position: int | None = None) -> None:
        """Fill ``row`` (zeros, (d,)) with the features of the next request."""
        V, recent = self.n_instruments, self._recent
        o_count, count_index = self._offsets
        for k in range(RECENT):
            row[k * (V + 1) + recent[-1 - k]] = 1.0
        row[o_count + count_index + np.minimum(self.counts, COUNT_CAP)] = 1.0
        o_run = o_count + V * (COUNT_CAP + 1)
        row[o_run + min(self.run, RUN_CAP)] = 1.0
        o_pos = o_run + RUN_CAP + 1
        at = self.length if position is None else position
        row[o_pos], row[o_pos + 1] = np.log1p(at), min(at, POSITION_CAP) / POSITION_CAP
        row[o_pos + 2:] = np.minimum(self.cache[self.last], CACHE_CAP) / CACHE_CAP

    def row(self, position: int | None = None) -> np.ndarray:
        """(1, d): the features of the next request; ``position`` (requests so far) overrides
        :attr:`length` when the state holds only the latest."""
        out = np.zeros((1, n_features(self.n_instruments)))
        self._write(out[0], position)
        return out


def trial_features(ids: Sequence[int], n_instruments: int, position: int | None = None,
                   final: bool = False) -> np.ndarray:
    """Feature rows of one trial (ids 1..V): row t from the ids before request t, (len(ids), d);
    with ``final`` also one more row after the last id (the history ``ids`` itself), and
    ``position`` (requests so far, >= len(ids)) overriding that row's position."""
    ids = request_id_list(ids, n_instruments)  # Python ints: the loop below reads them one by one
    out = np.zeros((len(ids) + bool(final), n_features(n_instruments)))
    state = TrialState(n_instruments)
    for t, instrument in enumerate(ids):
        state._write(out[t])
        state.push(instrument)
    if final:
        state._write(out[-1], position)
    return out


def trial_state(ids: Sequence[int], n_instruments: int, keep: int = RECENT) -> TrialState:
    """The :class:`TrialState` after the requests ``ids`` (1..V), checked."""
    state = TrialState(n_instruments, keep)
    for instrument in request_id_list(ids, n_instruments):
        state.push(instrument)
    return state


class FeatureModel:
    """P(next id | features of the trial so far): multinomial logistic regression, ids 1..V.

    ``C``: inverse L2 strength of scikit-learn's ``LogisticRegression``. An instrument never
    requested in training gets probability 0 from the regression (the robot mixes it with an
    n-gram, which keeps every instrument positive).
    """

    def __init__(self, n_instruments: int, C: float = 1.0):
        if not is_int(n_instruments, low=1):
            raise InputError(f"FeatureModel needs an integer n_instruments >= 1, got "
                             f"{n_instruments!r}")
        if not is_real(C) or C <= 0:
            raise InputError(f"FeatureModel C must be a finite number > 0, got {C!r}")
        self.n_instruments, self.C = int(n_instruments), float(C)
        self.coef_: np.ndarray | None = None
        self.intercept_: np.ndarray | None = None
        self.classes_: np.ndarray | None = None

    def fit(self, trials: Iterable[Sequence[int]]) -> FeatureModel:
        """Fit on every request of ``trials`` (id sequences, 1..V)."""
        trials = [list(ids) for ids in trials if len(ids)]
        if not trials:
            raise InputError("FeatureModel.fit needs at least one request")
        y = np.concatenate([request_ids(ids, self.n_instruments) for ids in trials])
        return self.fit_features(np.vstack([trial_features(ids, self.n_instruments)
                                            for ids in trials]), y)

    def fit_features(self, X: np.ndarray | sparse.spmatrix, y: np.ndarray) -> FeatureModel:
        """Fit on rows of :func:`trial_features` ``X`` (n, d; dense or sparse) and their
        requested ids ``y``."""
        self.classes_ = np.unique(y)
        if self.classes_.size == 1:  # one instrument ever requested: it is certain
            self.coef_ = np.zeros((1, X.shape[1]))
            self.intercept_ = np.zeros(1)
            return self
        # The rows are mostly one-hot (about 1 in 7 entries set at 25 instruments), so a sparse
        # matrix; Newton-CG reaches a lower loss than L-BFGS at the same tolerance in half the
        # time on long trials (9600 requests: 1.2-1.7 s against 2.7-3.5 s a fit). A loose
        # tolerance is enough for probabilities scored by log loss; one BLAS thread, as threads
        # only add overhead on matrices this small (several times the CPU time)
        with warnings.catch_warnings(), threadpool_limits(limits=1, user_api="blas"):
            warnings.simplefilter("ignore", ConvergenceWarning)
            lr = LogisticRegression(C=self.C, tol=1e-3, max_iter=500, solver="newton-cg"
                                    ).fit(sparse.csr_matrix(X), y)
        coef, intercept = lr.coef_, lr.intercept_
        if self.classes_.size == 2:  # sklearn keeps one row for two classes
            coef, intercept = np.vstack([-coef / 2, coef / 2]), np.r_[-intercept / 2,
                                                                      intercept / 2]
        # C order, as the loaded model holds them: the product's last bit depends on the layout
        self.coef_, self.intercept_ = np.ascontiguousarray(coef), np.ascontiguousarray(intercept)
        return self

    def proba_features(self, X: np.ndarray | sparse.spmatrix) -> np.ndarray:
        """(n, V) predictions for rows of :func:`trial_features` (dense or sparse)."""
        if self.coef_ is None:
            raise InputError("the FeatureModel is not fitted")
        out = np.zeros((X.shape[0], self.n_instruments))
        out[:, self.classes_ - 1] = softmax(X @ self.coef_.T + self.intercept_, axis=1)
        return out

    def proba_rows(self, trials: Iterable[Sequence[int]]) -> np.ndarray:
        """(n, V) predictions for every request of ``trials``, each from the ids before it."""
        rows = [trial_features(ids, self.n_instruments) for ids in trials if len(ids)]
        if not rows:
            return np.zeros((0, self.n_instruments))
        return self.proba_features(np.vstack(rows))

    def proba(self, history: Sequence[int] | TrialState, position: int | None = None
              ) -> np.ndarray:
        """(V,) P(next id | ``history``: the ids so far, or their :class:`TrialState`),
        ``position`` the requests so far in the trial when ``history`` holds only the latest
        of them."""
        if not isinstance(history, TrialState):
            history = trial_state(history, self.n_instruments)
        elif history.n_instruments != self.n_instruments:
            raise InputError(f"the trial state knows {history.n_instruments} instruments, the "
                             f"model {self.n_instruments}")
        return self.proba_features(history.row(position))[0]

    def to_json(self) -> str:
        """The fitted coefficients as JSON."""
        if self.coef_ is None:
            raise InputError("the FeatureModel is not fitted")
        return json.dumps({"n_instruments": self.n_instruments, "C": self.C,
                           "classes": self.classes_.tolist(), "coef": self.coef_.tolist(),
                           "intercept": self.intercept_.tolist()})

    @classmethod
    def from_json(cls, text: str, source: object = "feature-model JSON") -> FeatureModel:
        """Read :meth:`to_json`'s output; ``source`` (the file) names it in errors."""
        data = json_object(text, source)
        V = field(data, "n_instruments", source, lambda v: is_int(v, low=1), "an integer >= 1")
        model = cls(V, field(data, "C", source, lambda v: is_real(v) and v > 0, "a number > 0"))
        classes = field(data, "classes", source,
                        lambda v: isinstance(v, list) and len(v) > 0
                        and all(is_int(c, 1, V) for c in v) and v == sorted(set(v)),
                        f"distinct instrument ids in 1..{V}, increasing")
        model.classes_ = np.asarray(classes, dtype=np.int64)
        model.coef_ = real_array(field(data, "coef", source), (len(classes), n_features(V)), source,
                                 "field 'coef'")
        model.intercept_ = real_array(field(data, "intercept", source), (len(classes),), source,
                                      "field 'intercept'")
        return model
