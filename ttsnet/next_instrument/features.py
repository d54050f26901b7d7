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


def trial_features(ids: Sequence[int], n_instruments: int, position: int | None = None,
                   final: bool = False, last_only: bool = False) -> np.ndarray:
    """Feature rows of one trial (ids 1..V): row t from the ids before request t, (len(ids), d);
    with ``final`` also one more row after the last id (the history ``ids`` itself), and
    ``position`` (requests so far, >= len(ids)) overriding that row's position. ``last_only``:
    only the last of those rows, (1, d), at a cost that stays linear in ``len(ids)`` (the robot
    asks this once per request during a trial)."""
    V = n_instruments
    ids = request_id_list(ids, V)  # Python ints: the loop below reads them one by one
    n_rows = len(ids) + bool(final)
    out = np.zeros((1 if last_only else n_rows, n_features(V)))
    counts = np.zeros(V, dtype=np.int64)
    cache = np.zeros((V + 1, V))  # cache[a, j]: j followed a earlier in the trial
    run, last = 0, 0
    recent = [0] * RECENT
    o_count = RECENT * (V + 1)
    o_run = o_count + V * (COUNT_CAP + 1)
    o_pos = o_run + RUN_CAP + 1
    o_cache = o_pos + 2
    for t in range(n_rows):
        if not last_only or t == n_rows - 1:
            row = out[-1 if last_only else t]
            for k in range(RECENT):
                row[k * (V + 1) + recent[-1 - k]] = 1.0
            row[o_count + np.arange(V) * (COUNT_CAP + 1) + np.minimum(counts, COUNT_CAP)] = 1.0
            row[o_run + min(run, RUN_CAP)] = 1.0
            at = position if (final and t == n_rows - 1 and position is not None) else t
            row[o_pos], row[o_pos + 1] = np.log1p(at), min(at, POSITION_CAP) / POSITION_CAP
            row[o_cache:] = np.minimum(cache[last], CACHE_CAP) / CACHE_CAP
        if t == len(ids):
            break
        current = int(ids[t])
        cache[last, current - 1] += 1
        run = run + 1 if current == last else 1
        counts[current - 1] += 1
        last = current
        recent = recent[1:] + [current]
    return out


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
        self.coef_, self.intercept_ = coef, intercept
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

    def proba(self, history: Sequence[int], position: int | None = None) -> np.ndarray:
        """(V,) P(next id | ``history``), ``position`` the requests so far in the trial when
        ``history`` holds only the latest of them."""
        return self.proba_features(trial_features(history, self.n_instruments, position,
                                                  final=True, last_only=True))[0]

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
