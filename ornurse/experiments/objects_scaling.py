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
    subjects: int = field(default=8, metadata={"help": "subjects per corpus"})
    trials: int = field(default=4, metadata={"help": "trials per subject"})
    instruments: int = field(default=25, metadata={"help": "instruments of the grammar"})
    concentration: float = field(default=0.3, metadata={
        "help": "Dirichlet concentration of each next-instrument distribution", "above": 0})
    methods: tuple[str, ...] = field(default=("counts", "robot"), metadata={
        "help": "next-instrument methods to time (ttsnet.next_instrument.evaluate.METHODS)"})
    seed: int = field(default=0, metadata={"help": "random seed of the grammar and the sequences"})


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


def run_objects_scaling(config: ObjectsScalingConfig = ObjectsScalingConfig()) -> dict:
    from ttsnet.corpus import requests_corpus
    from ttsnet.next_instrument.evaluate import evaluate_next_instrument

    rows = []
    for length in config.lengths:
        sequences, names = markov_sequences(config, int(length))
        results = evaluate_next_instrument(requests_corpus(sequences, names),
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
    return {"config": config_record(config),
            "rows": rows, "growth_exponent": exponents, "machine": machine()}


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
    return "\n".join(lines) + "\n"


def write_objects_scaling(results: dict, directory: Path) -> list[Path]:
    return write_json_and_markdown(results, directory, "objects_scaling", markdown)
