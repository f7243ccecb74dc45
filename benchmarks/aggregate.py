"""Aggregate scores over training runs and tasks, as rliable defines them: IQM, median, bootstrap CIs.

A small numpy re-implementation of the aggregate estimators and interval estimates of rliable
(Agarwal et al., 2021; ``rliable/metrics.py`` and ``rliable/library.py``). rliable 1.2.0 installs
beside our versions but does not import: its dependency arch 7.2.0 fails on pandas 3.1
(``TypeError: deprecate_kwarg() missing 1 required positional argument``, checked 2026-12-14), and it
would pull pandas, statsmodels, arch and seaborn for two estimators. Scores come as one array per
*task* (here: per evaluation scenario), each holding one score per *run* (here: per training seed);
NaN entries are runs for which the task does not apply and are dropped. rliable takes a
``(num_runs, num_tasks)`` matrix; the definitions below are rliable's on such data and extend them to
tasks with different numbers of runs (tests/test_aggregate.py checks them against rliable's formulas).

* :func:`aggregate_iqm` (``"iqm"``) is the interquartile mean of the scores of every run of every
  task *pooled*: ``floor(0.25 n)`` values cut from each end of the ``n`` pooled scores, the rest
  averaged, as ``scipy.stats.trim_mean(scores, 0.25, axis=None)`` in rliable's ``aggregate_iqm``.
* :func:`aggregate_median` (``"median"``) is the median over tasks of each task's mean over its runs,
  as rliable's ``aggregate_median``: *not* the median of the pooled runs (on the quick sweep the two
  differ, 0.758 against 0.692).
* ``"mean"`` is the mean of the pooled scores; with the same number of runs in every task (rliable's
  case) it equals rliable's ``aggregate_mean``, the mean of the per-task means.
* :func:`stratified_bootstrap_ci` resamples the runs *within each task* independently, with
  replacement (rliable's ``StratifiedBootstrap`` without ``task_bootstrap``), recomputes the statistic
  on the resampled tasks, and reports the percentile interval. Tasks are the strata: every resample
  keeps the number of runs of every task.

References
----------
R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare. "Deep reinforcement learning
at the edge of the statistical precipice." NeurIPS 2021.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjs_env._checks import as_float, as_int

__all__ = [
    "STATISTICS",
    "aggregate_iqm",
    "aggregate_mean",
    "aggregate_median",
    "iqm",
    "median_iqr",
    "stratified_bootstrap_ci",
]

FloatArray = NDArray[np.float64]
PerTask = Sequence[ArrayLike]


def _finite(values: ArrayLike) -> FloatArray:
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    return v[np.isfinite(v)]


def iqm(values: ArrayLike) -> float:
    """Interquartile mean of the finite values: ``floor(0.25 n)`` cut from each end, the rest averaged.

    >>> iqm([1, 2, 3, 4, 100, 5, 6, 7])   # sorted 1..7, 100: cut 2 each side, mean of 3, 4, 5, 6
    4.5
    """
    v = np.sort(_finite(values))
    n = len(v)
    if n == 0:
        return math.nan
    k = int(0.25 * n)
    return float(np.mean(v[k : n - k]))


def _tasks(per_task: PerTask) -> list[FloatArray]:
    """The finite scores of each task, tasks without any left out."""
    tasks = [_finite(t) for t in per_task]
    return [t for t in tasks if len(t)]


def aggregate_iqm(per_task: PerTask) -> float:
    """Interquartile mean of the runs of every task, pooled (rliable's ``aggregate_iqm``)."""
    tasks = _tasks(per_task)
    return iqm(np.concatenate(tasks)) if tasks else math.nan


def aggregate_median(per_task: PerTask) -> float:
    """Median over tasks of each task's mean over its runs (rliable's ``aggregate_median``)."""
    tasks = _tasks(per_task)
    return float(np.median([np.mean(t) for t in tasks])) if tasks else math.nan


def aggregate_mean(per_task: PerTask) -> float:
    """Mean of the pooled runs (rliable's ``aggregate_mean`` when every task has as many runs)."""
    tasks = _tasks(per_task)
    return float(np.mean(np.concatenate(tasks))) if tasks else math.nan


# name -> statistic of the per-task scores
STATISTICS: dict[str, Callable[[PerTask], float]] = {
    "iqm": aggregate_iqm,
    "median": aggregate_median,
    "mean": aggregate_mean,
}


def median_iqr(values: ArrayLike) -> dict[str, Any]:
    """Median, quartiles (numpy linear interpolation) and count of the finite values."""
    v = _finite(values)
    if len(v) == 0:
        return {"median": math.nan, "q25": math.nan, "q75": math.nan, "n": 0}
    q25, med, q75 = np.quantile(v, [0.25, 0.5, 0.75])
    return {"median": float(med), "q25": float(q25), "q75": float(q75), "n": int(len(v))}


def stratified_bootstrap_ci(
    per_task: PerTask,
    statistic: str | Callable[[PerTask], float] = "iqm",
    n_boot: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> dict[str, Any]:
    """Point estimate and stratified-bootstrap percentile interval of an aggregate ``statistic``.

    Parameters
    ----------
    per_task : sequence of array_like
        One 1-d array of run scores per task (lengths may differ; NaNs are dropped).
    statistic : str or callable
        ``"iqm"``, ``"median"``, ``"mean"`` (:data:`STATISTICS`), or a function of the list of per-task
        1-d score arrays (as rliable's ``func`` takes the score matrix).
    n_boot : int
        Number of bootstrap resamples (>= 1).
    level : float
        Confidence level in (0, 1).
    seed : int
        Seed of the ``numpy.random.default_rng`` that draws the resamples (deterministic).

    Returns
    -------
    dict
        ``estimate`` (the statistic on the data), ``ci`` ([low, high], the ``(1 -+ level) / 2``
        quantiles of the bootstrap distribution; [nan, nan] when no task has 2 or more runs, since
        then every resample equals the data), ``n_runs`` per task, ``n_boot``, ``level``.
    """
    if isinstance(statistic, str):
        if statistic not in STATISTICS:
            raise ValueError(
                f"statistic: expected one of {sorted(STATISTICS)} or a callable, got {statistic!r}"
            )
        fn = STATISTICS[statistic]
    elif callable(statistic):
        fn = statistic
    else:
        raise TypeError(f"statistic: expected a name or a callable, got {type(statistic).__name__}")
    n_boot = as_int("n_boot", n_boot, low=1)
    if as_float("level", level, low=0.0, strict_low=True) >= 1:
        raise ValueError(f"level: expected a float in (0, 1), got {level!r}")
    tasks = _tasks(per_task)
    n_runs = [int(len(t)) for t in tasks]
    if not tasks:
        return {
            "estimate": math.nan,
            "ci": [math.nan, math.nan],
            "n_runs": n_runs,
            "n_boot": int(n_boot),
            "level": level,
        }
    estimate = float(fn(tasks))
    if max(n_runs) < 2:
        return {
            "estimate": estimate,
            "ci": [math.nan, math.nan],
            "n_runs": n_runs,
            "n_boot": int(n_boot),
            "level": level,
        }
    rng = np.random.default_rng(seed)
    # One index matrix per task, drawn in task order: reproducible for a given seed and data shape.
    idx = [rng.integers(0, len(t), size=(n_boot, len(t))) for t in tasks]
    boot = np.empty(n_boot)
    for b in range(n_boot):
        boot[b] = fn([t[i[b]] for t, i in zip(tasks, idx, strict=True)])
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return {
        "estimate": estimate,
        "ci": [float(lo), float(hi)],
        "n_runs": n_runs,
        "n_boot": int(n_boot),
        "level": level,
    }
