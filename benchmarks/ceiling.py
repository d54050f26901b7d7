"""What the cues could tell: rf-stats on the sensors and on the behaviour behind them; the same
as ``ornurse bench ceiling``.

    python benchmarks/ceiling.py [--seed 0] [--difficulty default]

Writes benchmarks/results/ceiling.{json,md} (see ornurse/experiments/ceiling.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("ceiling"))
