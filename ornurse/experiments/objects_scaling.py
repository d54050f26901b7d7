"""Next-instrument evaluation time against trial length (issue 12: "trials of any length, up to
thousands of requests").

The default corpus's trials are short (about 15 requests), so this experiment builds events-only
corpora of request sequences from a random second-order Markov grammar over ``instruments``
names (each next-instrument distribution ~ Dirichlet(``concentration``), drawn from ``seed``):
``subjects`` x ``trials`` trials of each length in ``lengths``. For each corpus it runs the
leave-one-subject-out evaluation of ``methods`` (:func:`ttsnet.next_instrument.evaluate.
evaluate_next_instrument`, one job) and records each method's CPU seconds over the folds and its
top-1 accuracy and log loss. The growth exponent of a method is the least-squares slope of
log(CPU seconds) against log(requests): 1 is linear. Only the cost is the point here; the grammar
is not the surgeon's, and its scores say only that the models still learn at every length.

With ``robot`` among the methods it also times the robot as the policy asks it during a trial
(:func:`online_latency`): fitted on the corpus of the longest trials, asked before each request of
one more trial of ``online`` requests from the same grammar, the predictor (its trial state goes
on from request to request) against the same model counting the whole history again each time
(and, when the chosen robot is the n-gram alone, its mixture with the feature regression).
Writes ``objects_scaling.{json,md}``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ornurse.experiments.corpora import (
    config_record,
    growth_exponent,
    machine,
    write_json_and_markdown,
)


@dataclass(frozen=True)
class ObjectsScalingConfig:
    lengths: tuple[int, ...] = field(default=(25, 50, 100, 200, 400),
                                     metadata={"help": "requests per trial, one corpus each"})
    subjects: int = field(default=8, metadata={"help": "subjects per corpus", "min": 2})
    trials: int = field(default=4, metadata={"help": "trials per subject", "min": 1})
    instruments: int = field(default=25, metadata={"help": "instruments of the grammar", "min": 2})
    concentration: float = field(default=0.3, metadata={
        "help": "Dirichlet concentration of each next-instrument distribution", "above": 0})
    methods: tuple[str, ...] = field(default=("counts", "robot"), metadata={
        "help": "next-instrument methods to time (ttsnet.next_instrument.evaluate.METHODS)"})
    seed: int = field(default=0, metadata={"help": "random seed of the grammar and the sequences", "min": 0})
    online: int = field(default=3200, metadata={
        "help": "requests of the trial the fitted robot is asked about one request at a time "
                "(0: not timed)", "min": 0})


CONFIG = ObjectsScalingConfig


def markov_sequences(config: ObjectsScalingConfig, length: int) -> tuple[dict, list[str]]:
    """``(subject, trial) -> names`` of ``length`` requests each, and the instrument names. The
    grammar depends on the seed alone, so every length draws from the same one."""
    from ttsnet.errors import ConfigError

    if length < 1 or config.subjects < 2 or config.trials < 1 or config.instruments < 2:
        raise ConfigError(f"objects_scaling needs lengths >= 1, subjects >= 2, trials >= 1 and "
                         f"instruments >= 2; got length {length}, {config.subjects} subjects, "
                         f"{config.trials} trials, {config.instruments} instruments")
    V = config.instruments
    names = [f"instrument_{i:03d}" for i in range(V)]
    grammar = np.random.default_rng([config.seed, 0]).dirichlet(
        np.full(V, config.concentration), size=(V, V))
    rng = np.random.default_rng([config.seed, length])
    sequences = {}
    for s in range(config.subjects):
        for t in range(1, config.trials + 1):
            a, b = rng.integers(V, size=2)
            ids = []
            for _ in range(length):
                a, b = b, rng.choice(V, p=grammar[a, b])
                ids.append(int(b))
            sequences[(f"S{s + 1:02d}", t)] = [names[i] for i in ids]
    return sequences, names


MIXTURE = 0.7  # n-gram share of the mixture timed beside an n-gram-only robot (the default
# corpus's folds choose 0.7 most often, docs/RESULTS.md)


def online_latency(config: ObjectsScalingConfig, corpus) -> dict:
    """Milliseconds per request of the robot fitted on ``corpus``, asked before each request of
    one trial of ``config.online`` requests (the first trial :func:`markov_sequences` draws at
    that length) with the history so far: the :class:`NextInstrumentPredictor` and the same
    model recounting the history (``RobotModel.proba`` of the ids), alternately, in one run.
    When the inner folds chose the n-gram alone, the mixture with the feature regression
    (``MIXTURE`` : 1 - ``MIXTURE``, C 1, fitted on the same corpus) is timed too, as the part
    whose cost grew with the history. Medians over the first, middle and last 100 requests,
    and whether both paths gave the same probabilities."""
    from dataclasses import replace

    from ttsnet.next_instrument import FeatureModel, NextInstrumentPredictor, RobotModel
    from ttsnet.next_instrument.sequences import id_sequences

    chosen = NextInstrumentPredictor.from_corpus(corpus)
    models = {"chosen": chosen}
    if chosen.model.features is None:
        trials = id_sequences(corpus.instrument_sequences(), corpus.instruments).values()
        regression = FeatureModel(len(corpus.instruments), 1.0).fit(trials)
        models["mixture"] = NextInstrumentPredictor(
            RobotModel(chosen.model.ngram, chosen.model.config, regression, MIXTURE),
            corpus.instruments)
    sequences, _ = markov_sequences(replace(config, subjects=2, trials=1), config.online)
    trial = next(iter(sequences.values()))
    return {"requests": len(trial),
            **{name: {"model": predictor.model.chosen(), **_timed(predictor, trial)}
               for name, predictor in models.items()}}


def _timed(predictor, trial: list[str]) -> dict:
    import time

    from ttsnet.next_instrument.sequences import history_ids

    seconds = np.zeros((2, len(trial)))
    same, history = True, []
    for n, name in enumerate(trial):
        start = time.perf_counter()
        carried = predictor.probability_vector(history)
        seconds[0, n] = time.perf_counter() - start
        start = time.perf_counter()
        recounted = predictor.model.proba(history_ids(history, predictor.instruments))
        seconds[1, n] = time.perf_counter() - start
        same = same and bool(np.array_equal(carried, recounted))
        history.append(name)
    return {"same_probabilities": same,
            **{path: {where: round(float(np.median(seconds[i, b])) * 1e3, 4)
                      for where, b in _blocks(len(trial)).items()}
               for i, path in enumerate(("carried_ms", "recounted_ms"))}}


def _blocks(n: int) -> dict[str, slice]:
    """The first, middle and last 100 requests (all of them when fewer)."""
    block = min(100, n)
    return {"first": slice(0, block), "middle": slice((n - block) // 2, (n + block) // 2),
            "last": slice(n - block, n)}


def run_objects_scaling(config: ObjectsScalingConfig = ObjectsScalingConfig()) -> dict:
    from ttsnet.corpus import requests_corpus
    from ttsnet.errors import ConfigError
    from ttsnet.next_instrument.evaluate import evaluate_next_instrument

    if config.online < 0:
        raise ConfigError(f"objects_scaling online must be >= 0 requests, got {config.online}")
    rows, corpus = [], None
    for length in config.lengths:
        sequences, names = markov_sequences(config, int(length))
        corpus = requests_corpus(sequences, names)
        results = evaluate_next_instrument(corpus,
                                           methods=config.methods, seed=config.seed,
                                           oversample=False)
        rows.append({"length": int(length), "requests": results["corpus"]["requests"],
                     "wall_s": round(results["runtime_s"], 2),
                     "methods": {m: {"cpu_s": round(r["cpu_s"], 2), "top1": r["top1"],
                                     "log_loss": r["log_loss"]}
                                 for m, r in results["methods"].items()}})
    requests = [r["requests"] for r in rows]
    exponents = {m: growth_exponent(requests, [r["methods"][m]["cpu_s"] for r in rows])
                 for m in config.methods}
    online = (online_latency(config, corpus) if config.online and "robot" in config.methods
              else None)
    return {"config": config_record(config), "rows": rows, "growth_exponent": exponents,
            "online": online, "machine": machine()}


def markdown(results: dict) -> str:
    c, m = results["config"], results["machine"]
    methods = c["methods"]
    lines = [f"`{results.get('command', '')}`", "",
             f"Leave-one-subject-out next-instrument evaluation time against trial length: "
             f"events-only corpora of {c['subjects']} subjects x {c['trials']} trials from a "
             f"random second-order Markov grammar over {c['instruments']} instruments "
             f"(Dirichlet {c['concentration']:g}), one job; {m['cores']} cores, load average "
             f"{m['load_15min']:.1f} over the last 15 minutes of the run. CPU seconds over all "
             f"folds; top-1 and log loss (nats) of the held-out requests, pooled.", "",
             "| requests / trial | requests | " + " | ".join(
                 f"{n} CPU s | {n} top-1 | {n} log loss" for n in methods) + " |",
             "|---|---|" + "---|---|---|" * len(methods)]
    for r in results["rows"]:
        cells = [f"{r['methods'][n]['cpu_s']:.1f} | {r['methods'][n]['top1']:.3f} | "
                 f"{r['methods'][n]['log_loss']:.3f}" for n in methods]
        lines.append(f"| {r['length']} | {r['requests']} | " + " | ".join(cells) + " |")
    g = results["growth_exponent"]
    lines += ["", "Growth exponent of CPU time in requests (1 = linear): " + ", ".join(
        f"{n} " + ("n/a (one length, or too fast to time)" if g[n] is None else f"{g[n]:.2f}")
        for n in methods) + "."]
    o = results.get("online")
    if o:
        lines += ["", f"The robot during a trial: fitted on the {c['lengths'][-1]}-request "
                      f"corpus, asked before each of {o['requests']} requests of one more trial "
                      f"with the history so far; median ms per request, the predictor (its "
                      f"trial state carried on) and the same model recounting the history, "
                      f"alternately in this run.", "",
                  "| model | requests so far | predictor | recounting | ratio | same "
                  "probabilities |", "|---|---|---|---|---|---|"]
        for name in ("chosen", "mixture"):
            if name not in o:
                continue
            r, m = o[name], o[name]["model"]
            label = (f"{'chosen on inner folds' if name == 'chosen' else 'mixture'}: "
                     f"{m['smoothing']}, context {m['context']}, n-gram share "
                     f"{m['ngram_weight']:g}")
            for where, b in _blocks(o["requests"]).items():
                carried, recounted = r["carried_ms"][where], r["recounted_ms"][where]
                lines.append(f"| {label} | {b.start}-{b.stop - 1} | {carried:.3f} | "
                             f"{recounted:.3f} | {recounted / carried:.1f}x | "
                             f"{r['same_probabilities']} |")
    return "\n".join(lines) + "\n"


def write_objects_scaling(results: dict, directory: Path) -> list[Path]:
    return write_json_and_markdown(results, directory, "objects_scaling", markdown)
