"""Readers of a sweep config's YAML fields: each checks one value and names its key in the message.

``path`` is the key as the user writes it (``train.agents[1].timesteps``); a refused value raises a
TypeError (wrong type) or ValueError (out of range) that says what was expected and what was found.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from mjs_env._checks import as_float, as_int, check_keys
from mjs_env.protocol import TEST_SEED0

__all__ = [
    "LABEL_CHARS",
    "check_fields",
    "read_float",
    "read_int",
    "read_label",
    "read_mapping",
    "read_seeds",
    "read_str",
    "read_str_list",
]

LABEL_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.+-")


def read_mapping(value: Any, path: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{path or 'config'}: expected a mapping, got {type(value).__name__} {value!r}")
    return dict(value)


def check_fields(data: Mapping[str, Any], allowed: set[str], path: str) -> None:
    check_keys(path or "config", data, allowed)


def read_int(value: Any, path: str, low: int | None = 0, allow_none: bool = False) -> Any:
    """``value`` as an int >= ``low`` (``3.0``, bools and strings refused, as ``agents.train`` does)."""
    if value is None and allow_none:
        return None
    as_int(path, value)  # the type first: "expected an int, got 'a'"
    return as_int(path, value, low)


def read_float(
    value: Any, path: str, low: float = 0.0, high: float | None = None, open_low: bool = False
) -> float:
    """``value`` as a finite float >= ``low`` (> with ``open_low``) and < ``high``."""
    v = as_float(path, value, low=low, strict_low=open_low)
    if high is not None and v >= high:
        sign = ">" if open_low else ">="
        raise ValueError(f"{path}: expected a finite float {sign} {low:g} and < {high:g}, got {value!r}")
    return v


def read_str(value: Any, path: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise TypeError(f"{path}: expected a non-empty string, got {value!r}")
    return value.strip()


def read_label(value: Any, path: str) -> str:
    text = read_str(value, path)
    if not set(text) <= LABEL_CHARS:
        raise ValueError(f"{path}: expected letters, digits and '_.+-' only, got {text!r}")
    return text


def read_str_list(value: Any, path: str) -> list[str]:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise TypeError(f"{path}: expected a list of strings, got {value!r}")
    out = [read_str(v, f"{path}[{i}]") for i, v in enumerate(value)]
    dup = sorted({v for v in out if out.count(v) > 1})
    if dup:
        raise ValueError(f"{path}: duplicate entries {dup}")
    return out


def read_seeds(value: Any, path: str) -> list[int]:
    if isinstance(value, Mapping):
        data = dict(value)
        check_fields(data, {"first", "count"}, path)
        first = read_int(data.get("first", TEST_SEED0), f"{path}.first", 0)
        count = read_int(data.get("count"), f"{path}.count", 1)
        return list(range(first, first + count))
    if isinstance(value, (list, tuple)):
        seeds = [read_int(v, f"{path}[{i}]", 0) for i, v in enumerate(value)]
        if not seeds:
            raise ValueError(f"{path}: expected at least one seed")
        dup = sorted({s for s in seeds if seeds.count(s) > 1})
        if dup:
            raise ValueError(f"{path}: duplicate seeds {dup}")
        return seeds
    raise TypeError(f"{path}: expected a list of ints or {{first: int, count: int}}, got {value!r}")
