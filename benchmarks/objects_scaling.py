"""Next-instrument evaluation time against trial length; the same as ``ornurse bench objects_scaling``.

    python benchmarks/objects_scaling.py [--lengths 25,50,100,200,400] [--subjects 8] [--methods counts,robot]

Writes benchmarks/results/objects_scaling.{json,md} (see ornurse/experiments/objects_scaling.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("objects_scaling"))
