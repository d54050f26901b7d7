"""Leave-one-subject-out evaluation of early turn-taking prediction (paper section VI.C).

Every subject is held out in turn. Within a fold, preprocessing statistics, feature selection,
STDP training and classifier grid searches see the training subjects only. Each method is
trained on full events and scored by the F1 of the give class on the first ``tau`` of every
held-out event, for each ``tau``; the AUC of the F1(tau) curve (eq. (11)) summarises a method.

Methods are registered in :data:`METHODS` by name; a method is a factory taking the fold's
:class:`FoldContext` and returning an object with ``predict_at(events, tau) -> labels`` and,
optionally, ``fit_report() -> dict`` (JSON-able), stored with the fold's results.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Protocol, Sequence

import numpy as np
from sklearn.metrics import f1_score

from ttsnet.baselines.hmm import hmm_method
from ttsnet.baselines.ishii import ishii_method
from ttsnet.baselines.snn_png import snn_png_method
from ttsnet.corpus import Corpus
from ttsnet.encoding import prefix_length
from ttsnet.model import TTSNetClassifier
from ttsnet.preprocess import make_preprocessor
from ttsnet.errors import ConfigError, InputError

DEFAULT_TAUS = tuple(round(0.1 * k, 1) for k in range(1, 11))  # section VI.C: 10 % ... 100 %


@dataclass(frozen=True)
class EvalConfig:
    """What one evaluation run does. Defaults are the paper's protocol (section VI.C)."""

    methods: tuple[str, ...] = ("ttsnet",)
    taus: tuple[float, ...] = DEFAULT_TAUS
    seed: int = 0
    n_features: int = 10  # m = 10 selected features, one network each (section VI.B)
    n_bins: int = 10  # NHNF bins B
    classifier: str = "svm"
    kernels: tuple[str, str] = ("RS", "FS")
    n_presentations: int = 3600  # 3600 x 250 ms of STDP per network (section V.B.1)
    max_folds: int | None = None  # None: every subject is held out once
    quick: bool = False

    @classmethod
    def quick_config(cls, **overrides) -> "EvalConfig":
        """The ``--quick`` protocol: 3 folds, 150 STDP presentations a network, 6 networks."""
        values = dict(n_presentations=150, max_folds=3, n_features=6, quick=True)
        values.update(overrides)
        return cls(**values)

    def __post_init__(self):
        if not self.methods:
            raise ConfigError("methods: at least one method is needed")
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown:
            raise ConfigError(f"methods: unknown {unknown}; known: {sorted(METHODS)}")
        if not self.taus:
            raise ConfigError("taus: at least one tau is needed")
        for tau in self.taus:
            prefix_length(1, tau)
        if self.max_folds is not None and self.max_folds < 1:
            raise ConfigError(f"max_folds must be >= 1 or None, got {self.max_folds}")


@dataclass
class FoldData:
    """Preprocessed events of one fold, split by subject."""

    held_out: str
    train_events: list[np.ndarray]
    train_labels: np.ndarray
    train_subjects: np.ndarray
    test_events: list[np.ndarray]
    test_labels: np.ndarray


@dataclass
class FoldContext:
    """What a method may use in one fold; models shared between methods are fitted once."""

    data: FoldData
    config: EvalConfig
    _cache: dict = field(default_factory=dict)

    def ttsnet(self) -> TTSNetClassifier:
        """The fold's TTSNet (its SNN group is shared by every method that asks)."""
        if "ttsnet" not in self._cache:
            c = self.config
            model = TTSNetClassifier(n_features=c.n_features, n_bins=c.n_bins, classifier=c.classifier,
                                     kernels=c.kernels, n_presentations=c.n_presentations,
                                     random_state=c.seed)
            self._cache["ttsnet"] = model.fit(self.data.train_events, self.data.train_labels)
        return self._cache["ttsnet"]


class Method(Protocol):
    def predict_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray: ...


class _TTSNetMethod:
    def __init__(self, context: FoldContext, mode: str):
        self.model = context.ttsnet()
        self.mode = mode

    def predict_at(self, events, tau):
        return self.model.predict(events, tau=tau, mode=self.mode)


METHODS: dict[str, Callable[[FoldContext], Method]] = {
    "ttsnet": lambda ctx: _TTSNetMethod(ctx, "continue"),
    "ttsnet-prefix": lambda ctx: _TTSNetMethod(ctx, "prefix"),
    "hmm": hmm_method,  # baselines, section VI.C.3
    "ishii": ishii_method,
    "snn-png": snn_png_method,
}


def register_method(name: str, factory: Callable[[FoldContext], Method]) -> None:
    """Make a method available to :func:`evaluate` and ``ttsnet eval --methods``."""
    METHODS[name] = factory


def auc(taus: Sequence[float], f1: Sequence[float]) -> float:
    """Area under the F1(tau) curve by the trapezoid rule, divided by the tau range (eq. (11)),
    so a method with F1 = 1 everywhere scores 1. With a single tau it is that F1."""
    taus, f1 = np.asarray(taus, float), np.asarray(f1, float)
    if taus.size == 1:
        return float(f1[0])
    order = np.argsort(taus)
    taus, f1 = taus[order], f1[order]
    return float(np.sum((f1[1:] + f1[:-1]) * np.diff(taus)) / 2.0 / (taus[-1] - taus[0]))


def fold_data(corpus: Corpus, held_out: str) -> FoldData:
    """Preprocess with training-subject statistics and cut the events of one fold."""
    keys = sorted(corpus.recordings)
    pipeline = make_preprocessor().fit([corpus.recordings[k].signals for k in keys if k[0] != held_out])
    recordings = {k: pipeline.transform(corpus.recordings[k].signals) for k in keys}
    train, test = ([], [], []), ([], [])
    for event in corpus.events:
        segment = recordings[(event.subject, event.trial)][event.start:event.end]
        label = 1 if event.label == "give" else 0
        if event.subject == held_out:
            test[0].append(segment)
            test[1].append(label)
        else:
            train[0].append(segment)
            train[1].append(label)
            train[2].append(event.subject)
    return FoldData(held_out, train[0], np.array(train[1]), np.array(train[2]), test[0], np.array(test[1]))


def run_fold(corpus: Corpus, held_out: str, config: EvalConfig) -> dict[str, dict]:
    """Per method, for one held-out subject: ``{"f1": {tau: F1 of give}}``, plus ``"fit"``, the
    method's own report of its training (e.g. HMM convergence), when it gives one."""
    context = FoldContext(fold_data(corpus, held_out), config)
    scores = {}
    for name in config.methods:
        method = METHODS[name](context)
        scores[name] = {"f1": {
            f"{tau:.1f}": float(f1_score(context.data.test_labels,
                                         method.predict_at(context.data.test_events, tau),
                                         pos_label=1, zero_division=0))
            for tau in config.taus}}
        if callable(getattr(method, "fit_report", None)):
            scores[name]["fit"] = method.fit_report()
    return scores


def check_corpus_for_evaluation(corpus: Corpus) -> None:
    """Raise ValueError unless the corpus can be evaluated leave-one-subject-out."""
    if not corpus.recordings:
        raise InputError("corpus has no signals (signals.csv): turn-taking evaluation needs them")
    if len(corpus.subjects) < 2:
        raise InputError(f"leave-one-subject-out needs at least two subjects, corpus has {corpus.subjects}")
    labels = {e.label for e in corpus.events}
    if labels != {"give", "keep"}:
        raise InputError(f"corpus events must include both give and keep, found {sorted(labels)}")


def evaluate(corpus: Corpus, config: EvalConfig = EvalConfig(), n_jobs: int = 1,
             backend: str = "loky", scheduler: str | None = None, progress: bool = False) -> dict:
    """Run the protocol; returns the ``results.json`` dictionary (see ``ttsnet eval``)."""
    from ttsnet.loso import run_folds  # joblib / dask plumbing stays out of the science

    check_corpus_for_evaluation(corpus)
    start = time.perf_counter()
    subjects = corpus.subjects[: config.max_folds] if config.max_folds else corpus.subjects
    fold_scores = run_folds(run_fold, corpus, subjects, config, n_jobs=n_jobs, backend=backend,
                            scheduler=scheduler, progress=progress)
    methods = {}
    for name in config.methods:
        folds = [{"subject": s, **scores[name]} for s, scores in zip(subjects, fold_scores)]
        methods[name] = summarise(folds, config.taus)
    n_give = sum(e.label == "give" for e in corpus.events)
    return {
        "corpus": {"subjects": len(corpus.subjects), "recordings": len(corpus.recordings),
                   "channels": len(corpus.channels), "events": len(corpus.events),
                   "give": n_give, "keep": len(corpus.events) - n_give},
        "config": {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(config).items()},
        "methods": methods,
        "runtime_s": round(time.perf_counter() - start, 3),
    }


def summarise(folds: list[dict], taus: Sequence[float]) -> dict:
    """Mean over folds per tau, its AUC, and median with MAD (the per-fold spread)."""
    keys = [f"{tau:.1f}" for tau in taus]
    table = np.array([[fold["f1"][k] for k in keys] for fold in folds])
    mean = table.mean(axis=0)
    median = np.median(table, axis=0)
    mad = np.median(np.abs(table - median), axis=0)
    return {
        "f1": dict(zip(keys, map(float, mean))),
        "auc": auc(taus, mean),
        "f1_median": dict(zip(keys, map(float, median))),
        "f1_mad": dict(zip(keys, map(float, mad))),
        "folds": folds,
    }
