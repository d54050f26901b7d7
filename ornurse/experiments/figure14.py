"""Figure 14: TTSNet against the baselines (HMM, Ishii's features + SVM, SNN-PNG), F1(tau).

Every method runs in the same leave-one-subject-out protocol, :func:`ttsnet.evaluate.evaluate`
(what ``ornurse eval --methods ttsnet,hmm,ishii,snn-png`` runs); within a fold the SNN group is
trained once and shared by TTSNet and SNN-PNG. ``quick`` is the evaluation's quick protocol.
Writes ``figure14.{json,md,png}``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence


from ornurse.experiments.corpora import experiment_corpus, machine
from ornurse.experiments.paired import paired_cells
from ttsnet.report import PAPER_TTSNET, f1_table, plot_f1_curves, ranking_table

# The paper shows the baselines only as curves in Fig. 14, without numbers, so only TTSNet's
# values (ttsnet.report.PAPER_TTSNET) are quoted.
LABELS = {"ttsnet": "TTSNet", "ttsnet-paper": "TTSNet, earlier reading (--config paper)",
          "no-snn": "same pipeline, no network (input level histogram)",
          "rf-stats": "random forest on per-channel statistics", "hmm": "HMM",
          "ishii": "Ishii et al. (SVM)", "snn-png": "SNN-PNG"}


@dataclass(frozen=True)
class Figure14Config:
    corpus: Path | None = field(default=None, metadata={"help": "corpus directory (default: the synthetic default corpus)"})
    methods: tuple[str, ...] = field(default=("ttsnet", "ttsnet-paper", "no-snn", "rf-stats", "ishii",
                                              "hmm", "snn-png"),
                                     metadata={"help": "methods"})
    quick: bool = field(default=False, metadata={"help": "the evaluation's quick protocol (3 folds)"})
    jobs: int = field(default=1, metadata={"help": "folds run in parallel"})
    seed: int = field(default=0, metadata={"help": "random seed", "min": 0})


CONFIG = Figure14Config


def run_figure14(config: Figure14Config = Figure14Config()) -> dict:
    from ttsnet.evaluate import EvalConfig, evaluate

    options = dict(methods=config.methods, seed=config.seed)
    eval_config = EvalConfig.quick_config(**options) if config.quick else EvalConfig(**options)
    corpus, note = experiment_corpus(config.corpus, config.seed)
    results = evaluate(corpus, eval_config, n_jobs=config.jobs, progress=True)
    results.update(corpus_note=note, machine=machine(), paper_ttsnet=PAPER_TTSNET)
    return results


def markdown(results: dict) -> str:
    methods, cfg, m = results["methods"], results["config"], results["machine"]
    folds = len(next(iter(methods.values()))["folds"])
    lines = [f"`{results.get('command', '')}`", "",
             f"{results['corpus_note']}; {folds} leave-one-subject-out folds, "
             f"{cfg['n_presentations']} STDP presentations x {cfg['n_features']} networks (the "
             f"inner folds choose how many of the best-ranked ones TTSNet uses); scored "
             f"by F1 of give on the first tau of each held-out event (mean over folds). Runtime "
             f"{results['runtime_s']:.0f} s for all methods together ({m['cores']} cores, load "
             f"average {m['load_15min']:.1f} over the last 15 minutes of the run).", "",
             f1_table(methods, LABELS), "",
             "ROC AUC and fraction predicted give (mean over folds; a method that predicts one "
             "class shows ROC AUC 0.5 and a give rate of 0 or 1):", "", ranking_table(methods, LABELS, taus=("0.1", "0.5", "1.0")), ""]
    if "ttsnet" in methods and len(methods) > 1:
        lines += ["TTSNet against each other method, fold by fold (the same held-out subjects): "
                  "the difference of the AUC of F1(tau) and of the ROC AUC at tau 0.1 (TTSNet "
                  "minus the method; mean over folds, folds where TTSNet is ahead, two-sided "
                  "Wilcoxon signed-rank p):", "", paired_table(methods), ""]
    heads = tau_head_table(methods, cfg.get("tau_heads", ()))
    if heads:
        lines += ["Folds in which the per-tau challenger, alone or blended with the chosen "
                  "head, answers each training fraction (the inner folds give it a fraction "
                  "only where its give-F1 there is higher, `ttsnet.heads`):", "", heads, ""]
    lines.append("Our numbers come from the synthetic corpus, not the paper's recordings; the "
                 "paper reports its baselines only as curves (Fig. 14), so only TTSNet's values "
                 "are quoted.")
    return "\n".join(lines) + "\n"


def paired_table(methods: dict, reference: str = "ttsnet") -> str:
    """Per-fold paired differences of ``reference`` against every other method (markdown)."""
    from ttsnet.evaluate import auc

    def per_fold(name: str, what: str) -> dict[str, float]:
        out = {}
        for fold in methods[name]["folds"]:
            if what == "auc":
                keys = sorted(fold["f1"], key=float)
                out[fold["subject"]] = auc([float(k) for k in keys], [fold["f1"][k] for k in keys])
            elif fold.get("roc_auc", {}).get("0.1") is not None:
                out[fold["subject"]] = fold["roc_auc"]["0.1"]
        return out

    lines = ["| method | F1(tau) AUC: difference | ahead | p | ROC@0.1: difference | ahead | p |",
             "|---|---|---|---|---|---|---|"]
    for name in methods:
        if name == reference:
            continue
        cells = [c for what in ("auc", "roc")
                 for c in paired_cells(per_fold(reference, what), per_fold(name, what))]
        lines.append(f"| {LABELS.get(name, name)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def tau_head_table(methods: dict, challengers: Sequence[str]) -> str:
    """For the methods that record per-tau answers (the TTSNet family): in how many folds one of
    ``challengers`` (the run's ``tau_heads``) answered each training fraction, and how many of
    those answers were blends with the chosen head (markdown; empty without challengers)."""
    if not challengers:
        return ""
    rows = []
    for name, method in methods.items():
        fits = [f.get("fit", {}) for f in method["folds"]]
        if not fits or not all("tau_heads" in fit for fit in fits):
            continue
        taus = sorted({t for fit in fits for t in fit["thresholds"]}, key=float)
        cells = []
        for t in taus:
            answers = [fit["tau_heads"][t] for fit in fits if t in fit["tau_heads"]]
            blends = sum("blend" in a for a in answers)
            cells.append(f"{len(answers)} of {len(fits)} ({blends} blended)")
        rows.append((LABELS.get(name, name), ", ".join(challengers), taus, cells))
    if not rows:
        return ""
    taus = rows[0][2]
    lines = ["| method | challenger | " + " | ".join(f"tau {float(t):.1f}" for t in taus) + " |",
             "|---|---|" + "---|" * len(taus)]
    lines += [f"| {label} | {kinds} | " + " | ".join(cells) + " |" for label, kinds, _, cells in rows]
    return "\n".join(lines)


def write_figure14(results: dict, directory: Path) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    paths = [directory / f"figure14.{ext}" for ext in ("json", "md", "png")]
    paths[0].write_text(json.dumps(results, indent=2))
    paths[1].write_text(markdown(results))
    plot_f1_curves(results["methods"], "Figure 14: TTSNet against the baselines", paths[2], LABELS)
    return paths
