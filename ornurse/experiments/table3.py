"""Table 3 and the robot's next-instrument model: leave-one-subject-out prediction of the next
requested instrument, with the Bayes limit of the synthetic surgeon's grammar.

``ttsnet.next_instrument.evaluate_next_instrument`` scores the six Table 3 methods (the
paper's protocol over-samples their training classes; ``no_oversampling`` trains them on the
classes as they come), the back-off trigram count table (``counts``) and the robot's calibrated
n-gram (``robot``). The corpus is read as an events-only corpus: the default synthetic corpus is
written without its channels and signals and read back, so only meta.json and events.csv count.

The Bayes limit: no predictor that sees only the trial's requests so far can beat the grammar's
own predictive distribution P(next | every request so far) for a new subject, whose habits are
unknown (drawn from the population, or_env/procedure.py). It is estimated by Monte Carlo:
``bayes_trials`` trials, each from a freshly drawn subject, give the table of next-request
frequencies of every prefix; that table then predicts the corpus's requests (``bayes`` in the
table, same folds) and ``bayes_trials // 5`` fresh Monte Carlo trials (its expectation).
Written as ``table3.{json,md,png}`` (paper protocol) or ``next_instrument.{json,md,png}``.
"""

from __future__ import annotations

import json
import tempfile
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ornurse.experiments.corpora import experiment_corpus, machine
from ornurse.experiments.paired import paired_cells
from ttsnet.corpus import Corpus, load_corpus, save_corpus
from ttsnet.errors import InputError
from ttsnet.next_instrument import (
    METHODS,
    NgramConfig,
    NgramModel,
    evaluate_next_instrument,
    fit_robot,
    log_loss,
    score_predictions,
    top_k_accuracy,
    weighted_f1,
)
from ttsnet.next_instrument.ngram import config_to_dict

NGRAM_FIELDS = ("context", "smoothing", "discount", "run_length", "temperature")
CLOSE_CALL_P = 0.6  # a request is a close call where the Bayes limit's top probability is below this

LABELS = {"hmm": "HMM (per instrument)", "naive_bayes": "Naive Bayes", "linear_svm": "Linear SVM",
          "rbf_svm": "RBF SVM", "decision_tree": "Decision tree", "random_forest": "Random forest",
          "counts": "Back-off trigram counts", "robot": "Robot (calibrated model)",
          "bayes": "Bayes limit (true grammar)"}
# Weighted F1 on the paper's recordings (Zhou & Wachs, Table 3); the paper gives a spread only
# for the HMM.
PAPER = {"hmm": "0.932 +- 0.010", "decision_tree": "0.900", "random_forest": "0.899",
         "rbf_svm": "0.888", "linear_svm": "0.877", "naive_bayes": "0.766"}


@dataclass(frozen=True)
class Table3Config:
    corpus: Path | None = field(default=None, metadata={
        "help": "corpus directory, meta.json + events.csv (default: the synthetic default corpus)"})
    no_oversampling: bool = field(default=False, metadata={
        "help": "train the Table 3 methods without the paper's random over-sampling"})
    methods: tuple[str, ...] = field(default=METHODS, metadata={"help": "methods"})
    jobs: int = field(default=2, metadata={"help": "folds run in parallel"})
    seed: int = field(default=0, metadata={"help": "random seed", "min": 0})
    bayes_trials: int = field(default=100_000, metadata={
        "help": "Monte Carlo trials of the grammar for the Bayes limit (synthetic corpus only; "
                "0: no limit)", "min": 0})
    fresh_draws: int = field(default=20, metadata={
        "help": "draws of fresh training subjects from the grammar for the robot's reference "
                "without leave-one-subject-out (synthetic corpus only; 0: none)", "min": 0})


CONFIG = Table3Config


def events_only(corpus: Corpus) -> Corpus:
    """``corpus`` without channels and recordings (its events alone)."""
    return Corpus(corpus.rate_hz, [], list(corpus.instruments), list(corpus.events))


def run_table3(config: Table3Config = Table3Config()) -> dict:
    """Evaluate every method of ``config`` (and the Bayes limit on the synthetic corpus)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = config.corpus
        corpus, note = experiment_corpus(path, config.seed, signals=False)
        if path is None:
            path = Path(tmp) / "corpus"
            save_corpus(events_only(corpus), path)  # read back: meta.json + events.csv suffice
        corpus = load_corpus(path, signals=False)
        started_on = machine()
        limit = config.corpus is None and config.bayes_trials > 0
        results = evaluate_next_instrument(corpus, methods=config.methods, seed=config.seed,
                                           n_jobs=config.jobs,
                                           oversample=not config.no_oversampling, progress=True,
                                           return_proba=limit)
    results.update(corpus_note=note, machine=started_on, n_jobs=config.jobs,
                   synthetic=config.corpus is None)
    if limit:
        chosen = [NgramConfig(**{k: fold[k] for k in NGRAM_FIELDS})
                  for fold in results.get("robot_selection", [])]
        held_out = {m: r.pop("proba") for m, r in results["methods"].items()}
        results["bayes_limit"] = bayes_limit(corpus, config.bayes_trials, config.seed,
                                             max(chosen, key=chosen.count) if chosen else None,
                                             held_out, config.fresh_draws)
    return results


def bayes_limit(corpus: Corpus, n_trials: int, seed: int,
                ngram: NgramConfig | None = None,
                held_out: dict[str, np.ndarray] | None = None, fresh_draws: int = 0) -> dict:
    """The synthetic grammar's predictive distribution, by Monte Carlo, scored on ``corpus``
    (leave-one-subject-out folds are moot: it is not trained on the corpus) and on fresh
    Monte Carlo trials. With ``ngram`` (the robot's n-gram), that n-gram is also counted on
    the fresh trials and scored on ``corpus``: how close the model class comes to the limit
    when data is plentiful (``ngram_on_grammar``).

    ``held_out`` (method -> its leave-one-subject-out probabilities of the corpus's requests)
    and ``fresh_draws`` separate two things that keep a learner from the limit:
    ``fresh_subjects`` refits the robot on as many training subjects and trials as a fold has,
    drawn fresh from the grammar ``fresh_draws`` times, and scores it on every corpus subject
    (how much a score moves with which surgeons a model learnt from); ``close_calls`` gives
    each method's top-1 on the requests where the limit's own top probability is below
    :data:`CLOSE_CALL_P` (a branch of the grammar whose outcome is a habit that differs
    between subjects)."""
    from or_env.procedure import sample_preferences, sample_requests
    from or_env.surgeon import SurgeonConfig

    grammar = SurgeonConfig().grammar
    ids = {name: i for i, name in enumerate(corpus.instruments)}
    rng = np.random.default_rng([seed, 2026])

    def trial(prefs=None) -> list[int]:
        names = sample_requests(rng, prefs or sample_preferences(rng, grammar), grammar)
        missing = [n for n in names if n not in ids]
        if missing:
            raise InputError(f"the grammar requests {missing}, not in the corpus instruments")
        return [ids[n] for n in names]

    table: dict[tuple[int, ...], np.ndarray] = defaultdict(lambda: np.zeros(len(ids)))
    for _ in range(n_trials):
        seq = trial()
        for k, target in enumerate(seq):
            table[tuple(seq[:k])][target] += 1
    uniform = np.full(len(ids), 1.0 / len(ids))

    def predict(seqs: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
        rows = [table[tuple(s[:k])] / table[tuple(s[:k])].sum() if tuple(s[:k]) in table
                else uniform for s in seqs for k in range(len(s))]
        return np.asarray(rows), np.asarray([t + 1 for s in seqs for t in s])

    sequences = corpus.instrument_sequences()
    keys = [k for k, names in sequences.items() if names]
    proba, y = predict([[ids[n] for n in sequences[k]] for k in keys])
    groups = np.asarray([k[0] for k in keys for _ in sequences[k]])
    subjects = sorted(set(groups))
    fresh = [trial() for _ in range(max(1, n_trials // 5))]
    fresh_proba, fresh_y = predict(fresh)
    extra = {}
    if ngram is not None:
        ngram = replace(ngram, temperature=1.0)  # the temperature corrects small-data counts
        counted = NgramModel(len(ids), ngram.context).fit([[i + 1 for i in s] for s in fresh])
        p = counted.proba_rows([[ids[n] + 1 for n in sequences[k]] for k in keys], ngram)
        extra["ngram_on_grammar"] = {"config": config_to_dict(ngram), "trials": len(fresh),
                                     "corpus": score_predictions(p, y, groups,
                                                                 subjects)}
    if held_out or fresh_draws:
        close = proba.max(axis=1) < CLOSE_CALL_P
        extra["close_calls"] = {"threshold": CLOSE_CALL_P, "requests": int(close.sum()),
                                "top1": {m: _top1(p, y, close)
                                         for m, p in {**(held_out or {}), "bayes": proba}.items()}}
    if fresh_draws:
        n_subjects = len(subjects) - 1
        per_subject = max(1, round(len(keys) / len(subjects)))
        draws = []
        for _ in range(int(fresh_draws)):
            train = {}
            for s in range(n_subjects):
                prefs = sample_preferences(rng, grammar)
                train.update({(f"fresh{s}", t): [i + 1 for i in trial(prefs)]
                              for t in range(1, per_subject + 1)})
            robot, _ = fit_robot(train, len(ids))
            p = robot.proba_rows([[ids[n] + 1 for n in sequences[k]] for k in keys])
            draws.append({**{k: v for k, v in score_predictions(p, y, groups, subjects)
                             .items() if k in ("median", "f1_pooled", "top1", "log_loss")},
                          "close_calls_top1": _top1(p, y, close)})
        extra["fresh_subjects"] = {"draws": draws, "subjects": n_subjects,
                                   "trials_per_subject": per_subject,
                                   **{k: {"mean": float(np.mean([d[k] for d in draws])),
                                          "sd": float(np.std([d[k] for d in draws])),
                                          "min": float(np.min([d[k] for d in draws])),
                                          "max": float(np.max([d[k] for d in draws]))}
                                      for k in draws[0] if draws[0][k] is not None}}
    return {**extra, "monte_carlo_trials": n_trials, "prefixes": len(table),
            "corpus": score_predictions(proba, y, groups, subjects),
            "expected": {"trials": max(1, n_trials // 5), "requests": int(fresh_y.size),
                         "top1": top_k_accuracy(fresh_proba, fresh_y, 1),
                         "top2": top_k_accuracy(fresh_proba, fresh_y, 2),
                         "f1_weighted": weighted_f1(fresh_proba, fresh_y),
                         "log_loss": log_loss(fresh_proba, fresh_y)}}


def _top1(proba: np.ndarray, y: np.ndarray, mask: np.ndarray) -> float | None:
    """Top-1 accuracy over the requests of ``mask`` (ids ``y`` 1..V); None if there are none."""
    return top_k_accuracy(proba[mask], y[mask], 1) if mask.any() else None


def method_table(results: dict) -> str:
    """One row per method: weighted F1 median +- MAD over folds (Table 3), pooled top-1/top-2
    accuracy, log loss, Brier score, ECE and the commitments at p >= 0.9. Shared by
    ``ornurse objects`` and this experiment's markdown."""
    rows = dict(results["methods"])
    if "bayes_limit" in results:
        rows["bayes"] = results["bayes_limit"]["corpus"]
    lines = ["| method | weighted F1 median +- MAD | pooled F1 | top-1 | top-2 | log loss | Brier | "
             "ECE | p >= 0.9: share, right | CPU s |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, m in rows.items():
        commit = m["commit"]
        right = "-" if commit["accuracy"] is None else f"{commit['accuracy']:.3f}"
        cpu = f"{m['cpu_s']:.0f}" if "cpu_s" in m else "-"
        lines.append(f"| {LABELS.get(name, name)} | {m['median']:.3f} +- {m['mad']:.3f} | "
                     f"{m['f1_pooled']:.3f} | {m['top1']:.3f} | {m['top2']:.3f} | "
                     f"{m['log_loss']:.3f} | {m['brier']:.3f} | {m['ece']:.3f} | "
                     f"{commit['coverage']:.2f}, {right} | {cpu} |")
    return "\n".join(lines)


def paired_f1_table(results: dict, reference: str = "robot") -> str:
    """Per-fold weighted-F1 differences of ``reference`` against every other method and the
    Bayes limit (markdown)."""
    rows = dict(results["methods"])
    if "bayes_limit" in results:
        rows["bayes"] = results["bayes_limit"]["corpus"]
    mine = {f["subject"]: f["f1"] for f in rows[reference]["folds"]}
    lines = ["| method | weighted F1: difference | robot ahead | p |", "|---|---|---|---|"]
    for name, m in rows.items():
        if name == reference:
            continue
        cells = paired_cells(mine, {f["subject"]: f["f1"] for f in m["folds"]})
        lines.append(f"| {LABELS.get(name, name)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def reliability_markdown(method: dict) -> str:
    """The reliability table of one method: top-1 probability bins against observed accuracy."""
    lines = ["| top-1 probability | requests | mean probability | right |", "|---|---|---|---|"]
    for row in method["reliability"]:
        if row["n"]:
            lines.append(f"| {row['lo']:.1f}-{row['hi']:.1f} | {row['n']} | "
                         f"{row['confidence']:.3f} | {row['accuracy']:.3f} |")
    return "\n".join(lines)


def markdown(results: dict) -> str:
    corpus, m = results["corpus"], results["machine"]
    lines = [f"`{results.get('command', '')}`", "",
             f"{results['corpus_note']}, read as an events-only corpus (meta.json + events.csv): "
             f"{corpus['requests']} instrument requests in {corpus['trials']} trials of "
             f"{corpus['subjects']} subjects, {len(corpus['instruments'])} instruments. "
             f"Protocol: **{results['protocol']}**. Leave-one-subject-out: weighted F1 per held-out "
             f"subject, median +- MAD over the {corpus['subjects']} folds (Table 3); pooled "
             f"weighted F1, top-1/top-2 accuracy, log loss (nats), Brier score, expected "
             f"calibration error (10 bins of the top-1 probability) and the share of requests "
             f"predicted with p >= 0.9 with how often those were right, over all held-out "
             f"requests pooled; CPU seconds over the {corpus['subjects']} folds. All methods together: "
             f"{results['cpu_s']:.0f} s of CPU, {results['runtime_s']:.0f} s wall with "
             f"n_jobs={results['n_jobs']} on {m['cores']} cores (load average {m['load_1min']:.1f} "
             f"when it started).", "", method_table(results), ""]
    table3 = [n for n in PAPER if n in results["methods"]]
    if table3:
        lines += ["Paper (real recordings, over-sampled), weighted F1: "
                  + ", ".join(f"{LABELS[n]} {PAPER[n]}" for n in table3) + ".", ""]
    if "hmm_convergence" in results:
        conv = results["hmm_convergence"]
        lines += [f"HMM Baum-Welch: {conv['not_converged']} of {conv['fits']} kept "
                  f"per-instrument fits stopped at the iteration cap rather than on the tolerance.",
                  ""]
    if "robot_selection" in results:
        chosen: dict[str, int] = {}
        for fold in results["robot_selection"]:
            key = (f"{fold['smoothing']}, context {fold['context']}"
                   + (f", D {fold['discount']:g}" if fold["smoothing"] != "witten_bell" else "")
                   + (", run-length level" if fold["run_length"] else "")
                   + f", temperature {fold['temperature']:.2f}"
                   + (f"; mixed {fold['ngram_weight']:.1f} : {1 - fold['ngram_weight']:.1f} "
                      f"with the feature regression (C {fold['feature_C']:g})"
                      if fold.get("feature_C") is not None else "; n-gram alone"))
            chosen[key] = chosen.get(key, 0) + 1
        lines += ["Robot model chosen on each fold's training subjects alone (inner "
                  "leave-one-subject-out log loss; candidates: the n-grams, a logistic "
                  "regression over counts so far, position, run length and a trial cache, "
                  "and their mixture): "
                  + "; ".join(f"{k} ({n} of {len(results['robot_selection'])} folds)"
                              for k, n in chosen.items()) + ".", "",
                  "Robot reliability (held-out requests pooled):", "",
                  reliability_markdown(results["methods"]["robot"]), ""]
    if "robot" in results["methods"]:
        lines += ["The robot's weighted F1 against the others, fold by fold (the same held-out "
                  "subjects; robot minus the method, mean over folds, folds where the robot is "
                  "ahead, two-sided Wilcoxon signed-rank p): a median over 12 folds moves with "
                  "a few requests, the paired differences show whether a gap is more than that.",
                  "", paired_f1_table(results), ""]
    if "bayes_limit" in results:
        b = results["bayes_limit"]
        e = b["expected"]
        lines += [f"Bayes limit: the grammar's own P(next | requests so far) for an unseen "
                  f"subject, from {b['monte_carlo_trials']} Monte Carlo trials "
                  f"({b['prefixes']} prefixes), scored on this corpus (row above) and on "
                  f"{e['trials']} fresh trials: top-1 {e['top1']:.3f}, top-2 {e['top2']:.3f}, "
                  f"weighted F1 {e['f1_weighted']:.3f}, log loss {e['log_loss']:.3f}.", ""]
        if "ngram_on_grammar" in b:
            g, c = b["ngram_on_grammar"], b["ngram_on_grammar"]["corpus"]
            lines += [f"The robot's n-gram ({g['config']['smoothing']}, context "
                      f"{g['config']['context']}"
                      + (", run-length level" if g["config"]["run_length"] else "")
                      + f", temperature 1) counted on {g['trials']} Monte Carlo trials instead of "
                      f"{corpus['subjects'] - 1} training subjects scores on this corpus: weighted F1 median "
                      f"{c['median']:.3f} +- {c['mad']:.3f}, pooled {c['f1_pooled']:.3f}, top-1 "
                      f"{c['top1']:.3f}, log loss {c['log_loss']:.3f}: its contexts see nearly "
                      f"what the limit sees.", ""]
        lines += _fresh_and_close_calls(b, corpus["subjects"])
    lines.append("Our numbers come from the synthetic corpus (its stochastic request grammar, "
                 "or_env/procedure.py), not from the paper's recordings; the paper's are printed "
                 "beside them as anchors only." if results.get("synthetic", True) else
                 "The paper's numbers come from its own recordings, not from this corpus: they "
                 "are printed beside ours as anchors only.")
    return "\n".join(lines) + "\n"


def _fresh_and_close_calls(b: dict, n_subjects: int) -> list[str]:
    """What keeps the leave-one-subject-out robot from the limit (:func:`bayes_limit`)."""
    lines = []
    if "fresh_subjects" in b:
        f = b["fresh_subjects"]

        def cell(key: str) -> str:
            return f"{f[key]['mean']:.3f} +- {f[key]['sd']:.3f}"

        lines += [f"How much a score moves with which surgeons the model learnt from: the robot "
                  f"refitted on {f['subjects']} subjects x {f['trials_per_subject']} trials drawn "
                  f"fresh from the grammar (as much data as a fold has, none of it from this "
                  f"corpus), {len(f['draws'])} draws, each scored on every subject of this "
                  f"corpus; mean +- sd over the draws: weighted F1 median {cell('median')} "
                  f"(from {f['median']['min']:.3f} to {f['median']['max']:.3f}), pooled "
                  f"{cell('f1_pooled')}, top-1 {cell('top1')}, log loss {cell('log_loss')}.", ""]
    if "close_calls" in b:
        c = b["close_calls"]
        top1 = {**c["top1"]}
        fresh = b.get("fresh_subjects", {}).get("close_calls_top1")
        if fresh:
            top1[f"robot trained on fresh subjects (mean of the draws; sd {fresh['sd']:.3f})"] = \
                fresh["mean"]
        lines += [f"Close calls: the {c['requests']} requests where the limit's own top "
                  f"probability is below {c['threshold']:g}, branches of the grammar decided by a "
                  f"habit that differs between subjects. Top-1 there: "
                  + ", ".join(f"{LABELS.get(m, m)} {v:.3f}" for m, v in top1.items()
                              if v is not None)
                  + f". A fold's training subjects are the other {n_subjects - 1} of the same "
                  f"{n_subjects}, so at such a branch their majority leans, if anything, away "
                  f"from the held-out subject's own habit; fresh subjects' does not.", ""]
    return lines


def plot_reliability(results: dict, path: Path) -> None:
    """Observed accuracy against mean top-1 probability per bin (marker area ~ requests in the
    bin), for the robot, the count table, the per-instrument HMM and the Bayes limit (those
    present), with the diagonal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = {name: results["methods"][name] for name in ("robot", "counts", "hmm")
              if name in results["methods"]}
    if "bayes_limit" in results:
        curves["bayes"] = results["bayes_limit"]["corpus"]
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot([0, 1], [0, 1], color="grey", ls="--", lw=1, label="perfect calibration")
    for name, m in curves.items():
        rows = [r for r in m["reliability"] if r["n"]]
        x, y = [r["confidence"] for r in rows], [r["accuracy"] for r in rows]
        line, = ax.plot(x, y, lw=1, label=f"{LABELS[name]} (ECE {m['ece']:.3f})")
        ax.scatter(x, y, s=[4 + r["n"] / 2 for r in rows], color=line.get_color(), zorder=3)
    ax.set_xlabel("predicted probability of the top-1 instrument (bin mean)")
    ax.set_ylabel("observed frequency of the top-1 instrument")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.05)
    protocol = "paper protocol" if results["oversample"] else "no over-sampling"
    ax.set_title(f"Next-instrument reliability, held-out requests ({protocol})", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_table3(results: dict, directory: Path) -> list[Path]:
    """``table3.{json,md,png}`` for the paper's protocol, else ``next_instrument.*``."""
    directory.mkdir(parents=True, exist_ok=True)
    stem = "table3" if results["oversample"] else "next_instrument"
    paths = [directory / f"{stem}.{ext}" for ext in ("json", "md", "png")]
    paths[0].write_text(json.dumps(results, indent=2))
    paths[1].write_text(markdown(results))
    if any(name in results["methods"] for name in ("robot", "counts", "hmm")):
        plot_reliability(results, paths[2])
    else:
        paths.pop()
    return paths
