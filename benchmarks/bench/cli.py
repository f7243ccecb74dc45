"""The ``bench`` subcommand: ``mjs-ism bench [POLICY ...]`` scores policies on MJS-Bench.

With no policy named it scores the experts (:data:`DEFAULT_EXPERTS` where the mode is observed,
``compare``'s hidden-mode baselines where it is hidden), every shipped agent, each task's yardstick
(:func:`benchmarks.yardsticks.yardstick_for`) and the hindsight bound. Named policies are resolved as
``mjs-ism compare`` resolves them (:func:`benchmarks.policies.parse_policy_spec`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from benchmarks.bench.hindsight_cache import DEFAULT_CACHE, HindsightCache
from benchmarks.bench.scoring import run_suite
from benchmarks.bench.suite import Suite, get_suite
from benchmarks.bench.suite_report import console_tables, profile_figure
from benchmarks.compare.cli import HIDDEN_MODE_BASELINES
from benchmarks.policies import (
    PolicySpec,
    cwd_on_path,
    known_baselines,
    parse_policy_spec,
    pretrained_available,
    shipped_agents,
    shipped_task,
)
from mjs_env import jsonio
from mjs_env.outputs import OutputWriteError

__all__ = ["DEFAULT_EXPERTS", "BenchRequest", "default_policies", "exit_code", "run"]

# The model-based experts of the default run where the mode is observed (the yardstick joins anyway).
DEFAULT_EXPERTS = ("jump-lq", "ism", "ism-lq")


@dataclass
class BenchRequest:
    """One ``mjs-ism bench`` run: the fields are its flags (``mjs-ism bench --help``), same defaults."""

    policies: Sequence[str] = ()
    suite_version: str | None = None
    task: list[str] | None = None
    seeds: int | None = None
    max_steps: int | None = None
    workers: int = 2
    n_boot: int = 2000
    hindsight_cache: str = str(DEFAULT_CACHE)
    """A JSON file of hindsight costs per episode; ``"none"``: no file."""
    recompute_hindsight: bool = False
    out: str | None = None
    no_plots: bool = False
    no_progress: bool = False
    force: bool = False
    argv: Sequence[str] | None = field(default=None, compare=False)
    """The command line as typed, recorded in bench.json."""


def _chosen(suite: Suite, tasks: list[str] | None, seeds: int | None) -> Suite:
    chosen = suite.tasks if not tasks else tuple(suite.task(n) for n in dict.fromkeys(tasks))
    if seeds is not None and not 1 <= seeds <= len(suite.seeds):
        raise ValueError(f"--seeds: expected an int in [1, {len(suite.seeds)}], got {seeds}")
    picked = suite.seeds if seeds is None else suite.seeds[:seeds]
    return Suite(suite.name, suite.version, chosen, picked)


def default_policies(suite: Suite) -> tuple[dict[str, list[PolicySpec]], dict[str, dict[str, str]],
                                             list[str]]:
    """Per task, the default run's policies, the ones skipped there with why, and notes."""
    baselines = known_baselines()
    agents: list[tuple[PolicySpec, str | None]] = []
    notes: list[str] = []
    for name in shipped_agents():
        ok, why = pretrained_available(name)
        if ok:
            agents.append((parse_policy_spec(name), shipped_task(name)))  # a task agent: its task only
        else:
            notes.append(f"note: {name} skipped: {why}")
    policies: dict[str, list[PolicySpec]] = {}
    skipped: dict[str, dict[str, str]] = {}
    for task in suite.tasks:
        hidden = not task.scenario_for(suite.seeds[0]).policy_config().observe_mode
        names = HIDDEN_MODE_BASELINES if hidden else DEFAULT_EXPERTS
        skip = dict(task.default_skip)
        policies[task.name] = [parse_policy_spec(n) for n in names if n in baselines and n not in skip]
        policies[task.name] += [spec for spec, only in agents if only is None or only == task.name]
        skipped[task.name] = {n: why for n, why in skip.items() if n in names}
    return policies, skipped, notes


def _out_dir(out: str | None, force: bool) -> Path:
    if out is None:
        out = str(Path("runs") / f"bench-{datetime.now(timezone.utc).strftime('%Y%m%d-%H%M%S')}")
    path = Path(out)
    if path.exists() and (not path.is_dir() or not force):
        raise FileExistsError(f"--out: {path} exists; pass --force to write into it")
    return path


def run(args: BenchRequest) -> dict[str, Any]:
    """Run the suite the arguments describe; print the tables; write bench.json and the figure."""
    t0 = time.perf_counter()
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"--max-steps: expected an int >= 1, got {args.max_steps}")
    if args.workers < 1:
        raise ValueError(f"--workers: expected an int >= 1, got {args.workers}")
    out = _out_dir(args.out, args.force)
    suite = _chosen(get_suite(args.suite_version), args.task, args.seeds)
    cwd_on_path()
    if args.policies:
        specs = [parse_policy_spec(n) for n in args.policies]
        policies = {t.name: list(specs) for t in suite.tasks}
        skipped: dict[str, dict[str, str]] = {}
        notes: list[str] = []
    else:
        policies, skipped, notes = default_policies(suite)
    for note in notes:
        print(note)
    cache_path = None if args.hindsight_cache.lower() == "none" else args.hindsight_cache
    cache = HindsightCache(cache_path, recompute=args.recompute_hindsight)
    print(f"{suite.name} v{suite.version}: {len(suite.tasks)} tasks x {len(suite.seeds)} seeds, "
          f"{args.workers} workers")
    result = run_suite(suite, policies, skipped, max_steps=args.max_steps, workers=args.workers,
                       progress=not args.no_progress, cache=cache, n_boot=args.n_boot)
    result.notes.extend(notes)
    cache.save()
    print(console_tables(result))
    data = result.to_dict()
    data["argv"] = None if args.argv is None else list(args.argv)
    files: list[Path] = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        files.append(jsonio.write_json(out / "bench.json", data, force=True, name="--out"))
        if not args.no_plots:
            files.append(profile_figure(result, out / "performance_profile.png"))
    except OutputWriteError as exc:  # a full disk: the results still go to --json (mjs_ism.cli)
        exc.result = {**data, "files": [str(f) for f in files]}
        raise
    data["files"] = [str(f) for f in files]
    data["elapsed_total_s"] = time.perf_counter() - t0
    print(f"elapsed: {result.elapsed_s:.1f} s for the episodes ({data['elapsed_total_s']:.1f} s in all; "
          f"{result.hindsight_cached} hindsight episodes from the cache); results in {out}/",
          file=sys.stdout)
    return data


def exit_code(result: dict[str, Any]) -> int:
    """1 if some policy could not be built or loaded, or its ``predict`` raised, on some task; else 0."""
    return 1 if any(row.get("status") == "error" for t in result.get("tasks", [])
                    for row in t.get("rows", [])) else 0
