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
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.utils.validation import check_is_fitted

from ttsnet.corpus import Corpus
from ttsnet.errors import InputError
from ttsnet.loso import run_folds
from ttsnet.next_instrument.hmm import InstrumentHMM
from ttsnet.next_instrument.ngram import NgramConfig, NgramModel, config_to_dict, temper
from ttsnet.next_instrument.scores import log_loss
from ttsnet.next_instrument.sequences import (
    history_ids,
    id_sequences,
    instrument_ids,
    trigram_dataset,
)

PREDICTOR_METHODS = ("robot", "hmm")
_PREDICTOR_FILE = "next_instrument.json"
_NGRAM_FILE = "ngram.json"


def candidate_grid(max_context: int = 6) -> list[NgramConfig]:
    """Every candidate: contexts 1..``max_context`` x (Witten-Bell; Kneser-Ney with D in
    {0.5, 0.75, 0.9}; back-off count table with add-D, D in {0.1, 0.5}) x without and with the
    run-length level."""
    smoothings = [("witten_bell", 1.0), ("kneser_ney", 0.5), ("kneser_ney", 0.75),
                  ("kneser_ney", 0.9), ("backoff", 0.1), ("backoff", 0.5)]
    return [NgramConfig(context=k, smoothing=s, discount=d, run_length=run)
            for run in (False, True) for k in range(1, max_context + 1) for s, d in smoothings]


TEMPERATURES = tuple(float(t) for t in np.geomspace(0.5, 2.0, 13))  # includes 1.0


def _inner_fold(data, held_out: str, grid: list[NgramConfig]) -> tuple[np.ndarray, list]:
    trials, n_instruments = data
    train = [ids for (subject, _), ids in trials.items() if subject != held_out]
    test = [ids for (subject, _), ids in trials.items() if subject == held_out]
    model = NgramModel(n_instruments, max(c.context for c in grid)).fit(train)
    y = np.asarray([i for ids in test for i in ids], dtype=np.int64)
    return y, list(model.proba_rows_many(test, grid))


def select_ngram(trials: Mapping[tuple[str, int], Sequence[int]], n_instruments: int,
                 grid: Sequence[NgramConfig] | None = None) -> tuple[NgramConfig, dict]:
    """The candidate of least pooled leave-one-subject-out log loss over the subjects of
    ``trials`` ((subject, trial) -> ids 1..V), with the temperature of least log loss on those
    same held-out predictions. Fewer than two subjects with requests: the default
    :class:`NgramConfig`. Returns ``(config, {"rule", "log_loss": {candidate: nats}})``."""
    grid = list(grid or candidate_grid())
    subjects = sorted({s for (s, _), ids in trials.items() if ids})
    if len(subjects) < 2:
        return NgramConfig(), {"rule": "default (fewer than two training subjects)"}
    folds = run_folds(_inner_fold, (dict(trials), n_instruments), subjects, grid)
    y = np.concatenate([fold_y for fold_y, _ in folds])
    losses = [log_loss(np.vstack([probas[j] for _, probas in folds]), y)
              for j in range(len(grid))]
    best = int(np.argmin(losses))  # first of equals: the shortest context
    held_out = np.vstack([probas[best] for _, probas in folds])
    tempered = [log_loss(temper(held_out, t), y) for t in TEMPERATURES]
    temperature = TEMPERATURES[int(np.argmin(tempered))]
    return replace(grid[best], temperature=temperature), {
        "rule": f"leave-one-subject-out log loss over {len(subjects)} training subjects",
        "log_loss": {_label(c): loss for c, loss in zip(grid, losses)},
        "temperature_log_loss": dict(zip(map(str, TEMPERATURES), tempered))}


def _label(config: NgramConfig) -> str:
    return (f"{config.smoothing}/context {config.context}/D {config.discount:g}"
            + ("/run length" if config.run_length else ""))


def fit_robot(trials: Mapping[tuple[str, int], Sequence[int]], n_instruments: int,
              grid: Sequence[NgramConfig] | None = None) -> tuple[NgramModel, NgramConfig, dict]:
    """:func:`select_ngram`, then the chosen candidate's counts over every trial."""
    config, selection = select_ngram(trials, n_instruments, grid)
    model = NgramModel(n_instruments, config.context).fit(trials.values())
    return model, config, selection


class _HMMHistory:
    """The per-instrument HMMs asked about a history: the softmax over the trigram's
    likelihoods (equation 10), 0 for an instrument never requested in training."""

    def __init__(self, model: InstrumentHMM, n_instruments: int):
        check_is_fitted(model, "hmms_")
        if model.n_symbols_ != n_instruments + 1:
            raise InputError(f"the model has {model.n_symbols_} symbols but "
                             f"{n_instruments} instruments + none make {n_instruments + 1}")
        self.model, self.n_instruments = model, n_instruments

    def vector(self, ids: Sequence[int]) -> np.ndarray:
        trigram = np.asarray([([0, 0, 0] + list(ids))[-3:]], dtype=np.int64)
        vector = np.zeros(self.n_instruments)
        vector[np.asarray(self.model.classes_, dtype=np.int64) - 1] = \
            self.model.predict_proba(trigram)[0]
        return vector


class NextInstrumentPredictor:
    """Which instrument the surgeon will ask for next, given those handed so far in the trial.

    ``model`` is either an :class:`NgramModel` with its :class:`NgramConfig` (``config``; the
    robot's calibrated model, ``method == "robot"``) or a fitted :class:`InstrumentHMM` whose ids
    index ``instruments`` (id = index + 1; ``method == "hmm"``).
    """

    def __init__(self, model: NgramModel | InstrumentHMM, instruments: Sequence[str],
                 config: NgramConfig | None = None, selection: dict | None = None):
        self.instruments = list(instruments)
        instrument_ids(self.instruments)
        self.model, self.config, self.selection = model, config, selection or {}
        if isinstance(model, InstrumentHMM):
            self.method = "hmm"
            self._history = _HMMHistory(model, len(self.instruments))
        elif isinstance(model, NgramModel):
            if config is None:
                raise InputError("an NgramModel needs its NgramConfig (config=...)")
            if model.n_instruments != len(self.instruments):
                raise InputError(f"the n-gram model knows {model.n_instruments} instruments, "
                                 f"the list has {len(self.instruments)}")
            self.method = "robot"
            self._history = None
        else:
            raise InputError(f"model must be an NgramModel or an InstrumentHMM, got "
                             f"{type(model).__name__}")

    @classmethod
    def from_corpus(cls, corpus: Corpus, method: str = "robot", random_state: int | None = 0,
                    **hmm_params: Any) -> NextInstrumentPredictor:
        """Fit on every instrument request of ``corpus`` (pass the training subjects only).

        ``method="robot"``: the n-gram chosen on leave-one-subject-out log loss over the
        corpus's subjects (deterministic; ``random_state`` is unused). ``method="hmm"``: the
        per-instrument HMMs, ``hmm_params`` overriding :class:`InstrumentHMM` defaults.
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
        model, config, selection = fit_robot(trials, len(corpus.instruments))
        return cls(model, corpus.instruments, config, selection)

    def probability_vector(self, handed_so_far: Sequence[str]) -> np.ndarray:
        """(len(instruments),) probabilities in corpus order; sums to 1."""
        ids = history_ids(handed_so_far, self.instruments)
        if self._history is not None:
            return self._history.vector(ids)
        return self.model.proba(ids, self.config)

    def probabilities(self, handed_so_far: Sequence[str]) -> dict[str, float]:
        """Instrument name -> probability of being requested next."""
        return dict(zip(self.instruments, self.probability_vector(handed_so_far).tolist()))

    def most_likely(self, handed_so_far: Sequence[str]) -> str:
        """The name of the most probable next instrument."""
        return self.instruments[int(np.argmax(self.probability_vector(handed_so_far)))]

    def save(self, directory: str | Path) -> Path:
        """Write the model and the instrument list to ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        meta: dict[str, Any] = {"instruments": self.instruments, "method": self.method}
        if self.method == "hmm":
            self.model.save(directory)
        else:
            (directory / _NGRAM_FILE).write_text(self.model.to_json())
            meta["config"] = config_to_dict(self.config)
            meta["selection"] = self.selection
        (directory / _PREDICTOR_FILE).write_text(json.dumps(meta, indent=1))
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> NextInstrumentPredictor:
        """Read a predictor written by :meth:`save`."""
        path = Path(directory) / _PREDICTOR_FILE
        if not path.is_file():
            raise InputError(f"{path}: missing; not a saved NextInstrumentPredictor")
        meta = json.loads(path.read_text())
        if meta.get("method", "hmm") == "hmm":
            return cls(InstrumentHMM.load(directory), meta["instruments"])
        ngram = Path(directory) / _NGRAM_FILE
        if not ngram.is_file():
            raise InputError(f"{ngram}: missing; the saved robot predictor needs its counts")
        return cls(NgramModel.from_json(ngram.read_text()), meta["instruments"],
                   NgramConfig(**meta["config"]), meta.get("selection"))
