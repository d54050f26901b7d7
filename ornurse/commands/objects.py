"""``ornurse objects CORPUS_DIR --out objects.json``: leave-one-subject-out next-instrument
prediction (paper Table 3, the back-off trigram count table and the robot's calibrated model).
Reads only meta.json and events.csv; an events-only corpus (``"channels": []``, no signals.csv)
is enough. The Table 3 methods are trained without over-sampling unless ``--paper`` is given
(the paper over-samples their training classes); the report says which."""

from __future__ import annotations

import json
from pathlib import Path

from ornurse.commands import comma_names, help_text, writable_file


def register(subparsers) -> None:
    from ttsnet.next_instrument import METHODS

    p = subparsers.add_parser("objects", help="leave-one-subject-out next-instrument prediction",
                              description=help_text(__doc__))
    p.add_argument("corpus", type=Path, metavar="CORPUS_DIR")
    p.add_argument("--out", type=writable_file, required=True, help="results JSON file to write")
    p.add_argument("--methods", type=comma_names, default=None,
                   help=f"comma-separated, of {','.join(METHODS)} (default: all)")
    p.add_argument("--paper", action="store_true",
                   help="train the Table 3 methods on randomly over-sampled classes (section V.D)")
    p.add_argument("--jobs", type=int, default=1, help="folds run in parallel")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args) -> int:
    from ornurse.experiments.table3 import method_table
    from ttsnet.corpus import load_corpus
    from ttsnet.next_instrument import METHODS, evaluate_next_instrument

    corpus = load_corpus(args.corpus, signals=False)
    methods = METHODS if args.methods is None else args.methods  # "" names none: an error
    results = evaluate_next_instrument(corpus, methods=methods, seed=args.seed, n_jobs=args.jobs,
                                       oversample=args.paper)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"protocol: {results['protocol']}")
    print(method_table(results))
    print(f"wrote {args.out} ({results['runtime_s']:.1f} s wall, {results['cpu_s']:.1f} s CPU)")
    return 0
