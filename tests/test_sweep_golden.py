"""Every committed sweep config expands to the grid recorded in ``tests/data/sweep_golden.json``:
the same task keys, specs and dependencies, so that a sweep started before a change resumes after it
(see :mod:`sweep_golden`)."""

from __future__ import annotations

import json

import pytest
from sweep_golden import CONFIGS, GOLDEN, REPO, grid_digest

RECORDED = json.loads(GOLDEN.read_text())


def test_the_recorded_configs_are_the_committed_ones() -> None:
    assert sorted(RECORDED) == sorted(p.name for p in CONFIGS.glob("*.yaml"))


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_config_expands_to_its_recorded_grid(name: str) -> None:
    now = grid_digest(CONFIGS / name)
    assert now == RECORDED[name], (
        f"{name}: the grid changed ({RECORDED[name]['tasks']} -> {now['tasks']} tasks); a sweep started "
        "before this change would refuse to resume. If the change is meant, regenerate with "
        "`python tests/sweep_golden.py`")


def test_the_digest_is_independent_of_the_checkout_but_sees_a_changed_spec(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import benchmarks.sweep.grid as grid

    quick = CONFIGS / "sweep-quick.yaml"
    assert str(REPO) not in json.dumps(RECORDED)
    original = grid.expand

    def changed(config: object) -> list[grid.TaskSpec]:
        tasks = original(config)  # type: ignore[arg-type]
        tasks[-1].spec["max_steps"] = 1 + int(tasks[-1].spec.get("max_steps") or 0)
        return tasks

    monkeypatch.setattr(grid, "expand", changed)
    assert grid_digest(quick)["sha256"] != RECORDED["sweep-quick.yaml"]["sha256"]
