"""Files that do different jobs have different names (docs/architecture.md, "Words: one meaning each").

Shared names are allowed where the name is a role, not a job: a package's ``__init__.py`` and
``__main__.py``, a package's ``cli.py``, and ``mjs_ism/commands/NAME.py``, the parser of the library
module or subcommand it is named after. ``ship.py`` is the one exception: ``python -m agents.ship``
(ship one run) and ``python -m benchmarks.ship`` (build the shipped agents) are commands the README
shows, so both names are part of the command line.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mjs_env", "baselines", "agents", "benchmarks", "mjs_ism")
ROLES = {"__init__.py", "__main__.py", "cli.py"}
COMMAND_LINE_NAMES = {"ship.py": {"agents/ship.py", "benchmarks/ship.py"}}


def _library_names() -> dict[str, set[str]]:
    names: dict[str, set[str]] = defaultdict(set)
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            rel = path.relative_to(ROOT).as_posix()
            if path.name in ROLES or rel.startswith("mjs_ism/commands/"):
                continue
            names[path.name].add(rel)
    return names


def test_no_two_library_modules_share_a_name() -> None:
    shared = {name: paths for name, paths in _library_names().items()
              if len(paths) > 1 and COMMAND_LINE_NAMES.get(name) != paths}
    assert shared == {}


def test_a_command_module_is_named_after_what_it_parses() -> None:
    from mjs_ism.cli import COMMANDS

    library = _library_names()
    for path in sorted((ROOT / "mjs_ism" / "commands").glob("*.py")):
        name = path.name
        if name.startswith("_") or name in ROLES or name[:-3] in COMMANDS:
            continue
        assert name in library or name == "benchmarks_ship.py", f"{path.name}: parses no module of that name"


def test_the_check_sees_a_planted_clash(monkeypatch: pytest.MonkeyPatch) -> None:
    planted = ROOT / "agents" / "grid.py"  # benchmarks/sweep/grid.py exists
    assert not planted.exists()
    monkeypatch.setattr(Path, "rglob", lambda self, pattern: [*Path.glob(self, "**/" + pattern),
                                                              *([planted] if self.name == "agents" else [])])
    assert "grid.py" in {n for n, p in _library_names().items() if len(p) > 1}
