"""Per-instrument hidden Markov models of the Table 3 reproduction (paper equations 9-10).

:class:`InstrumentHMM` holds one categorical HMM (hmmlearn ``CategoricalHMM``) per instrument,
trained on the trigrams that preceded that instrument. A trigram's probability vector over
instruments is the softmax of its log-likelihood under each HMM (equation 10: no class prior) and
the prediction is its argmax (equation 9). The forward recursion and the batched E-step are plain
functions over arrays, vectorised over sequences.
"""

from __future__ import annotations

import json
from numbers import Integral, Real
from pathlib import Path
from typing import Any

import numpy as np
from hmmlearn.hmm import CategoricalHMM
from scipy.special import softmax
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.utils._param_validation import Interval
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from ttsnet.checks import is_int
from ttsnet.errors import InputError
from ttsnet.hmm_logging import quiet_hmmlearn
from ttsnet.next_instrument.sequences import integer_ids, random_oversample
from ttsnet.saved import class_labels, every_field, field, read_json, read_npz, real_array

_MODEL_FILE = "instrument_hmm.json"
_ARRAYS_FILE = "instrument_hmm.npz"


def scaled_forward(startprob: np.ndarray, transmat: np.ndarray, emissionprob: np.ndarray,
                   X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The forward recursion of a categorical HMM over rows of ``X`` (n, L), vectorised over
    rows (L steps, no per-row loop). Returns the normalised forward variables (n, L, S) and the
    per-step scale factors (n, L), whose logs sum to each row's log-likelihood; a zero scale
    (an impossible row) stays zero instead of dividing by it."""
    n, length = X.shape
    alpha = np.empty((n, length, startprob.size))
    scale = np.empty((n, length))
    step = startprob[None, :] * emissionprob[:, X[:, 0]].T
    for t in range(length):
        if t:
            step = (alpha[:, t - 1] @ transmat) * emissionprob[:, X[:, t]].T
        scale[:, t] = step.sum(axis=1)
        alpha[:, t] = step / np.where(scale[:, t] > 0, scale[:, t], 1.0)[:, None]
    return alpha, scale


def hmm_log_likelihood(startprob: np.ndarray, transmat: np.ndarray, emissionprob: np.ndarray,
                       X: np.ndarray) -> np.ndarray:
    """Log-likelihood of each row of ``X`` (n, L) as one symbol sequence under one categorical
    HMM (-inf for a row the model cannot emit)."""
    _, scale = scaled_forward(startprob, transmat, emissionprob, X)
    with np.errstate(divide="ignore"):
        return np.log(scale).sum(axis=1)


class BatchedCategoricalHMM(CategoricalHMM):
    """hmmlearn's ``CategoricalHMM`` whose E-step is vectorised over equal-length sequences.

    hmmlearn's E-step visits sequences one at a time in Python (about 20 us each), which for
    thousands of trigrams x restarts x folds dominates the run. When every sequence has the
    same length this E-step runs forward-backward on the distinct sequences at once and weights
    their sufficient statistics by how often each occurs: the same expected counts, so
    hmmlearn's own M-step (with its Dirichlet priors), convergence monitor and checks run
    unchanged and give the same fit (tested against ``CategoricalHMM``). Unequal lengths fall
    back to hmmlearn's loop.
    """

    def fit(self, X, lengths=None):
        self._distinct = None  # the distinct sequences of this X, found once per fit
        try:
            return super().fit(X, lengths)
        finally:
            del self._distinct

    def _do_estep(self, X, lengths):
        lengths = np.asarray(lengths)
        if lengths.size == 0 or np.any(lengths != lengths[0]):
            return super()._do_estep(X, lengths)
        distinct = getattr(self, "_distinct", None)
        if distinct is None:
            distinct = np.unique(X.reshape(lengths.size, lengths[0]), axis=0, return_counts=True)
            if hasattr(self, "_distinct"):
                self._distinct = distinct
        rows, counts = distinct
        start, trans, emit = self.startprob_, self.transmat_, self.emissionprob_
        alpha, scale = scaled_forward(start, trans, emit, rows)
        beta = np.ones_like(alpha)
        stats = self._initialize_sufficient_statistics()
        for t in range(rows.shape[1] - 2, -1, -1):
            ahead = emit[:, rows[:, t + 1]].T * beta[:, t + 1] / scale[:, t + 1, None]
            beta[:, t] = ahead @ trans.T
            stats["trans"] += trans * np.einsum("m,mi,mj->ij", counts, alpha[:, t], ahead)
        gamma = alpha * beta
        stats["nobs"] = int(counts.sum())
        stats["start"] += counts @ gamma[:, 0]
        for t in range(rows.shape[1]):
            np.add.at(stats["obs"].T, rows[:, t], counts[:, None] * gamma[:, t])
        with np.errstate(divide="ignore"):
            log_prob = float(counts @ np.log(scale).sum(axis=1))
        return stats, log_prob


class InstrumentHMM(ClassifierMixin, BaseEstimator):
    """One categorical HMM per class; classify a symbol sequence by equations (9)-(10).

    ``X`` is (n, L) integer symbols >= 0 (categorical: an id is a name, not a quantity), each row
    one sequence; ``y`` any class labels (instrument ids in this project).

    Parameters
    ----------
    n_symbols : int or None
        Size of the symbol alphabet: instruments + 1 (id 0 = none). Set it explicitly (the
        number of corpus instruments + 1) so that a symbol absent from training cannot crash
        scoring; ``None`` takes ``max(X) + 1`` from the training data.
    n_states : int
        Hidden states per HMM, fully connected (section V.D: 5).
    n_restarts : int
        Random initialisations per HMM; the one with the highest log-likelihood on the
        validation subject is kept (section V.D: 10).
    n_iter, tol : int, float
        Baum-Welch iteration cap and the log-likelihood gain below which it stops (the paper
        gives neither; with 300 every fit on the default synthetic corpus stops on ``tol``).
    pseudocount : float
        Dirichlet prior counts (MAP Baum-Welch) added to start, transition and emission
        counts: no state ends with a zero row or NaN start probability, and a symbol never seen
        with an instrument gets a small, finite emission probability.
    oversample : bool
        Randomly over-sample the training rows so every class has as many as the largest
        (section V.D).
    random_state : int or None
        Seed of every random choice (over-sampling, validation subject, initialisations).

    Model selection. For each class, one training subject that has rows of it is held out
    (drawn at random among those that do, provided at least one other subject also does); each
    restart is fitted on the other subjects and scored on that subject's original (not
    over-sampled) rows; the best restart's initialisation is then refitted on all of the class's
    rows. When fewer than two subjects have the class (or ``groups`` is not given), the restart
    with the highest training log-likelihood is kept. ``selection_[c]`` says which rule was used.

    Attributes
    ----------
    classes_ : ndarray, the class labels seen in training
    n_symbols_ : int
    n_features_in_ : int, the sequence length L
    hmms_ : list of BatchedCategoricalHMM (hmmlearn CategoricalHMM), one per class
    class_counts_ : ndarray of int, training rows per class (after over-sampling)
    converged_ : ndarray of bool, per class: Baum-Welch stopped on ``tol`` before ``n_iter``
    failed_restarts_ : ndarray of int, per class: restarts discarded for invalid parameters
    selection_ : list of str, per class
    """

    _parameter_constraints: dict = {
        "n_symbols": [Interval(Integral, 2, None, closed="left"), None],
        "n_states": [Interval(Integral, 1, None, closed="left")],
        "n_restarts": [Interval(Integral, 1, None, closed="left")],
        "n_iter": [Interval(Integral, 1, None, closed="left")],
        "tol": [Interval(Real, 0, None, closed="neither")],
        "pseudocount": [Interval(Real, 0, None, closed="neither")],
        "oversample": ["boolean"],
        "random_state": ["random_state"],
    }

    def __init__(self, n_symbols: int | None = None, n_states: int = 5, n_restarts: int = 10,
                 n_iter: int = 300, tol: float = 1e-2, pseudocount: float = 1e-2,
                 oversample: bool = True, random_state: int | None = None):
        self.n_symbols = n_symbols
        self.n_states = n_states
        self.n_restarts = n_restarts
        self.n_iter = n_iter
        self.tol = tol
        self.pseudocount = pseudocount
        self.oversample = oversample
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.categorical = True  # symbols are names: integer codes >= 0
        tags.input_tags.positive_only = True
        return tags

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: Any, y: Any, groups: Any = None) -> InstrumentHMM:
        """Fit one HMM per class in ``y`` on its rows of ``X`` (n, L) int symbols.

        ``groups`` (n,) names the subject of each row; it drives the validation split.
        """
        X, y = validate_data(self, X, y, dtype="numeric")
        X = integer_ids(X, "X")
        check_classification_targets(y)
        if groups is not None:
            groups = np.asarray(groups)
            if groups.shape != (X.shape[0],):
                raise InputError(f"groups must have shape ({X.shape[0]},) to match X, "
                                 f"got {groups.shape}")
        largest = int(X.max())
        n_symbols = largest + 1 if self.n_symbols is None else int(self.n_symbols)
        if largest >= n_symbols:
            raise InputError(f"symbol {largest} is outside the alphabet 0..{n_symbols - 1} "
                             f"(n_symbols={n_symbols})")
        n_symbols = max(n_symbols, 2)  # hmmlearn needs two symbols even if X holds one
        rng = np.random.default_rng(self.random_state)
        classes, codes = np.unique(y, return_inverse=True)
        rows = random_oversample(codes, rng) if self.oversample else np.arange(codes.size)
        if groups is None:
            groups = np.zeros(codes.size, dtype=np.int64)
        self.n_symbols_ = n_symbols
        self.classes_ = classes
        self.class_counts_ = np.bincount(codes[rows], minlength=classes.size)
        self.hmms_, converged, failed, self.selection_ = [], [], [], []
        with quiet_hmmlearn():
            for c in range(classes.size):
                model, ok, n_failed, rule = self._fit_class(X, codes == c, groups, rows,
                                                            n_symbols, rng)
                self.hmms_.append(model)
                converged.append(ok)
                failed.append(n_failed)
                self.selection_.append(rule)
        self.converged_ = np.asarray(converged, dtype=bool)
        self.failed_restarts_ = np.asarray(failed, dtype=np.int64)
        return self

    def _fit_class(self, X: np.ndarray, member: np.ndarray, groups: np.ndarray,
                   rows: np.ndarray, n_symbols: int, rng: np.random.Generator
                   ) -> tuple[CategoricalHMM, bool, int, str]:
        """Select and fit the HMM of one class: ``member`` marks its rows of ``X``, ``rows`` is
        the (over-sampled) training row order; validation scores original rows only."""
        inits = [self._random_init(n_symbols, rng) for _ in range(self.n_restarts)]
        mine = rows[member[rows]]
        subjects = np.unique(groups[member])
        if subjects.size >= 2:
            held_out = subjects[rng.integers(subjects.size)]
            validation = X[member & (groups == held_out)]
            train = X[mine[groups[mine] != held_out]]
            rule = f"validation subject {held_out}"
        else:
            validation, train = None, X[mine]
            rule = "training log-likelihood (fewer than two subjects)"
        best, best_score, n_failed = None, -np.inf, 0
        for init in inits:
            model = self._baum_welch(train, init, n_symbols)
            if model is None:
                n_failed += 1
                continue
            data = train if validation is None else validation
            score = float(hmm_log_likelihood(model.startprob_, model.transmat_,
                                             model.emissionprob_, data).sum())
            if score > best_score:
                best, best_score = init, score
        if best is None:
            raise InputError(f"every one of the {self.n_restarts} HMM restarts ended with "
                             f"invalid parameters on {len(train)} training sequences")
        model = self._baum_welch(X[mine], best, n_symbols)
        if model is None:
            raise InputError(f"the selected HMM initialisation diverged when refitted on all "
                             f"{mine.size} training sequences")
        history = model.monitor_.history
        converged = bool(model.monitor_.converged and (
            model.monitor_.iter < self.n_iter
            or (len(history) >= 2 and history[-1] - history[-2] < self.tol)))
        return model, converged, n_failed, rule

    def _random_init(self, n_symbols: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        s = self.n_states
        return {"startprob_": rng.dirichlet(np.ones(s)),
                "transmat_": rng.dirichlet(np.ones(s), size=s),
                "emissionprob_": rng.dirichlet(np.ones(n_symbols), size=s)}

    def _baum_welch(self, X: np.ndarray, init: dict[str, np.ndarray], n_symbols: int
                    ) -> CategoricalHMM | None:
        """Fit from ``init``; None when the result is not a valid distribution (guarded)."""
        prior = 1.0 + self.pseudocount
        model = BatchedCategoricalHMM(
            n_components=self.n_states, n_features=n_symbols, startprob_prior=prior,
            transmat_prior=prior, emissionprob_prior=prior, n_iter=self.n_iter, tol=self.tol,
            init_params="", params="ste", implementation="scaling")
        for name, value in init.items():
            setattr(model, name, value.copy())
        model.fit(X.reshape(-1, 1), lengths=np.full(X.shape[0], X.shape[1]))
        for name in init:
            value = getattr(model, name)
            if not np.all(np.isfinite(value)) or not np.allclose(value.sum(axis=-1), 1.0):
                return None
        return model

    def log_likelihoods(self, X: Any) -> np.ndarray:
        """(n, n_classes) log-likelihood of each row under each class's HMM."""
        check_is_fitted(self, "hmms_")
        X = integer_ids(validate_data(self, X, dtype="numeric", reset=False), "X")
        if X.max() >= self.n_symbols_:
            raise InputError(f"symbol {X.max()} is outside the alphabet 0..{self.n_symbols_ - 1} "
                             f"this model was fitted with")
        return np.column_stack([hmm_log_likelihood(m.startprob_, m.transmat_, m.emissionprob_, X)
                                for m in self.hmms_])

    def predict_proba(self, X: Any) -> np.ndarray:
        """Softmax of the per-class log-likelihoods (equation 10); columns follow ``classes_``."""
        return softmax(self.log_likelihoods(X), axis=1)

    def predict(self, X: Any) -> np.ndarray:
        """The class of largest likelihood (equation 9)."""
        log_likelihoods = self.log_likelihoods(X)
        return self.classes_[np.argmax(log_likelihoods, axis=1)]

    def save(self, directory: str | Path) -> Path:
        """Write the fitted model as ``instrument_hmm.json`` + ``instrument_hmm.npz``."""
        check_is_fitted(self, "hmms_")
        params = {k: (int(v) if isinstance(v, np.integer) else v)
                  for k, v in self.get_params().items()}
        for k, v in params.items():
            try:
                json.dumps(v)
            except TypeError:  # a RandomState fits, but a file cannot hold it
                raise InputError(f"InstrumentHMM.save: parameter {k}={v!r} cannot be saved; "
                                 f"give an integer seed or None") from None
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        meta = {"params": params,
                "classes": self.classes_.tolist(), "class_counts": self.class_counts_.tolist(),
                "n_symbols": self.n_symbols_, "n_features_in": self.n_features_in_,
                "converged": self.converged_.tolist(),
                "failed_restarts": self.failed_restarts_.tolist(), "selection": self.selection_}
        (directory / _MODEL_FILE).write_text(json.dumps(meta, indent=2))
        np.savez(directory / _ARRAYS_FILE,
                 startprob=np.stack([m.startprob_ for m in self.hmms_]),
                 transmat=np.stack([m.transmat_ for m in self.hmms_]),
                 emissionprob=np.stack([m.emissionprob_ for m in self.hmms_]))
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> InstrumentHMM:
        """Read a model written by :meth:`save`."""
        directory = Path(directory)
        for name in (_MODEL_FILE, _ARRAYS_FILE):
            if not (directory / name).is_file():
                raise InputError(f"{directory / name}: missing; not a saved InstrumentHMM")
        path, arrays_path = directory / _MODEL_FILE, directory / _ARRAYS_FILE
        meta = read_json(path)
        params = every_field(field(meta, "params", path, lambda v: isinstance(v, dict),
                                   "an object of InstrumentHMM parameters"),
                             cls._get_param_names(), path, "field 'params'")
        try:
            model = cls(**params)
            model._validate_params()
        except (TypeError, ValueError) as exc:  # unknown names; values out of range
            raise InputError(f"{path}: field 'params': {exc}") from None
        classes = field(meta, "classes", path, _class_labels,
                        "a non-empty list of distinct class labels (all numbers, all strings "
                        "or all bools), increasing")
        n = len(classes)

        def per_class(name: str, ok, what: str) -> list:
            return field(meta, name, path, lambda v: isinstance(v, list) and len(v) == n
                         and all(ok(x) for x in v), f"a list of {n} {what} (one per class)")

        class_counts = per_class("class_counts", lambda x: is_int(x, low=0), "integers >= 0")
        converged = per_class("converged", lambda x: isinstance(x, bool), "booleans")
        failed = per_class("failed_restarts", lambda x: is_int(x, low=0), "integers >= 0")
        selection = per_class("selection", lambda x: isinstance(x, str), "strings")
        n_symbols = field(meta, "n_symbols", path, lambda v: is_int(v, low=2), "an integer >= 2")
        n_features_in = field(meta, "n_features_in", path, lambda v: is_int(v, low=1),
                              "an integer >= 1")
        arrays = read_npz(arrays_path, ("startprob", "transmat", "emissionprob"))
        S = model.n_states
        start = real_array(arrays["startprob"], (n, S), arrays_path, "startprob", low=0)
        trans = real_array(arrays["transmat"], (n, S, S), arrays_path, "transmat", low=0)
        emit = real_array(arrays["emissionprob"], (n, S, n_symbols), arrays_path, "emissionprob",
                          low=0)
        for name, probabilities in (("startprob", start), ("transmat", trans),
                                    ("emissionprob", emit)):
            if not (probabilities > 0).all():  # a zero made every class -inf: NaN predictions
                where = [int(i) for i in np.argwhere(probabilities <= 0)[0]]
                raise InputError(f"{arrays_path}: {name}{where} is 0; a fitted model's Dirichlet "
                                 f"prior (pseudocount > 0) keeps every probability above 0")
            sums = probabilities.sum(axis=-1)
            if not np.allclose(sums, 1.0):
                where = tuple(int(i) for i in np.argwhere(~np.isclose(sums, 1.0))[0])
                raise InputError(f"{arrays_path}: {name}{list(where)} sums to "
                                 f"{float(sums[where]):g}; each row must be a distribution "
                                 f"(sum 1)")
        model.classes_ = np.asarray(classes)
        model.class_counts_ = np.asarray(class_counts, dtype=np.int64)
        model.n_symbols_ = int(n_symbols)
        model.n_features_in_ = int(n_features_in)
        model.converged_ = np.asarray(converged, dtype=bool)
        model.failed_restarts_ = np.asarray(failed, dtype=np.int64)
        model.selection_ = list(selection)
        model.hmms_ = []
        for k in range(n):
            hmm = BatchedCategoricalHMM(n_components=S, n_features=model.n_symbols_)
            hmm.startprob_, hmm.transmat_, hmm.emissionprob_ = start[k], trans[k], emit[k]
            model.hmms_.append(hmm)
        return model


def _class_labels(value: object) -> bool:
    """Whether ``value`` is what ``classes_.tolist()`` saves: distinct numbers, strings or bools
    (one kind), increasing (as :func:`numpy.unique` returns them)."""
    return class_labels(value) and value == sorted(set(value))
