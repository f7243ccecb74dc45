"""Suite statistics over tasks: normalized scores, IQM and median with stratified-bootstrap intervals,
probability of improvement and performance profiles (rliable's definitions, Agarwal et al. 2021).

Scores are costs (lower is better). A run is one seed of one task; its normalized score is the run's
cost over the **yardstick's cost on the same seed** (the env makes a seed fix the episode whatever the
actions, so the ratio is paired). The yardstick itself scores exactly 1 on every run, and a task's
spread of seed difficulty cancels. (The per-task row ``ratio_to_yardstick`` is the ratio of the means,
which weighs the costly seeds more; rliable's median, the median of per-task means of the per-seed
ratios, need not equal the median of those rows.) The aggregate estimators and the stratified
bootstrap are :mod:`benchmarks.aggregate` (IQM of the pooled runs, median of the per-task means, runs
resampled within each task); this module adds what the suite needs beside them:

* :func:`probability_of_improvement`: rliable's ``probability_of_improvement`` for costs: per task,
  ``P(X < Y)`` over every pair of a run of ``X`` and a run of ``Y`` (the Mann-Whitney U statistic over
  ``n m``, ties counting 1/2), averaged over the tasks;
* :func:`performance_profile`: rliable's score distribution for ratios: per ``tau``, the fraction of a
  task's runs with normalized score ``<= tau``, averaged over the tasks (the pooled fraction when every
  task has as many runs).

The reference (Agarwal et al., NeurIPS 2021) is cited in full in :mod:`benchmarks.aggregate`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from benchmarks.aggregate import stratified_bootstrap_ci

__all__ = [
    "AggregateRow",
    "aggregate_policy",
    "normalized_scores",
    "performance_profile",
    "profile_taus",
    "probability_of_improvement",
]

FloatArray = NDArray[np.float64]


def _vector(name: str, values: ArrayLike) -> FloatArray:
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"{name}: expected a 1-d array of per-seed costs, got shape {v.shape}")
    return v


def normalized_scores(costs: ArrayLike, yardstick_costs: ArrayLike) -> FloatArray:
    """Per-seed ``cost / yardstick cost`` on the same seed; a non-finite ratio becomes NaN.

    Raises
    ------
    ValueError
        Different lengths, or a yardstick cost that is not a finite float > 0.
    """
    c, y = _vector("costs", costs), _vector("yardstick_costs", yardstick_costs)
    if c.shape != y.shape:
        raise ValueError(f"costs, yardstick_costs: expected the same seeds, got {c.size} and {y.size} values")
    bad = ~(np.isfinite(y) & (y > 0))
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(f"yardstick_costs: expected finite floats > 0, got {float(y[i])!r} at index {i}")
    out = c / y
    out[~np.isfinite(out)] = np.nan
    return out


def _prob_less(x: FloatArray, y: FloatArray) -> float:
    """``P(X < Y)`` over all pairs, ties 1/2: ``(#{x_i < y_j} + #{x_i = y_j} / 2) / (n m)``."""
    less = np.sum(x[:, None] < y[None, :])
    ties = np.sum(x[:, None] == y[None, :])
    return float((less + 0.5 * ties) / (len(x) * len(y)))


def probability_of_improvement(policy: Sequence[ArrayLike], yardstick: Sequence[ArrayLike]) -> float:
    """Average over tasks of ``P(policy cost < yardstick cost)`` (rliable's, for lower-is-better).

    Parameters
    ----------
    policy, yardstick : sequence of array_like
        Per task, the per-seed costs of the policy and of the yardstick. NaN entries are dropped;
        a task where either side has no finite run is left out.

    Returns
    -------
    float
        In [0, 1]; 0.5 for a policy equal to the yardstick; NaN when no task is left.
    """
    if len(policy) != len(yardstick):
        raise ValueError(f"policy, yardstick: expected the same number of tasks, got {len(policy)} "
                         f"and {len(yardstick)}")
    per_task = []
    for x, y in zip(policy, yardstick, strict=True):
        xv, yv = _vector("policy", x), _vector("yardstick", y)
        xv, yv = xv[np.isfinite(xv)], yv[np.isfinite(yv)]
        if len(xv) and len(yv):
            per_task.append(_prob_less(xv, yv))
    return float(np.mean(per_task)) if per_task else math.nan


def performance_profile(per_task: Sequence[ArrayLike], taus: ArrayLike) -> FloatArray:
    """Fraction of runs with normalized score ``<= tau``, per task, averaged over tasks, for each tau.

    Tasks with no finite run are left out; NaN runs are dropped. Returns an array shaped like ``taus``
    (NaN everywhere when no task is left).
    """
    t = np.asarray(taus, dtype=np.float64)
    tasks = [v[np.isfinite(v)] for v in (_vector("per_task", x) for x in per_task)]
    tasks = [v for v in tasks if len(v)]
    if not tasks:
        return np.full(t.shape, np.nan)
    fractions = [np.mean(v[:, None] <= t.reshape(1, -1), axis=0) for v in tasks]
    return np.asarray(np.mean(fractions, axis=0), dtype=np.float64).reshape(t.shape)


def profile_taus(scores: Sequence[ArrayLike], n_tau: int) -> FloatArray:
    """``n_tau`` log-spaced taus covering every finite positive score of ``scores`` and [0.5, 2] (the
    grid of a performance profile; [0.1, 10] when there is no such score)."""
    pooled = np.concatenate([_vector("scores", x) for x in scores]) if len(scores) else np.ones(0)
    pooled = pooled[np.isfinite(pooled) & (pooled > 0)]
    lo, hi = (float(pooled.min()), float(pooled.max())) if len(pooled) else (0.1, 10.0)
    return np.geomspace(min(lo, 0.5), max(hi, 2.0), n_tau)


@dataclass(frozen=True)
class AggregateRow:
    """One policy's scores over the tasks where it and the yardstick ran.

    Attributes
    ----------
    policy : str
        The policy's label.
    tasks : list of str
        The tasks that entered the aggregate.
    iqm, median : float
        rliable's IQM (pooled runs) and median (of per-task means) of the normalized scores.
    iqm_ci, median_ci : list of float
        Their stratified-bootstrap percentile intervals ([low, high]; NaN with fewer than 2 runs).
    prob_improvement : float
        Average over tasks of ``P(cost < yardstick cost)``.
    n_boot : int
        Bootstrap resamples.
    """

    policy: str
    tasks: list[str]
    iqm: float
    iqm_ci: list[float]
    median: float
    median_ci: list[float]
    prob_improvement: float
    n_boot: int

    def to_dict(self) -> dict[str, object]:
        """The public layout of one ``aggregate`` entry."""
        return {"policy": self.policy, "iqm": self.iqm, "iqm_ci": list(self.iqm_ci), "median": self.median,
                "median_ci": list(self.median_ci), "prob_improvement": self.prob_improvement,
                "tasks": list(self.tasks), "n_tasks": len(self.tasks), "n_boot": self.n_boot}


def aggregate_policy(policy: str, tasks: Sequence[str], costs: Sequence[ArrayLike],
                     yardstick_costs: Sequence[ArrayLike], n_boot: int = 2000, level: float = 0.95,
                     seed: int = 0) -> AggregateRow:
    """IQM, median (stratified-bootstrap intervals, seeded) and probability of improvement of one policy.

    ``costs[m]`` are the policy's per-seed costs on task ``tasks[m]``, ``yardstick_costs[m]`` the
    yardstick's on the same seeds; the scores are their ratios (:func:`normalized_scores`).
    """
    if not (len(tasks) == len(costs) == len(yardstick_costs)):
        raise ValueError(f"tasks, costs, yardstick_costs: expected equal lengths, got {len(tasks)}, "
                         f"{len(costs)} and {len(yardstick_costs)}")
    scores = [normalized_scores(c, y) for c, y in zip(costs, yardstick_costs, strict=True)]
    iqm = stratified_bootstrap_ci(scores, "iqm", n_boot=n_boot, level=level, seed=seed)
    med = stratified_bootstrap_ci(scores, "median", n_boot=n_boot, level=level, seed=seed)
    return AggregateRow(policy, list(tasks), float(iqm["estimate"]), [float(v) for v in iqm["ci"]],
                        float(med["estimate"]), [float(v) for v in med["ci"]],
                        probability_of_improvement(costs, yardstick_costs), int(n_boot))
