"""Figure 14: TTSNet against the baselines; the same as ``ornurse bench figure14``.

    python benchmarks/figure14.py [--corpus DIR] [--quick] [--jobs N] [--methods a,b,...]

Writes benchmarks/results/figure14.{json,md,png} (see ornurse/experiments/figure14.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("figure14"))
