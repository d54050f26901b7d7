"""``ornurse objects CORPUS_DIR --out objects.json``: leave-one-subject-out next-instrument
prediction (paper Table 3). Reads only meta.json and events.csv."""

from __future__ import annotations

import json
from pathlib import Path

from ornurse.commands import comma_names, help_text, writable_file


def register(subparsers) -> None:
    p = subparsers.add_parser("objects", help="leave-one-subject-out next-instrument prediction",
                              description=help_text(__doc__))
    p.add_argument("corpus", type=Path, metavar="CORPUS_DIR")
    p.add_argument("--out", type=writable_file, required=True, help="results JSON file to write")
    p.add_argument("--methods", type=comma_names, default=None,
                   help="comma-separated, of hmm,naive_bayes,linear_svm,rbf_svm,decision_tree,"
                        "random_forest (default: all)")
    p.add_argument("--jobs", type=int, default=1, help="(method, fold) pairs run in parallel")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args) -> int:
    from ttsnet.corpus import load_corpus
    from ttsnet.next_instrument import METHODS, evaluate_next_instrument

    corpus = load_corpus(args.corpus, signals=False)
    results = evaluate_next_instrument(corpus, methods=args.methods or METHODS, seed=args.seed,
                                       n_jobs=args.jobs)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(format_table(results))
    print(f"wrote {args.out} ({results['runtime_s']:.1f} s wall, {results['cpu_s']:.1f} s CPU)")
    return 0


def format_table(results: dict) -> str:
    """A markdown table of the median weighted F1 and its MAD, one row per method."""
    lines = ["| method | median F1 | MAD | folds |", "|---|---|---|---|"]
    for name, m in results["methods"].items():
        lines.append(f"| {name} | {m['median']:.3f} | {m['mad']:.3f} | {len(m['folds'])} |")
    return "\n".join(lines)
