"""``ornurse corpus``: make, check and plot corpus directories, and rank their features (see docs/CORPUS.md)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ttsnet.corpus import EVENTS_FILE, META_FILE, SIGNALS_FILE, load_corpus, save_corpus
from ornurse.commands import figure_file, positive_int, writable_dir
from ttsnet.errors import InputError


def register(subparsers) -> None:
    parser = subparsers.add_parser("corpus", help="make, check or plot a corpus directory, or rank "
                                                   "its features")
    sub = parser.add_subparsers(dest="corpus_command", metavar="ACTION", required=True)

    make = sub.add_parser("make", help="write the synthetic surgeon's corpus")
    make.add_argument("out_dir", type=writable_dir, metavar="OUT_DIR")
    make.add_argument("--subjects", type=positive_int, default=12,
                      help="number of subjects (default 12)")
    make.add_argument("--trials", type=positive_int, default=5,
                      help="trials per subject (default 5)")
    make.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    make.add_argument("--difficulty", default="default",
                      help="easy, default or hard (docs/CORPUS.md)")
    make.add_argument("--force", action="store_true",
                      help="overwrite the corpus files already in OUT_DIR")
    make.set_defaults(func=_make)

    check = sub.add_parser("check", help="validate a corpus and print its statistics")
    check.add_argument("dir", type=Path, metavar="DIR")
    check.add_argument("--json", action="store_true", help="print the statistics as JSON")
    check.add_argument("--events-only", action="store_true",
                       help="check meta.json and events.csv alone, as next-instrument prediction "
                            "reads them (every subject needs an instrument request)")
    check.set_defaults(func=_check)

    plot = sub.add_parser("plot", help="draw the channels of one trial with its events shaded")
    plot.add_argument("dir", type=Path, metavar="DIR")
    plot.add_argument("--subject", required=True)
    plot.add_argument("--trial", type=int, required=True)
    plot.add_argument("--out", type=figure_file, required=True, metavar="FILE.png")
    plot.set_defaults(func=_plot)

    features = sub.add_parser("features", help="rank the filter-bank features by chi-square "
                                               "(the paper's Table 2)")
    features.add_argument("dir", type=Path, metavar="DIR")
    features.add_argument("--m", type=positive_int, default=10, help="rows to print (default 10)")
    features.set_defaults(func=_features)


def _make(args: argparse.Namespace) -> int:
    from or_env.surgeon import SurgeonConfig, SyntheticSurgeon  # app layer may use or_env

    t0 = time.perf_counter()
    present = [name for name in (META_FILE, SIGNALS_FILE, EVENTS_FILE)
               if (args.out_dir / name).exists()]
    if present and not args.force:  # it may hold recordings of real people
        raise InputError(f"{args.out_dir} already holds a corpus ({', '.join(present)}); pass "
                         f"--force to overwrite it")
    config = SurgeonConfig(n_subjects=args.subjects, n_trials=args.trials,
                           difficulty=args.difficulty, seed=args.seed)
    corpus = SyntheticSurgeon(config).corpus()
    save_corpus(corpus, args.out_dir)
    stats = corpus.statistics()
    print(f"wrote {args.out_dir}: {stats['n_recordings']} recordings, {stats['n_frames']} frames, "
          f"{stats['events_per_label']['give']} give / {stats['events_per_label']['keep']} keep "
          f"events ({time.perf_counter() - t0:.1f} s)")
    return 0


def _check(args: argparse.Namespace) -> int:
    corpus = load_corpus(args.dir, signals=not args.events_only)
    if args.events_only:
        from ttsnet.next_instrument import check_requests

        check_requests(corpus)
    stats = corpus.statistics()
    if args.json:
        print(json.dumps(stats, indent=1))
        return 0
    lab = stats["events_per_label"]
    lengths = stats["event_length_frames"]
    print(f"{args.dir}: OK")
    print(f"  rate {stats['rate_hz']:g} Hz, {stats['n_channels']} channels, "
          f"{stats['n_instruments']} instruments")
    print(f"  {stats['n_subjects']} subjects, {stats['n_recordings']} recordings"
          + (f", {stats['n_frames']} frames ({stats['duration_s'] / 60:.1f} min), "
             f"dropouts {100 * stats['dropout_fraction']:.2f} %" if stats["has_signals"]
             else " (signals.csv not read: --events-only)" if args.events_only
             else " (no signals.csv)"))
    print(f"  events: {stats['n_events']} ({lab['give']} give, {lab['keep']} keep), length "
          f"{lengths['min']}-{lengths['max']} frames (mean {lengths['mean']:.1f})")
    unnamed = lab["give"] - sum(stats["requests_per_instrument"].values())
    print("  requests: "
          + ", ".join(f"{k} {v}" for k, v in stats["requests_per_instrument"].items())
          + (f"; {unnamed} give events name no instrument" if unnamed else ""))
    for subject, counts in stats["events_per_subject"].items():
        print(f"  {subject}: {counts['give']} give, {counts['keep']} keep")
    return 0


def _features(args: argparse.Namespace) -> int:
    from ttsnet.filters import feature_table, rank_features
    from ttsnet.preprocess import make_preprocessor

    corpus = load_corpus(args.dir)
    if not corpus.has_signals:
        raise InputError(f"{args.dir}: has no signals.csv; ranking features needs the cue streams")
    keys = sorted(corpus.recordings)
    signals = [corpus.recordings[k].signals for k in keys]
    pre = corpus.with_signals(dict(zip(keys, make_preprocessor().fit(signals).transform(signals))))
    ranked = rank_features(pre.event_segments(), pre.labels(), pre.channels)
    print(f"{args.dir}: chi-square of each (channel, filter) feature against give/keep, "
          "preprocessing fitted on the whole corpus")
    print(feature_table(ranked, pre.channels, m=args.m))
    return 0


def _plot(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    corpus = load_corpus(args.dir)
    key = (args.subject, args.trial)
    if key not in corpus.recordings:
        raise InputError(f"{args.dir}: no recording {args.subject}/{args.trial} (have "
                         f"{sorted(corpus.recordings)[:5]}...)" if corpus.recordings
                         else f"{args.dir}: the corpus has no signals.csv to plot")
    x = corpus.recordings[key].signals
    t = np.arange(x.shape[0]) / corpus.rate_hz
    m = len(corpus.channels)
    fig, axes = plt.subplots(m, 1, figsize=(14, 0.45 * m + 1), sharex=True)
    axes = np.atleast_1d(axes)
    colours = {"give": "tab:red", "keep": "tab:blue"}
    for j, ax in enumerate(axes):
        ax.plot(t, x[:, j], lw=0.5, color="k")
        for e in corpus.events_of(*key):
            ax.axvspan(e.start / corpus.rate_hz, e.end / corpus.rate_hz,
                       color=colours[e.label], alpha=0.25, lw=0)
        ax.set_ylabel(corpus.channels[j], rotation=0, ha="right", va="center", fontsize=6)
        ax.tick_params(labelsize=5)
        ax.set_yticks([])
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"{args.subject} trial {args.trial}: give (red) / keep (blue) events")
    fig.tight_layout(h_pad=0)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0
