"""HMM baseline for early turn-taking prediction (paper section VI.C.3, eq. (12)).

One Gaussian HMM per class (keep, give), ``n_states`` = 5 hidden states, fully connected
(every transition allowed), trained with Baum-Welch on the full training events of its class.
An event prefix O_{1:k}, k = ceil(tau L), is given the class whose model explains it best:

    c* = argmax_c log P(O_{1:k} | lambda_c)                                          (12)

Observations: all M channels of the preprocessed event (each frame is one M-dimensional
observation), as the paper's HMM baseline used the multimodal features; no feature selection,
so the baseline shares nothing with TTSNet. (PCA-whitened projections onto 5, 10 or 20
components were tried on two folds of the synthetic corpus and were not better.) Covariances are diagonal: with 50 channels and a
few thousand frames per class a full covariance (1275 parameters a state) is poorly conditioned,
and diagonal fits are fast. Baum-Welch is hmmlearn's, with a numba E-step
(:class:`FlooredGaussianHMM`); prefixes are scored by hmmlearn in log space, so a test frame far
from every state gives a very low, finite likelihood rather than an underflow.

Restarts and model choice: ``n_restarts`` = 5 random initialisations a class (random
Dirichlet start and transition probabilities, means at random training frames).
The training subjects are split once (a ``validation_fraction`` of the subjects, or of the
events when no subject ids are given); every restart is fitted on the rest and the restart with
the highest log-likelihood of its class's validation events is kept, as fitted.

Guards against hmmlearn's failure modes:
- degenerate covariances: diagonal covariances floored at ``min_covar`` after every M-step
  (:class:`FlooredGaussianHMM`; a constant channel gets variance ``min_covar``, not ~0);
- NaN or all-zero start probabilities or transition rows (a state no frame visited) are
  replaced by uniform ones; a restart whose parameters or validation score are still not
  finite, or that hmmlearn refuses, is discarded; if every restart of a class is discarded
  the fit raises ValueError;
- non-convergence: hmmlearn's ``monitor_.converged`` also reports True when EM merely ran out
  of iterations, so convergence is judged here from the monitor's history: the last EM step
  gained less than ``tol`` nats a training frame. Per class, ``convergence_`` records whether
  the kept restart converged, its iterations, its validation score and how many restarts were
  discarded; a :class:`HMMConvergenceWarning` is emitted for a class that did not converge.
"""

from __future__ import annotations

import warnings
from numbers import Integral, Real
from typing import Sequence

import numpy as np
from hmmlearn.hmm import GaussianHMM
from numba import njit
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.model_selection import GroupShuffleSplit, ShuffleSplit
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted

from ttsnet.baselines.inputs import check_events, observed_prefixes
from ttsnet.sklearn_api import encode_labels, event_list_tags, give_labels, positive_score
from ttsnet.hmm_logging import quiet_hmmlearn
from ttsnet.report import jsonable
from ttsnet.errors import InputError


class HMMConvergenceWarning(UserWarning):
    """Baum-Welch stopped at ``n_iter`` before the log-likelihood gain fell below ``tol``."""


@njit(cache=True)
def diag_gaussian_estep(X, bounds, startprob, transmat, means, variances):
    """One Baum-Welch E-step of a diagonal-covariance Gaussian HMM over many sequences.

    ``X`` (n frames x d), sequence s = ``X[bounds[s]:bounds[s + 1]]``. Forward-backward is
    scaled, and each frame's emission likelihoods are divided by their largest (added back in
    log space), so a frame far from every state cannot underflow to zero. Returns
    ``(log P(X), start, trans, post, obs, obs2)``: the sufficient statistics hmmlearn's M-step
    reads (expected first states, transition counts, state occupancies, and posterior-weighted
    sums of x and x^2); log P is -inf if a sequence had probability zero."""
    n, d = X.shape
    k = startprob.shape[0]
    log_norm = np.empty(k)
    for s in range(k):
        log_norm[s] = -0.5 * (d * np.log(2.0 * np.pi) + np.sum(np.log(variances[s])))
    start = np.zeros(k)
    trans = np.zeros((k, k))
    post = np.zeros(k)
    obs = np.zeros((k, d))
    obs2 = np.zeros((k, d))
    log_prob = 0.0
    for q in range(bounds.shape[0] - 1):
        lo, hi = bounds[q], bounds[q + 1]
        length = hi - lo
        b = np.empty((length, k))
        for t in range(length):
            best = -np.inf
            for s in range(k):
                acc = 0.0
                for j in range(d):
                    diff = X[lo + t, j] - means[s, j]
                    acc += diff * diff / variances[s, j]
                b[t, s] = log_norm[s] - 0.5 * acc
                best = max(best, b[t, s])
            for s in range(k):
                b[t, s] = np.exp(b[t, s] - best)
            log_prob += best
        alpha = np.empty((length, k))
        scale = np.empty(length)
        for t in range(length):
            total = 0.0
            for s in range(k):
                if t == 0:
                    a = startprob[s]
                else:
                    a = 0.0
                    for r in range(k):
                        a += alpha[t - 1, r] * transmat[r, s]
                alpha[t, s] = a * b[t, s]
                total += alpha[t, s]
            if not total > 0.0:
                return -np.inf, start, trans, post, obs, obs2
            scale[t] = total
            alpha[t] /= total
            log_prob += np.log(total)
        beta = np.ones((length, k))
        for t in range(length - 2, -1, -1):
            for r in range(k):
                acc = 0.0
                for s in range(k):
                    acc += transmat[r, s] * b[t + 1, s] * beta[t + 1, s]
                beta[t, r] = acc / scale[t + 1]
        for t in range(length):
            norm = 0.0
            for s in range(k):
                norm += alpha[t, s] * beta[t, s]
            for s in range(k):
                g = alpha[t, s] * beta[t, s] / norm
                if t == 0:
                    start[s] += g
                post[s] += g
                for j in range(d):
                    x = X[lo + t, j]
                    obs[s, j] += g * x
                    obs2[s, j] += g * x * x
            if t + 1 < length:
                for r in range(k):
                    for s in range(k):
                        trans[r, s] += (alpha[t, r] * transmat[r, s] * b[t + 1, s] * beta[t + 1, s]
                                        / scale[t + 1])
    return log_prob, start, trans, post, obs, obs2


class FlooredGaussianHMM(GaussianHMM):
    """hmmlearn's diagonal GaussianHMM with two changes to its EM:

    - every variance is kept >= ``min_covar`` after each M-step (hmmlearn applies ``min_covar``
      only at initialisation; its M-step lets the variance of a constant channel collapse
      towards ``covars_prior / n_frames``);
    - the E-step is :func:`diag_gaussian_estep` (numba, all sequences in one call, emission
      likelihoods rescaled per frame) instead of hmmlearn's per-sequence Python loop, which
      costs ~0.1 ms a sequence and underflows for a frame far from every state. It yields the
      same sufficient statistics (tested), and hmmlearn's M-step, checks and scoring are kept.
    """

    def _do_estep(self, X, lengths):
        if self.covariance_type != "diag":
            return super()._do_estep(X, lengths)
        bounds = np.zeros(len(lengths) + 1, np.int64)
        bounds[1:] = np.cumsum(lengths)
        log_prob, start, trans, post, obs, obs2 = diag_gaussian_estep(
            np.ascontiguousarray(X, np.float64), bounds, self.startprob_, self.transmat_,
            self.means_, self._covars_)
        stats = self._initialize_sufficient_statistics()
        stats["nobs"] = len(lengths)
        stats["start"], stats["trans"] = start, trans
        stats["post"], stats["obs"], stats["obs**2"] = post, obs, obs2
        return stats, log_prob

    def _do_mstep(self, stats):
        super()._do_mstep(stats)
        if "c" in self.params:
            self._covars_ = np.maximum(self._covars_, self.min_covar)


class HMMTurnClassifier(ClassifierMixin, BaseEstimator):
    """Per-class Gaussian HMMs; predicts the class of larger prefix log-likelihood (eq. (12)).

    Parameters (paper section VI.C.3 where it states them):
        n_states: hidden states per class model (5).
        n_restarts: random initialisations per class, best on validation kept (5).
        n_iter: maximum Baum-Welch iterations per restart.
        tol: convergence threshold, log-likelihood gain in nats per training frame.
        min_covar: floor of every diagonal variance (channels are z-scored, so 1e-3 is small).
        validation_fraction: share of training subjects (or events) held out to pick a restart.
        random_state: seed of every random choice.
    """

    _parameter_constraints: dict = {
        "n_states": [Interval(Integral, 1, None, closed="left")],
        "n_restarts": [Interval(Integral, 1, None, closed="left")],
        "n_iter": [Interval(Integral, 1, None, closed="left")],
        "tol": [Interval(Real, 0, None, closed="left")],
        "min_covar": [Interval(Real, 0, None, closed="neither")],
        "validation_fraction": [Interval(Real, 0, 1, closed="neither")],
        "random_state": [Interval(Integral, 0, None, closed="left")],
    }

    def __init__(self, n_states: int = 5, n_restarts: int = 5, n_iter: int = 50, tol: float = 1e-3,
                 min_covar: float = 1e-3, validation_fraction: float = 0.2, random_state: int = 0):
        self.n_states = n_states
        self.n_restarts = n_restarts
        self.n_iter = n_iter
        self.tol = tol
        self.min_covar = min_covar
        self.validation_fraction = validation_fraction
        self.random_state = random_state

    def __sklearn_tags__(self):
        return event_list_tags(super().__sklearn_tags__())

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: Sequence[np.ndarray], y, groups=None) -> "HMMTurnClassifier":
        """Fit one HMM per class on full events. ``groups``: subject id of each event, so that
        the validation split holds out whole subjects."""
        X = check_events(X, None)
        self.classes_, y = encode_labels(y, len(X))
        self.n_features_in_ = X[0].shape[1]
        train, valid = self._split(len(X), groups)
        rng = np.random.default_rng(self.random_state)
        self.models_, self.convergence_ = [], []
        for c in range(2):
            fit_events = [X[i] for i in train if y[i] == c]
            valid_events = [X[i] for i in valid if y[i] == c]
            if not fit_events or not valid_events:
                # the split left this class on one side only: fit and judge on all its events
                fit_events = valid_events = [x for x, label in zip(X, y) if label == c]
            label = _plain(give_labels(self.classes_, c == 1))
            model, report = self._best_restart(fit_events, valid_events, rng, label)
            self.models_.append(model)
            self.convergence_.append(report)
        return self

    def fit_report(self) -> dict:
        """Convergence of each class's kept HMM, for the evaluation's results."""
        check_is_fitted(self, "models_")
        return {"convergence": [jsonable(r) for r in self.convergence_]}

    def log_likelihoods(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """(n_events x 2) log P(O_{1:k} | lambda_c) of the first ``tau`` of each event."""
        check_is_fitted(self, "models_")
        X = observed_prefixes(check_events(X, self.n_features_in_), tau)
        return np.array([[model.score(x) for model in self.models_] for x in X])

    def predict(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """Class of the larger prefix log-likelihood, eq. (12); a tie goes to keep."""
        ll = self.log_likelihoods(X, tau)
        return give_labels(self.classes_, ll[:, 1] > ll[:, 0])

    def decision_function(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """Score of ``classes_[1]`` from the first ``tau`` of each event: the give score of
        :meth:`scores_at`, negated when ``classes_[1]`` is keep (labels "give" / "keep")."""
        score = self.scores_at(X, tau)  # checks the fit first
        return positive_score(self.classes_, score)

    def predict_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray:
        """The evaluation protocol's entry point: :meth:`predict` on the first ``tau``."""
        return self.predict(events, tau)

    def scores_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray:
        """Give score for the ROC AUC: log P(prefix | give) - log P(prefix | keep)."""
        ll = self.log_likelihoods(events, tau)
        return ll[:, 1] - ll[:, 0]

    # ------------------------------------------------------------------ fitting
    def _split(self, n: int, groups) -> tuple[np.ndarray, np.ndarray]:
        index = np.arange(n)
        if groups is not None:
            groups = np.asarray(groups)
            if groups.shape != (n,):
                raise InputError(f"groups must hold one subject id per event ({n}), got shape {groups.shape}")
            if np.unique(groups).size >= 2:
                splitter = GroupShuffleSplit(1, test_size=self.validation_fraction,
                                             random_state=self.random_state)
                return next(splitter.split(index, groups=groups))
        if n < 4:  # too few events to hold any out: pick the restart on the training events
            return index, index
        splitter = ShuffleSplit(1, test_size=self.validation_fraction, random_state=self.random_state)
        return next(splitter.split(index))

    def _best_restart(self, fit_events, valid_events, rng, label):
        frames = np.concatenate(fit_events)
        if frames.shape[0] < self.n_states:
            raise InputError(f"class {label!r}: {frames.shape[0]} training frames cannot fit "
                             f"{self.n_states} HMM states")
        lengths = [x.shape[0] for x in fit_events]
        valid_frames = np.concatenate(valid_events)
        valid_lengths = [x.shape[0] for x in valid_events]
        best, best_score, scores = None, -np.inf, []
        for _ in range(self.n_restarts):
            model = self._restart(rng, frames, tol=self.tol * frames.shape[0])
            try:
                with warnings.catch_warnings(), quiet_hmmlearn():
                    warnings.simplefilter("ignore")  # EM chatter; the outcome is checked below
                    model.fit(frames, lengths)
                _repair_probabilities(model)
                score = model.score(valid_frames, valid_lengths) if _finite(model) else np.nan
            except ValueError:  # hmmlearn refuses degenerate parameters (e.g. non-positive covars)
                score = np.nan
            scores.append(float(score) if np.isfinite(score) else None)
            if np.isfinite(score) and score > best_score:
                best, best_score = model, score
        if best is None:
            raise InputError(f"class {label!r}: all {self.n_restarts} HMM restarts gave non-finite "
                             "parameters or likelihoods (degenerate training data?)")
        history = list(best.monitor_.history)
        converged = len(history) >= 2 and history[-1] - history[-2] < self.tol * frames.shape[0]
        if not converged:
            warnings.warn(f"class {label!r}: Baum-Welch did not converge in {self.n_iter} iterations",
                          HMMConvergenceWarning, stacklevel=3)
        report = {"class": label, "converged": bool(converged), "n_iter": int(best.monitor_.iter),
                  "validation_log_likelihood": float(best_score), "validation_scores": scores,
                  "restarts_failed": scores.count(None)}
        return best, report

    def _restart(self, rng: np.random.Generator, frames: np.ndarray, tol: float) -> FlooredGaussianHMM:
        k = self.n_states
        # A random start: Dirichlet start and transition probabilities (every entry positive, so
        # fully connected), means at k distinct random training frames, every state with the
        # class's per-channel variance. (hmmlearn's default k-means start is deterministic up to
        # its seed and costs more than the EM itself on these sizes.)
        model = FlooredGaussianHMM(n_components=k, covariance_type="diag", min_covar=self.min_covar,
                                   n_iter=self.n_iter, tol=tol, init_params="", params="stmc",
                                   implementation="log")
        model.startprob_ = rng.dirichlet(np.ones(k))
        model.transmat_ = rng.dirichlet(np.ones(k), size=k)
        model.means_ = frames[rng.choice(frames.shape[0], size=k, replace=False)]
        model.covars_ = np.tile(frames.var(axis=0) + self.min_covar, (k, 1))
        return model


def _repair_probabilities(model: GaussianHMM) -> None:
    """Uniform start probabilities / transition rows where EM left NaN or an all-zero row."""
    k = model.n_components
    start = model.startprob_
    if not np.all(np.isfinite(start)) or start.sum() <= 0:
        model.startprob_ = np.full(k, 1.0 / k)
    trans = model.transmat_.copy()
    bad = ~np.all(np.isfinite(trans), axis=1) | (trans.sum(axis=1) <= 0)
    if bad.any():
        trans[bad] = 1.0 / k
        model.transmat_ = trans


def _finite(model: GaussianHMM) -> bool:
    variances = np.diagonal(model.covars_, axis1=1, axis2=2)
    return bool(np.all(np.isfinite(model.means_)) and np.all(np.isfinite(variances))
                and np.all(variances > 0))


def _plain(label):
    return label.item() if isinstance(label, np.generic) else label


def hmm_method(context) -> HMMTurnClassifier:
    """Factory for :data:`ttsnet.evaluate.METHODS`: fit on the fold's training events, with the
    validation split holding out whole training subjects."""
    data = context.data
    return HMMTurnClassifier(random_state=context.config.seed).fit(
        data.train_events, data.train_labels, groups=data.train_subjects)

