"""Assemble docs/RESULTS.md, and the README's result blocks, from the benchmarks' tables.

    python benchmarks/make_results.py

No number is typed here: every table is the markdown a benchmark script wrote under
benchmarks/results/, shown under the command that produced it. Missing tables are listed as not
yet run. In README.md, the text between ``<!-- BEGIN name -->`` and ``<!-- END name -->`` is
replaced by ``benchmarks/results/name.md``.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
OUT = HERE.parent / "docs" / "RESULTS.md"
README = HERE.parent / "README.md"

SECTIONS = (
    ("Spiking-network speed (issue: foundation)", "snn_speed"),
    ("Synthetic surgeon calibration (simple baselines only)", "calibrate_surgeon"),
    ("TTSNet: base classifiers (paper Fig. 12)", "fig12"),
    ("TTSNet: kernel pairs (paper Fig. 13)", "fig13"),
    ("TTSNet: features alone and together (paper Fig. 15)", "fig15"),
    ("TTSNet: firing maps of keep and give events (paper Fig. 16)", "fig16"),
    ("TTSNet: NHNF bins", "bins"),
    ("TTSNet: partial-observation modes", "modes"),
    ("TTSNet against the baselines (paper Fig. 14)", "figure14"),
    ("TTSNet against the baselines on a fresh corpus (seed 1, the configuration frozen)",
     "seed1/figure14"),
    ("What the cues could tell: sensors against the behaviour behind them", "ceiling"),
    ("TTSNet and the strongest baselines with more training subjects (the same held-out ones)",
     "learning_curve"),
    ("TTSNet: does STDP converge? (the paper's pair rule and Izhikevich's reference rule)",
     "stdp_convergence"),
    ("Turn-taking evaluation time against corpus size", "eval_scaling"),
    ("Next-instrument prediction (paper Table 3)", "table3"),
    ("Next-instrument prediction without over-sampling; the robot's calibrated model",
     "next_instrument"),
    ("Next-instrument evaluation time against trial length", "objects_scaling"),
    ("Next-instrument evaluation time against trial length: the Table 3 methods",
     "objects_scaling_table3/objects_scaling"),
    ("Streaming TTSNet: latency, memory, detection", "streaming"),
    ("Environment speed", "env_speed"),
    ("Efficiency: proactive against reactive", "efficiency"),
)

PREAMBLE = """# Results

Every table below was written by the benchmark script named above it and copied here by
`python benchmarks/make_results.py`. **Our numbers come from the synthetic corpus**
(`ornurse corpus make`, 12 subjects x 5 trials, seed 0), not from the paper's recordings, which
are not public; the paper's own numbers are printed beside ours as anchors (TTSNet F1 0.683 /
0.852 / 0.894 at tau 0.1 / 0.5 / 1.0; next-instrument HMM weighted F1 0.932). Speeds were
measured on the project's 2-core machine.

Figures 12, 13, 15, 16 and the bins and modes sweeps read the paper's protocol as this project
first did (full-event heads, centred filters: `ttsnet.model.PAPER_PARAMS`); Figure 14 and
`ornurse eval` use the early-prediction defaults (causal filters, prefix-trained heads, inner-fold
thresholds).
"""


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(prog="python benchmarks/make_results.py", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(argv)
    parts = [PREAMBLE]
    for title, stem in SECTIONS:
        parts.append(f"## {title}\n")
        table, figure = RESULTS / f"{stem}.md", RESULTS / f"{stem}.png"
        if table.exists():
            parts.append(table.read_text().strip() + "\n")
        if figure.exists():
            parts.append(f"![{stem}](../benchmarks/results/{stem}.png)\n")
        if not table.exists() and not figure.exists():
            parts.append(f"_Not yet run: `{stem}` has no table under benchmarks/results/._\n")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(parts))
    print(f"wrote {OUT}")
    update_readme()
    return 0


def update_readme() -> None:
    text = README.read_text()

    def block(match: re.Match) -> str:
        name = match.group(1)
        table = RESULTS / f"{name}.md"
        body = table.read_text().strip() if table.exists() else f"_Not yet run: {name}._"
        return f"<!-- BEGIN {name} -->\n{body}\n<!-- END {name} -->"

    new = re.sub(r"<!-- BEGIN (\w+) -->.*?<!-- END \1 -->", block, text, flags=re.S)
    if new != text:
        README.write_text(new)
        print(f"updated {README}")


if __name__ == "__main__":
    sys.exit(main())
