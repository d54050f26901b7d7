"""Subcommands of the ``ornurse`` command line, one module each, and their shared argument types.

Each module exposes ``register(subparsers)``, which adds its parser and sets ``func`` to a
callable taking the parsed arguments and returning an exit code. Output paths are argparse types
that check, before any work starts, that the file or directory can be written.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

from ttsnet.errors import ConfigError


def comma_names(text: str) -> tuple[str, ...]:
    """``"a, b,c"`` -> ``("a", "b", "c")`` (an argparse type)."""
    return tuple(t.strip() for t in text.split(",") if t.strip())


def some_names(text: str) -> tuple[str, ...]:
    """:func:`comma_names` that names at least one (an argparse type): ``","`` read as none
    would mean "all" to a command whose default is all."""
    names = comma_names(text)
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def comma_floats(text: str) -> tuple[float, ...]:
    """``"0.1,0.5"`` -> ``(0.1, 0.5)`` (an argparse type)."""
    try:
        return tuple(float(t) for t in comma_names(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def refuse_beside_quick(flags: Sequence[str]) -> None:
    """Options that ``--quick`` sets itself, given beside it: an error, never silently ignored."""
    if flags:
        raise ConfigError(f"{', '.join(flags)} and --quick: --quick sets "
                          f"{'it' if len(flags) == 1 else 'them'} itself; give one or the other")


def _int_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = low - 1
    if value < low:
        raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """``"3"`` -> ``3``, an integer >= 1 (an argparse type)."""
    return _int_at_least(text, 1)


def seed_int(text: str) -> int:
    """``"3"`` -> ``3``, an integer >= 0: a random seed (an argparse type)."""
    return _int_at_least(text, 0)


def comma_ints(text: str) -> tuple[int, ...]:
    """``"6,12"`` -> ``(6, 12)`` (an argparse type)."""
    try:
        return tuple(int(t) for t in comma_names(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def writable_dir(text: str) -> Path:
    """A directory that exists or can be created, and in which a file can really be written (an
    argparse type).

    Nothing is created here: a command that fails later (a bad option, a bad corpus) leaves no
    empty directory behind; the command creates it when it writes. The check writes and deletes a
    temporary file in the directory, or in its nearest existing parent, so permissions, read-only
    mounts and a file in the way all fail here, before any work starts, not after it.
    """
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} exists and is not a directory")
    existing = path
    while not existing.exists() and existing.parent != existing:
        if existing.is_symlink():  # dangling, or a loop: mkdir would fail after the work
            raise argparse.ArgumentTypeError(f"cannot create {path}: {existing} is a symbolic "
                                             f"link to nothing")
        existing = existing.parent
    if not existing.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create {path}: {existing} is not a directory")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot write into {existing}: {exc.strerror or exc}") from None
    return path


def writable_file(text: str) -> Path:
    """A file path in a writable directory (see :func:`writable_dir`; not created here), not a
    directory itself."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a directory; expected a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{path} exists and is not writable")
    writable_dir(str(path.parent))
    return path


def figure_file(text: str) -> Path:
    """A :func:`writable_file` whose suffix names an image format matplotlib writes (.png, .pdf,
    .svg, ...): an unknown one failed in ``savefig`` after the work."""
    path = writable_file(text)
    from matplotlib.figure import Figure

    formats = Figure().canvas.get_supported_filetypes()
    if path.suffix[1:].lower() not in formats:
        raise argparse.ArgumentTypeError(f"{path}: expected an image file ending in one of "
                                         f"{', '.join('.' + f for f in sorted(formats))}")
    return path


def help_text(doc: str | None) -> str:
    """A module docstring as plain terminal text (reST double backticks dropped)."""
    return (doc or "").replace("``", "").strip()
