"""Evaluation time against corpus size (see ornurse/experiments/eval_scaling.py).

    python benchmarks/eval_scaling.py [--subjects 6,12,24,48] [--methods ttsnet] [--full] [--folds 3]

Writes benchmarks/results/eval_scaling.{json,md}.
"""

import argparse
import sys
from pathlib import Path

from ornurse.experiments.eval_scaling import CONFIG, run_eval_scaling, write_eval_scaling
from ornurse.experiments.options import add_config_arguments, command_line, config_from_args

RESULTS = Path(__file__).resolve().parent / "results"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_config_arguments(parser, CONFIG)
    config = config_from_args(CONFIG, parser.parse_args(argv))
    results = run_eval_scaling(config)
    results["command"] = command_line("python benchmarks/eval_scaling.py", config)
    for path in write_eval_scaling(results, RESULTS):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
