"""Next-instrument prediction from the instruments requested so far (paper sections III.D, V.D).

The observation for a request is the trigram of the three instruments requested before it in the
same trial, oldest first, as ids (index in ``corpus.instruments`` + 1); the start of a trial is
zero-padded (id 0 = none/unknown). The target is the id of the requested instrument.

:class:`InstrumentHMM` holds one categorical HMM (hmmlearn ``CategoricalHMM``) per instrument,
trained on the trigrams that preceded that instrument. A trigram's probability vector over
instruments is the softmax of its log-likelihood under each HMM (equation 10) and the prediction
is its argmax (equation 9). Five baselines (Naive Bayes, linear and RBF SVMs, decision tree, random
forest) see the same trigram. :func:`evaluate_next_instrument` runs them all leave-one-subject-out
and reports the weighted F1 of each fold with its median and MAD (equation 16, Table 3).
:class:`NextInstrumentPredictor` is the online object the robot's policy asks, during a trial,
which instrument comes next.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from hmmlearn.hmm import CategoricalHMM
from joblib import Parallel, delayed
from scipy.special import softmax
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.ensemble import RandomForestClassifier
from sklearn.metrics import f1_score
from sklearn.model_selection import GridSearchCV, GroupKFold
from sklearn.naive_bayes import CategoricalNB
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import OneHotEncoder
from sklearn.svm import SVC
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils.validation import check_is_fitted

from ttsnet.corpus import Corpus
from ttsnet.hmm_logging import quiet_hmmlearn
from ttsnet.errors import InputError

ORDER = 3  # previously requested instruments in one observation (section V.D)
METHODS = ("hmm", "naive_bayes", "linear_svm", "rbf_svm", "decision_tree", "random_forest")
BASELINES = METHODS[1:]
_MODEL_FILE = "instrument_hmm.json"
_ARRAYS_FILE = "instrument_hmm.npz"
_PREDICTOR_FILE = "next_instrument.json"


# --------------------------------------------------------------------------------- observations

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
    ids = _instrument_ids(instruments)
    rows: list[list[int]] = []
    subjects: list[str] = []
    for (subject, trial), names in sequences.items():
        padded = [0] * ORDER
        for position, name in enumerate(names):
            if name not in ids:
                raise InputError(
                    f"subject {subject!r} trial {trial} request {position}: instrument {name!r} "
                    f"is not in the corpus instrument list {list(instruments)}")
            rows.append(padded[-ORDER:] + [ids[name]])
            padded.append(ids[name])
            subjects.append(str(subject))
    if not rows:
        raise InputError("no instrument requests: next-instrument prediction needs give events "
                         "that name an instrument")
    table = np.asarray(rows, dtype=np.int64)
    return table[:, :ORDER], table[:, ORDER], np.asarray(subjects, dtype=object)


def history_trigram(handed_so_far: Sequence[str], instruments: Sequence[str]) -> np.ndarray:
    """The (1, 3) observation after ``handed_so_far`` (names, oldest first) in the current trial."""
    ids = _instrument_ids(instruments)
    if isinstance(handed_so_far, str):
        raise InputError(f"handed_so_far must be a sequence of instrument names, "
                         f"got the single string {handed_so_far!r}")
    unknown = [name for name in handed_so_far if name not in ids]
    if unknown:
        raise InputError(f"unknown instrument name(s) {unknown}; expected names from "
                         f"{list(instruments)}")
    recent = [0] * ORDER + [ids[name] for name in handed_so_far]
    return np.asarray([recent[-ORDER:]], dtype=np.int64)


def _instrument_ids(instruments: Sequence[str]) -> dict[str, int]:
    names = list(instruments)
    if not names:
        raise InputError("the instrument list is empty")
    if len(set(names)) != len(names):
        raise InputError(f"the instrument list has duplicate names: {names}")
    return {name: index + 1 for index, name in enumerate(names)}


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


def median_mad(values: Sequence[float]) -> tuple[float, float]:
    """Median and median absolute deviation from it (equation 16), unscaled."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise InputError(f"median/MAD needs finite values, got {values.tolist()}")
    median = float(np.median(values))
    return median, float(np.median(np.abs(values - median)))


def _validate_observations(X: Any, y: Any = None, groups: Any = None
                           ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    X = np.asarray(X)
    if X.ndim != 2 or X.shape[0] == 0 or X.shape[1] == 0:
        raise InputError(f"X must be a non-empty 2-D array (observations x symbols), "
                         f"got shape {X.shape}")
    if not np.issubdtype(X.dtype, np.integer):
        if not np.issubdtype(X.dtype, np.number) or not np.all(np.isfinite(X)) \
                or np.any(X != np.round(X)):
            raise InputError("X must hold integer instrument ids (0 = none); found "
                             "non-integer or non-finite values")
    X = X.astype(np.int64)
    if X.min() < 0:
        raise InputError(f"X holds a negative instrument id ({X.min()}); ids are >= 0")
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


# ------------------------------------------------------------------------------ per-class HMMs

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
    """One categorical HMM per instrument; classify a symbol sequence by equations (9)-(10).

    Parameters
    ----------
    n_symbols : int or None
        Size of the symbol alphabet: instruments + 1 (id 0 = none). Set it explicitly (the
        number of corpus instruments + 1) so that a symbol absent from training cannot crash
        scoring; ``None`` takes ``max(X, y) + 1`` from the training data.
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
        Randomly over-sample the training rows so every class has as many as the largest.
    random_state : int or None
        Seed of every random choice (over-sampling, validation subject, initialisations).

    Model selection. For each instrument, one training subject that requested it is held out
    (drawn at random among those that did, provided at least one other subject also did); each
    restart is fitted on the other subjects and scored on that subject's original (not
    over-sampled) rows; the best
    restart's initialisation is then refitted on all of the instrument's rows. When fewer than
    two subjects requested an instrument (or ``groups`` is not given), the restart with the
    highest training log-likelihood is kept. ``selection_[c]`` says which rule was used.

    Attributes
    ----------
    classes_ : ndarray of int, the instrument ids seen in training
    n_symbols_ : int
    hmms_ : list of BatchedCategoricalHMM (hmmlearn CategoricalHMM), one per class
    class_counts_ : ndarray of int, training rows per class (after over-sampling)
    converged_ : ndarray of bool, per class: Baum-Welch stopped on ``tol`` before ``n_iter``
    failed_restarts_ : ndarray of int, per class: restarts discarded for invalid parameters
    selection_ : list of str, per class
    """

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

    def _check_params(self) -> None:
        checks = {
            "n_states": isinstance(self.n_states, (int, np.integer)) and self.n_states >= 1,
            "n_restarts": isinstance(self.n_restarts, (int, np.integer)) and self.n_restarts >= 1,
            "n_iter": isinstance(self.n_iter, (int, np.integer)) and self.n_iter >= 1,
            "tol": np.isfinite(self.tol) and self.tol > 0,
            "pseudocount": np.isfinite(self.pseudocount) and self.pseudocount > 0,
        }
        if self.n_symbols is not None:
            checks["n_symbols"] = (isinstance(self.n_symbols, (int, np.integer))
                                   and self.n_symbols >= 2)
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise InputError(f"InstrumentHMM: invalid {', '.join(bad)} "
                             f"({', '.join(f'{b}={getattr(self, b)!r}' for b in bad)}); "
                             f"counts must be positive integers, tol and pseudocount > 0, "
                             f"n_symbols >= 2")

    def fit(self, X: Any, y: Any, groups: Any = None) -> InstrumentHMM:
        """Fit one HMM per instrument id in ``y`` on its rows of ``X`` (n, L) int symbols.

        ``groups`` (n,) names the subject of each row; it drives the validation split.
        """
        self._check_params()
        X, y, groups = _validate_observations(X, y, groups)
        largest = int(max(X.max(), y.max()))
        n_symbols = largest + 1 if self.n_symbols is None else int(self.n_symbols)
        if largest >= n_symbols:
            raise InputError(f"symbol {largest} is outside the alphabet 0..{n_symbols - 1} "
                             f"(n_symbols={n_symbols})")
        rng = np.random.default_rng(self.random_state)
        rows = random_oversample(y, rng) if self.oversample else np.arange(y.size)
        if groups is None:
            groups = np.zeros(y.size, dtype=np.int64)
        self.n_symbols_ = n_symbols
        self.classes_, self.class_counts_ = np.unique(y[rows], return_counts=True)
        self.hmms_, converged, failed, self.selection_ = [], [], [], []
        with quiet_hmmlearn():
            for c in self.classes_:
                model, ok, n_failed, rule = self._fit_class(X, y == c, groups, rows, n_symbols,
                                                            rng)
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
        X, _, _ = _validate_observations(X)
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
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        meta = {"params": {k: (int(v) if isinstance(v, np.integer) else v)
                           for k, v in self.get_params().items()},
                "classes": self.classes_.tolist(), "class_counts": self.class_counts_.tolist(),
                "n_symbols": self.n_symbols_,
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
        meta = json.loads((directory / _MODEL_FILE).read_text())
        model = cls(**meta["params"])
        with np.load(directory / _ARRAYS_FILE) as arrays:
            start, trans, emit = arrays["startprob"], arrays["transmat"], arrays["emissionprob"]
        n_classes = len(meta["classes"])
        if not (start.shape[0] == trans.shape[0] == emit.shape[0] == n_classes
                and emit.shape[2] == meta["n_symbols"]):
            raise InputError(f"{directory / _ARRAYS_FILE}: arrays do not match "
                             f"{n_classes} classes x {meta['n_symbols']} symbols in {_MODEL_FILE}")
        model.classes_ = np.asarray(meta["classes"], dtype=np.int64)
        model.class_counts_ = np.asarray(meta["class_counts"], dtype=np.int64)
        model.n_symbols_ = int(meta["n_symbols"])
        model.converged_ = np.asarray(meta["converged"], dtype=bool)
        model.failed_restarts_ = np.asarray(meta["failed_restarts"], dtype=np.int64)
        model.selection_ = list(meta["selection"])
        model.hmms_ = []
        for k in range(n_classes):
            hmm = BatchedCategoricalHMM(n_components=start.shape[1], n_features=model.n_symbols_)
            hmm.startprob_, hmm.transmat_, hmm.emissionprob_ = start[k], trans[k], emit[k]
            model.hmms_.append(hmm)
        return model


# ------------------------------------------------------------------------------------ baselines

def make_baseline(name: str, n_symbols: int, random_state: int
                  ) -> tuple[BaseEstimator, dict[str, list[Any]]]:
    """A fresh baseline on the trigram and its log-linear parameter grid, by name.

    Naive Bayes sees the ids as categories; the others see them one-hot encoded (an id is a
    name, not a quantity), over the full alphabet of ``n_symbols`` ids.
    """
    def one_hot(estimator: BaseEstimator) -> BaseEstimator:
        encoder = OneHotEncoder(categories=[list(range(n_symbols))] * ORDER, dtype=np.float64)
        return make_pipeline(encoder, estimator)

    if name == "naive_bayes":
        return CategoricalNB(min_categories=n_symbols), {"alpha": list(np.logspace(-3, 1, 5))}
    if name == "linear_svm":
        return one_hot(SVC(kernel="linear")), {"svc__C": list(np.logspace(-3, 2, 6))}
    if name == "rbf_svm":
        return one_hot(SVC(kernel="rbf")), {"svc__C": list(np.logspace(-1, 3, 5)),
                                             "svc__gamma": list(np.logspace(-2, 1, 4))}
    if name == "decision_tree":
        return one_hot(DecisionTreeClassifier(random_state=random_state)), {
            "decisiontreeclassifier__max_depth": [2, 4, 8, 16, 32],
            "decisiontreeclassifier__min_samples_leaf": [1, 2, 4, 8]}
    if name == "random_forest":
        return one_hot(RandomForestClassifier(n_estimators=100, random_state=random_state)), {
            "randomforestclassifier__max_depth": [4, 8, 16, 32]}
    raise InputError(f"unknown baseline {name!r}; expected one of {', '.join(BASELINES)}")


def _inner_groups(groups: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Inner-CV groups: the subject when the training split has two or more, else the original
    row (so over-sampled repeats of a row never sit on both sides of an inner split)."""
    return groups[rows] if np.unique(groups).size >= 2 else rows


def fit_baseline(name: str, X: np.ndarray, y: np.ndarray, groups: np.ndarray, n_symbols: int,
                 random_state: int, oversample: bool = True) -> BaseEstimator:
    """Grid-search a baseline on the training split only (group-aware inner CV, weighted F1)."""
    X, y, groups = _validate_observations(X, y, groups)
    if groups is None or np.unique(y).size < 2:
        raise InputError(f"{name}: needs subject groups and at least two instruments in the "
                         f"training split, got instruments {np.unique(y).tolist()}")
    rng = np.random.default_rng(random_state)
    rows = random_oversample(y, rng) if oversample else np.arange(y.size)
    estimator, grid = make_baseline(name, n_symbols, random_state)
    inner = _inner_groups(groups, rows)
    search = GridSearchCV(estimator, grid, scoring="f1_weighted",
                          cv=GroupKFold(min(5, np.unique(inner).size)))
    return search.fit(X[rows], y[rows], groups=inner)


# ----------------------------------------------------------------------------------- evaluation

def evaluate_next_instrument(corpus: Corpus, methods: Sequence[str] = METHODS, seed: int = 0,
                             n_jobs: int = 1, hmm_params: Mapping[str, Any] | None = None
                             ) -> dict[str, Any]:
    """Leave-one-subject-out weighted F1 of each method on the corpus's instrument requests.

    Returns ``{"methods": {name: {"median", "mad", "folds": [{"subject", "f1"}]}}, "corpus":
    {...}, "hmm_convergence": {...}, "cpu_s": s, "runtime_s": s}`` (``cpu_s``: CPU time of
    all folds summed, which does not depend on other load on the machine; ``runtime_s``: wall).
    Folds and methods run through joblib with ``n_jobs`` workers; each (method, fold) draws its
    seed from ``seed`` alone, so the result does not depend on ``n_jobs``. ``hmm_params``
    override :class:`InstrumentHMM` defaults.
    """
    started = time.perf_counter()
    methods = list(methods)
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise InputError(f"unknown method(s) {unknown}; expected some of {', '.join(METHODS)}")
    if len(set(methods)) != len(methods):
        raise InputError(f"methods listed twice: {methods}")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, (int, np.integer)) \
            or (n_jobs < 1 and n_jobs != -1):
        raise InputError(f"n_jobs must be a positive integer or -1 (every core), got {n_jobs!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    tunable = set(InstrumentHMM().get_params()) - {"n_symbols", "random_state"}
    if set(hmm_params or {}) - tunable:
        raise InputError(f"unknown hmm_params {sorted(set(hmm_params) - tunable)}; expected "
                         f"some of {sorted(tunable)}")
    sequences = corpus.instrument_sequences()
    X, y, groups = trigram_dataset(sequences, corpus.instruments)
    requested = np.unique(y)
    if requested.size < 2:
        name = corpus.instruments[requested[0] - 1]
        raise InputError(f"every request is for {name!r}: next-instrument prediction needs at "
                         f"least two distinct requested instruments")
    subjects = sorted(set(groups))
    if len(subjects) < 2:
        raise InputError(f"leave-one-subject-out needs at least two subjects with instrument "
                         f"requests; found {subjects}")
    for subject in subjects:
        if np.unique(y[groups != subject]).size < 2:
            raise InputError(f"without subject {subject!r} every request is for one "
                             f"instrument: that fold cannot train a classifier")
    n_symbols = len(corpus.instruments) + 1
    tasks = [(m, f) for m in methods for f in range(len(subjects))]
    results = Parallel(n_jobs=n_jobs)(
        delayed(_run_fold)(method, subjects[fold], X, y, groups, n_symbols,
                           int(np.random.SeedSequence([seed, METHODS.index(method), fold])
                               .generate_state(1)[0]), dict(hmm_params or {}))
        for method, fold in tasks)
    report: dict[str, Any] = {"methods": {}}
    for method in methods:
        folds = [{"subject": subject, "f1": f1}
                 for (m, _), (subject, f1, _, _) in zip(tasks, results) if m == method]
        median, mad = median_mad([fold["f1"] for fold in folds])
        report["methods"][method] = {"median": median, "mad": mad, "folds": folds}
    report["corpus"] = {"subjects": len(subjects),
                        "trials": sum(1 for names in sequences.values() if names),
                        "requests": int(y.size), "instruments": list(corpus.instruments)}
    if "hmm" in methods:
        converged = [ok for _, _, per_class, _ in results for ok in per_class]  # HMM folds only
        report["hmm_convergence"] = {"fits": len(converged),
                                     "not_converged": converged.count(False)}
    report["cpu_s"] = float(sum(result[3] for result in results))
    report["runtime_s"] = time.perf_counter() - started
    return report


def _run_fold(method: str, subject: str, X: np.ndarray, y: np.ndarray, groups: np.ndarray,
              n_symbols: int, seed: int, hmm_params: dict[str, Any]
              ) -> tuple[str, float, list[bool], float]:
    started = time.process_time()
    train, test = groups != subject, groups == subject
    if method == "hmm":
        model = InstrumentHMM(n_symbols=n_symbols, random_state=seed, **hmm_params)
        model.fit(X[train], y[train], groups[train])
        converged = model.converged_.tolist()
    else:
        model = fit_baseline(method, X[train], y[train], groups[train], n_symbols, seed)
        converged = []
    f1 = f1_score(y[test], model.predict(X[test]), average="weighted", zero_division=0.0)
    return subject, float(f1), converged, time.process_time() - started


# ------------------------------------------------------------------------------- online use

class NextInstrumentPredictor:
    """Which instrument the surgeon will ask for next, given those handed so far in the trial.

    Wraps a fitted :class:`InstrumentHMM` whose ids index ``instruments`` (id = index + 1).
    Instruments the model never saw requested get probability 0.
    """

    def __init__(self, model: InstrumentHMM, instruments: Sequence[str]):
        check_is_fitted(model, "hmms_")
        self.instruments = list(instruments)
        _instrument_ids(self.instruments)
        if model.n_symbols_ != len(self.instruments) + 1:
            raise InputError(f"the model has {model.n_symbols_} symbols but "
                             f"{len(self.instruments)} instruments + none make "
                             f"{len(self.instruments) + 1}")
        self.model = model

    @classmethod
    def from_corpus(cls, corpus: Corpus, random_state: int | None = 0, **hmm_params: Any
            ) -> NextInstrumentPredictor:
        """Fit the HMMs on every instrument request of ``corpus``."""
        X, y, groups = trigram_dataset(corpus.instrument_sequences(), corpus.instruments)
        model = InstrumentHMM(n_symbols=len(corpus.instruments) + 1, random_state=random_state,
                              **hmm_params).fit(X, y, groups)
        return cls(model, corpus.instruments)

    def probability_vector(self, handed_so_far: Sequence[str]) -> np.ndarray:
        """(len(instruments),) probabilities in corpus order; sums to 1."""
        proba = self.model.predict_proba(history_trigram(handed_so_far, self.instruments))[0]
        vector = np.zeros(len(self.instruments))
        vector[self.model.classes_ - 1] = proba
        return vector

    def probabilities(self, handed_so_far: Sequence[str]) -> dict[str, float]:
        """Instrument name -> probability of being requested next (equation 10)."""
        return dict(zip(self.instruments, self.probability_vector(handed_so_far).tolist()))

    def most_likely(self, handed_so_far: Sequence[str]) -> str:
        """The name of the most probable next instrument (equation 9)."""
        return self.instruments[int(np.argmax(self.probability_vector(handed_so_far)))]

    def save(self, directory: str | Path) -> Path:
        """Write the model and the instrument list to ``directory``."""
        directory = self.model.save(directory)
        (directory / _PREDICTOR_FILE).write_text(json.dumps({"instruments": self.instruments}))
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> NextInstrumentPredictor:
        """Read a predictor written by :meth:`save`."""
        path = Path(directory) / _PREDICTOR_FILE
        if not path.is_file():
            raise InputError(f"{path}: missing; not a saved NextInstrumentPredictor")
        return cls(InstrumentHMM.load(directory), json.loads(path.read_text())["instruments"])
