"""The one home of the input checks every package uses.

Each helper takes the parameter's ``name`` and puts it in its message, with what was expected and
what was found (``"dt: expected a finite float > 0, got -1"``). Library code names its parameter,
never a command-line flag; a command that wants its flag in the message passes the flag as ``name``.
Type errors raise :class:`TypeError`, bad values :class:`ValueError` (never ``assert``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "as_bool",
    "as_float",
    "as_int",
    "as_matrix",
    "as_pair",
    "check_keys",
    "nonneg",
    "one_of",
    "positive",
]

FloatArray = NDArray[np.float64]
_REAL = (int, float, np.floating, np.integer)


def _is_real(value: Any) -> bool:
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, _REAL)


def as_float(name: str, value: Any, low: float | None = None, high: float | None = None,
             strict_low: bool = False, unit: str = "") -> float:
    """``value`` as a finite float in ``[low, high]`` (``(low, high]`` with ``strict_low``).

    Strings and bools are refused (``"0.01"`` is not a number here, ``True`` is not 1).
    """
    bounds = ""
    if low is not None:
        bounds = f" {'>' if strict_low else '>='} {low:g}"
    if high is not None:
        bounds += f"{' and' if low is not None else ''} <= {high:g}"
    what = f"a finite float{bounds}{' ' + unit if unit else ''}"
    if not _is_real(value):
        raise TypeError(f"{name}: expected {what}, got {value!r} ({type(value).__name__})")
    v = float(value)
    ok = math.isfinite(v)
    if ok and low is not None:
        ok = v > low if strict_low else v >= low
    if ok and high is not None:
        ok = v <= high
    if not ok:
        raise ValueError(f"{name}: expected {what}, got {value!r}")
    return v


def positive(name: str, value: Any, unit: str = "") -> float:
    """``value`` as a finite float > 0."""
    return as_float(name, value, low=0.0, strict_low=True, unit=unit)


def nonneg(name: str, value: Any, unit: str = "") -> float:
    """``value`` as a finite float >= 0."""
    return as_float(name, value, low=0.0, unit=unit)


def as_int(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]``. Floats (even ``3.0``), strings and bools are refused."""
    bounds = "" if low is None else f" >= {low}"
    if high is not None:
        bounds += f"{' and' if low is not None else ''} <= {high}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected an int{bounds}, got {value!r} ({type(value).__name__})")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        raise ValueError(f"{name}: expected an int{bounds}, got {v}")
    return v


def as_bool(name: str, value: Any) -> bool:
    """``value`` if it is a bool (numpy's included). ``"False"``, ``"no"``, 0 and 1 are refused:
    ``bool("False")`` is True, so accepting strings would silently invert a user's intent."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise TypeError(f"{name}: expected a bool (True or False), got {value!r} ({type(value).__name__})")


def one_of(name: str, value: Any, choices: Iterable[Any]) -> Any:
    """``value`` if it is one of ``choices``, else ValueError listing them."""
    options = tuple(choices)
    if value not in options:
        raise ValueError(f"{name}: expected one of {options}, got {value!r}")
    return value


def as_pair(name: str, value: Any, positive_low: bool = False) -> tuple[float, float] | None:
    """``None`` or a pair ``(low, high)`` of finite floats with ``low <= high`` (and ``low > 0``)."""
    if value is None:
        return None
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
        raise TypeError(f"{name}: expected a pair (low, high) or None, got {value!r}")
    lo = as_float(f"{name}[0]", value[0])
    hi = as_float(f"{name}[1]", value[1])
    if lo > hi or (positive_low and lo <= 0):
        kind = "0 < low <= high" if positive_low else "low <= high"
        raise ValueError(f"{name}: expected {kind}, got {value!r}")
    return lo, hi


def as_matrix(name: str, value: ArrayLike, shape: tuple[int | None, ...] | None = None) -> FloatArray:
    """``value`` as a finite float array; ``shape`` entries that are None match any size.

    The message says ``"expected (n, m), got (...)"`` as python-control's checks do.
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected a numeric array, got {type(value).__name__}") from exc
    if shape is not None:
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        sizes_ok = all(s is None or s == a for s, a in zip(shape, arr.shape, strict=False))
        if arr.ndim != len(shape) or not sizes_ok:
            raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every entry must be finite, found non-finite values")
    return arr


def check_keys(name: str, given: Iterable[str], allowed: Iterable[str]) -> None:
    """Raise ValueError naming every key of ``given`` that is not ``allowed`` (no silent ignoring)."""
    allowed_t = tuple(allowed)
    bad = sorted(set(given) - set(allowed_t))
    if bad:
        raise ValueError(f"{name}: unknown key(s) {bad}; expected some of {sorted(allowed_t)}")
