"""The task grid of every committed sweep config, as digests: what guards a sweep's resumability.

A sweep resumes by task key, and refuses a key whose spec changed (``benchmarks.sweep.store``): a
refactor of the config parsing or of the grid must give every committed config the same tasks, keys,
specs and dependencies. ``tests/data/sweep_golden.json`` holds, per ``configs/*.yaml``, the number of
tasks and the SHA-256 of their canonical JSON (the repository's absolute path replaced by ``<repo>``,
so that any clone gives the same digest); ``tests/test_sweep_golden.py`` checks it. Regenerate the file
(only when a grid changes on purpose: a config, a hyperparameter or scenario file it reads, a spec
entry added) with ``python tests/sweep_golden.py`` from the repository root.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).resolve().parent / "data" / "sweep_golden.json"
CONFIGS = REPO / "benchmarks" / "configs"


def grid_digest(config: Path) -> dict[str, object]:
    """``{"tasks": n, "sha256": ...}`` of the expanded grid of the sweep config ``config``."""
    from benchmarks.sweep.config import load_config
    from benchmarks.sweep.grid import expand

    tasks = expand(load_config(config))
    text = json.dumps([[t.key, t.kind, t.spec, list(t.deps)] for t in tasks], sort_keys=True)
    text = text.replace(str(REPO), "<repo>")
    return {"tasks": len(tasks), "sha256": hashlib.sha256(text.encode()).hexdigest()}


def digests() -> dict[str, dict[str, object]]:
    return {p.name: grid_digest(p) for p in sorted(CONFIGS.glob("*.yaml"))}


if __name__ == "__main__":
    now = digests()
    GOLDEN.write_text(json.dumps(now, indent=1, sort_keys=True) + "\n")
    print(f"{GOLDEN}: {len(now)} configs, {sum(int(str(d['tasks'])) for d in now.values())} tasks")
