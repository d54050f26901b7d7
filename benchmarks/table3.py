"""Table 3 and the robot's next-instrument model; the same as ``ornurse bench table3``.

    python benchmarks/table3.py [--corpus DIR] [--no-oversampling] [--jobs N] [--seed S]

The paper's protocol (over-sampled Table 3 methods) by default, written to
benchmarks/results/table3.{json,md,png}; ``--no-oversampling`` writes next_instrument.* instead
(see ornurse/experiments/table3.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("table3"))
