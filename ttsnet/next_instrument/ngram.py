"""Smoothed n-gram models of request sequences: P(next instrument | the requests before it).

A context is the last ``context`` ids of the trial, padded with 0 (start of trial) so that the
first requests of a trial see where they are. Each level k = 0..context (the last k ids) mixes
its counts with the level below; the level below 0 is uniform over the V instruments, so every
instrument, even one never requested in training, keeps a positive probability, and an unseen
context falls through to the longest seen suffix.

Smoothing (``NgramConfig.smoothing``):

- ``"witten_bell"``: P_k = (c + T P_{k-1}) / (N + T), N the context's count, T its number of
  distinct next instruments;
- ``"kneser_ney"``: interpolated Kneser-Ney, P_k = max(c - D, 0) / N + D T / N P_{k-1}, whose
  lower levels count distinct left extensions (continuation counts) instead of occurrences;
- ``"backoff"``: a back-off count table: the counts of the longest context seen in training
  alone, add-D smoothed, P = (c + D) / (N + D V).

``run_length`` adds one finer level on top: the longest context together with how many times in a
row its last instrument has been requested (capped at ``RUN_CAP``), which tells a third request
of a run from a fourth however short the context. ``temperature`` T sharpens (< 1) or flattens
(> 1) the result: p^(1/T), renormalised.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ttsnet.checks import is_int, is_real
from ttsnet.errors import InputError
from ttsnet.next_instrument.sequences import request_id_list
from ttsnet.saved import field, invalid, json_object, real_array

SMOOTHINGS = ("witten_bell", "kneser_ney", "backoff")
RUN_CAP = 8  # run lengths above this count as this many
CHUNK = 4096  # histories scored at once (bounds the count arrays to CHUNK x V x levels)


@dataclass(frozen=True)
class NgramConfig:
    """One candidate model. Defaults: the Table 3 context (three previous requests, section V.D)
    with the usual Kneser-Ney discount."""

    context: int = 3  # previous requests in the longest context
    smoothing: str = "kneser_ney"
    discount: float = 0.75  # Kneser-Ney D in (0, 1); back-off additive count D > 0; unused by WB
    run_length: bool = False  # one more level: the context split by its last id's run length
    temperature: float = 1.0

    def __post_init__(self) -> None:
        if not is_int(self.context, low=0):
            raise InputError(f"NgramConfig.context must be an integer >= 0, got {self.context!r}")
        if self.smoothing not in SMOOTHINGS:
            raise InputError(f"NgramConfig.smoothing must be one of {SMOOTHINGS}, "
                             f"got {self.smoothing!r}")
        if not is_real(self.discount) or self.discount <= 0 or (
                self.smoothing == "kneser_ney" and self.discount >= 1):
            raise InputError(f"NgramConfig.discount must be > 0 (and < 1 for Kneser-Ney), "
                             f"got {self.discount!r}")
        if not isinstance(self.run_length, (bool, np.bool_)):
            raise InputError(f"NgramConfig.run_length must be True or False, "
                             f"got {self.run_length!r}")
        if not is_real(self.temperature) or self.temperature <= 0:
            raise InputError(f"NgramConfig.temperature must be > 0, got {self.temperature!r}")


class NgramModel:
    """Counts of every context of length 0..``max_context`` in the training trials, and of
    every such context extended by the run length of its last instrument.

    ``n_instruments`` V: ids 1..V. Fit once with the longest context any candidate uses, then
    :meth:`proba` serves every ``NgramConfig`` up to that length.
    """

    def __init__(self, n_instruments: int, max_context: int):
        if not is_int(n_instruments, low=1) or not is_int(max_context, low=0):
            raise InputError(f"NgramModel needs integers n_instruments >= 1 and max_context >= 0, "
                             f"got {n_instruments!r}, {max_context!r}")
        self.n_instruments = int(n_instruments)
        self.max_context = int(max_context)
        K = self.max_context
        # counts[k][last k ids] -> (V,) occurrences of each next id; runs[k][last k ids + (-run,)]
        # the same split by the run length (a negative entry, so keys stay int tuples)
        self.counts: list[dict[tuple[int, ...], np.ndarray]] = [{} for _ in range(K + 1)]
        self.runs: list[dict[tuple[int, ...], np.ndarray]] = [{} for _ in range(K + 1)]
        # Kneser-Ney continuation counts of a level: distinct refinements (one level up) in
        # which each next id was seen; from the next symbol level, or from the run level
        self.continuation: list[dict[tuple[int, ...], np.ndarray]] = [{} for _ in range(K + 1)]
        self.run_continuation: list[dict[tuple[int, ...], np.ndarray]] = [
            {} for _ in range(K + 1)]

    def fit(self, trials: Iterable[Sequence[int]]) -> NgramModel:
        """Count every request of every trial (``trials``: id sequences, 1..V)."""
        V, K = self.n_instruments, self.max_context
        for ids in trials:
            ids = request_id_list(ids, V)
            padded = [0] * K + ids
            run = 0
            for t in range(len(ids)):
                if t:
                    run = run + 1 if t >= 2 and ids[t - 1] == ids[t - 2] else 1
                for k in range(K + 1):
                    context = tuple(padded[K + t - k:K + t])
                    self.counts[k].setdefault(context, np.zeros(V))[ids[t] - 1] += 1
                    self.runs[k].setdefault(context + (-min(run, RUN_CAP),),
                                            np.zeros(V))[ids[t] - 1] += 1
        for k in range(K):
            for context, c in self.counts[k + 1].items():
                self.continuation[k].setdefault(context[1:], np.zeros(V))[:] += c > 0
        for k in range(K + 1):
            for context, c in self.runs[k].items():
                self.run_continuation[k].setdefault(context[:-1], np.zeros(V))[:] += c > 0
        return self

    @property
    def window(self) -> int:
        """How many of a history's latest ids a prediction reads: the longest context and the
        run length (capped at ``RUN_CAP``) depend on no earlier one."""
        return max(self.max_context, RUN_CAP)

    def proba(self, history: Sequence[int], config: NgramConfig) -> np.ndarray:
        """(V,) P(next id | ``history``: the trial's ids so far, oldest first), sums to 1."""
        return self.proba_histories([list(history)], [config])[0, 0]

    def proba_rows(self, trials: Iterable[Sequence[int]], config: NgramConfig) -> np.ndarray:
        """(n, V) predictions for every request of ``trials``, each from the ids before it."""
        return self.proba_rows_many(trials, [config])[0]

    def proba_rows_many(self, trials: Iterable[Sequence[int]], configs: Sequence[NgramConfig]
                        ) -> np.ndarray:
        """(len(configs), n, V): :meth:`proba_rows` under each config."""
        # a window of the latest ids keeps the cost linear in a trial's length
        window = self.window
        histories = [ids[max(0, t - window):t] for ids in trials for t in range(len(ids))]
        return self.proba_histories(histories, configs)

    def proba_histories(self, histories: Sequence[Sequence[int]],
                        configs: Sequence[NgramConfig]) -> np.ndarray:
        """(len(configs), len(histories), V): P(next | history) under each config. Every
        context is looked up once for all configs, and each smoothing runs over all histories
        at once (in chunks of ``CHUNK`` histories)."""
        for config in configs:
            if config.context > self.max_context:
                raise InputError(f"config.context {config.context} exceeds the fitted "
                                 f"max_context {self.max_context}")
        if len(histories) > CHUNK:
            return np.concatenate([self.proba_histories(histories[a:a + CHUNK], configs)
                                   for a in range(0, len(histories), CHUNK)], axis=1)
        V, n = self.n_instruments, len(histories)
        request_id_list([i for history in histories for i in history], V, "history ids")
        K = max((c.context for c in configs), default=0)
        with_runs = sorted({c.context for c in configs if c.run_length})
        # per level k: raw counts, continuation counts, whether the context was seen (a row
        # stops at its first unseen level: no finer context was seen either)
        raw, cont = np.zeros((K + 1, n, V)), np.zeros((K + 1, n, V))
        seen = np.zeros((K + 1, n), dtype=bool)
        run_raw, run_cont = np.zeros((K + 1, n, V)), np.zeros((K + 1, n, V))
        run_seen = np.zeros((K + 1, n), dtype=bool)
        for i, history in enumerate(histories):
            padded = [0] * K + [int(h) for h in history[max(0, len(history) - K):]]
            run = 0
            while run < min(len(history), RUN_CAP) and history[-1 - run] == history[-1]:
                run += 1
            for k in range(K + 1):
                key = tuple(padded[len(padded) - k:])
                counts = self.counts[k].get(key)
                if counts is None:
                    break
                seen[k, i], raw[k, i] = True, counts
                if k < self.max_context:
                    cont[k, i] = self.continuation[k][key]
                if k in with_runs:
                    run_cont[k, i] = self.run_continuation[k][key]
                    by_run = self.runs[k].get(key + (-run,))
                    if by_run is not None:
                        run_seen[k, i], run_raw[k, i] = True, by_run
        out = np.empty((len(configs), n, V))
        for j, config in enumerate(configs):
            c = config.context
            levels = [(raw[k], cont[k], seen[k]) for k in range(c)]
            if config.run_length:
                levels += [(raw[c], run_cont[c], seen[c]), (run_raw[c], run_raw[c], run_seen[c])]
            else:
                levels.append((raw[c], raw[c], seen[c]))
            out[j] = _smooth(levels, config, n, V)
        return out

    _TABLES = ("counts", "runs", "continuation", "run_continuation")

    def to_json(self) -> str:
        """The counts as JSON (contexts as comma-joined ids)."""
        def table(levels):
            return [{",".join(map(str, k)): v.tolist() for k, v in level.items()} for level in levels]
        return json.dumps({"n_instruments": self.n_instruments, "max_context": self.max_context,
                           **{name: table(getattr(self, name)) for name in self._TABLES}})

    @classmethod
    def from_json(cls, text: str, source: object = "n-gram JSON") -> NgramModel:
        """Read :meth:`to_json`'s output; ``source`` (the file) names it in errors."""
        data = json_object(text, source)
        V = field(data, "n_instruments", source, lambda v: is_int(v, low=1), "an integer >= 1")
        K = field(data, "max_context", source, lambda v: is_int(v, low=0), "an integer >= 0")
        model = cls(V, K)
        for name in cls._TABLES:
            levels = field(data, name, source, lambda v: isinstance(v, list) and len(v) == K + 1,
                           f"a list of max_context + 1 = {K + 1} levels")
            setattr(model, name, [_read_level(level, f"{name}[{k}]", k, name == "runs", V, source)
                                  for k, level in enumerate(levels)])
        # proba_histories looks up the continuation counts of every context it finds counted
        for k, counted in enumerate(model.counts):
            for name in ("continuation", "run_continuation")[k == K:]:
                missing = set(counted) - set(getattr(model, name)[k])
                if missing:
                    raise InputError(f"{source}: {name}[{k}] lacks context "
                                     f"{','.join(map(str, min(missing)))!r} of counts[{k}]")
        return model


def _read_level(level: object, name: str, k: int, runs: bool, V: int, source: object
                ) -> dict[tuple[int, ...], np.ndarray]:
    """One level of a saved count table: contexts (``k`` comma-joined ids 0..V, for ``runs``
    then a run length -RUN_CAP..0, 0 at a trial's first request) -> (V,) counts >= 0."""
    if not isinstance(level, dict):
        raise invalid(source, name, "an object of contexts -> counts", level)
    contexts = []
    for key in level:
        try:
            context = tuple(int(i) for i in key.split(",")) if key else ()
        except ValueError:
            context = None
        ids, run = (context[:-1], context[-1:]) if runs and context else (context, ())
        if context is None or len(context) != k + runs or not all(0 <= i <= V for i in ids) \
                or not all(-RUN_CAP <= r <= 0 for r in run):
            expected = (f"{k} comma-joined ids in 0..{V}"
                        + (f" and a run length in -{RUN_CAP}..0" if runs else ""))
            raise invalid(source, f"a context of {name}", expected, key)
        contexts.append(context)
    if not level:
        return {}
    try:  # all rows at once; only a bad table is read row by row, to name the bad context
        rows = np.asarray(list(level.values()), dtype=np.float64)
        good = rows.shape == (len(level), V) and bool(np.all(np.isfinite(rows) & (rows >= 0)))
    except (TypeError, ValueError):
        good = False
    if not good:
        for key, counts in level.items():
            real_array(counts, (V,), source, f"{name}[{key!r}]", low=0)
    return dict(zip(contexts, rows))


def _smooth(levels: list[tuple[np.ndarray, np.ndarray, np.ndarray]], config: NgramConfig,
            n_rows: int, n_instruments: int) -> np.ndarray:
    """(n_rows, V) interpolation of the levels (coarsest first: raw counts, continuation
    counts, which rows saw the context) under ``config``'s smoothing and temperature."""
    p = np.full((n_rows, n_instruments), 1.0 / n_instruments)
    last = len(levels) - 1
    for level, (raw, cont, seen) in enumerate(levels):
        c = cont if config.smoothing == "kneser_ney" and level < last else raw
        n = np.maximum(c.sum(axis=1, keepdims=True), 1e-300)  # unseen rows are masked below
        if config.smoothing == "witten_bell":
            distinct = np.count_nonzero(c, axis=1)[:, None]
            new = (c + distinct * p) / (n + distinct)
        elif config.smoothing == "kneser_ney":
            distinct = np.count_nonzero(c, axis=1)[:, None]
            new = np.maximum(c - config.discount, 0.0) / n + config.discount * distinct / n * p
        else:
            new = (c + config.discount) / (n + config.discount * n_instruments)
        p = np.where(seen[:, None], new, p)
    return temper(p, config.temperature)


def temper(proba: np.ndarray, temperature: float) -> np.ndarray:
    """Rows of ``proba`` raised to 1/``temperature`` and renormalised (in log space, so a low
    temperature sharpens a row towards its largest entry instead of underflowing to 0 / 0)."""
    if temperature == 1.0:
        return proba / proba.sum(axis=-1, keepdims=True)
    with np.errstate(divide="ignore"):  # a zero stays zero
        log_p = np.log(proba) / temperature
    p = np.exp(log_p - log_p.max(axis=-1, keepdims=True))
    return p / p.sum(axis=-1, keepdims=True)


def config_to_dict(config: NgramConfig) -> dict:
    """The config as a plain JSON-able dict."""
    return asdict(config)
