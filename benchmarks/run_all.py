"""``make bench``: the benchmarks behind the README's tables and most of docs/RESULTS.md, in turn,
then both regenerated from their output (the README lists the scripts it leaves out).

    python benchmarks/run_all.py [--quick]

Each benchmark is its own script (run it alone to reproduce one table); this runner only calls
them in order and stops at the first failure.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

# (script, its arguments, extra arguments for --quick)
BENCHMARKS = (
    ("snn_speed.py", [], ["--quick"]),
    ("env_speed.py", [], []),
    ("render_scene.py", [], []),
    ("calibration.py", [], []),
    ("figures.py", [], ["--quick"]),
    ("figure14.py", [], ["--quick"]),
    ("table3.py", [], []),
    ("table3.py", ["--no-oversampling"], []),
    ("objects_scaling.py", [], ["--lengths", "25,50"]),
    ("streaming.py", [], ["--quick"]),
    ("efficiency.py", [], ["--quick"]),
)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/run_all.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true",
                        help="each benchmark's smoke-run settings (where it has them)")
    quick = parser.parse_args(argv).quick
    for script, args, quick_args in BENCHMARKS:
        path = HERE / script
        if not path.exists():
            print(f"skipping {script}: not present", flush=True)
            continue
        cmd = [sys.executable, str(path), *args, *(quick_args if quick else [])]
        print(f"==> {' '.join(cmd)}", flush=True)
        if subprocess.call(cmd) != 0:
            print(f"{script} failed", file=sys.stderr)
            return 1
    return subprocess.call([sys.executable, str(HERE / "make_results.py")])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
