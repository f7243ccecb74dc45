"""Suite statistics over tasks: normalized scores, IQM and median with stratified-bootstrap intervals,
probability of improvement and performance profiles (rliable's definitions, Agarwal et al. 2021).

Scores are costs (lower is better). A run is one seed of one task; its normalized score is the run's
cost over the task's **yardstick cost** (the mean over the task's seeds of the yardstick's cost), the
per-task constant that plays the role of rliable's human-normalization. So the mean of a task's
normalized scores is that task's ``ratio_to_yardstick``. The aggregate estimators and the stratified
bootstrap are :mod:`benchmarks.aggregate` (IQM of the pooled runs, median of the per-task means, runs
resampled within each task); this module adds what the suite needs beside them:

* :func:`probability_of_improvement`: rliable's ``probability_of_improvement`` for costs: per task,
  ``P(X < Y)`` over every pair of a run of ``X`` and a run of ``Y`` (the Mann-Whitney U statistic over
  ``n m``, ties counting 1/2), averaged over the tasks;
* :func:`performance_profile`: rliable's score distribution for costs: per ``tau``, the fraction of a
  task's runs with normalized score ``<= tau``, averaged over the tasks (the pooled fraction when every
  task has as many runs).

References
----------
R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare. "Deep reinforcement learning
at the edge of the statistical precipice." NeurIPS 2021.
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
    "probability_of_improvement",
]

FloatArray = NDArray[np.float64]


def _vector(name: str, values: ArrayLike) -> FloatArray:
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"{name}: expected a 1-d array of per-seed costs, got shape {v.shape}")
    return v


def normalized_scores(costs: ArrayLike, yardstick_cost: float) -> FloatArray:
    """Per-seed costs over the task's yardstick cost (a float > 0); non-finite costs become NaN."""
    c = _vector("costs", costs)
    y = float(yardstick_cost)
    if not (math.isfinite(y) and y > 0):
        raise ValueError(f"yardstick_cost: expected a finite float > 0, got {yardstick_cost!r}")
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
        Per task, the per-seed costs (or normalized scores: the same per-task constant divides both)
        of the policy and of the yardstick. NaN entries are dropped; a task where either side has no
        finite run is left out.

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


def aggregate_policy(policy: str, tasks: Sequence[str], scores: Sequence[ArrayLike],
                     yardstick_scores: Sequence[ArrayLike], n_boot: int = 2000, level: float = 0.95,
                     seed: int = 0) -> AggregateRow:
    """IQM, median (stratified-bootstrap intervals, seeded) and probability of improvement of one policy.

    ``scores[m]`` are the policy's normalized scores on task ``tasks[m]``, ``yardstick_scores[m]`` the
    yardstick's on the same seeds.
    """
    if not (len(tasks) == len(scores) == len(yardstick_scores)):
        raise ValueError(f"tasks, scores, yardstick_scores: expected equal lengths, got {len(tasks)}, "
                         f"{len(scores)} and {len(yardstick_scores)}")
    iqm = stratified_bootstrap_ci(scores, "iqm", n_boot=n_boot, level=level, seed=seed)
    med = stratified_bootstrap_ci(scores, "median", n_boot=n_boot, level=level, seed=seed)
    return AggregateRow(policy, list(tasks), float(iqm["estimate"]), [float(v) for v in iqm["ci"]],
                        float(med["estimate"]), [float(v) for v in med["ci"]],
                        probability_of_improvement(scores, yardstick_scores), int(n_boot))
