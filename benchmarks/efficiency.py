"""Efficiency: every policy on the same procedures, each subject held out in turn.

    python benchmarks/efficiency.py [--quick] [--subjects S01,S02] [--presentations N]

Same as ``ttsnet bench efficiency``. Writes benchmarks/results/efficiency.{json,md,png}.
"""

import sys

from ornurse.commands.bench import main

if __name__ == "__main__":
    sys.exit(main(["efficiency", *sys.argv[1:]]))
