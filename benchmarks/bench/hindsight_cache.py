"""A file cache of the per-episode hindsight costs of the suite's tasks.

The clairvoyant QP (:mod:`benchmarks.hindsight`) costs about 0.4 s per episode and does not depend on
the policies scored, so its cost per (suite version, task, seed) is computed once and kept in a JSON
file. An entry's key is ``"<suite>/<version>/<task>/<seed>/<max_steps>/<digest>"``, where the digest
is the sha256 of the code-relevant inputs: the content of the episode's scenario (env keywords, plant,
perturbation: :meth:`mjs_env.scenario.Scenario.content_key`) and the source of the modules that
define the QP and the env it reads (:data:`CODE_MODULES`). A change to any of them misses the cache, so
a stale cost is never reused; ``--recompute-hindsight`` ignores the file and overwrites its entries.
"""

from __future__ import annotations

import hashlib
import importlib
import math
from pathlib import Path
from typing import Any

from benchmarks.scenarios import Scenario
from mjs_env import jsonio

__all__ = ["CODE_MODULES", "DEFAULT_CACHE", "HindsightCache", "code_digest"]

DEFAULT_CACHE = Path("runs") / "bench-cache" / "hindsight.json"
# The modules whose code decides a hindsight cost: the QP and the env's episode (plant, simulator,
# chain, disturbances).
CODE_MODULES = ("benchmarks.hindsight", "mjs_env.env", "mjs_env.settings", "mjs_env.tables",
                "mjs_env.episode", "mjs_env.simulator", "mjs_env.markov", "mjs_env.disturbances",
                "mjs_env.plant")
_DIGESTS: dict[str, str] = {}


def code_digest() -> str:
    """sha256 of the source files of :data:`CODE_MODULES` (once per process)."""
    if "code" not in _DIGESTS:
        h = hashlib.sha256()
        for name in CODE_MODULES:
            module = importlib.import_module(name)
            h.update(name.encode())
            h.update(Path(str(module.__file__)).read_bytes())
        _DIGESTS["code"] = h.hexdigest()
    return _DIGESTS["code"]


class HindsightCache:
    """Hindsight costs keyed per episode, read from and written to one JSON file.

    Parameters
    ----------
    path : str or Path or None
        The file (created on :meth:`save`); None: a cache in memory only.
    recompute : bool
        Ignore the entries read from the file (they are overwritten on :meth:`save`).
    """

    def __init__(self, path: str | Path | None = DEFAULT_CACHE, recompute: bool = False) -> None:
        self.path = None if path is None else Path(path)
        self.entries: dict[str, float] = {}
        self.hits = 0
        if self.path is not None and self.path.is_file() and not recompute:
            data = jsonio.read_json(self.path)
            if not isinstance(data, dict) or not isinstance(data.get("entries"), dict):
                raise ValueError(f"hindsight cache {str(self.path)!r}: expected a JSON object with "
                                 f"'entries', got {type(data).__name__}")
            self.entries = {str(k): float(v) for k, v in data["entries"].items()}

    @staticmethod
    def key(suite: str, version: str, task: str, seed: int, max_steps: int | None,
            scenario: Scenario) -> str:
        """The entry's key (see the module docstring)."""
        digest = hashlib.sha256(f"{scenario.content_key()}/{code_digest()}".encode()).hexdigest()[:24]
        return f"{suite}/{version}/{task}/{int(seed)}/{max_steps}/{digest}"

    def get(self, key: str) -> float | None:
        """The cached cost, or None."""
        value = self.entries.get(key)
        if value is not None:
            self.hits += 1
        return value

    def put(self, key: str, cost: float) -> None:
        """Store a finite cost (a non-finite one is not cached)."""
        if math.isfinite(cost):
            self.entries[key] = float(cost)

    def save(self) -> Path | None:
        """Write the file (atomically); None for an in-memory cache."""
        if self.path is None:
            return None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        data: dict[str, Any] = {"what": "hindsight costs of MJS-Bench episodes (benchmarks.bench)",
                                "entries": dict(sorted(self.entries.items()))}
        jsonio.write_json(self.path, data, force=True, name="hindsight cache")
        return self.path
