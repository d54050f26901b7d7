"""The same held-out subjects, more training subjects; the same as ``ornurse bench learning_curve``.

    python benchmarks/learning_curve.py [--subjects 12,24,48] [--methods ttsnet,no-snn,rf-stats] [--jobs 2]

Writes benchmarks/results/learning_curve.{json,md} (see ornurse/experiments/learning_curve.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("learning_curve"))
