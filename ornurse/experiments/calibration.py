"""Calibrate the synthetic surgeon's difficulty with simple baselines (never with TTSNet).

For each difficulty preset: generate the corpus (12 subjects x 5 trials by default), z-normalise
each recording on its own (offline, label-free), describe every event prefix (first 10 %, 50 %,
100 % of its frames) by per-channel summary statistics (mean, std, min, max, last - first;
dropouts ignored), and score a random forest by leave-one-subject-out cross-validation: the F1
of the give class over the pooled held-out predictions (train and test on the same prefix).
Also ranks the filter bank by chi-square on the default corpus (paper Table 2 form).
Writes ``calibrate_surgeon.{json,md}``.
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from sklearn.metrics import f1_score

from ornurse.experiments.corpora import machine
from or_env.surgeon import DIFFICULTIES, SurgeonConfig, SyntheticSurgeon, default_corpus
from ttsnet.classifiers import FixedOrderForest
from ttsnet.loso import run_folds
from ttsnet.filters import feature_table, rank_features
from ttsnet.preprocess import ZNormalizer, make_preprocessor

FRACTIONS = (0.1, 0.5, 1.0)


def summary_features(segment: np.ndarray) -> np.ndarray:
    """(5 M,) per-channel mean, std, min, max, last - first of one (L x M) prefix, NaN -> 0."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN channels in short prefixes
        valid = ~np.isnan(segment)
        first = np.take_along_axis(segment, np.argmax(valid, axis=0)[None, :], axis=0)[0]
        last_i = segment.shape[0] - 1 - np.argmax(valid[::-1], axis=0)
        last = np.take_along_axis(segment, last_i[None, :], axis=0)[0]
        f = np.concatenate([np.nanmean(segment, 0), np.nanstd(segment, 0), np.nanmin(segment, 0),
                            np.nanmax(segment, 0), last - first])
    return np.nan_to_num(f, nan=0.0)


def _fold_predictions(data, held_out: str, config: "CalibrationConfig") -> tuple[np.ndarray, float]:
    X, y, groups = data
    test = groups == held_out
    rf = FixedOrderForest(n_estimators=config.trees, random_state=config.seed, n_jobs=2)
    rf.fit(X[~test], y[~test])
    pred = rf.predict(X[test])
    return pred, float(f1_score(y[test], pred, zero_division=0.0))


def loso_f1(X: np.ndarray, y: np.ndarray, groups: np.ndarray, config: "CalibrationConfig"):
    """Pooled held-out F1 of give, and the mean and sd of the per-fold F1."""
    subjects = list(dict.fromkeys(groups))
    folds = run_folds(_fold_predictions, (X, y, groups), subjects, config)
    pred = np.zeros_like(y)
    for s, (p, _) in zip(subjects, folds):
        pred[groups == s] = p
    per_fold = [f for _, f in folds]
    return float(f1_score(y, pred)), float(np.mean(per_fold)), float(np.std(per_fold))


def calibrate(difficulty: str, config: "CalibrationConfig") -> dict:
    t0 = time.perf_counter()
    corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=config.subjects, n_trials=config.trials,
                                            difficulty=difficulty, seed=config.seed)).corpus()
    t_gen = time.perf_counter() - t0
    keys = list(corpus.recordings)
    z = ZNormalizer(mode="recording").fit([corpus.recordings[k].signals for k in keys])
    normed = dict(zip(keys, z.transform([corpus.recordings[k].signals for k in keys])))
    y = corpus.labels()
    groups = np.array([e.subject for e in corpus.events])
    out = {"difficulty": difficulty, "n_give": int(y.sum()), "n_keep": int((y == 0).sum()),
           "generate_s": round(t_gen, 2),
           "always_give_f1": round(2 * y.mean() / (1 + y.mean()), 3), "rf": {}}
    for frac in FRACTIONS:
        X = np.array([summary_features(normed[e.key][e.start:e.start + max(1, int(np.ceil(frac * e.length)))])
                      for e in corpus.events])
        pooled, mean, sd = loso_f1(X, y, groups, config)
        out["rf"][f"{int(frac * 100)}%"] = {"f1_pooled": round(pooled, 3),
                                            "f1_fold_mean": round(mean, 3), "f1_fold_sd": round(sd, 3)}
        print(f"  {difficulty:>7}  prefix {int(frac * 100):>3}%  F1(give) {pooled:.3f} "
              f"(folds {mean:.3f} +- {sd:.3f})", flush=True)
    return out


def table2(seed: int) -> tuple[str, list]:
    corpus = default_corpus(seed)
    keys = list(corpus.recordings)
    pipe = make_preprocessor().fit([corpus.recordings[k].signals for k in keys])
    pre = corpus.with_signals(dict(zip(keys, pipe.transform([corpus.recordings[k].signals
                                                              for k in keys]))))
    ranked = rank_features(pre.event_segments(), pre.labels(), pre.channels)
    return feature_table(ranked, pre.channels, m=10), [
        {"rank": i + 1, "feature": s.name(pre.channels), "chi2": round(v, 3)}
        for i, (s, v) in enumerate(ranked[:10])]


@dataclass(frozen=True)
class CalibrationConfig:
    difficulties: tuple[str, ...] = field(default=tuple(DIFFICULTIES), metadata={"help": "difficulty presets"})
    subjects: int = field(default=12, metadata={"help": "subjects per corpus", "min": 2})
    trials: int = field(default=5, metadata={"help": "trials per subject", "min": 1})
    seed: int = field(default=0, metadata={"help": "random seed", "min": 0})
    trees: int = field(default=200, metadata={"help": "random-forest trees", "min": 1})


CONFIG = CalibrationConfig


def run_calibration(config: CalibrationConfig = CalibrationConfig()) -> dict:
    t0 = time.perf_counter()
    print("random forest on per-channel summary statistics, leave-one-subject-out")
    results = [calibrate(d, config) for d in config.difficulties]
    text, top = table2(config.seed)
    return {"baseline": "RandomForest(n_estimators=trees) on mean/std/min/max/last-first of each "
                        "channel over the event prefix, per-recording z-normalised; LOSO; "
                        "F1 of the give class over pooled held-out predictions",
            "machine": machine(), "results": results, "table2_default": top, "table2_text": text,
            "total_s": round(time.perf_counter() - t0, 1)}


def write_calibration(results: dict, directory: Path) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    json_path, md_path = directory / "calibrate_surgeon.json", directory / "calibrate_surgeon.md"
    json_path.write_text(json.dumps(results, indent=1) + "\n")
    md_path.write_text(markdown(results))
    return [json_path, md_path]


def markdown(report: dict) -> str:
    """The calibration table (and the Table 2 form ranking) for docs/RESULTS.md."""
    table_text = report["table2_text"]
    lines = [f"`{report.get('command', '')}` ({report['total_s']} s)", "",
             f"Baseline: {report['baseline']}.", "",
             "| difficulty | give / keep events | F1 10 % | F1 50 % | F1 100 % | always-give F1 |",
             "|---|---|---|---|---|---|"]
    for r in report["results"]:
        f = [r["rf"][k]["f1_pooled"] for k in ("10%", "50%", "100%")]
        lines.append(f"| {r['difficulty']} | {r['n_give']} / {r['n_keep']} | {f[0]:.3f} | "
                     f"{f[1]:.3f} | {f[2]:.3f} | {r['always_give_f1']:.3f} |")
    lines += ["", "Chi-square ranking of the filter bank, default corpus (paper Table 2 form):", "",
              "```", table_text, "```"]
    return "\n".join(lines) + "\n"
