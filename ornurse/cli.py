"""The ``ornurse`` command line (``ttsnet`` is the same program under its earlier name).

Subcommands live under :mod:`ornurse.commands`, one module each. A user error (any
:class:`~ttsnet.errors.OrnurseError`: a bad corpus file, a bad option, or scikit-learn's
``InvalidParameterError`` for an estimator parameter out of its range) prints one line and exits
with 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ornurse import __version__
from ttsnet.errors import OrnurseError

# Subcommand modules, in the order --help lists them.
COMMANDS: tuple[str, ...] = ("corpus", "eval", "objects", "bench", "demo")


def build_parser(prog: str = "ornurse") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description="ornurse: a robotic scrub nurse that predicts when the surgeon will ask "
                    "(TTSNet) and for which instrument, in a MuJoCo operating room.",
    )
    parser.add_argument("--version", action="version", version=f"{prog} {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"ornurse.commands.{name}").register(subparsers)
    return parser


def offscreen_gl(environ=os.environ) -> None:
    """Every command renders offscreen (the demo's videos, the benchmarks' frames): on a Linux
    machine without a display, where MuJoCo's default GLFW cannot start, use EGL (Mesa's
    software EGL where there is no GPU), unless ``MUJOCO_GL`` already says otherwise."""
    headless = sys.platform.startswith("linux") and not (environ.get("DISPLAY")
                                                         or environ.get("WAYLAND_DISPLAY"))
    if headless and "MUJOCO_GL" not in environ:
        environ["MUJOCO_GL"] = "egl"


def main(argv: list[str] | None = None) -> int:
    offscreen_gl()  # before build_parser: registering the commands imports mujoco
    prog = os.path.basename(sys.argv[0]) if argv is None else "ornurse"
    prog = prog if prog in ("ornurse", "ttsnet") else "ornurse"
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    from sklearn.utils._param_validation import InvalidParameterError

    try:
        return int(args.func(args) or 0)
    except (OrnurseError, InvalidParameterError) as exc:  # user errors: one line, no traceback
        print(f"{prog} {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (| head): stop quietly, as cat does
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # Python's flush at exit would raise again
        return 141  # 128 + SIGPIPE


if __name__ == "__main__":
    sys.exit(main())
