"""Command lines from config dataclasses: one definition of each experiment's options.

An experiment's ``Config`` dataclass is its command line: every field becomes ``--field-name``
(its default, type and the ``help`` in the field's metadata), :func:`config_from_args` builds the
config back, and :func:`command_line` writes the command that reproduces a config (defaults left
out) for the results files. Field types: ``bool`` (a flag), ``int``, ``float``, ``str``,
``Path | None``, ``tuple[str | int | float, ...]`` (comma-separated).

Field metadata beside ``help``: ``min`` / ``above`` bound a number (or each number of a tuple)
from below, inclusive / exclusive, so a bad value is a parse error before any work starts;
``quick: True`` marks a field that the experiment's ``--quick`` sets itself, so giving both is
an error rather than a silently ignored option.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import typing
from pathlib import Path

from ornurse.commands import comma_floats, comma_ints, comma_names, refuse_beside_quick


def _kind(cls, field: dataclasses.Field) -> str:
    hint = typing.get_type_hints(cls)[field.name]
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if hint is bool:
        return "flag"
    if hint in (int, float, str):
        return hint.__name__
    if hint is Path or (args and args[0] is Path):
        return "path"
    if typing.get_origin(hint) is tuple or (args and typing.get_origin(args[0]) is tuple):
        inner = typing.get_args(hint if typing.get_origin(hint) is tuple else args[0])[0]
        return {float: "floats", int: "ints"}.get(inner, "names")
    if args and args[0] in (int, float, str):
        return args[0].__name__
    raise TypeError(f"{cls.__name__}.{field.name}: no command-line form for {hint}")


def _default(field: dataclasses.Field):
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return field.default


_PARSE = {"int": int, "float": float, "str": str, "path": Path, "floats": comma_floats,
          "ints": comma_ints, "names": comma_names}


def _bounded(parse, field: dataclasses.Field):
    """``parse``, then the field's ``min`` (inclusive) or ``above`` (exclusive) bound."""
    strict = "above" in field.metadata
    low = field.metadata.get("above", field.metadata.get("min"))
    if low is None:
        return parse

    def check(text: str):
        value = parse(text)
        for v in value if isinstance(value, tuple) else (value,):
            if not (math.isfinite(v) and (v > low if strict else v >= low)):
                raise argparse.ArgumentTypeError(
                    f"expected {'numbers' if isinstance(value, tuple) else 'a number'} "
                    f"{'>' if strict else '>='} {low:g}, got {text!r}")
        return value

    return check


def add_config_arguments(parser: argparse.ArgumentParser, cls) -> None:
    """One ``--option`` per field of the dataclass ``cls`` (``cli=False`` in metadata skips one)."""
    for field in dataclasses.fields(cls):
        if not field.metadata.get("cli", True):
            continue
        flag = "--" + field.name.replace("_", "-")
        help_text = field.metadata.get("help", "")
        kind = _kind(cls, field)
        if kind == "flag":
            parser.add_argument(flag, action="store_true", dest=field.name, help=help_text)
        else:
            default = _default(field)
            shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
            suffix = "" if default is None else f" (default {shown})"
            # a field --quick sets parses to None when absent, so that giving it is detectable
            parser.add_argument(flag, type=_bounded(_PARSE[kind], field),
                                default=None if field.metadata.get("quick") else default,
                                dest=field.name, help=f"{help_text}{suffix}".strip())


def config_from_args(cls, args: argparse.Namespace):
    """The ``cls`` instance the parsed options describe (fields without an option keep defaults)."""
    fields = {f.name: f for f in dataclasses.fields(cls) if f.metadata.get("cli", True)}
    values = {k: v for k, v in vars(args).items() if k in fields}
    quick_set = [name for name, f in fields.items() if f.metadata.get("quick") and name in values]
    if values.get("quick"):
        refuse_beside_quick(["--" + n.replace("_", "-") for n in quick_set
                             if values[n] is not None])
    for name in quick_set:
        if values[name] is None:
            values[name] = _default(fields[name])
    return cls(**values)


def command_line(prog: str, config) -> str:
    """``prog`` followed by the options that differ from their defaults: reproduces ``config``."""
    parts = [prog]
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        if not field.metadata.get("cli", True) or value == _default(field):
            continue
        flag = "--" + field.name.replace("_", "-")
        if isinstance(value, bool):
            parts.append(flag)
        else:
            parts.append(f"{flag} {','.join(map(str, value)) if isinstance(value, tuple) else value}")
    return " ".join(parts)
