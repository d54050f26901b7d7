"""The paper's TTSNet experiments on a corpus (section VI.C): figures 12, 13, 15, 16, the NHNF
bin sweep and the two partial-observation modes.

Without a corpus directory the synthetic default corpus (12 subjects x 5 trials, seed 0) is
used. Every experiment is leave-one-subject-out; within a fold the SNN group is trained once and
all heads (classifiers, feature subsets, bin counts, modes) are fitted on its responses to the
training events. These experiments read the paper's protocol as this project first did
(``ttsnet.model.PAPER_PARAMS``: full-event heads, centred filters, the RS-FS pair unless Fig. 13
varies it), so they reproduce the tables in docs/RESULTS.md; ``ornurse eval`` and Figure 14 use
the early-prediction defaults. Writes ``<experiment>.{json,md,png}`` for each curve experiment run
(``fig16.{md,png}`` for the firing-map raster).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from sklearn.metrics import f1_score
from sklearn.preprocessing import StandardScaler

from ttsnet.classifiers import CLASSIFIERS, best_params, fit_classifier
from ttsnet.evaluate import DEFAULT_TAUS, fold_data, summarise
from ttsnet.model import PAPER_PARAMS, TTSNetClassifier, descriptors_of
from ornurse.experiments.corpora import experiment_corpus, machine
from ttsnet.loso import run_folds
from ttsnet.errors import ConfigError
from ttsnet.report import f1_table, plot_f1_curves

KERNEL_PAIRS = [(e, i) for e in ("RS", "IB", "CH") for i in ("FS", "LTS")]
BIN_SWEEP = (5, 10, 25, 50)
EXPERIMENTS = ("fig12", "fig13", "fig15", "bins", "modes", "fig16")


def head_f1(train_x, train_y, tests, test_y, classifier, seed):
    """Fit a standardised, grid-searched head; F1 of give on each test matrix."""
    scaler = StandardScaler().fit(train_x)
    z = scaler.transform(train_x)
    params = best_params(classifier, z, train_y, seed)
    clf = fit_classifier(classifier, params, z, train_y, seed)
    return {key: float(f1_score(test_y, clf.predict(scaler.transform(x)), zero_division=0))
            for key, x in tests.items()}


def run_fold(corpus, held_out, config: "FiguresConfig", kernels=PAPER_PARAMS["kernels"], which=EXPERIMENTS):
    data = fold_data(corpus, held_out)
    model = TTSNetClassifier(**{**PAPER_PARAMS, "kernels": kernels}, n_presentations=config.n_presentations,
                             n_features=config.features, random_state=config.seed)
    model.fit(data.train_events, data.train_labels)
    taus = [f"{t:.1f}" for t in DEFAULT_TAUS]
    train_resp = model.responses(data.train_events, 1.0, "continue")
    test_resp = {(t, mode): model.responses(data.test_events, float(t), mode)
                 for t in taus for mode in (("continue", "prefix") if "modes" in which else ("continue",))}
    y, ty, seed = data.train_labels, data.test_labels, config.seed
    B = model.n_bins
    out = {}

    def desc(resp, bins, columns=None):
        d = descriptors_of(*resp, bins)
        return d if columns is None else d[:, columns]

    train_b = desc(train_resp, B)
    if "fig12" in which:
        tests = {t: desc(test_resp[t, "continue"], B) for t in taus}
        out["fig12"] = {c: head_f1(train_b, y, tests, ty, c, seed) for c in CLASSIFIERS}
    if "fig13" in which:
        tests = {t: desc(test_resp[t, "continue"], B) for t in taus}
        out["fig13"] = {"+".join(kernels): head_f1(train_b, y, tests, ty, "svm", seed)}
    if "fig15" in which:
        out["fig15"] = {}
        for j, spec in enumerate(model.feature_specs_):
            cols = np.arange(j * B, (j + 1) * B)
            tests = {t: desc(test_resp[t, "continue"], B, cols) for t in taus}
            out["fig15"][spec.name(corpus.channels)] = head_f1(train_b[:, cols], y, tests, ty, "svm", seed)
        tests = {t: desc(test_resp[t, "continue"], B) for t in taus}
        out["fig15"]["all"] = head_f1(train_b, y, tests, ty, "svm", seed)
    if "bins" in which:
        out["bins"] = {}
        for bins in BIN_SWEEP:
            tests = {t: desc(test_resp[t, "continue"], bins) for t in taus}
            out["bins"][f"B={bins}"] = head_f1(desc(train_resp, bins), y, tests, ty, "svm", seed)
    if "modes" in which:
        out["modes"] = {mode: head_f1(train_b, y, {t: desc(test_resp[t, mode], B) for t in taus},
                                      ty, "svm", seed)
                        for mode in ("continue", "prefix")}
    return out, model, data


def summarise_curves(per_fold: list[dict], subjects: list[str]) -> dict:
    """{curve: evaluate.summarise(...)} from per-fold {curve: {tau: F1}} dictionaries.

    A curve missing from some folds (fig15: the chi-square selection picks features per fold)
    is summarised over the folds that have it, and its name says in how many it was."""
    names = list(dict.fromkeys(name for fold in per_fold for name in fold))
    out = {}
    for name in names:
        folds = [{"subject": s, "f1": fold[name]} for s, fold in zip(subjects, per_fold) if name in fold]
        taus = [float(k) for k in folds[0]["f1"]]
        label = name if len(folds) == len(per_fold) else f"{name} ({len(folds)}/{len(per_fold)} folds)"
        out[label] = summarise(folds, taus)
    return out


TITLES = {"fig12": "Figure 12: base classifiers", "fig13": "Figure 13: excitatory-inhibitory kernel pairs (SVM)",
          "fig15": "Figure 15: single features and all ten", "bins": "NHNF bins B (SVM)",
          "modes": "Partial observation: continue vs prefix (SVM)"}


@dataclass(frozen=True)
class FiguresConfig:
    corpus: Path | None = field(default=None, metadata={"help": "corpus directory (default: the synthetic default corpus)"})
    only: tuple[str, ...] = field(default=EXPERIMENTS, metadata={"help": "experiments to run"})
    quick: bool = field(default=False, metadata={"help": "3 folds, 150 presentations"})
    folds: int = field(default=0, metadata={"help": "at most this many folds (0: all)", "min": 0})
    presentations: int = field(default=3600, metadata={"help": "STDP presentations per network",
                                                       "min": 1, "quick": True})
    features: int = field(default=10, metadata={"help": "networks (selected features)", "min": 1})
    seed: int = field(default=0, metadata={"help": "random seed", "min": 0})
    jobs: int = field(default=1, metadata={"help": "folds run in parallel"})

    def __post_init__(self):
        if unknown := set(self.only) - set(EXPERIMENTS):
            raise ConfigError(f"only: unknown experiments {sorted(unknown)}; expected some of {EXPERIMENTS}")

    @property
    def n_presentations(self) -> int:
        return 150 if self.quick else self.presentations

    @property
    def n_folds(self) -> int | None:
        return self.folds or (3 if self.quick else None)


CONFIG = FiguresConfig


def raster(model, data, corpus) -> dict:
    """Figure 16's data: network 1's spikes for the first six keep and six give held-out events."""
    keep = np.flatnonzero(data.test_labels == 0)[:6]
    give = np.flatnonzero(data.test_labels == 1)[:6]
    events = [data.test_events[i] for i in np.concatenate([keep, give])]
    spikes, _ = model.responses(events, 1.0, "continue")
    batch = spikes[0]
    trains = [[a.tolist() for a in batch.spikes(k)] for k in range(len(events))]
    return {"feature": model.feature_specs_[0].name(corpus.channels), "subject": data.held_out,
            "labels": ["keep"] * len(keep) + ["give"] * len(give), "spikes": trains}


@dataclass(frozen=True)
class _FoldJob:
    """What one fold computes: the experiments, the kernel pair, and whether it draws Fig. 16."""

    config: FiguresConfig
    which: tuple[str, ...]
    kernels: tuple[str, str]
    raster_subject: str | None


def _fold(corpus, held_out: str, job: _FoldJob) -> tuple[dict, dict | None]:
    scores, model, data = run_fold(corpus, held_out, job.config, kernels=job.kernels, which=job.which)
    return scores, (raster(model, data, corpus) if held_out == job.raster_subject else None)


def run_figures(config: FiguresConfig = FiguresConfig()) -> dict:
    corpus, note = experiment_corpus(config.corpus, config.seed)
    subjects = corpus.subjects[: config.n_folds] if config.n_folds else corpus.subjects
    which = config.only
    start = time.perf_counter()
    main_which = tuple(w for w in which if w not in ("fig13", "fig16"))
    per_fold, fig16 = [], None
    if main_which or "fig16" in which:
        job = _FoldJob(config, main_which, PAPER_PARAMS["kernels"], subjects[-1] if "fig16" in which else None)
        outputs = run_folds(_fold, corpus, subjects, job, n_jobs=config.jobs, progress=True)
        per_fold = [scores for scores, _ in outputs]
        fig16 = outputs[-1][1]
    meta = {"folds": len(subjects), "presentations": config.n_presentations, "seed": config.seed,
            "corpus": note, "runtime_s": time.perf_counter() - start, "machine": machine()}
    results = {"meta": meta, "curves": {name: summarise_curves([f[name] for f in per_fold], subjects)
                                        for name in main_which}}
    if fig16 is not None:
        results["fig16"] = fig16
    if "fig13" in which:
        start13 = time.perf_counter()
        curves = {}
        for pair in KERNEL_PAIRS:
            outputs = run_folds(_fold, corpus, subjects, _FoldJob(config, ("fig13",), pair, None),
                                n_jobs=config.jobs)
            curves.update(summarise_curves([scores["fig13"] for scores, _ in outputs], subjects))
            print(f"kernels {pair} done ({time.perf_counter() - start13:.0f} s)", flush=True)
        results["curves"]["fig13"] = curves
        results["meta"]["fig13_runtime_s"] = time.perf_counter() - start13
    return results


def write_figures(results: dict, directory: Path) -> list[Path]:
    """``<experiment>.{json,md,png}`` for each curve experiment, ``fig16.{md,png}`` for the raster."""
    directory.mkdir(parents=True, exist_ok=True)
    meta, command, paths = results["meta"], results.get("command", ""), []
    for name, summary in results["curves"].items():
        runtime = meta.get("fig13_runtime_s", meta["runtime_s"]) if name == "fig13" else meta["runtime_s"]
        lines = [f"### {TITLES[name]}", "", f"`{command}`", "",
                 f"{meta['folds']} leave-one-subject-out folds, {meta['presentations']} STDP presentations "
                 f"per network, {meta['corpus']}; {runtime:.0f} s.", "", f1_table(summary)]
        json_path, md_path, png_path = (directory / f"{name}.{ext}" for ext in ("json", "md", "png"))
        json_path.write_text(json.dumps({"meta": meta, "command": command, "curves": summary}, indent=2))
        md_path.write_text("\n".join(lines) + "\n")
        plot_f1_curves(summary, TITLES[name], png_path)
        paths += [json_path, md_path, png_path]
    if "fig16" in results:
        paths += figure16(results["fig16"], command, directory)
    return paths


def figure16(raster_data: dict, command: str, directory: Path) -> list[Path]:
    """Raster plots of one network's firing maps for six keep and six give held-out events."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(raster_data["spikes"])
    fig, axes = plt.subplots(2, max(1, (n + 1) // 2), figsize=(15, 5), sharex=True, sharey=True,
                             squeeze=False)
    counts = {"keep": 0, "give": 0}
    for ax, (times, neurons), label in zip(axes.ravel(), raster_data["spikes"], raster_data["labels"]):
        counts[label] += 1
        ax.scatter(times, neurons, s=0.5, c="k")
        ax.set_title(f"{label} #{counts[label]}", fontsize=8)
    fig.supxlabel("time (ms)")
    fig.supylabel("neuron")
    fig.suptitle(f"Firing maps of network 1 ({raster_data['feature']})")
    fig.tight_layout()
    png, md = directory / "fig16.png", directory / "fig16.md"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    md.write_text(f"`{command}`\n\nNetwork 1 of the SNN group ({raster_data['feature']}), frozen "
                  f"after STDP, on the first six keep and six give events of held-out subject "
                  f"{raster_data['subject']}; one dot per spike.\n")
    return [md, png]
