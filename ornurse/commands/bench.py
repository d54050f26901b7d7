"""``ornurse bench NAME``: the experiments behind the README's tables (see ornurse.experiments).

Each writes its JSON, markdown and figures into ``--out`` (default benchmarks/results), where
``python benchmarks/make_results.py`` collects them into docs/RESULTS.md and the README."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ornurse.commands import help_text, writable_dir
from ornurse.experiments import EXPERIMENTS
from ornurse.experiments.options import add_config_arguments, command_line, config_from_args

RESULTS = Path("benchmarks/results")


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="benchmarks that need the whole system",
                              description=help_text(__doc__))
    sub = p.add_subparsers(dest="bench", metavar="BENCHMARK", required=True)
    e = sub.add_parser("efficiency", help="surgeon idle time and fluency per policy")
    e.add_argument("--subjects", default=None, help="comma-separated held-out subjects (default all)")
    e.add_argument("--trial", type=int, default=1)
    e.add_argument("--presentations", type=int, default=3600, help="STDP presentations per network")
    e.add_argument("--max-requests", type=int, default=None, help="stop each procedure after N requests")
    e.add_argument("--quick", action="store_true",
                   help="2 subjects, 6 requests each, 300 presentations, 6 networks")
    e.add_argument("--out", type=writable_dir, default=RESULTS, help="directory for efficiency.{json,md,png}")
    e.add_argument("--seed", type=int, default=0)
    e.set_defaults(func=run_efficiency_command)
    for experiment in EXPERIMENTS.values():
        x = sub.add_parser(experiment.name, help=experiment.summary,
                           description=help_text(experiment.load().__doc__))
        add_config_arguments(x, experiment.config)
        x.add_argument("--out", type=writable_dir, default=RESULTS,
                       help=f"directory for the results (default {RESULTS})")
        x.set_defaults(func=run_experiment_command, prog=f"ornurse bench {experiment.name}")


def run_experiment_command(args) -> int:
    """Run one registered experiment, write its files, print its markdown table."""
    experiment = EXPERIMENTS[args.bench]
    config = config_from_args(experiment.config, args)
    results = experiment.run(config)
    results["command"] = command_line(args.prog, config)
    paths = experiment.write(results, args.out)
    for path in paths:
        if path.suffix == ".md":
            print(path.read_text())
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def script_main(name: str, argv: list[str] | None = None) -> int:
    """``benchmarks/<name>.py``: the same command, its results recorded under the script's name."""
    from ornurse.cli import build_parser

    from ttsnet.errors import OrnurseError

    args = build_parser().parse_args(["bench", name, *(sys.argv[1:] if argv is None else argv)])
    args.prog = f"python benchmarks/{name}.py"
    try:
        return int(args.func(args) or 0)
    except OrnurseError as exc:
        print(f"benchmarks/{name}.py: error: {exc}", file=sys.stderr)
        return 2


def run_efficiency_command(args) -> int:
    from ornurse.experiments.efficiency import EfficiencyConfig, format_table, run_efficiency

    options = dict(trial=args.trial, n_presentations=args.presentations,
                   max_requests=args.max_requests, seed=args.seed)
    if args.quick:
        options.update(subjects=("S01", "S02"), max_requests=6, n_presentations=300, n_features=6)
    if args.subjects:
        options["subjects"] = tuple(s.strip() for s in args.subjects.split(",") if s.strip())
    config = EfficiencyConfig(**options)
    results, episodes = run_efficiency(config=config, progress=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "efficiency.json").write_text(json.dumps(results, indent=2))
    command = "python benchmarks/efficiency.py" + ("".join(f" {a}" for a in sys.argv[3:]) if sys.argv[1:2] == ["bench"] else "")
    table = format_table(results)
    subjects = sorted({e.subject for e in episodes})
    text = (f"Produced by `{command}` in {results['runtime_s']:.0f} s: {len(subjects)} held-out "
            f"subjects, trial {config.trial}"
            + (f", first {config.max_requests} requests" if config.max_requests else ", whole procedures")
            + f", streaming TTSNet {config.n_features} networks x {config.n_presentations} presentations, "
              "trained without the held-out subject.\n\n" + table + "\n")
    (args.out / "efficiency.md").write_text(text)
    plot(results, args.out / "efficiency.png")
    print(text)
    return 0


def plot(results: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(results["policies"])
    idle = [[e["per_request_idle_s"] for e in results["episodes"] if e["policy"] == n] for n in names]
    idle = [np.concatenate(x) if x else np.zeros(0) for x in idle]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.boxplot(idle, showmeans=True)
    ax.set_xticks(range(1, len(names) + 1), names)
    for label, value in results["anchors_s"].items():
        if "mean surgeon wait" in label:
            ax.axhline(value, color="grey", ls="--", lw=1, label=f"human scrub technician {value:.2f} s")
    ax.set_ylabel("surgeon idle time per request (s)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from ornurse.cli import main as cli_main

    return cli_main(["bench", *(argv or [])])
