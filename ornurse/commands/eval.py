"""``ornurse eval CORPUS_DIR --out results.json``: leave-one-subject-out early prediction."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ornurse.commands import comma_floats, comma_names, help_text, writable_file

# ttsnet.heads.HEADS, spelled out so that parsing the command line imports no model code
HEADS = ("nystroem", "linear", "rbf-svm", "trees")


def tau_heads(text: str) -> tuple[str, ...]:
    """``"trees"`` -> ``("trees",)``, ``"none"`` -> ``()`` (an argparse type)."""
    names = comma_names(text)
    if names == ("none",):
        return ()
    unknown = [n for n in names if n not in HEADS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"expected 'none' or comma-separated heads of {HEADS}, "
                                         f"got {text!r}")
    return names


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help="leave-one-subject-out F1(tau) of turn-taking methods",
                              description=help_text(__doc__))
    p.add_argument("corpus", type=Path, metavar="CORPUS_DIR")
    p.add_argument("--out", type=writable_file, required=True, help="results JSON file to write")
    p.add_argument("--methods", type=comma_names, default=("ttsnet",),
                   help="comma-separated methods of ttsnet.evaluate.METHODS: ttsnet, ttsnet-prefix, "
                        "ttsnet-paper, no-snn, rf-stats, hmm, ishii, snn-png (default: ttsnet)")
    p.add_argument("--taus", type=comma_floats, default=None,
                   help="comma-separated observed fractions in (0, 1] (default 0.1,...,1.0)")
    p.add_argument("--jobs", type=int, default=1, help="folds run in parallel (default 1)")
    p.add_argument("--backend", choices=("loky", "dask"), default="loky")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (default: start a LocalCluster)")
    p.add_argument("--quick", action="store_true",
                   help="3 folds, 150 STDP presentations, 6 networks (--config paper: its 10): a smoke run")
    p.add_argument("--config", choices=("default", "paper"), default="default",
                   help="default: causal, prefix-trained TTSNet chosen on inner folds (issue 11); "
                        "paper: this project's earlier reading (full-event training, Platt + argmax)")
    p.add_argument("--head", choices=HEADS, default="nystroem",
                   help="TTSNet's decision head in the default configuration (default nystroem)")
    p.add_argument("--tau-heads", type=tau_heads, default=None, metavar="HEADS",
                   help="comma-separated heads that may answer single training fractions instead "
                        "of --head, where the inner folds' give-F1 at that fraction is higher "
                        "(default: trees; 'none' for none; the default configuration only)")
    p.add_argument("--fusion", choices=("feature", "decision"), default="feature",
                   help="how the networks are combined (paper section V.A): one head on their "
                        "concatenated descriptors (feature, default) or one head per network, "
                        "scores averaged (decision)")
    p.add_argument("--stdp-rule", choices=("pair", "reference"), default="pair",
                   help="STDP of the networks: the paper's pair rule (default) or Izhikevich's "
                        "reference code (nearest-spike traces, weights updated once a second)")
    p.add_argument("--i-stim", type=float, default=None,
                   help="current of one 1 ms stimulation in the default configuration (default "
                        "ttsnet.evaluate.I_STIM, 60; the paper's is 20)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args) -> int:
    from ttsnet.corpus import load_corpus
    from ttsnet.evaluate import DEFAULT_TAUS, PAPER_READING, EvalConfig, evaluate

    options = dict(methods=args.methods, taus=args.taus or DEFAULT_TAUS, seed=args.seed,
                   head=args.head, fusion=args.fusion, stdp_rule=args.stdp_rule)
    if args.i_stim is not None:
        options["i_stim"] = args.i_stim
    if args.tau_heads is not None:
        options["tau_heads"] = args.tau_heads
    if args.config == "paper":
        options.update(PAPER_READING)
    config = EvalConfig.quick_config(**options) if args.quick else EvalConfig(**options)
    corpus = load_corpus(args.corpus)
    results = evaluate(corpus, config, n_jobs=args.jobs, backend=args.backend,
                       scheduler=args.scheduler, progress=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(format_table(results))
    print(f"wrote {args.out} ({results['runtime_s']:.1f} s)")
    return 0


def format_table(results: dict) -> str:
    """Markdown tables: mean F1 per tau and AUC, and mean ROC AUC / give rate, per method."""
    from ttsnet.report import f1_table, ranking_table

    return f1_table(results["methods"], paper=None) + "\n\n" + ranking_table(results["methods"])
