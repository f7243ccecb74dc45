"""Aggregate scores over training runs and tasks, as rliable defines them: IQM, median, bootstrap CIs.

The aggregate estimators of rliable (Agarwal et al., 2021; ``rliable/metrics.py``), taken from
rliable itself where it imports (the optional extra ``pip install mjs-ism[rliable]``, which pins
``pandas<3``: rliable 1.2.0's dependency arch 7.2.0 fails to import on pandas 3.1, ``TypeError:
deprecate_kwarg() missing 1 required positional argument``) and the data is rliable's case (the same
number of runs in every task), else from the numpy definitions below, which the tests check against
rliable's formulas; :func:`rliable_metrics` says which. The interval estimates are ``scipy.stats.bootstrap``
(rliable's own bootstrap needs arch). Scores come as one array per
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
* :func:`clustered_bootstrap_ci` is the interval for runs that come in clusters shared by the tasks:
  an agent's training seeds, each a model that plays every task, on episodes that are the same
  evaluation seeds for every model. A resample draws the training seeds with replacement (one draw for
  every task), then each task's episodes with replacement (one draw for every training seed); so the
  interval holds the spread between training seeds, which the stratified bootstrap of the pooled
  episodes leaves out (it treats 5 seeds x 20 episodes as 100 independent runs).
* :func:`stratified_bootstrap_ci` resamples the runs *within each task* independently, with
  replacement (rliable's ``StratifiedBootstrap`` without ``task_bootstrap``), recomputes the statistic
  on the resampled tasks, and reports the percentile interval. Tasks are the strata: every resample
  keeps the number of runs of every task. The resampling and the interval are
  ``scipy.stats.bootstrap`` (one sample per task, ``paired=False``, ``method="percentile"``).

References
----------
R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare. "Deep reinforcement learning
at the edge of the statistical precipice." NeurIPS 2021.
"""

from __future__ import annotations

import functools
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
    "clustered_bootstrap_ci",
    "iqm",
    "median_iqr",
    "rliable_metrics",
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


@functools.cache
def rliable_metrics() -> Any:
    """``rliable.metrics`` where rliable is installed and imports (the ``rliable`` extra), else None
    (not installed, or broken by its dependencies: arch on pandas 3 raises a TypeError on import).
    Imported on first use: it pulls pandas, arch and seaborn."""
    import importlib.util

    if importlib.util.find_spec("rliable") is None:
        return None
    try:
        from rliable import metrics
    except Exception:  # noqa: BLE001 (any failure of an optional import means: use the fallback)
        return None
    return metrics


def _rliable(name: str, tasks: list[FloatArray]) -> float | None:
    """rliable's ``name`` on the ``(num_runs, num_tasks)`` matrix of ``tasks``, where rliable imports
    and every task has as many runs (its case); else None (the caller's numpy definition)."""
    metrics = rliable_metrics()
    if metrics is None or len({len(t) for t in tasks}) != 1:
        return None
    return float(getattr(metrics, name)(np.stack(tasks, axis=1)))


def aggregate_iqm(per_task: PerTask) -> float:
    """Interquartile mean of the runs of every task, pooled (rliable's ``aggregate_iqm``)."""
    tasks = _tasks(per_task)
    if not tasks:
        return math.nan
    theirs = _rliable("aggregate_iqm", tasks)
    return theirs if theirs is not None else iqm(np.concatenate(tasks))


def aggregate_median(per_task: PerTask) -> float:
    """Median over tasks of each task's mean over its runs (rliable's ``aggregate_median``)."""
    tasks = _tasks(per_task)
    if not tasks:
        return math.nan
    theirs = _rliable("aggregate_median", tasks)
    return theirs if theirs is not None else float(np.median([np.mean(t) for t in tasks]))


def aggregate_mean(per_task: PerTask) -> float:
    """Mean of the pooled runs (rliable's ``aggregate_mean`` when every task has as many runs)."""
    tasks = _tasks(per_task)
    if not tasks:
        return math.nan
    theirs = _rliable("aggregate_mean", tasks)
    return theirs if theirs is not None else float(np.mean(np.concatenate(tasks)))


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
    fn = _statistic(statistic)
    n_boot = _checked_resamples(n_boot, level)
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
    # scipy resamples each sample (here: each task of 2 or more runs) independently, in task order;
    # a task of one run is the same in every resample, so it joins the statistic as it is.
    varying = [k for k, t in enumerate(tasks) if len(t) >= 2]

    def on_resample(*resampled: FloatArray) -> float:
        chosen = list(tasks)
        for k, sample in zip(varying, resampled, strict=True):
            chosen[k] = sample
        return float(fn(chosen))

    from scipy import stats  # scipy.stats takes ~1 s to import: only where the bootstrap runs

    res = stats.bootstrap([tasks[k] for k in varying], on_resample, n_resamples=n_boot, vectorized=False,
                          paired=False, confidence_level=level, method="percentile",
                          rng=np.random.default_rng(seed))
    lo, hi = res.confidence_interval
    return {
        "estimate": estimate,
        "ci": [float(lo), float(hi)],
        "n_runs": n_runs,
        "n_boot": int(n_boot),
        "level": level,
    }


def clustered_bootstrap_ci(
    per_task: Sequence[ArrayLike],
    statistic: str | Callable[[PerTask], float] = "iqm",
    n_boot: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> dict[str, Any]:
    """Point estimate and two-stage (clusters, then runs) bootstrap percentile interval of ``statistic``.

    Parameters
    ----------
    per_task : sequence of array_like
        One 2-d array per task, shaped ``(clusters, runs)``: row ``i`` the scores of cluster ``i`` (a
        training seed's model, the same clusters in the same order in every task), column ``j`` run
        ``j`` (an evaluation seed, the same for every cluster). NaNs are runs where the task does not
        apply and are dropped by the statistic.
    statistic, n_boot, level, seed
        As :func:`stratified_bootstrap_ci`.

    Returns
    -------
    dict
        As :func:`stratified_bootstrap_ci` (``estimate``: the statistic of the flattened per-task
        scores, the same as the pooled runs give), plus ``n_clusters``. The interval is [nan, nan] with
        one cluster and one run per task.

    Raises
    ------
    ValueError
        A task that is not 2-d, or tasks with different numbers of clusters.
    """
    fn = _statistic(statistic)
    n_boot = _checked_resamples(n_boot, level)
    arrays = [np.asarray(t, dtype=np.float64) for t in per_task]
    for k, a in enumerate(arrays):
        if a.ndim != 2:
            raise ValueError(f"per_task[{k}]: expected a 2-d array (clusters, runs), got shape {a.shape}")
    if len({a.shape[0] for a in arrays}) > 1:
        raise ValueError(f"per_task: expected the same clusters in every task, got "
                         f"{[a.shape[0] for a in arrays]} rows")
    out: dict[str, Any] = {"estimate": math.nan, "ci": [math.nan, math.nan],
                           "n_runs": [int(np.isfinite(a).sum()) for a in arrays],
                           "n_clusters": int(arrays[0].shape[0]) if arrays else 0,
                           "n_boot": int(n_boot), "level": level}
    if not arrays or not any(np.isfinite(a).any() for a in arrays):
        return out
    out["estimate"] = float(fn([a.reshape(-1) for a in arrays]))
    n_clusters = arrays[0].shape[0]
    if n_clusters < 2 and max(a.shape[1] for a in arrays) < 2:
        return out
    rng = np.random.default_rng(seed)
    draws = np.empty(n_boot)
    for b in range(n_boot):
        rows = rng.integers(0, n_clusters, n_clusters)
        draws[b] = fn([a[rows][:, rng.integers(0, a.shape[1], a.shape[1])].reshape(-1) for a in arrays])
    draws = draws[np.isfinite(draws)]
    if len(draws):
        lo, hi = np.quantile(draws, [(1 - level) / 2, (1 + level) / 2])
        out["ci"] = [float(lo), float(hi)]
    return out


def _checked_resamples(n_boot: int, level: float) -> int:
    """``n_boot`` as an int >= 1, after checking ``level`` in (0, 1) (the one check of both bootstraps)."""
    n_boot = as_int("n_boot", n_boot, low=1)
    if as_float("level", level, low=0.0, strict_low=True) >= 1:
        raise ValueError(f"level: expected a float in (0, 1), got {level!r}")
    return n_boot


def _statistic(statistic: str | Callable[[PerTask], float]) -> Callable[[PerTask], float]:
    if isinstance(statistic, str):
        if statistic not in STATISTICS:
            raise ValueError(
                f"statistic: expected one of {sorted(STATISTICS)} or a callable, got {statistic!r}"
            )
        return STATISTICS[statistic]
    if callable(statistic):
        return statistic
    raise TypeError(f"statistic: expected a name or a callable, got {type(statistic).__name__}")
