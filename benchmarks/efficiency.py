"""Efficiency: every policy on the same procedures, each subject held out in turn.

    python benchmarks/efficiency.py [--quick] [--subjects S01,S02] [--presentations N] [--jobs 2]

Same as ``ornurse bench efficiency``. Writes benchmarks/results/efficiency.{json,md,png}
(see ornurse/experiments/efficiency.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("efficiency"))
