"""benchmarks.aggregate against rliable's definitions (rliable/metrics.py, rliable/library.py).

rliable does not import beside pandas 3, so its formulas are written out here, independently of the
module under test, on rliable's data layout: a ``(num_runs, num_tasks)`` score matrix.

* ``aggregate_median(scores) = np.median(np.mean(scores, axis=0))``: the median of per-task means;
* ``aggregate_iqm(scores) = scipy.stats.trim_mean(scores, 0.25, axis=None)``: all runs pooled;
* ``aggregate_mean(scores) = np.mean(np.mean(scores, axis=0))``;
* ``StratifiedBootstrap``: ``indices = choice(num_runs, scores.shape)``, the resample is
  ``scores[indices, arange(num_tasks)]`` (runs drawn with replacement within each task column), and
  the percentile interval of the statistic over the resamples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.aggregate import (
    aggregate_iqm,
    aggregate_mean,
    aggregate_median,
    stratified_bootstrap_ci,
)

# 3 runs x 4 tasks. Task means 0.7, 0.6, 1.0, 1.0: median 0.85. The 12 pooled runs sorted are
# 0.2 0.3 0.4 0.4 0.5 0.6 | 0.7 0.9 1.0 1.1 1.6 2.2: pooled median 0.65 (the quantity the sweep
# reported as "median" before; rliable's is 0.85). IQM: 3 cut from each end, mean of
# 0.4 0.5 0.6 0.7 0.9 1.0 = 4.1 / 6.
SCORES = np.array(
    [
        [0.2, 0.5, 0.9, 0.4],
        [0.3, 0.6, 1.0, 0.4],
        [1.6, 0.7, 1.1, 2.2],
    ]
)


def rliable_median(scores: np.ndarray) -> float:
    return float(np.median(np.mean(scores, axis=0)))


def rliable_iqm(scores: np.ndarray) -> float:
    from scipy import stats

    return float(stats.trim_mean(scores, proportiontocut=0.25, axis=None))


def rliable_mean(scores: np.ndarray) -> float:
    return float(np.mean(np.mean(scores, axis=0)))


def per_task(scores: np.ndarray) -> list[np.ndarray]:
    return [scores[:, m] for m in range(scores.shape[1])]


def test_hand_computed_values_of_rliable_definitions() -> None:
    assert rliable_median(SCORES) == pytest.approx(0.85, abs=1e-12)
    assert rliable_iqm(SCORES) == pytest.approx(4.1 / 6, abs=1e-12)
    assert rliable_mean(SCORES) == pytest.approx(3.3 / 4, abs=1e-12)
    assert aggregate_median(per_task(SCORES)) == pytest.approx(0.85, abs=1e-12)
    assert aggregate_iqm(per_task(SCORES)) == pytest.approx(4.1 / 6, abs=1e-12)
    assert aggregate_mean(per_task(SCORES)) == pytest.approx(3.3 / 4, abs=1e-12)


def test_median_is_of_per_task_means_not_pooled() -> None:
    # The discrepancy of the quick sweep (0.758 per-task against 0.692 pooled), on fixed data.
    pooled = float(np.median(SCORES))
    assert pooled == pytest.approx(0.65, abs=1e-12)
    assert aggregate_median(per_task(SCORES)) != pytest.approx(pooled, abs=0.1)
    out = stratified_bootstrap_ci(per_task(SCORES), "median", n_boot=10)
    assert out["estimate"] == pytest.approx(0.85, abs=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_agrees_with_rliable_formulas_on_random_matrices(seed: int) -> None:
    rng = np.random.default_rng(seed)
    scores = rng.lognormal(size=(int(rng.integers(2, 9)), int(rng.integers(1, 8))))
    assert aggregate_median(per_task(scores)) == pytest.approx(rliable_median(scores), rel=1e-12)
    assert aggregate_iqm(per_task(scores)) == pytest.approx(rliable_iqm(scores), rel=1e-12)
    assert aggregate_mean(per_task(scores)) == pytest.approx(rliable_mean(scores), rel=1e-12)


def test_nan_runs_are_dropped_per_task() -> None:
    # a run for which the task does not apply: task means over the remaining runs
    from scipy import stats

    tasks = [[1.0, math.nan, 3.0], [10.0, 20.0, 30.0], [math.nan]]
    assert aggregate_median(tasks) == pytest.approx(np.median([2.0, 20.0]))
    assert aggregate_iqm(tasks) == pytest.approx(stats.trim_mean([1.0, 3.0, 10.0, 20.0, 30.0], 0.25))
    assert math.isnan(aggregate_median([[math.nan]])) and math.isnan(aggregate_iqm([]))


def test_bootstrap_of_the_median_hand_enumerated() -> None:
    # Task A has runs (0, 4), tasks B and C one run each (1 and 3). A resample of A has mean 0, 2 or 4
    # with probabilities 1/4, 1/2, 1/4, so the median of the task means {a, 1, 3} is 1, 2 or 3 with
    # the same probabilities: the 95% interval is [1, 3]. The pooled median (what the sweep reported
    # before) would range over 0.5, 2, 3.5 instead.
    out = stratified_bootstrap_ci([[0.0, 4.0], [1.0], [3.0]], "median", n_boot=4000, level=0.95, seed=3)
    assert out["estimate"] == 2.0
    assert out["ci"] == [1.0, 3.0]
    assert out["n_runs"] == [2, 1, 1]


def _rliable_bootstrap(scores: np.ndarray, fn: object, reps: int, level: float, seed: int) -> list[float]:
    """rliable's StratifiedBootstrap with percentile intervals, written out from library.py."""
    rng = np.random.default_rng(seed)
    n_runs, n_tasks = scores.shape
    task_index = np.arange(n_tasks)[None, :]
    boot = []
    for _ in range(reps):
        idx = rng.choice(n_runs, size=scores.shape, replace=True)
        boot.append(fn(scores[idx, task_index]))  # type: ignore[operator]
    lo, hi = np.percentile(boot, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return [float(lo), float(hi)]


@pytest.mark.parametrize(("name", "ref"), [("iqm", rliable_iqm), ("median", rliable_median)])
def test_bootstrap_interval_agrees_with_rliable_procedure(name: str, ref: object) -> None:
    # Independent resamples (different generators): the intervals agree within Monte Carlo error.
    rng = np.random.default_rng(42)
    scores = rng.lognormal(size=(10, 5))
    ours = stratified_bootstrap_ci(per_task(scores), name, n_boot=6000, level=0.9, seed=1)
    theirs = _rliable_bootstrap(scores, ref, reps=6000, level=0.9, seed=2)
    width = theirs[1] - theirs[0]
    assert ours["estimate"] == pytest.approx(ref(scores), rel=1e-12)  # type: ignore[operator]
    assert ours["ci"] == pytest.approx(theirs, abs=0.05 * width)
    # the anti-test: the pooled median is a different statistic, with a visibly different interval
    if name == "median":
        pooled = _rliable_bootstrap(scores, lambda s: float(np.median(s)), reps=6000, level=0.9, seed=2)
        assert abs(pooled[0] - ours["ci"][0]) + abs(pooled[1] - ours["ci"][1]) > 0.2 * width


def test_stratification_keeps_single_run_tasks_fixed() -> None:
    # every resample keeps task B's single run: the mean of the pooled runs is (a1 + a2 + 5) / 3
    out = stratified_bootstrap_ci([[0.0, 1.0], [5.0]], "mean", n_boot=4000, level=0.95, seed=1)
    assert out["ci"] == pytest.approx([5 / 3, 7 / 3])


def test_callable_statistic_gets_the_tasks() -> None:
    seen: list[int] = []

    def n_tasks(tasks: list[np.ndarray]) -> float:
        seen.append(len(tasks))
        return float(len(tasks))

    out = stratified_bootstrap_ci([[1.0, 2.0], [3.0, 4.0], [math.nan]], n_tasks, n_boot=5)
    assert out["estimate"] == 2.0 and set(seen) == {2}


def test_against_rliable_itself_when_importable() -> None:
    metrics = pytest.importorskip("rliable.metrics")
    assert aggregate_median(per_task(SCORES)) == pytest.approx(metrics.aggregate_median(SCORES))
    assert aggregate_iqm(per_task(SCORES)) == pytest.approx(metrics.aggregate_iqm(SCORES))


def test_bad_arguments_name_the_parameter() -> None:
    with pytest.raises(TypeError, match="n_boot"):
        stratified_bootstrap_ci([[1.0]], "iqm", n_boot=2.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"level: expected a float in \(0, 1\)"):
        stratified_bootstrap_ci([[1.0]], "iqm", level=1.0)
