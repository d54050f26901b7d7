"""The robot's next-instrument model: calibrated P(next instrument | the trial so far).

:func:`select_ngram` chooses an n-gram candidate (context length, smoothing, discount; see
:mod:`ttsnet.next_instrument.ngram`) by leave-one-subject-out log loss over the training subjects
only, then a temperature on the same held-out predictions, and :func:`fit_robot` refits the
winner on every training trial. :class:`NextInstrumentPredictor` is the object the policy asks
during a trial; ``method="hmm"`` gives the paper's per-instrument HMMs (equation 10) instead.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import sparse
from sklearn.utils.validation import check_is_fitted

from ttsnet.checks import is_int, is_real
from ttsnet.corpus import Corpus
from ttsnet.errors import InputError
from ttsnet.loso import run_folds
from ttsnet.next_instrument.features import FeatureModel, TrialState, trial_features
from ttsnet.next_instrument.hmm import _MODEL_FILE as _HMM_FILE
from ttsnet.next_instrument.hmm import InstrumentHMM
from ttsnet.next_instrument.ngram import NgramConfig, NgramModel, config_to_dict, temper
from ttsnet.next_instrument.scores import log_loss
from ttsnet.next_instrument.sequences import (
    history_ids,
    history_names,
    id_sequences,
    instrument_ids,
    request_id_list,
    trigram_dataset,
)
from ttsnet.saved import every_field, field, invalid, read_json, read_text

PREDICTOR_METHODS = ("robot", "hmm")
_PREDICTOR_FILE = "next_instrument.json"
_NGRAM_FILE = "ngram.json"
_FEATURES_FILE = "features.json"


def candidate_grid(max_context: int = 6) -> list[NgramConfig]:
    """Every candidate: contexts 1..``max_context`` x (Witten-Bell; Kneser-Ney with D in
    {0.5, 0.75, 0.9}; back-off count table with add-D, D in {0.1, 0.5}) x without and with the
    run-length level."""
    smoothings = [("witten_bell", 1.0), ("kneser_ney", 0.5), ("kneser_ney", 0.75),
                  ("kneser_ney", 0.9), ("backoff", 0.1), ("backoff", 0.5)]
    return [NgramConfig(context=k, smoothing=s, discount=d, run_length=run)
            for run in (False, True) for k in range(1, max_context + 1) for s, d in smoothings]


TEMPERATURES = tuple(float(t) for t in np.geomspace(0.5, 2.0, 13))  # includes 1.0


FEATURE_C = (1.0, 10.0)  # inverse L2 strengths of the feature regression tried on inner folds
# n-gram share in the mixture; never 0: the n-gram alone gives every instrument, even one never
# requested in training, a positive probability (the regression knows only the requested ones)
WEIGHTS = tuple(float(w) for w in np.linspace(0.1, 1.0, 10))


def _inner_fold(data, held_out: str, config) -> tuple[np.ndarray, list, list]:
    trials, n_instruments, rows = data
    grid, feature_c = config
    train = [ids for (subject, _), ids in trials.items() if subject != held_out]
    test = [ids for (subject, _), ids in trials.items() if subject == held_out]
    model = NgramModel(n_instruments, max(c.context for c in grid)).fit(train)
    y = np.asarray([i for ids in test for i in ids], dtype=np.int64)
    features = []
    if feature_c:  # the feature rows of every trial are computed once, outside the folds
        mine = np.asarray([k[0] == held_out for k, ids in trials.items() for _ in ids])
        X, every_y = rows
        features = [FeatureModel(n_instruments, C).fit_features(X[~mine], every_y[~mine])
                    .proba_features(X[mine]) for C in feature_c]
    return y, list(model.proba_rows_many(test, grid)), features


def _held_out(trials, n_instruments: int, grid: list[NgramConfig], feature_c: Sequence[float],
              subjects: list[str]) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """Inner leave-one-subject-out predictions of every n-gram and feature candidate."""
    trials = dict(trials)
    rows = None
    if feature_c:
        rows = (sparse.csr_matrix(np.vstack([trial_features(ids, n_instruments)
                                             for ids in trials.values()])),
                np.asarray([i for ids in trials.values() for i in ids], dtype=np.int64))
    folds = run_folds(_inner_fold, (trials, n_instruments, rows), subjects,
                      (grid, tuple(feature_c)))
    y = np.concatenate([fold[0] for fold in folds])
    ngrams = [np.vstack([fold[1][j] for fold in folds]) for j in range(len(grid))]
    features = [np.vstack([fold[2][j] for fold in folds]) for j in range(len(feature_c))]
    return y, ngrams, features


def _best_ngram(y: np.ndarray, ngrams: list[np.ndarray], grid: list[NgramConfig]
                ) -> tuple[NgramConfig, np.ndarray, dict]:
    losses = [log_loss(p, y) for p in ngrams]
    best = int(np.argmin(losses))  # first of equals: the shortest context
    tempered = [log_loss(temper(ngrams[best], t), y) for t in TEMPERATURES]
    temperature = TEMPERATURES[int(np.argmin(tempered))]
    return replace(grid[best], temperature=temperature), temper(ngrams[best], temperature), {
        "log_loss": {_label(c): loss for c, loss in zip(grid, losses)},
        "temperature_log_loss": dict(zip(map(str, TEMPERATURES), tempered))}


def _subjects(trials: Mapping[tuple[str, int], Sequence[int]]) -> list[str]:
    return sorted({s for (s, _), ids in trials.items() if ids})


def select_ngram(trials: Mapping[tuple[str, int], Sequence[int]], n_instruments: int,
                 grid: Sequence[NgramConfig] | None = None) -> tuple[NgramConfig, dict]:
    """The candidate of least pooled leave-one-subject-out log loss over the subjects of
    ``trials`` ((subject, trial) -> ids 1..V), with the temperature of least log loss on those
    same held-out predictions. Fewer than two subjects with requests: the default
    :class:`NgramConfig`. Returns ``(config, {"rule", "log_loss": {candidate: nats}})``."""
    grid = list(grid or candidate_grid())
    subjects = _subjects(trials)
    if len(subjects) < 2:
        return NgramConfig(), {"rule": "default (fewer than two training subjects)"}
    y, ngrams, _ = _held_out(trials, n_instruments, grid, (), subjects)
    config, _, losses = _best_ngram(y, ngrams, grid)
    return config, {"rule": f"leave-one-subject-out log loss over {len(subjects)} training "
                            f"subjects", **losses}


def _label(config: NgramConfig) -> str:
    return (f"{config.smoothing}/context {config.context}/D {config.discount:g}"
            + ("/run length" if config.run_length else ""))


class RobotModel:
    """The robot's model: ``weight`` x the n-gram (``ngram`` under ``config``) + (1 - ``weight``)
    x the feature regression (``features``; absent when ``weight`` is 1)."""

    def __init__(self, ngram: NgramModel, config: NgramConfig,
                 features: FeatureModel | None = None, weight: float = 1.0):
        if not 0.0 < weight <= 1.0 or (features is None and weight != 1.0):
            raise InputError(f"RobotModel weight must lie in (0, 1] (1 without a feature "
                             f"model), got {weight!r}")
        if features is not None and features.n_instruments != ngram.n_instruments:
            raise InputError(f"the feature model knows {features.n_instruments} instruments, "
                             f"the n-gram {ngram.n_instruments}")
        if config.context > ngram.max_context:
            raise InputError(f"config.context {config.context} exceeds the n-gram's fitted "
                             f"max_context {ngram.max_context}")
        self.ngram, self.config, self.features, self.weight = ngram, config, features, weight
        self.n_instruments = ngram.n_instruments

    def proba_rows(self, trials: Sequence[Sequence[int]]) -> np.ndarray:
        """(n, V) predictions for every request of ``trials``, each from the ids before it."""
        p = self.ngram.proba_rows(trials, self.config)
        if self.features is None or self.weight == 1.0:
            return p
        return self.weight * p + (1.0 - self.weight) * self.features.proba_rows(trials)

    def new_trial(self) -> TrialState:
        """An empty :class:`TrialState` keeping as many ids as the n-gram reads: ``push`` each
        request of a trial into it and ask :meth:`proba` at O(V) a request."""
        return TrialState(self.n_instruments, keep=self.ngram.window)

    def proba(self, history: Sequence[int] | TrialState, position: int | None = None
              ) -> np.ndarray:
        """(V,) P(next id | ``history``: the trial's ids so far, or their state from
        :meth:`new_trial`); ``position``: requests so far in the trial."""
        if isinstance(history, TrialState):
            if history.n_instruments != self.n_instruments or history.keep < self.ngram.window:
                raise InputError(f"the trial state ({history.n_instruments} instruments, keeping "
                                 f"{history.keep} ids) is not one of this model's (new_trial: "
                                 f"{self.n_instruments} instruments, {self.ngram.window} ids)")
            recent = history.recent_ids
        else:
            history = request_id_list(history, self.n_instruments, "history ids")
            recent = history[max(0, len(history) - self.ngram.window):]
        p = self.ngram.proba(recent, self.config)
        if self.features is None or self.weight == 1.0:
            return p
        return self.weight * p + (1.0 - self.weight) * self.features.proba(history, position)

    def chosen(self) -> dict:
        """The choice as a plain dict: the n-gram config, the mixture weight, the feature C."""
        return {**config_to_dict(self.config), "ngram_weight": self.weight,
                "feature_C": None if self.features is None else self.features.C}


def fit_robot(trials: Mapping[tuple[str, int], Sequence[int]], n_instruments: int,
              grid: Sequence[NgramConfig] | None = None,
              feature_c: Sequence[float] = FEATURE_C) -> tuple[RobotModel, dict]:
    """Choose and fit the robot's model on ``trials`` ((subject, trial) -> ids 1..V).

    On inner leave-one-subject-out folds over the subjects of ``trials`` alone: the n-gram
    candidate of least pooled log loss and its temperature (as :func:`select_ngram`), the
    feature regression's ``C`` of least log loss, then the mixture weight (the n-gram's share,
    ``WEIGHTS``; 1 keeps the n-gram alone) of least log loss; every part is refitted on all of
    ``trials``. Fewer than two subjects: the default :class:`NgramConfig` alone. Returns the
    model and ``{"rule", "log_loss", "temperature_log_loss", "feature_log_loss",
    "weight_log_loss"}``.
    """
    grid = list(grid or candidate_grid())
    subjects = _subjects(trials)
    if len(subjects) < 2:
        config = NgramConfig()
        return (RobotModel(NgramModel(n_instruments, config.context).fit(trials.values()),
                           config), {"rule": "default (fewer than two training subjects)"})
    y, ngrams, features = _held_out(trials, n_instruments, grid, feature_c, subjects)
    config, ngram_p, selection = _best_ngram(y, ngrams, grid)
    selection = {"rule": f"leave-one-subject-out log loss over {len(subjects)} training "
                         f"subjects", **selection}
    ngram = NgramModel(n_instruments, config.context).fit(trials.values())
    if not features:
        return RobotModel(ngram, config), selection
    feature_losses = [log_loss(p, y) for p in features]
    best_c = int(np.argmin(feature_losses))
    mixed = [log_loss(w * ngram_p + (1.0 - w) * features[best_c], y) for w in WEIGHTS]
    weight = WEIGHTS[len(WEIGHTS) - 1 - int(np.argmin(mixed[::-1]))]  # ties: more n-gram
    selection.update(feature_log_loss=dict(zip(map(str, feature_c), feature_losses)),
                     weight_log_loss=dict(zip(map(str, WEIGHTS), mixed)))
    if weight == 1.0:
        return RobotModel(ngram, config), selection
    model = FeatureModel(n_instruments, feature_c[best_c]).fit(trials.values())
    return RobotModel(ngram, config, model, weight), selection


class _HMMHistory:
    """The per-instrument HMMs asked about a history: the softmax over the trigram's
    likelihoods (equation 10), 0 for an instrument never requested in training."""

    def __init__(self, model: InstrumentHMM, n_instruments: int):
        check_is_fitted(model, "hmms_")
        if model.n_symbols_ != n_instruments + 1:
            raise InputError(f"the model has {model.n_symbols_} symbols but "
                             f"{n_instruments} instruments + none make {n_instruments + 1}")
        classes = np.asarray(model.classes_)
        if classes.dtype.kind not in "iuf" \
                or not np.isin(classes, np.arange(1, n_instruments + 1)).all():
            raise InputError(f"the model's classes must be instrument ids in 1..{n_instruments}, "
                             f"got {classes.tolist()}")
        if model.n_features_in_ != 3:
            raise InputError(f"the model reads sequences of {model.n_features_in_} ids; the "
                             f"predictor asks it about trigrams (3)")
        self.model, self.n_instruments = model, n_instruments

    def vector(self, ids: Sequence[int]) -> np.ndarray:
        trigram = np.asarray([([0, 0, 0] + list(ids))[-3:]], dtype=np.int64)
        vector = np.zeros(self.n_instruments)
        vector[np.asarray(self.model.classes_, dtype=np.int64) - 1] = \
            self.model.predict_proba(trigram)[0]
        return vector


class NextInstrumentPredictor:
    """Which instrument the surgeon will ask for next, given those handed so far in the trial.

    ``model`` is either the robot's calibrated model (``method == "robot"``): a
    :class:`RobotModel`, or an :class:`NgramModel` with its :class:`NgramConfig` (``config``),
    or a fitted :class:`InstrumentHMM` whose ids index ``instruments`` (id = index + 1;
    ``method == "hmm"``).
    """

    def __init__(self, model: RobotModel | NgramModel | InstrumentHMM, instruments: Sequence[str],
                 config: NgramConfig | None = None, selection: dict | None = None):
        self.instruments = list(instruments)
        instrument_ids(self.instruments)
        self.selection = selection or {}
        if isinstance(model, InstrumentHMM):
            self.method, self.model, self.config = "hmm", model, None
            self._history = _HMMHistory(model, len(self.instruments))
            return
        if isinstance(model, NgramModel):
            if config is None:
                raise InputError("an NgramModel needs its NgramConfig (config=...)")
            model = RobotModel(model, config)
        elif not isinstance(model, RobotModel):
            raise InputError(f"model must be a RobotModel, an NgramModel or an InstrumentHMM, "
                             f"got {type(model).__name__}")
        if model.n_instruments != len(self.instruments):
            raise InputError(f"the robot model knows {model.n_instruments} instruments, "
                             f"the list has {len(self.instruments)}")
        self.method, self.model, self.config, self._history = "robot", model, model.config, None
        self._last_trial: tuple[list[str], TrialState | None] = ([], None)

    @classmethod
    def from_corpus(cls, corpus: Corpus, method: str = "robot", random_state: int | None = 0,
                    **hmm_params: Any) -> NextInstrumentPredictor:
        """Fit on every instrument request of ``corpus`` (pass the training subjects only).

        ``method="robot"``: :func:`fit_robot` over the corpus's subjects (deterministic;
        ``random_state`` is unused). ``method="hmm"``: the per-instrument HMMs, ``hmm_params``
        overriding :class:`InstrumentHMM` defaults.
        """
        if method not in PREDICTOR_METHODS:
            raise InputError(f"method must be one of {PREDICTOR_METHODS}, got {method!r}")
        if method == "hmm":
            X, y, groups = trigram_dataset(corpus.instrument_sequences(), corpus.instruments)
            model = InstrumentHMM(n_symbols=len(corpus.instruments) + 1,
                                  random_state=random_state, **hmm_params).fit(X, y, groups)
            return cls(model, corpus.instruments)
        if hmm_params:
            raise InputError(f"hmm parameters {sorted(hmm_params)} apply to method 'hmm' only")
        trials = id_sequences(corpus.instrument_sequences(), corpus.instruments)
        if not any(trials.values()):
            raise InputError("no instrument requests: next-instrument prediction needs give "
                             "events that name an instrument")
        model, selection = fit_robot(trials, len(corpus.instruments))
        return cls(model, corpus.instruments, selection=selection)

    def probability_vector(self, handed_so_far: Sequence[str], *, position: int | None = None,
                           available: Sequence[bool] | None = None) -> np.ndarray:
        """(len(instruments),) probabilities in corpus order; sums to 1.

        ``handed_so_far``: the trial's requested instruments, oldest first (all of them, or
        only the latest when ``position`` says how many requests the trial has had so far;
        used by the robot's feature regression). ``available``: per instrument (corpus order)
        whether the tray can still give it; an unavailable one gets probability 0 and the rest
        is renormalised (all unavailable: an error).
        """
        trial = (history_ids(handed_so_far, self.instruments) if self._history is not None
                 else self._trial(handed_so_far))
        n_so_far = len(trial) if isinstance(trial, list) else trial.length
        if position is not None and not is_int(position, low=n_so_far):
            raise InputError(f"position must be an integer >= len(handed_so_far) "
                             f"({n_so_far}), got {position!r}")
        p = (self._history.vector(trial) if self._history is not None
             else self.model.proba(trial, position))
        if available is None:
            return p
        mask = np.asarray(available)
        if mask.shape != p.shape or mask.dtype != bool:
            raise InputError(f"available must be {p.size} booleans (one per instrument, "
                             f"{self.instruments}), got {mask.tolist()}")
        if not mask.any():
            raise InputError("available: no instrument is available")
        p = np.where(mask, p, 0.0)
        total = p.sum()
        # every available kind had probability 0 (an HMM never trained on it): uniform over them
        return p / total if total > 0 else mask / mask.sum()

    def _trial(self, handed_so_far: Sequence[str]) -> TrialState:
        """The robot model's state after ``handed_so_far``. A policy asks once per request,
        each time with one more name: when this history extends the last call's, that call's
        state takes the new names alone (the model's work is O(V) a request, not O(history);
        only the list comparison that tells an extension stays linear, at C speed), else it
        is counted from the start."""
        names = history_names(handed_so_far)
        seen, state = self._last_trial
        # only names compare with the last history's: an array equals a name elementwise
        strings = all(issubclass(kind, str) for kind in set(map(type, names)))
        if state is None or not strings or len(names) < len(seen) or names[:len(seen)] != seen:
            seen, state = [], self.model.new_trial()
        for instrument in history_ids(names[len(seen):], self.instruments):  # checked first
            state.push(instrument)
        self._last_trial = (names, state)
        return state

    def probabilities(self, handed_so_far: Sequence[str], **kwargs: Any) -> dict[str, float]:
        """Instrument name -> probability of being requested next (keywords as
        :meth:`probability_vector`)."""
        return dict(zip(self.instruments,
                        self.probability_vector(handed_so_far, **kwargs).tolist()))

    def most_likely(self, handed_so_far: Sequence[str], **kwargs: Any) -> str:
        """The name of the most probable next instrument (keywords as
        :meth:`probability_vector`)."""
        return self.instruments[int(np.argmax(self.probability_vector(handed_so_far,
                                                                        **kwargs)))]

    def save(self, directory: str | Path) -> Path:
        """Write the model and the instrument list to ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        meta: dict[str, Any] = {"instruments": self.instruments, "method": self.method}
        if self.method == "hmm":
            self.model.save(directory)
        else:
            (directory / _NGRAM_FILE).write_text(self.model.ngram.to_json())
            if self.model.features is not None:
                (directory / _FEATURES_FILE).write_text(self.model.features.to_json())
            meta["config"] = config_to_dict(self.config)
            meta["ngram_weight"] = self.model.weight
            meta["selection"] = self.selection
        (directory / _PREDICTOR_FILE).write_text(json.dumps(meta, indent=1))
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> NextInstrumentPredictor:
        """Read a predictor written by :meth:`save`."""
        path = Path(directory) / _PREDICTOR_FILE
        if not path.is_file():
            raise InputError(f"{path}: missing; not a saved NextInstrumentPredictor")
        meta = read_json(path)
        instruments = field(meta, "instruments", path,
                            lambda v: isinstance(v, list) and all(isinstance(n, str) for n in v),
                            "a list of instrument names")
        method = field(meta, "method", path, lambda v: v in PREDICTOR_METHODS,
                       f"one of {PREDICTOR_METHODS}")
        if method == "hmm":
            model = InstrumentHMM.load(directory)
            files = f"{path} and {Path(directory) / _HMM_FILE}"
        else:
            model, files = cls._load_robot(Path(directory), meta, path), str(path)
        selection = meta.get("selection")
        if selection is not None and not isinstance(selection, dict):
            raise invalid(path, "field 'selection'", "an object", selection)
        try:
            return cls(model, instruments, selection=selection)
        except InputError as exc:  # the list and the saved model disagree
            raise InputError(f"{files}: {exc}") from None

    @staticmethod
    def _load_robot(directory: Path, meta: dict, path: Path) -> RobotModel:
        ngram, features = directory / _NGRAM_FILE, directory / _FEATURES_FILE
        if not ngram.is_file():
            raise InputError(f"{ngram}: missing; the saved robot predictor needs its counts")
        weight = field(meta, "ngram_weight", path, lambda v: is_real(v) and 0.0 < v <= 1.0,
                       "a number in (0, 1]")
        if weight < 1.0 and not features.is_file():
            raise InputError(f"{features}: missing; the saved robot predictor mixes in its "
                             f"feature regression")
        config = every_field(field(meta, "config", path, lambda v: isinstance(v, dict),
                                   "an object of NgramConfig fields"),
                             [f.name for f in fields(NgramConfig)], path, "field 'config'")
        try:
            config = NgramConfig(**config)
        except (TypeError, InputError) as exc:  # unknown field names; values out of range
            raise InputError(f"{path}: field 'config': {exc}") from None
        counts = NgramModel.from_json(read_text(ngram), ngram)
        regression = (FeatureModel.from_json(read_text(features), features) if weight < 1.0
                      else None)
        try:
            return RobotModel(counts, config, regression, float(weight))
        except InputError as exc:  # the files disagree
            raise InputError(f"{directory}: {exc}") from None
