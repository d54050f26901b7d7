"""Evaluation time against corpus size (issue 11, "cost that grows linearly").

For each corpus size (subjects of the synthetic surgeon, the default 5 trials each) the
evaluation runs its protocol (``quick`` by default: 3 folds, 150 STDP presentations, 6
networks) on the given methods, one job, and records the wall time, the events, the training
events per fold and the accuracy it reached. The growth exponent is the least-squares slope of
log(time per fold) against log(training events per fold): 1 is linear. Writes
``eval_scaling.{json,md}``.
"""

from __future__ import annotations

import time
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
class EvalScalingConfig:
    subjects: tuple[int, ...] = field(default=(6, 12, 24, 48),
                                        metadata={"help": "corpus sizes, in subjects"})
    methods: tuple[str, ...] = field(default=("ttsnet",), metadata={"help": "methods"})
    full: bool = field(default=False, metadata={"help": "the full protocol's settings (default: quick)"})
    folds: int = field(default=3, metadata={"help": "folds per corpus size", "min": 1})
    seed: int = field(default=0, metadata={"help": "random seed of the corpora and the models", "min": 0})


CONFIG = EvalScalingConfig


def run_eval_scaling(config: EvalScalingConfig = EvalScalingConfig()) -> dict:
    from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
    from ttsnet.evaluate import EvalConfig, evaluate

    options = dict(methods=tuple(config.methods), seed=config.seed, max_folds=config.folds)
    eval_config = EvalConfig(**options) if config.full else EvalConfig.quick_config(**options)
    rows = []
    for n in config.subjects:
        corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=int(n), seed=config.seed)).corpus()
        start = time.perf_counter()
        results = evaluate(corpus, eval_config)
        seconds = time.perf_counter() - start
        folds = len(corpus.subjects[: config.folds])
        held_out = [sum(e.subject == s for e in corpus.events) for s in corpus.subjects[:folds]]
        rows.append({
            "subjects": int(n), "events": len(corpus.events), "folds": folds,
            "train_events_per_fold": float(len(corpus.events) - np.mean(held_out)),
            "seconds": round(seconds, 2), "seconds_per_fold": round(seconds / folds, 2),
            "methods": {m: {"f1": {k: r["f1"][k] for k in ("0.1", "0.5", "1.0") if k in r["f1"]},
                            "roc_auc": {k: r["roc_auc"][k] for k in ("0.1", "0.5", "1.0")
                                        if k in r.get("roc_auc", {})}}
                        for m, r in results["methods"].items()},
        })
    exponent = growth_exponent([r["train_events_per_fold"] for r in rows],
                               [r["seconds_per_fold"] for r in rows])
    return {"config": config_record(config),
            "rows": rows, "growth_exponent": exponent, "machine": machine()}


def markdown(results: dict) -> str:
    m = results["machine"]
    lines = [f"`{results.get('command', '')}`", "",
             f"Evaluation time against corpus size ({'full' if results['config']['full'] else 'quick'} "
             f"protocol, up to {results['config']['folds']} folds, methods "
             f"{', '.join(results['config']['methods'])}, one job; {m['cores']} cores, load average "
             f"{m['load_15min']:.1f} over the last 15 minutes of the run).", "",
             "| subjects | events | folds | training events / fold | s | s / fold |",
             "|---|---|---|---|---|---|"]
    for r in results["rows"]:
        lines.append(f"| {r['subjects']} | {r['events']} | {r['folds']} | "
                     f"{r['train_events_per_fold']:.0f} | {r['seconds']:.1f} | "
                     f"{r['seconds_per_fold']:.1f} |")
    g = results["growth_exponent"]
    lines += ["", "Growth exponent of time per fold in training events per fold: "
              + ("n/a (one size, or too fast to time)" if g is None else f"{g:.2f}")
              + " (1 = linear)."]
    return "\n".join(lines) + "\n"


def write_eval_scaling(results: dict, directory: Path) -> list[Path]:
    return write_json_and_markdown(results, directory, "eval_scaling", markdown)
