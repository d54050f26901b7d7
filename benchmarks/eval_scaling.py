"""Evaluation time against corpus size; the same as ``ornurse bench eval_scaling``.

    python benchmarks/eval_scaling.py [--subjects 6,12,24,48] [--methods ttsnet] [--full] [--folds 3]

Writes benchmarks/results/eval_scaling.{json,md} (see ornurse/experiments/eval_scaling.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("eval_scaling"))
