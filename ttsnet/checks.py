"""What the boundary checks count as an integer or a real-number argument, an array of finite
numbers or of whole numbers, in one place, and where two name lists first differ.

Python's ``True`` is an ``int`` and numpy's integers are not, so ``isinstance(v, int)`` both lets a
bool through as a count and refuses ``np.int64(3)``; every check of an integer argument or field
asks :func:`is_int` instead, and of a real number :func:`is_real`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence

import numpy as np

from ttsnet.errors import ConfigError


def is_int(value: object, low: int | None = None, high: int | None = None) -> bool:
    """True for a Python or numpy integer (never a bool) with ``low <= value <= high`` (either
    bound left out: unbounded on that side)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        return False
    return (low is None or value >= low) and (high is None or value <= high)


def is_real(value: object) -> bool:
    """True for a finite Python or numpy real number (never a bool) that a float can hold (an
    integer of 400 digits is none: the checks' comparisons and the kernels need floats)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def finite_array(value: object, shape: tuple[int, ...]) -> np.ndarray | None:
    """``value`` as a float64 array of ``shape`` with finite entries, else None (not numbers,
    ragged lists, complex or bool values, another shape, NaN or infinity): the caller raises the
    error that names the argument."""
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in "iuf":
            return None
        arr = raw.astype(np.float64, copy=False)
    except (TypeError, ValueError):
        return None
    return arr if arr.shape == tuple(shape) and np.all(np.isfinite(arr)) else None


def whole_numbers(a: np.ndarray) -> bool:
    """Every value of ``a`` a whole number: an integer dtype, or finite real floats without a
    fraction (not bools, not complex numbers)."""
    return bool(np.issubdtype(a.dtype, np.integer) or (
        np.issubdtype(a.dtype, np.floating) and np.all(np.isfinite(a)) and np.all(a == np.round(a))))


def config_numbers(config: object, ranges: bool = True, non_negative: Sequence[str] = (),
                   positive: Sequence[str] = ()) -> None:
    """Check every number field of a (dataclass) config, naming the field in a ConfigError: each
    number (alone or in a tuple) a finite real, never a bool or text; with ``ranges`` a pair is
    an ordered ``(lo, hi)``; a field named ``p_*`` or ``*_prob`` lies in [0, 1], one named
    ``*_sd`` or ``*_noise`` is >= 0 (a spread), ``*_rho`` (a lag-one correlation) lies in (-1, 1);
    the fields named in ``non_negative`` are >= 0 and those in ``positive`` > 0. Fields holding
    names or other configs are left to their own checks."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        values = value if isinstance(value, tuple) else (value,)
        if dataclasses.is_dataclass(value) or all(isinstance(v, str) for v in values):
            continue
        where = f"{type(config).__name__}.{f.name}"
        if not all(is_real(v) for v in values):
            raise ConfigError(f"{where} must hold finite numbers, got {value!r}")
        if ranges and isinstance(value, tuple) and len(value) == 2 and value[0] > value[1]:
            raise ConfigError(f"{where} must be an ordered (lo, hi) range, got {value!r}")
        if (f.name.startswith("p_") or f.name.endswith("_prob")) \
                and not all(0.0 <= v <= 1.0 for v in values):
            raise ConfigError(f"{where} must lie in [0, 1], got {value!r}")
        if (f.name.endswith(("_sd", "_noise")) or f.name in non_negative) and min(values) < 0:
            raise ConfigError(f"{where} must be >= 0, got {value!r}")
        if f.name in positive and min(values) <= 0:
            raise ConfigError(f"{where} must be > 0, got {value!r}")
        # |rho| >= 1 made the AR(1) noise's innovation scale sqrt(1 - rho^2) NaN or zero
        if f.name.endswith("_rho") and not all(-1.0 < v < 1.0 for v in values):
            raise ConfigError(f"{where} must lie in (-1, 1) (a lag-one correlation), got {value!r}")
    unknown = (set(non_negative) | set(positive)) - {f.name for f in dataclasses.fields(config)}
    if unknown:
        raise ValueError(f"config_numbers: {type(config).__name__} has no fields {sorted(unknown)}")


def config_parts(config: object, kinds: dict[str, type]) -> None:
    """Check that each named field of a config holds a config of its kind (a dict or None there
    failed only later, deep inside whatever first read it)."""
    for name, kind in kinds.items():
        value = getattr(config, name)
        if not isinstance(value, kind):
            raise ConfigError(f"{type(config).__name__}.{name} must be a {kind.__name__}, got {value!r}")


def plain_numbers(config: object, floats: Sequence[str] = (), ints: Sequence[str] = ()) -> None:
    """Hold checked numeric fields of a (frozen) config as Python floats and ints: a numpy scalar
    passes :func:`is_int` / :func:`is_real`, but saving the config as JSON needs plain numbers."""
    for name in floats:
        object.__setattr__(config, name, float(getattr(config, name)))
    for name in ints:
        object.__setattr__(config, name, int(getattr(config, name)))


def first_difference(a: Sequence, b: Sequence) -> int | None:
    """Where two sequences (of channel names, say) first differ: an index, the shorter length when
    one is a prefix of the other, None when they are equal (for error messages that name the
    first mismatch)."""
    j = next((j for j, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
    return None if j == len(a) == len(b) else j
