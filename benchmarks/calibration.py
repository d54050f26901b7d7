"""Calibrate the synthetic surgeon's difficulty with simple baselines (never with TTSNet); the same
as ``ornurse bench calibration``.

    python benchmarks/calibration.py [--difficulties easy,default,hard] [--trees 200]

Writes benchmarks/results/calibrate_surgeon.{json,md} (see ornurse/experiments/calibration.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("calibration"))
