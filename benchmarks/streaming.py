"""Streaming TTSNet: per-frame latency, memory over a long stream, detection; the same as
``ornurse bench streaming``.

    python benchmarks/streaming.py [--quick] [--folds 3] [--hours 1.0]

Writes benchmarks/results/streaming.{json,md} (see ornurse/experiments/streaming.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("streaming"))
