"""JSON output for every writer of the project: one rule for the values JSON cannot hold.

JSON has no infinity or NaN. Every file we write maps them the same way:

* ``nan`` (a metric that is undefined, e.g. a window the episode never reached) -> ``null``;
* ``+inf`` / ``-inf`` (a metric that is unbounded, e.g. a recovery that never happened) ->
  the strings ``"inf"`` / ``"-inf"``, so the sign survives;
* numpy scalars and arrays -> Python numbers and lists; paths -> strings; tuples -> lists;
  dataclass instances -> dicts of their fields.

:func:`read_json` undoes the mapping of ``"inf"`` / ``"-inf"`` (``null`` stays ``None``).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from mjs_env.outputs import atomic_write

__all__ = ["STDOUT", "ResultExit", "check_json_target", "dumps", "from_jsonable", "read_json", "to_jsonable",
           "write_json"]

_INF = {"inf": math.inf, "-inf": -math.inf}


def to_jsonable(obj: Any) -> Any:
    """``obj`` with every value JSON cannot hold replaced by the rule of this module."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, Path):
        return str(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})
    return obj


def from_jsonable(obj: Any) -> Any:
    """Inverse of :func:`to_jsonable` for the infinities: ``"inf"`` / ``"-inf"`` become floats."""
    if isinstance(obj, dict):
        return {k: from_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [from_jsonable(v) for v in obj]
    if isinstance(obj, str) and obj in _INF:
        return _INF[obj]
    return obj


def dumps(data: Any, indent: int | None = 2) -> str:
    """``data`` as JSON text (strict: no NaN or Infinity tokens)."""
    return json.dumps(to_jsonable(data), indent=indent, allow_nan=False)


def write_json(path: str | Path, data: Any, force: bool = False, name: str = "path") -> Path:
    """Write ``data`` as JSON to ``path``, atomically; an existing file is replaced only with ``force``.

    A failed write raises :class:`mjs_env.outputs.OutputWriteError` naming ``path`` (no ``.tmp`` left).

    ``name`` is the parameter named in the error (a command passes its option, e.g. ``"--json"``).
    """
    p = Path(path)
    if p.exists() and not force:
        raise FileExistsError(f"{name}: {p} exists; pass force=True (--force) to overwrite it")
    text = dumps(data) + "\n"  # before the file is touched: a value JSON cannot hold fails here
    return atomic_write(p, lambda tmp: tmp.write_text(text))


STDOUT = "-"
"""The ``--json`` value that means standard output (``mjs-ism``)."""


def check_json_target(path: str | Path | None, force: bool, name: str = "--json") -> None:
    """Refuse, before any work, a JSON target that is a folder or that exists without ``force``
    (None and :data:`STDOUT` pass)."""
    if path is None or str(path) == STDOUT:
        return
    p = Path(path)
    if p.is_dir():
        raise FileExistsError(f"{name}: {p} is a folder")
    if p.exists() and not force:
        raise FileExistsError(f"{name}: {p} exists; pass --force to overwrite it")


class ResultExit(SystemExit):
    """``SystemExit(code)`` that carries a command's result: ``mjs-ism`` writes it to ``--json``
    (a file or standard output) before exiting, as it does for a result returned normally."""

    def __init__(self, code: int, result: dict[str, Any]) -> None:
        super().__init__(code)
        self.result = result


def read_json(path: str | Path) -> Any:
    """Read a file written by :func:`write_json` (``"inf"`` / ``"-inf"`` back to floats)."""
    return from_jsonable(json.loads(Path(path).read_text()))
