"""The paper's TTSNet experiments (Figs. 12, 13, 15, 16, NHNF bins, partial-observation modes);
the same as ``ornurse bench figures``.

    python benchmarks/figures.py [--corpus DIR] [--quick] [--only fig12,fig13,...] [--folds N]

Writes benchmarks/results/<experiment>.{json,md,png} (see ornurse/experiments/figures.py).
"""

import sys

from ornurse.commands.bench import script_main

if __name__ == "__main__":
    sys.exit(script_main("figures"))
