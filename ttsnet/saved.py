"""Reading the project's saved-model files (JSON and ``.npz``, no pickle) at the loaders' boundary.

A file that is not JSON, not a JSON object, or lacks a field or holds one of the wrong type, shape
or range is an :class:`~ttsnet.errors.InputError` naming the file and the field and what was
expected, instead of a ``KeyError`` or a numpy traceback from inside the loader, or a model that
loads and then predicts NaN or crashes.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ttsnet.checks import is_real
from ttsnet.errors import InputError


def _brief(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def invalid(source: object, name: str, expected: str, value: Any) -> InputError:
    """The error for field ``name`` of ``source`` (a path) that is not ``expected``."""
    return InputError(f"{source}: {name} must be {expected}, got {_brief(value)}")


def json_object(text: str, source: object) -> dict:
    """``text`` parsed as a JSON object; ``source`` names it in the error."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{source}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a JSON object, got {type(data).__name__}")
    return data


def read_text(path: Path) -> str:
    """The UTF-8 text of the file ``path``."""
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text ({exc})") from None


def read_json(path: Path) -> dict:
    """The JSON object in the file ``path`` (UTF-8)."""
    return json_object(read_text(path), path)


def every_field(values: dict, names: Sequence[str], source: object, what: str) -> dict:
    """``values``, which must name every one of ``names``: a saver writes all of an object's
    parameters, so a missing one must not silently become today's default."""
    missing = sorted(set(names) - set(values))
    if missing:
        raise InputError(f"{source}: {what}: missing {missing} (save writes every one)")
    return values


def field(data: dict, name: str, source: object, ok: Callable[[Any], bool] | None = None,
          expected: str = "") -> Any:
    """``data[name]``, which must be there and, with ``ok``, pass it (else ``expected`` says what
    it should be)."""
    if name not in data:
        raise InputError(f"{source}: missing field {name!r}"
                         + (f" ({expected})" if expected else ""))
    value = data[name]
    if ok is not None and not ok(value):
        raise invalid(source, f"field {name!r}", expected, value)
    return value


def class_labels(value: Any) -> bool:
    """Whether ``value`` is a list of saved class labels (``classes_.tolist()``): not empty, all
    numbers, all strings or all bools (labels of one kind, as a fit accepts them)."""
    return isinstance(value, list) and bool(value) and any(
        all(ok(c) for c in value)
        for ok in (is_real, lambda c: isinstance(c, str), lambda c: isinstance(c, bool)))


def real_array(value: Any, shape: tuple[int, ...], source: object, name: str,
               low: float | None = None) -> np.ndarray:
    """``value`` as a float array of ``shape`` whose entries are finite (and ``>= low`` when
    given)."""
    expected = (f"a ({'x'.join(map(str, shape))}) array of finite numbers"
                + ("" if low is None else f" >= {low:g}"))
    try:
        if np.iscomplexobj(value):  # the cast would drop the imaginary parts with a warning
            raise TypeError("complex")
        arr = np.asarray(value, dtype=np.float64)
        got = None if arr.shape == shape else f"shape {arr.shape}" if arr.ndim else _brief(value)
    except (TypeError, ValueError):  # not numbers, or ragged lists
        got = f"dtype {value.dtype}" if isinstance(value, np.ndarray) else _brief(value)
    if got is None:
        bad = ~np.isfinite(arr) if low is None else ~np.isfinite(arr) | (arr < low)
        if not bad.any():
            return arr
        where = [int(i) for i in np.argwhere(bad)[0]]
        got = f"{float(arr[tuple(where)])} at {where}"
    raise InputError(f"{source}: {name} must be {expected}, got {got}")


def read_npz(path: Path, names: Sequence[str]) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` file ``path``, which must hold every one of ``names``."""
    if not path.is_file():
        raise InputError(f"{path}: missing")
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError("a single .npy array, not an .npz archive")
        with data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as exc:  # EOFError: an empty file
        raise InputError(f"{path}: not a readable .npz file ({exc or type(exc).__name__})") from None
    missing = [n for n in names if n not in arrays]
    if missing:
        raise InputError(f"{path}: missing arrays {missing}")
    return arrays
