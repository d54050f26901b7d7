"""Would more surgeons help? The same held-out subjects, more training subjects (issue 11).

The synthetic surgeon draws subject i's style and trials from the seed and i alone
(``or_env.surgeon.generator``), so a corpus of 24 or 48 subjects holds the default corpus's 12
subjects unchanged as S01..S12, beside new ones. This experiment runs the evaluation's protocol
(full by default: nested leave-one-subject-out, the same methods and defaults as Fig. 14) on
corpora of growing size, always holding out the same subjects S01..S``folds``, so each row
differs from the last only in how many subjects the methods learn from (11, 23, 47 by default).

It answers two questions the Fig. 14 table cannot: whether a method's deficit against another
is a small-sample effect that more training data closes (the spiking network has more to learn
than a forest on summary statistics), and how far the accuracy targets are from what these
learners reach as data grow: a curve that flattens below a target says the target is beyond
what they read from these sensors, not beyond 11 subjects. Writes ``learning_curve.{json,md}``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from ornurse.experiments.corpora import (
    config_record,
    fingerprint,
    machine,
    subset,
    write_json_and_markdown,
)

SHOWN_TAUS = ("0.1", "0.5", "1.0")


@dataclass(frozen=True)
class LearningCurveConfig:
    subjects: tuple[int, ...] = field(default=(12, 24, 48),
                                        metadata={"help": "corpus sizes, in subjects (each >= folds)"})
    methods: tuple[str, ...] = field(default=("ttsnet", "no-snn", "rf-stats"),
                                       metadata={"help": "methods"})
    folds: int = field(default=12, metadata={"help": "held-out subjects S01.. (the same in every corpus)"})
    quick: bool = field(default=False, metadata={"help": "the quick protocol's settings (default: full)"})
    jobs: int = field(default=1, metadata={"help": "folds run in parallel"})
    seed: int = field(default=0, metadata={"help": "random seed of the corpora and the models", "min": 0})


CONFIG = LearningCurveConfig


def run_learning_curve(config: LearningCurveConfig = LearningCurveConfig()) -> dict:
    from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
    from ttsnet.errors import ConfigError
    from ttsnet.evaluate import EvalConfig, evaluate

    if config.folds < 2 or any(int(n) < config.folds for n in config.subjects):
        raise ConfigError(f"learning_curve: every corpus size needs at least the "
                          f"{config.folds} subjects held out (and at least 2 held out), got "
                          f"{config.subjects}")
    options = dict(methods=tuple(config.methods), seed=config.seed, max_folds=config.folds)
    eval_config = EvalConfig.quick_config(**options) if config.quick else EvalConfig(**options)
    rows, reference = [], None
    for n in sorted(int(n) for n in config.subjects):
        corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=n, seed=config.seed)).corpus()
        held_out = corpus.subjects[: config.folds]
        part = subset(corpus, held_out)
        # The claim "the same held-out subjects" is checked, not assumed.
        if reference is None:
            reference = (held_out, fingerprint(part))
        elif (held_out, fingerprint(part)) != reference:
            raise RuntimeError(f"learning_curve: the held-out subjects of the {n}-subject corpus "
                               "differ from those of the smallest one")
        start = time.perf_counter()
        results = evaluate(corpus, eval_config, n_jobs=config.jobs, progress=True)
        rows.append({"subjects": n, "training_subjects": n - 1, "events": len(corpus.events),
                     "held_out_events": len(part.events),
                     "seconds": round(time.perf_counter() - start, 1),
                     "methods": results["methods"]})
    return {"config": config_record(config),
            "held_out": list(reference[0]), "rows": rows, "machine": machine()}


def _cell(value) -> str:
    return "-" if value is None else f"{value:.3f}"


def markdown(results: dict) -> str:
    from ornurse.experiments.figure14 import LABELS, paired_table

    cfg, m = results["config"], results["machine"]
    held = results["held_out"]
    lines = [f"`{results.get('command', '')}`", "",
             f"The same {len(held)} held-out subjects ({held[0]}..{held[-1]}: the first subjects "
             f"of every corpus, identical in each, checked), "
             f"{'quick' if cfg['quick'] else 'full'} protocol, "
             f"synthetic surgeon seed {cfg['seed']}; each row adds training subjects only. "
             "Mean over the held-out subjects; AUC is the area under F1(tau) over all taus.", "",
             "| method | training subjects | F1@" + " | F1@".join(SHOWN_TAUS) + " | AUC | ROC@"
             + " | ROC@".join(SHOWN_TAUS) + " |",
             "|---|---|" + "---|" * (2 * len(SHOWN_TAUS) + 1)]
    for name in cfg["methods"]:
        for row in results["rows"]:
            r = row["methods"][name]
            roc = r.get("roc_auc", {})
            lines.append(f"| {LABELS.get(name, name)} | {row['training_subjects']} | "
                         + " | ".join(_cell(r["f1"].get(k)) for k in SHOWN_TAUS)
                         + f" | {r['auc']:.3f} | "
                         + " | ".join(_cell(roc.get(k)) for k in SHOWN_TAUS) + " |")
    if "ttsnet" in cfg["methods"] and len(cfg["methods"]) > 1:
        lines += ["", "TTSNet minus each other method, fold by fold on the same held-out "
                  "subjects (mean difference, folds where TTSNet is ahead, two-sided Wilcoxon "
                  "signed-rank p):"]
        for row in results["rows"]:
            lines += ["", f"{row['training_subjects']} training subjects:", "",
                      paired_table(row["methods"])]
    lines += ["", "Run time per corpus size (all methods, " f"{cfg['jobs']} job(s), {m['cores']} cores): "
              + ", ".join(f"{row['subjects']} subjects {row['seconds']:.0f} s" for row in results["rows"])
              + "."]
    return "\n".join(lines) + "\n"


def write_learning_curve(results: dict, directory: Path) -> list[Path]:
    return write_json_and_markdown(results, directory, "learning_curve", markdown)
