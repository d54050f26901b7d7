"""Nested leave-one-subject-out evaluation of early turn-taking prediction (paper section VI.C,
issue 11).

Every subject is held out in turn. Within a fold, preprocessing statistics, feature selection,
STDP training, head parameters and decision thresholds see the training subjects only; every
choice a method makes is made on inner folds of the training subjects (``GroupKFold`` by
subject). Each method is scored on the first ``tau`` of every held-out event, for each ``tau``:
the F1 of the give class, the ROC AUC of its give score and the fraction of events it predicts
give (``give_rate``); the AUC of the F1(tau) curve (eq. (11)) summarises a method.

Events reach the methods preprocessed (causal fill, EWMA, z-score with the training subjects'
statistics, applied to the whole recording) and cut from the stream; TTSNet-family methods
(``ttsnet``, ``no-snn``, ``snn-png``) get each event with :data:`ttsnet.filters.LEAD_FRAMES`
frames of the stream before it (``*_context``), which their causal filters read as history; the
first frame of the recording is repeated where the recording starts later than that.

Methods are registered in :data:`METHODS` by name; a method is a factory taking the fold's
:class:`FoldContext` and returning an object with ``predict_at(events, tau) -> labels`` and,
optionally, ``scores_at(events, tau) -> give scores`` (for the ROC AUC) and
``fit_report() -> dict`` (JSON-able), stored with the fold's results.

``EvalConfig.paper_config()`` (``ttsnet eval --config paper``) is this project's earlier reading
of the paper (:data:`ttsnet.model.PAPER_PARAMS`: full-event training, Platt + argmax, centred
filters, RS+FS, ...), for comparison.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, Protocol, Sequence

import numpy as np
from sklearn.metrics import f1_score, roc_auc_score

from ttsnet.baselines.hmm import hmm_method
from ttsnet.baselines.ishii import ishii_method
from ttsnet.baselines.rf_stats import rf_stats_method
from ttsnet.baselines.snn_png import snn_png_method
from ttsnet.checks import is_int, is_real
from ttsnet.corpus import Corpus
from ttsnet.encoding import prefix_length
from ttsnet.filters import LEAD_FRAMES
from ttsnet.heads import FUSIONS, HEADS, tau_heads_problem
from ttsnet.snn import STDP_RULES
from ttsnet.model import PAPER_PARAMS, TTSNetClassifier, candidate_counts
from ttsnet.preprocess import EmptyChannelWarning, make_preprocessor
from ttsnet.errors import ConfigError, InputError

DEFAULT_TAUS = tuple(round(0.1 * k, 1) for k in range(1, 11))  # section VI.C: 10 % ... 100 %
READINGS = ("issue11", "paper")
# The stimulus current of the default reading. With the paper's I = 20 for 1 ms (section IV.B)
# only 13-18 % of the stimulations make their neuron spike within 5 ms (one frame), so the
# network drops most of its input as such (issue 11, item 9); with 60, 59-98 % do
# (benchmarks/stdp_convergence.py, the fold holding out S01, per network). Chosen by the
# inner folds' own objective (mean give-F1 over tau 0.1-0.3) on six folds of the default corpus
# (S01, S03, ..., S11), with everything else at the defaults: I = 20 / 40 / 60 / 100 scored
# 0.607 / 0.613 / 0.616 / 0.613 (mean over the six folds' inner selections).
I_STIM = 60.0
# The per-tau challenger heads of the default reading (TTSNetClassifier.tau_heads): each training
# fraction goes to them where the inner folds' give-F1 at that fraction says so
TAU_HEADS = ("trees",)
# EvalConfig fields of the paper reading (``--config paper``): m = 10 networks (section VI.B)
PAPER_READING = dict(reading="paper", kernels=tuple(PAPER_PARAMS["kernels"]), n_features=10,
                     feature_counts=None)


@dataclass(frozen=True)
class EvalConfig:
    """What one evaluation run does. Defaults are the paper's protocol (section VI.C)."""

    methods: tuple[str, ...] = ("ttsnet",)
    taus: tuple[float, ...] = DEFAULT_TAUS
    seed: int = 0
    # networks built, one per selected feature; the inner folds use the best-ranked
    # ``feature_counts`` of them (issue 11, item 7: m chosen on inner folds)
    n_features: int = 20
    n_bins: int = 10  # NHNF bins B
    classifier: str = "svm"  # base classifier of the paper reading's head
    kernels: tuple[str, str] = ("RS", "LTS")  # the pair the paper uses for Figs. 14-15 (after Fig. 13)
    n_presentations: int = 3600  # 3600 x 250 ms of STDP per network (section V.B.1)
    # current of one 1 ms stimulation (TTSNetClassifier.i_stim; I_STIM says why not the paper's
    # 20); the paper reading keeps 20
    i_stim: float = I_STIM
    max_folds: int | None = None  # None: every subject is held out once
    quick: bool = False
    reading: str = "issue11"  # "paper": this project's earlier reading (PAPER_PARAMS)
    head: str = "nystroem"  # TTSNet's decision head (ttsnet.heads), issue11 reading
    # heads that may answer single training fractions instead (TAU_HEADS); () for none; the
    # paper reading has none
    tau_heads: tuple[str, ...] = TAU_HEADS
    fusion: str = "feature"  # the networks' fusion (paper section V.A): "feature" or "decision"
    stdp_rule: str = "pair"  # the paper's pair STDP, or "reference" (Izhikevich's reference code)
    # candidate numbers of networks the inner folds choose from; None: a quarter, half and all
    # of n_features (5, 10, 20 at the default: the paper's m = 10, section VI.B, among them)
    feature_counts: tuple[int, ...] | None = None
    # candidate NHNF bin counts the inner folds choose from: with 250 neurons and contiguous
    # 5-neuron level blocks, bins of 5 levels (B = 50, one level a bin, was never chosen in the
    # 12 folds of the default corpus and doubled the inner-fold fits)
    bin_counts: tuple[int, ...] = (10,)
    # candidate time spans of the NHNF window (ttsnet.nhnf): 1 is eq. (8); 2 also keeps which
    # levels came first
    time_bin_counts: tuple[int, ...] = (1, 2)

    @classmethod
    def quick_config(cls, **overrides) -> "EvalConfig":
        """The ``--quick`` protocol: 3 folds, 150 STDP presentations a network, all of 6 networks
        and one time span (one descriptor view: the inner folds choose the head alone)."""
        values = dict(n_presentations=150, max_folds=3, n_features=6, feature_counts=(6,),
                      time_bin_counts=(1,), quick=True)
        values.update(overrides)
        return cls(**values)

    @classmethod
    def paper_config(cls, **overrides) -> "EvalConfig":
        """This project's earlier reading of the paper (``--config paper``), for comparison."""
        values = dict(PAPER_READING)
        values.update(overrides)
        return cls(**values)

    def ttsnet_params(self) -> dict:
        """The :class:`TTSNetClassifier` parameters of this configuration."""
        params = dict(n_features=self.n_features, n_bins=self.n_bins, classifier=self.classifier,
                      n_presentations=self.n_presentations, stdp_rule=self.stdp_rule,
                      random_state=self.seed)
        if self.reading == "paper":
            params.update(PAPER_PARAMS)
        else:
            n = self.n_features
            counts = self.feature_counts or tuple(sorted({max(1, n // 4), max(1, n // 2), n}))
            params.update(head=self.head, tau_heads=tuple(self.tau_heads), fusion=self.fusion,
                          lead_in=LEAD_FRAMES,
                          i_stim=float(self.i_stim),
                          feature_counts=tuple(counts),
                          bin_counts=tuple(self.bin_counts),
                          time_bin_counts=tuple(self.time_bin_counts))
        params["kernels"] = tuple(self.kernels)
        return params

    @property
    def lead_in(self) -> int:
        """Frames of stream history in front of each TTSNet-family event."""
        return 0 if self.reading == "paper" else LEAD_FRAMES

    def __post_init__(self):
        if not self.methods:
            raise ConfigError("methods: at least one method is needed")
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown:
            raise ConfigError(f"methods: unknown {unknown}; known: {sorted(METHODS)}")
        if isinstance(self.taus, (str, float, int)) or not self.taus:
            raise ConfigError(f"taus: a tuple of at least one tau is needed, got {self.taus!r}")
        for tau in self.taus:
            prefix_length(1, tau)
        keys = [tau_key(t) for t in self.taus]
        if len(set(keys)) != len(keys):
            raise ConfigError(f"taus: each tau once, got {list(self.taus)} (results are keyed "
                              f"by tau to 6 decimals)")
        if not is_real(self.i_stim) or self.i_stim <= 0:
            raise ConfigError(f"i_stim must be a finite current > 0, got {self.i_stim!r}")
        if self.reading == "paper" and self.i_stim != I_STIM:
            raise ConfigError("i_stim applies to the default reading; the paper reading "
                              "stimulates with the paper's 20 (section IV.B)")
        if self.max_folds is not None and not is_int(self.max_folds, low=1):
            raise ConfigError(f"max_folds must be an integer >= 1 or None, got {self.max_folds!r}")
        if self.reading not in READINGS:
            raise ConfigError(f"reading must be one of {READINGS}, got {self.reading!r}")
        if self.head not in HEADS:
            raise ConfigError(f"head must be one of {HEADS}, got {self.head!r}")
        if isinstance(self.tau_heads, str) or not isinstance(self.tau_heads, (tuple, list)):
            raise ConfigError(f"tau_heads must be a tuple of head names, e.g. {TAU_HEADS}, or "
                              f"() for none; got {self.tau_heads!r}")
        problem = tau_heads_problem(self.tau_heads)
        if problem:
            raise ConfigError(problem)
        if self.reading == "paper" and tuple(self.tau_heads) != TAU_HEADS:
            raise ConfigError("tau_heads applies to the default reading; the paper reading "
                              "decides by Platt probabilities, with no per-tau heads")
        if self.stdp_rule not in STDP_RULES:
            raise ConfigError(f"stdp_rule must be one of {STDP_RULES}, got {self.stdp_rule!r}")
        if self.fusion not in FUSIONS:
            raise ConfigError(f"fusion must be one of {FUSIONS}, got {self.fusion!r}")
        if self.reading == "paper" and self.fusion != "feature":
            raise ConfigError("fusion='decision' needs the default reading (the paper reading's "
                              "head fuses features only)")
        for name in ("feature_counts", "bin_counts", "time_bin_counts"):
            try:
                candidate_counts(name, getattr(self, name), 1)
            except InputError as error:
                raise ConfigError(str(error)) from None
        if self.feature_counts is not None and max(self.feature_counts) > self.n_features:
            raise ConfigError(f"feature_counts must lie in [1, n_features={self.n_features}], "
                              f"got {self.feature_counts}")


@dataclass
class FoldData:
    """Preprocessed events of one fold, split by subject. ``*_context``: the same events with
    ``lead_in`` frames of the stream before each (the events themselves when it is 0)."""

    held_out: str
    train_events: list[np.ndarray]
    train_labels: np.ndarray
    train_subjects: np.ndarray
    test_events: list[np.ndarray]
    test_labels: np.ndarray
    lead_in: int = 0
    train_context: list[np.ndarray] | None = None
    test_context: list[np.ndarray] | None = None

    def __post_init__(self):
        if self.train_context is None:
            self.train_context = self.train_events
        if self.test_context is None:
            self.test_context = self.test_events


@dataclass
class FoldContext:
    """What a method may use in one fold; models shared between methods are fitted once."""

    data: FoldData
    config: EvalConfig
    _cache: dict = field(default_factory=dict)

    def ttsnet(self, use_network: bool = True) -> TTSNetClassifier:
        """The fold's TTSNet (its SNN group is shared by every method that asks); with
        ``use_network=False`` the same pipeline without the network (``no-snn``)."""
        key = "ttsnet" if use_network else "no-snn"
        if key not in self._cache:
            model = TTSNetClassifier(**self.config.ttsnet_params(), use_network=use_network)
            self._cache[key] = model.fit(self.data.train_context, self.data.train_labels,
                                         groups=self.data.train_subjects)
        return self._cache[key]

    def paper_ttsnet(self) -> TTSNetClassifier:
        """The fold's TTSNet in this project's earlier reading of the paper (:data:`PAPER_READING`),
        trained on the events without lead-in, as ``--config paper`` does: the old configuration
        beside the new one on the same folds, so they compare pairwise."""
        if "paper" not in self._cache:
            # the paper reading stimulates with the paper's current, whatever this run's i_stim
            params = replace(self.config, **PAPER_READING, i_stim=I_STIM).ttsnet_params()
            self._cache["paper"] = TTSNetClassifier(**params).fit(self.data.train_events,
                                                                   self.data.train_labels)
        return self._cache["paper"]


class Method(Protocol):
    def predict_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray: ...


class _TTSNetMethod:
    """A fitted TTSNet in the protocol; it is handed the events with their lead-in
    (``FoldData.test_context``, see :func:`run_fold`), except the paper reading, which reads the
    events alone. The first call scores the events at
    every tau of the protocol at once (one simulation in "prefix" mode)."""

    def __init__(self, context: FoldContext, mode: str | None, use_network: bool = True,
                 paper: bool = False):
        self.model = context.paper_ttsnet() if paper else context.ttsnet(use_network)
        self.wants_context = not paper
        self.mode = mode
        self.taus = tuple(float(t) for t in context.config.taus)
        self._events, self._scores = None, {}

    def scores_at(self, events, tau):
        if events is not self._events:
            self._events = events
            self._scores = self.model.decision_at(events, self.taus, self.mode)
        if float(tau) not in self._scores:
            self._scores[float(tau)] = self.model.decision_at(events, [tau], self.mode)[float(tau)]
        return self._scores[float(tau)]

    def predict_at(self, events, tau):
        return self.model._label(self.scores_at(events, tau))

    def fit_report(self) -> dict:
        return self.model.fit_report()


METHODS: dict[str, Callable[[FoldContext], Method]] = {
    "ttsnet": lambda ctx: _TTSNetMethod(ctx, None),  # the model's own partial_mode
    "ttsnet-prefix": lambda ctx: _TTSNetMethod(ctx, "prefix"),
    "no-snn": lambda ctx: _TTSNetMethod(ctx, None, use_network=False),  # ablation, issue 11
    "ttsnet-paper": lambda ctx: _TTSNetMethod(ctx, None, paper=True),  # the old configuration
    "rf-stats": rf_stats_method,  # issue 11 baseline
    "hmm": hmm_method,  # baselines, section VI.C.3
    "ishii": ishii_method,
    "snn-png": snn_png_method,
}


def register_method(name: str, factory: Callable[[FoldContext], Method]) -> None:
    """Make a method available to :func:`evaluate` and ``ttsnet eval --methods``."""
    METHODS[name] = factory


def tau_key(tau: float) -> str:
    """The key of ``tau`` in ``results.json``: its value to 6 decimals ("0.1", "0.05", "1.0")."""
    return str(round(float(tau), 6))


def auc(taus: Sequence[float], f1: Sequence[float]) -> float:
    """Area under the F1(tau) curve by the trapezoid rule, divided by the tau range (eq. (11)),
    so a method with F1 = 1 everywhere scores 1. With a single tau it is that F1."""
    taus, f1 = np.asarray(taus, float), np.asarray(f1, float)
    if taus.ndim != 1 or taus.size == 0 or f1.shape != taus.shape:
        raise InputError(f"auc needs one F1 per tau, got {taus.size} taus and f1 of shape "
                         f"{f1.shape}")
    if np.unique(taus).size != taus.size:
        raise InputError(f"auc needs distinct taus, got {taus.tolist()}")
    if taus.size == 1:
        return float(f1[0])
    order = np.argsort(taus)
    taus, f1 = taus[order], f1[order]
    return float(np.sum((f1[1:] + f1[:-1]) * np.diff(taus)) / 2.0 / (taus[-1] - taus[0]))


def fold_data(corpus: Corpus, held_out: str, lead_in: int = 0) -> FoldData:
    """Preprocess with training-subject statistics and cut the events of one fold; with
    ``lead_in`` > 0 also each event with that many frames of the stream before it."""
    keys = sorted(corpus.recordings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EmptyChannelWarning)  # said below, with names
        pipeline = make_preprocessor().fit([corpus.recordings[k].signals for k in keys
                                            if k[0] != held_out])
    empty = np.flatnonzero(pipeline.named_steps["fill"].empty_)
    if empty.size:
        warnings.warn(f"fold holding out {held_out!r}: channels "
                      f"{[corpus.channels[j] for j in empty]} have no valid frame in any training "
                      f"subject's signals; that fold ignores them", EmptyChannelWarning,
                      stacklevel=2)
    recordings = {k: pipeline.transform(corpus.recordings[k].signals) for k in keys}
    train, test = ([], [], [], []), ([], [], [])
    for event in corpus.events:
        stream = recordings[(event.subject, event.trial)]
        segment = stream[event.start:event.end]
        context = with_history(stream, event.start, event.end, lead_in) if lead_in else segment
        label = 1 if event.label == "give" else 0
        side = test if event.subject == held_out else train
        side[0].append(segment)
        side[1].append(label)
        side[2].append(context)
        if side is train:
            train[3].append(event.subject)
    return FoldData(held_out, train[0], np.array(train[1]), np.array(train[3]), test[0],
                    np.array(test[1]), lead_in, train[2], test[2])


def with_history(stream: np.ndarray, start: int, end: int, lead_in: int) -> np.ndarray:
    """Frames ``start - lead_in .. end`` of ``stream``; before frame 0 the first frame repeats."""
    lo = start - lead_in
    if lo >= 0:
        return stream[lo:end]
    return np.concatenate([np.repeat(stream[:1], -lo, axis=0), stream[:end]])


def run_fold(corpus: Corpus, held_out: str, config: EvalConfig) -> dict[str, dict]:
    """Per method, for one held-out subject: ``{"f1": {tau: F1 of give}, "roc_auc": {tau: ROC
    AUC of the give score, None without a score or with one class}, "give_rate": {tau: fraction
    predicted give}}``, plus ``"fit"``, the method's own report of its training (e.g. HMM
    convergence, the inner folds' choices), when it gives one."""
    context = FoldContext(fold_data(corpus, held_out, config.lead_in), config)
    data = context.data
    scores = {}
    for name in config.methods:
        method = METHODS[name](context)
        events = data.test_context if getattr(method, "wants_context", False) else data.test_events
        row = {"f1": {}, "roc_auc": {}, "give_rate": {}}
        for tau in config.taus:
            key = tau_key(tau)
            predicted = np.asarray(method.predict_at(events, tau))
            row["f1"][key] = float(f1_score(data.test_labels, predicted, pos_label=1, zero_division=0))
            row["give_rate"][key] = float(np.mean(predicted == 1))
            ranking = getattr(method, "scores_at", None)
            both = np.unique(data.test_labels).size == 2
            row["roc_auc"][key] = (float(roc_auc_score(data.test_labels, ranking(events, tau)))
                                   if callable(ranking) and both else None)
        scores[name] = row
        if callable(getattr(method, "fit_report", None)):
            scores[name]["fit"] = method.fit_report()
    return scores


def labelled_subjects(corpus: Corpus) -> list[str]:
    """The subjects with at least one event: the folds. A subject with signals alone is never
    held out; its signals still count in the preprocessing statistics of every fold."""
    return sorted({e.subject for e in corpus.events})


def check_corpus_for_evaluation(corpus: Corpus) -> None:
    """Raise ValueError unless the corpus can be evaluated leave-one-subject-out."""
    if not corpus.recordings:
        raise InputError("corpus has no signals (signals.csv): turn-taking evaluation needs them")
    held_out = labelled_subjects(corpus)
    if len(held_out) < 2:
        silent = sorted(set(corpus.subjects) - set(held_out))
        raise InputError(f"leave-one-subject-out needs at least two subjects with events, corpus "
                         f"has {held_out}" + (f" (and {silent} with signals but no events)"
                                              if silent else ""))
    labels = {e.label for e in corpus.events}
    if labels != {"give", "keep"}:
        raise InputError(f"corpus events must include both give and keep, found {sorted(labels)}")


def evaluate(corpus: Corpus, config: EvalConfig = EvalConfig(), n_jobs: int = 1,
             backend: str = "loky", scheduler: str | None = None, progress: bool = False) -> dict:
    """Run the protocol; returns the ``results.json`` dictionary (see ``ttsnet eval``)."""
    from ttsnet.loso import run_folds  # joblib / dask plumbing stays out of the science

    check_corpus_for_evaluation(corpus)
    start = time.perf_counter()
    labelled = labelled_subjects(corpus)
    subjects = labelled[: config.max_folds] if config.max_folds else labelled
    givers = {e.subject for e in corpus.events if e.label == "give"}
    no_give = [s for s in subjects if s not in givers]
    if no_give:
        warnings.warn(f"held-out subjects {no_give} have no give event: their give-F1 is "
                      f"undefined and counts as 0 in the fold means (results.json lists them "
                      f"under corpus.subjects_without_give_events)", UserWarning, stacklevel=2)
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
                   "give": n_give, "keep": len(corpus.events) - n_give,
                   "subjects_without_events": sorted(set(corpus.subjects) - set(labelled)),
                   "subjects_without_give_events": no_give},
        "config": {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(config).items()},
        "methods": methods,
        "runtime_s": round(time.perf_counter() - start, 3),
    }


def summarise(folds: list[dict], taus: Sequence[float]) -> dict:
    """Mean over folds per tau, its AUC, and median with MAD (the per-fold spread); the mean
    ``roc_auc`` (over the folds that have one; None if none has) and ``give_rate`` when the
    folds carry them, and how many folds predicted a single class at some tau."""
    keys = [tau_key(tau) for tau in taus]
    table = np.array([[fold["f1"][k] for k in keys] for fold in folds])
    mean = table.mean(axis=0)
    median = np.median(table, axis=0)
    mad = np.median(np.abs(table - median), axis=0)
    out = {
        "f1": dict(zip(keys, map(float, mean))),
        "auc": auc(taus, mean),
        "f1_median": dict(zip(keys, map(float, median))),
        "f1_mad": dict(zip(keys, map(float, mad))),
    }
    if all("roc_auc" in fold for fold in folds):
        out["roc_auc"] = {k: _mean_or_none([fold["roc_auc"][k] for fold in folds]) for k in keys}
    if all("give_rate" in fold for fold in folds):
        out["give_rate"] = {k: float(np.mean([fold["give_rate"][k] for fold in folds])) for k in keys}
        out["single_class_folds"] = sum(
            any(fold["give_rate"][k] in (0.0, 1.0) for k in keys) for fold in folds)
    out["folds"] = folds
    return out


def _mean_or_none(values: list) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.mean(present)) if present else None
