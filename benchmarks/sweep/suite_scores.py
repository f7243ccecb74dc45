"""A sweep on MJS-Bench scored as ``mjs-ism bench`` scores the suite: per episode, against each task's
yardstick.

Three records of :class:`benchmarks.sweep.summary.SweepSummary` come from here, all on the same
per-task scores (:func:`task_scores`: each episode's cost over the yardstick's on the same evaluation
seed, :func:`benchmarks.bench.stats.normalized_scores`):

* :func:`suite_aggregate`: per policy, the IQM and the median with bootstrap intervals and P(better);
* :func:`suite_tasks`: per task, the yardstick's and the hindsight bound's mean cost and their ratio
  (the room a causal controller leaves), bench's ``yardstick/hindsight``;
* :func:`suite_profiles`: per policy, the performance profile (the fraction of runs with ratio <= tau,
  averaged over the tasks) on one tau grid for every policy, bench's ``performance_profile.png``.

A task enters a policy's scores where the policy and the yardstick ran on every evaluation seed and
every yardstick cost is a finite float > 0 (else the suite says "yardstick n/a" and leaves it out).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.aggregate import clustered_bootstrap_ci, stratified_bootstrap_ci
from benchmarks.bench.stats import (
    normalized_scores,
    performance_profile,
    probability_of_improvement,
    profile_taus,
)
from benchmarks.policies import HINDSIGHT
from benchmarks.sweep.config import SweepConfig

__all__ = ["TaskScores", "episode_costs", "suite_aggregate", "suite_profiles", "suite_scores", "suite_tasks",
           "task_scores"]

RunKey = tuple[str, int | None, str]  # (policy, train_seed, scenario)
Runs = dict[tuple[str, str], list[int | None]]  # (policy, scenario) -> its training seeds (None: baseline)
Costs = dict[RunKey, dict[int, float]]  # run -> evaluation seed -> episode cost
PROFILE_POINTS = 120  # taus of the performance profile, log-spaced


def episode_costs(results: list[dict[str, Any]]) -> Costs:
    """Per run and scenario, each evaluation episode's cost (NaN where the store holds NULL)."""
    out: Costs = defaultdict(dict)
    for r in results:
        if r["metric"] == "cost":
            v = r["value"]
            out[(r["policy"], r["train_seed"], r["scenario"])][int(r["eval_seed"])] = (
                math.nan if v is None else float(v))
    return out


@dataclass(frozen=True)
class TaskScores:
    """One policy's per-episode scores over the tasks it entered.

    Attributes
    ----------
    tasks : list of str
        The tasks, in the suite's order.
    ratios : list of ndarray
        Per task, each run's cost / the yardstick's on the same seed, training seed by training seed.
    costs, yardstick_costs : list of list of float
        Per task, the runs' costs and the yardstick's cost paired with each (P(better)'s input).
    train_seeds : tuple
        The training seeds of the runs where they are the same in every task (else empty).
    """

    tasks: list[str]
    ratios: list[np.ndarray]
    costs: list[list[float]]
    yardstick_costs: list[list[float]]
    train_seeds: tuple[int | None, ...]


def _yardstick_costs(config: SweepConfig, sc: str, runs: Runs, costs: Costs, seeds: list[int]
                     ) -> tuple[str, list[float]] | None:
    """The yardstick of ``sc`` and its episode costs, None where it did not run or is not > 0."""
    yard = config.reference_for(config.references[0], sc)
    if not runs.get((yard, sc)):
        return None
    y = [costs[(yard, None, sc)][s] for s in seeds]
    return (yard, y) if all(math.isfinite(v) and v > 0 for v in y) else None


def task_scores(config: SweepConfig, policy: str, runs: Runs, costs: Costs, seeds: list[int]) -> TaskScores:
    """``policy``'s scores on every task where it and the task's yardstick ran (module docstring)."""
    names: list[str] = []
    ratios: list[np.ndarray] = []
    policy_costs: list[list[float]] = []
    yard_costs: list[list[float]] = []
    trained: set[tuple[int | None, ...]] = set()
    for sc in config.scenarios:
        yard = _yardstick_costs(config, sc, runs, costs, seeds)
        if yard is None or not runs.get((policy, sc)):
            continue
        c = [costs[(policy, t, sc)][s] for t in runs[(policy, sc)] for s in seeds]
        tiled = yard[1] * len(runs[(policy, sc)])
        trained.add(tuple(runs[(policy, sc)]))
        names.append(sc)
        ratios.append(normalized_scores(c, tiled))
        policy_costs.append(c)
        yard_costs.append(tiled)
    same = next(iter(trained)) if len(trained) == 1 else ()
    return TaskScores(names, ratios, policy_costs, yard_costs, same)


def suite_scores(config: SweepConfig, policies: list[str], runs: Runs, costs: Costs, seeds: list[int]
                 ) -> dict[str, TaskScores]:
    """:func:`task_scores` of every policy, by label: the input of the aggregate and the profiles."""
    return {p: task_scores(config, p, runs, costs, seeds) for p in policies}


def suite_aggregate(config: SweepConfig, scores: dict[str, TaskScores], n_seeds: int) -> dict[str, Any]:
    """The suite's aggregate per policy of ``scores`` (:func:`suite_scores`; ``n_seeds`` evaluation
    seeds per run), as :func:`benchmarks.bench.scoring.run_suite` computes it.

    IQM of the pooled runs (one run = one episode), median of the per-task means, stratified-bootstrap
    intervals (``report.n_boot``, ``level``, ``seed``) and P(better) per task over every pair of a
    policy run and a yardstick run. For a baseline (one run per episode) this is exactly ``mjs-ism
    bench``'s aggregate on the same seeds and episode length. For an agent with two or more training
    seeds, the same in every task, the intervals are the two-stage bootstrap's
    (:func:`benchmarks.aggregate.clustered_bootstrap_ci`: a training seed's model plays every task, an
    evaluation seed is the same episode for every model).
    """
    out: dict[str, Any] = {}
    for p, ts in scores.items():
        clustered = len(ts.train_seeds) >= 2 and None not in ts.train_seeds
        if clustered:  # per task: (training seeds, evaluation seeds), the order of the pooled runs
            blocks = [np.reshape(v, (len(ts.train_seeds), n_seeds)) for v in ts.ratios]
            iqm_ci = clustered_bootstrap_ci(blocks, "iqm", config.n_boot, config.level, config.report_seed)
            median_ci = clustered_bootstrap_ci(blocks, "median", config.n_boot, config.level,
                                               config.report_seed)
        else:
            iqm_ci = stratified_bootstrap_ci(ts.ratios, "iqm", config.n_boot, config.level,
                                             config.report_seed)
            median_ci = stratified_bootstrap_ci(ts.ratios, "median", config.n_boot, config.level,
                                                config.report_seed)
        out[p] = {
            "score": f"cost / {config.references[0]}",
            "scenarios": ts.tasks,
            "runs": "episodes" + ("; intervals: training seeds, then episodes" if clustered else ""),
            "prob_improvement": (probability_of_improvement(ts.costs, ts.yardstick_costs) if ts.tasks
                                 else math.nan),
            "iqm": iqm_ci,
            "median": median_ci,
        }
    return out


def suite_tasks(config: SweepConfig, runs: Runs, costs: Costs, seeds: list[int]) -> dict[str, Any]:
    """Per task: the yardstick, its mean cost, the hindsight bound's mean cost and their ratio.

    The means are over the evaluation seeds, as bench's ``yardstick_cost`` and ``hindsight_cost``; a
    value is None where its policy did not run on every seed (hindsight: not among the baselines) or
    the yardstick's costs are not all > 0 (``status`` then says ``yardstick n/a``).
    """
    out: dict[str, Any] = {}
    for sc in config.scenarios:
        name = config.reference_for(config.references[0], sc)
        yard = _yardstick_costs(config, sc, runs, costs, seeds)
        y_cost = None if yard is None else float(np.mean(yard[1]))
        h_cost = None
        if runs.get((HINDSIGHT, sc)):
            h = [costs[(HINDSIGHT, None, sc)][s] for s in seeds]
            h_cost = float(np.mean(h)) if all(math.isfinite(v) for v in h) else None
        out[sc] = {"status": "ok" if yard is not None else "yardstick n/a", "yardstick": name,
                   "yardstick_cost": y_cost, "hindsight_cost": h_cost,
                   "yardstick_over_hindsight": (y_cost / h_cost if y_cost is not None and h_cost
                                                is not None and h_cost > 0 else None)}
    return out


def suite_profiles(scores: dict[str, TaskScores], n_tau: int = PROFILE_POINTS) -> dict[str, Any]:
    """Performance profiles of ``scores`` (:func:`suite_scores`) on one log-spaced tau grid: per policy
    with a task, for each tau, the fraction of runs with ratio <= tau averaged over its tasks
    (:func:`benchmarks.bench.stats.performance_profile`)."""
    entered = {p: s for p, s in scores.items() if s.tasks}
    taus = profile_taus([v for s in entered.values() for v in s.ratios] or [np.ones(1)], n_tau)
    return {"tau": taus.tolist(),
            "policies": {p: {"tasks": s.tasks, "fraction": performance_profile(s.ratios, taus).tolist()}
                         for p, s in entered.items()}}
