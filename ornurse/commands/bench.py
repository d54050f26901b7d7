"""``ornurse bench NAME``: the experiments behind the README's tables (see ornurse.experiments).

Each writes its JSON, markdown and figures into ``--out`` (default benchmarks/results), where
``python benchmarks/make_results.py`` collects them into docs/RESULTS.md and the README."""

from __future__ import annotations

from pathlib import Path

from ornurse.commands import (
    help_text,
    positive_int,
    refuse_beside_quick,
    seed_int,
    some_names,
    writable_dir,
)
from ornurse.experiments import EXPERIMENTS
from ornurse.experiments.options import add_config_arguments, command_line, config_from_args

RESULTS = Path("benchmarks/results")


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="benchmarks that need the whole system",
                              description=help_text(__doc__))
    sub = p.add_subparsers(dest="bench", metavar="BENCHMARK", required=True)
    e = sub.add_parser("efficiency", help="surgeon idle time and fluency per policy")
    e.add_argument("--subjects", type=some_names, default=None,
                   help="comma-separated held-out subjects (default all)")
    e.add_argument("--trial", type=positive_int, default=1,
                   help="the held-out subjects' trial every policy performs (default 1)")
    # None when absent, so that one given beside --quick (which sets them) is an error
    e.add_argument("--presentations", type=positive_int, default=None,
                   help="STDP presentations per network (default 3600)")
    e.add_argument("--max-requests", type=positive_int, default=None,
                   help="stop each procedure after N requests")
    e.add_argument("--quick", action="store_true",
                   help="2 subjects, 6 requests each, 300 presentations, 6 networks")
    e.add_argument("--out", type=writable_dir, default=RESULTS,
                   help="directory for efficiency.{json,md,png} (default benchmarks/results, "
                        "relative to the current directory)")
    e.add_argument("--seed", type=seed_int, default=0,
                   help="seed of the models' training and of the episodes (default 0)")
    e.add_argument("--jobs", type=int, default=2,
                   help="held-out subjects in parallel (default 2; -1: every core)")
    e.add_argument("--no-cache", action="store_true",
                   help="train every fold's models afresh (by default they are cached under "
                        "out/cache/efficiency, relative to the current directory)")
    e.set_defaults(func=run_efficiency_command)
    for exp in EXPERIMENTS.values():
        x = sub.add_parser(exp.name, help=exp.summary, description=help_text(exp.load().__doc__ or ""))
        add_config_arguments(x, exp.config)
        x.add_argument("--out", type=writable_dir, default=RESULTS,
                       help=f"directory for {exp.name}'s JSON, markdown and figures (default "
                            "benchmarks/results, relative to the current directory)")
        x.set_defaults(func=run_experiment, experiment=exp.name)


def run_experiment(args) -> int:
    """Run one registered experiment and write its results (the command that reproduces it
    goes into the results as ``command``)."""
    exp = EXPERIMENTS[args.experiment]
    config = config_from_args(exp.config, args)
    results = exp.run(config)
    command = command_line(f"python benchmarks/{exp.name}.py", config)
    if str(args.out) != str(RESULTS):
        command += f" --out {args.out}"
    results["command"] = command
    for path in exp.write(results, args.out):
        print(path)
    return 0


def efficiency_command(args) -> str:
    """The command line that reproduces this run (from the parsed options, not sys.argv)."""
    parts = ["python benchmarks/efficiency.py"]
    if args.quick:
        parts.append("--quick")
    for flag, value, default in (("--subjects", args.subjects, None), ("--trial", args.trial, 1),
                                 ("--presentations", args.presentations, None),
                                 ("--max-requests", args.max_requests, None), ("--seed", args.seed, 0),
                                 ("--jobs", args.jobs, 2)):
        if value != default:
            parts.append(f"{flag} {','.join(value) if isinstance(value, tuple) else value}")
    if str(args.out) != str(RESULTS):
        parts.append(f"--out {args.out}")
    return " ".join(parts)


def run_efficiency_command(args) -> int:
    from ornurse.experiments.efficiency import EfficiencyConfig, run_efficiency, write_efficiency

    given = [flag for flag, value in (("--subjects", args.subjects), ("--presentations",
             args.presentations), ("--max-requests", args.max_requests)) if value is not None]
    if args.quick:
        refuse_beside_quick(given)
    options = dict(trial=args.trial, n_presentations=args.presentations or 3600,
                   max_requests=args.max_requests, seed=args.seed, n_jobs=args.jobs)
    if args.quick:
        options.update(subjects=("S01", "S02"), max_requests=6, n_presentations=300, n_features=6)
    if args.subjects:
        options["subjects"] = args.subjects
    if args.no_cache:
        options["cache_dir"] = None
    results = run_efficiency(EfficiencyConfig(**options), progress=True)
    print(write_efficiency(results, args.out, efficiency_command(args)))
    return 0


def main(argv: list[str] | None = None) -> int:
    from ornurse.cli import main as cli_main

    return cli_main(["bench", *(argv or [])])


def script_main(name: str, argv: list[str] | None = None) -> int:
    """``benchmarks/NAME.py``: the same as ``ornurse bench NAME`` with the script's arguments."""
    import sys

    return main([name, *(sys.argv[1:] if argv is None else argv)])
