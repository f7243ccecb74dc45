"""Run the suite: every policy, the yardstick and hindsight on every task and seed, then the statistics.

Episodes run as :class:`benchmarks.compare.Task` batches through :func:`benchmarks.compare.run_tasks`
(the worker pool of ``compare``; the same policy resolution, the same n/a and error statuses). A task
with a plant per seed gets one batch per seed, with that seed's scenario, so its designs are made once
per plant (in the worker that runs it; the per-process caches of compare keep them). Hindsight costs
come from the :class:`~benchmarks.bench.hindsight_cache.HindsightCache` where present.

A task whose yardstick does not run (it does not apply to the task's observation) gets the status
``"yardstick n/a"``: its rows keep their costs, their ratios are None and the task is left out of the
aggregate.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from benchmarks.bench.hindsight_cache import HindsightCache
from benchmarks.bench.stats import AggregateRow, aggregate_policy
from benchmarks.bench.suite import BenchTask, Suite
from benchmarks.compare import Task, TaskResult, run_tasks
from benchmarks.metrics import MetricOptions
from benchmarks.policies import HINDSIGHT, PolicySpec, parse_policy_spec
from benchmarks.yardsticks import yardstick_for

__all__ = ["BenchResult", "PolicyRow", "TaskScore", "run_suite"]

_HINDSIGHT_SPEC = PolicySpec(HINDSIGHT, "hindsight", HINDSIGHT)


@dataclass
class PolicyRow:
    """One policy on one task.

    ``status``: ``"ok"``, ``"n/a"`` (does not apply), ``"error"`` or ``"skipped"`` (left out of the
    default run on this task, ``reason`` says why). ``costs`` per seed (the suite's order), ``cost_mean``
    their mean and ``ratio_to_yardstick`` = ``cost_mean / yardstick_cost`` (None where either is missing).
    """

    policy: str
    kind: str
    status: str
    reason: str = ""
    costs: list[float] = field(default_factory=list)
    cost_mean: float | None = None
    ratio_to_yardstick: float | None = None
    is_yardstick: bool = False
    diverged: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {"policy": self.policy, "kind": self.kind, "status": self.status, "reason": self.reason,
                "cost_mean": self.cost_mean, "ratio_to_yardstick": self.ratio_to_yardstick,
                "is_yardstick": self.is_yardstick, "diverged": self.diverged, "costs": list(self.costs)}


@dataclass
class TaskScore:
    """One task: its yardstick, the hindsight bound and every policy's row."""

    task: str
    description: str
    status: str
    yardstick: str
    yardstick_cost: float | None
    hindsight_cost: float | None
    seeds: list[int]
    rows: list[PolicyRow]
    hindsight_costs: list[float] = field(default_factory=list)

    @property
    def yardstick_over_hindsight(self) -> float | None:
        y, h = self.yardstick_cost, self.hindsight_cost
        return y / h if y is not None and h is not None and h > 0 else None

    def row(self, policy: str) -> PolicyRow | None:
        return next((r for r in self.rows if r.policy == policy), None)

    def to_dict(self) -> dict[str, Any]:
        return {"task": self.task, "description": self.description, "status": self.status,
                "yardstick": self.yardstick, "yardstick_cost": self.yardstick_cost,
                "hindsight_cost": self.hindsight_cost,
                "yardstick_over_hindsight": self.yardstick_over_hindsight, "seeds": list(self.seeds),
                "hindsight_costs": list(self.hindsight_costs), "rows": [r.to_dict() for r in self.rows]}


@dataclass
class BenchResult:
    """Everything a suite run produced."""

    suite: Suite
    tasks: list[TaskScore]
    aggregate: list[AggregateRow]
    max_steps: int | None
    elapsed_s: float
    hindsight_cached: int
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The public JSON layout (docs/bench.md)."""
        return {"suite": {"name": self.suite.name, "version": self.suite.version,
                          "tasks": [t.name for t in self.suite.tasks]},
                "tasks": [t.to_dict() for t in self.tasks],
                "aggregate": [a.to_dict() for a in self.aggregate],
                "max_steps": self.max_steps, "elapsed_s": self.elapsed_s,
                "hindsight_cached_episodes": self.hindsight_cached, "notes": list(self.notes)}


def _chunks(task: BenchTask, seeds: Sequence[int], batch: int) -> list[tuple[Any, tuple[int, ...]]]:
    if task.per_seed:
        return [(task.scenario_for(s), (s,)) for s in seeds]
    return [(task.scenario, tuple(seeds[i : i + batch])) for i in range(0, len(seeds), batch)]


def _with_yardstick(specs: Sequence[PolicySpec], yardstick: str) -> list[PolicySpec]:
    if any(s.label == yardstick for s in specs):
        return list(specs)
    return [parse_policy_spec(yardstick), *specs]


def _row(spec: PolicySpec, parts: list[TaskResult], seeds: Sequence[int]) -> PolicyRow:
    bad = [r for r in parts if r.status != "ok"]
    if bad:
        first = bad[0]
        where = f"seed {first.seeds[0]}: " if len(parts) > 1 and len(first.seeds) == 1 else ""
        return PolicyRow(spec.label, spec.kind, first.status, where + first.reason)
    cost: dict[int, float] = {}
    diverged = 0
    for r in parts:
        for s, m in zip(r.seeds, r.metrics, strict=True):
            cost[s] = float(m["cost"])
            diverged += bool(m.get("diverged"))
    costs = [cost[s] for s in seeds]
    return PolicyRow(spec.label, spec.kind, "ok", costs=costs, cost_mean=float(np.mean(costs)),
                     diverged=diverged)


def run_suite(suite: Suite, policies: dict[str, list[PolicySpec]], skipped: dict[str, dict[str, str]],
              seeds: Sequence[int] | None = None, max_steps: int | None = None, workers: int = 2,
              progress: bool = True, cache: HindsightCache | None = None, n_boot: int = 2000,
              options: MetricOptions | None = None) -> BenchResult:
    """Run ``suite`` and aggregate.

    Parameters
    ----------
    suite : Suite
        The tasks and their seeds.
    policies : dict
        Task name -> the policies to score there (the yardstick is added where it is not listed).
    skipped : dict
        Task name -> {policy label: reason}: rows reported as ``"skipped"`` without running.
    seeds : sequence of int, optional
        Overrides ``suite.seeds`` (the tests run 2).
    max_steps : int, optional
        Episode length (default: the env's).
    workers : int
        Worker processes.
    cache : HindsightCache, optional
        Hindsight costs already known (default: an in-memory cache).
    n_boot : int
        Bootstrap resamples of the aggregate intervals (seeded, so the intervals are reproducible).
    """
    t0 = time.perf_counter()
    seeds = [int(s) for s in (suite.seeds if seeds is None else seeds)]
    cache = cache if cache is not None else HindsightCache(None)
    options = options or MetricOptions()
    jobs: list[Task] = []
    plan: dict[str, tuple[str, list[PolicySpec]]] = {}
    hindsight_keys: dict[tuple[str, int], str] = {}
    task_of: dict[str, str] = {}  # scenario name -> task name
    for task in suite.tasks:
        config = task.scenario_for(seeds[0]).policy_config()
        yardstick = yardstick_for(config)
        specs = _with_yardstick(policies.get(task.name, []), yardstick)
        plan[task.name] = (yardstick, specs)
        missing: list[int] = []
        for s in seeds:
            key = cache.key(suite.name, suite.version, task.name, s, max_steps, task.scenario_for(s))
            hindsight_keys[(task.name, s)] = key
            if cache.get(key) is None:
                missing.append(s)
        for scenario, chunk in _chunks(task, seeds, 10):
            task_of[scenario.name] = task.name
            jobs += [Task(spec, scenario, chunk, max_steps, options) for spec in specs]
            todo = tuple(s for s in chunk if s in missing)
            if todo:
                jobs.append(Task(_HINDSIGHT_SPEC, scenario, todo, max_steps, options))
    done = run_tasks(jobs, workers, progress, desc="MJS-Bench batches", prebuild=False)
    by: dict[tuple[str, str], list[TaskResult]] = {}
    for r in done:
        by.setdefault((task_of[r.scenario], r.policy), []).append(r)
    scores = [_score(task, plan[task.name], skipped.get(task.name, {}), by, seeds, cache,
                     hindsight_keys) for task in suite.tasks]
    aggregate = _aggregate(scores, n_boot)
    return BenchResult(suite, scores, aggregate, max_steps, time.perf_counter() - t0, cache.hits)


def _score(task: BenchTask, plan: tuple[str, list[PolicySpec]], skipped: dict[str, str],
           by: dict[tuple[str, str], list[TaskResult]], seeds: list[int], cache: HindsightCache,
           keys: dict[tuple[str, int], str]) -> TaskScore:
    yardstick, specs = plan
    rows = [_row(spec, by.get((task.name, spec.label), []), seeds) for spec in specs]
    rows += [PolicyRow(label, "baseline", "skipped", why) for label, why in skipped.items()]
    for part in by.get((task.name, HINDSIGHT), []):
        for s, m in zip(part.seeds, part.metrics, strict=True):
            cache.put(keys[(task.name, s)], float(m["cost"]))
    h = [cache.entries.get(keys[(task.name, s)], math.nan) for s in seeds]
    hindsight = float(np.mean(h)) if all(math.isfinite(v) for v in h) else None
    yard = next(r for r in rows if r.policy == yardstick)
    yard.is_yardstick = True
    positive = yard.status == "ok" and all(math.isfinite(c) and c > 0 for c in yard.costs)
    status = "ok" if positive else "yardstick n/a"
    y_cost = yard.cost_mean if status == "ok" else None
    for r in rows:
        if y_cost is not None and r.cost_mean is not None:
            r.ratio_to_yardstick = r.cost_mean / y_cost
    return TaskScore(task.name, task.description, status, yardstick, y_cost, hindsight, seeds, rows, h)


def _aggregate(scores: list[TaskScore], n_boot: int) -> list[AggregateRow]:
    labels: list[str] = []
    for t in scores:
        labels += [r.policy for r in t.rows if r.policy not in labels]
    out = []
    for label in labels:
        names, per_task, yard_task = [], [], []
        for t in scores:
            row, yard = t.row(label), t.row(t.yardstick)
            if t.status != "ok" or row is None or row.status != "ok" or yard is None:
                continue
            names.append(t.task)
            per_task.append(np.asarray(row.costs))
            yard_task.append(np.asarray(yard.costs))
        if names:
            out.append(aggregate_policy(label, names, per_task, yard_task, n_boot=n_boot))
    return out
