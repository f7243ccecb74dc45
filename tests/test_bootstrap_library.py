"""The bootstrap intervals come from ``scipy.stats.bootstrap`` and equal the hand-written resampling
they replace (the same index draws of ``default_rng(seed)``, the same percentile interval); the
aggregate estimators come from rliable where it imports, from the numpy fallback elsewhere."""

from __future__ import annotations

import math
import types
from typing import Any

import numpy as np
import pytest

from benchmarks import aggregate
from benchmarks.aggregate import (
    STATISTICS,
    aggregate_iqm,
    aggregate_mean,
    aggregate_median,
    stratified_bootstrap_ci,
)
from benchmarks.metrics import bootstrap_ratio_ci


@pytest.fixture
def stats() -> Any:
    """scipy.stats, imported by the tests that use it rather than at collection (about 1 s)."""
    import scipy.stats

    return scipy.stats


# --- the hand-written procedures, kept here as the reference the library calls must reproduce ---
def _reference_stratified(tasks: list[np.ndarray], fn: Any, n_boot: int, level: float, seed: int) -> list[float]:
    rng = np.random.default_rng(seed)
    idx = [rng.integers(0, len(t), size=(n_boot, len(t))) for t in tasks]
    boot = [fn([t[i[b]] for t, i in zip(tasks, idx, strict=True)]) for b in range(n_boot)]
    return [float(q) for q in np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])]


def _reference_ratio(x: np.ndarray, y: np.ndarray, n_boot: int, level: float, seed: int) -> list[float]:
    idx = np.random.default_rng(seed).integers(0, len(x), size=(n_boot, len(x)))
    r = x[idx].mean(axis=1) / y[idx].mean(axis=1)
    return [float(q) for q in np.quantile(r, [0.5 - level / 2, 0.5 + level / 2])]


@pytest.mark.parametrize("name", sorted(STATISTICS))
@pytest.mark.parametrize("case", range(6))
def test_stratified_interval_equals_the_hand_written_one(name: str, case: int) -> None:
    rng = np.random.default_rng(100 + case)
    tasks = [rng.lognormal(size=int(rng.integers(1, 8))) for _ in range(int(rng.integers(1, 5)))]
    if max(len(t) for t in tasks) < 2:
        tasks.append(rng.lognormal(size=3))
    ours = stratified_bootstrap_ci(tasks, name, n_boot=400, level=0.9, seed=case)
    ref = _reference_stratified(tasks, STATISTICS[name], 400, 0.9, case)
    np.testing.assert_allclose(ours["ci"], ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_ratio_interval_equals_the_hand_written_one(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(1, 3, size=9), rng.uniform(1, 3, size=9)
    np.testing.assert_allclose(bootstrap_ratio_ci(x, y, n_boot=700, level=0.9, seed=seed),
                               _reference_ratio(x, y, 700, 0.9, seed), rtol=1e-12)


def test_the_intervals_are_scipys(monkeypatch: pytest.MonkeyPatch, stats: Any) -> None:
    calls: list[dict[str, Any]] = []
    real = stats.bootstrap

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(stats, "bootstrap", spy)  # looked up where the intervals are computed
    bootstrap_ratio_ci([1.0, 2.0, 3.0], [2.0, 2.0, 2.5], n_boot=50)
    stratified_bootstrap_ci([[1.0, 2.0], [3.0, 4.0, 5.0]], "iqm", n_boot=50)
    assert [(c["paired"], c["method"]) for c in calls] == [(True, "percentile"), (False, "percentile")]


def test_a_ratio_without_a_denominator_is_left_out() -> None:
    # resamples drawing only the zero of b have no ratio: the interval is over the others
    lo, hi = bootstrap_ratio_ci([1.0, 2.0], [0.0, 1.0], n_boot=400, seed=0)
    assert math.isfinite(lo) and math.isfinite(hi) and 1.5 <= lo <= hi <= 3.0


# ------------------------------------------------------------------------------ rliable or fallback
SCORES = np.array([[0.2, 1.1, 3.0], [0.5, 0.9, 2.0], [0.1, 1.4, 2.5], [0.4, 1.0, 9.0], [0.3, 1.2, 2.2]])


def _fake_rliable() -> tuple[Any, list[tuple[str, tuple[int, ...]]]]:
    seen: list[tuple[str, tuple[int, ...]]] = []

    def metric(name: str) -> Any:
        def f(m: np.ndarray) -> float:
            seen.append((name, m.shape))
            return 42.0
        return f

    return types.SimpleNamespace(**{n: metric(n) for n in ("aggregate_iqm", "aggregate_median",
                                                             "aggregate_mean")}), seen


def test_rliable_serves_where_it_imports(monkeypatch: pytest.MonkeyPatch, stats: Any) -> None:
    fake, seen = _fake_rliable()
    monkeypatch.setattr(aggregate, "rliable_metrics", lambda: fake)
    per_task = [SCORES[:, j] for j in range(3)]
    assert aggregate_iqm(per_task) == aggregate_median(per_task) == aggregate_mean(per_task) == 42.0
    assert seen == [(n, (5, 3)) for n in ("aggregate_iqm", "aggregate_median", "aggregate_mean")]
    # tasks of unequal runs are not rliable's case: the numpy definitions serve
    seen.clear()
    assert aggregate_iqm([[1.0, 2.0, 3.0, 4.0], [5.0]]) == pytest.approx(stats.trim_mean([1, 2, 3, 4, 5], 0.25))
    assert seen == []


def test_the_fallback_serves_without_rliable(monkeypatch: pytest.MonkeyPatch, stats: Any) -> None:
    monkeypatch.setattr(aggregate, "rliable_metrics", lambda: None)
    per_task = [SCORES[:, j] for j in range(3)]
    assert aggregate_iqm(per_task) == pytest.approx(stats.trim_mean(SCORES, 0.25, axis=None), rel=1e-12)
    assert aggregate_median(per_task) == pytest.approx(np.median(SCORES.mean(axis=0)), rel=1e-12)
    assert aggregate_mean(per_task) == pytest.approx(SCORES.mean(), rel=1e-12)


def test_a_broken_rliable_import_falls_back(monkeypatch: pytest.MonkeyPatch) -> None:
    import builtins
    import importlib.util

    real_import = builtins.__import__

    def broken(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.startswith("rliable"):
            raise TypeError("deprecate_kwarg() missing 1 required positional argument")  # arch on pandas 3
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: object() if name == "rliable" else None)
    monkeypatch.setattr(builtins, "__import__", broken)
    aggregate.rliable_metrics.cache_clear()
    try:
        assert aggregate.rliable_metrics() is None
    finally:
        aggregate.rliable_metrics.cache_clear()


def test_rliable_itself_agrees_with_the_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    metrics = aggregate.rliable_metrics()
    if metrics is None:
        pytest.skip("rliable is not installed or does not import (pip install mjs-ism[rliable])")
    per_task = [SCORES[:, j] for j in range(3)]
    theirs = [aggregate_iqm(per_task), aggregate_median(per_task), aggregate_mean(per_task)]
    monkeypatch.setattr(aggregate, "rliable_metrics", lambda: None)
    ours = [aggregate_iqm(per_task), aggregate_median(per_task), aggregate_mean(per_task)]
    np.testing.assert_allclose(theirs, ours, rtol=1e-12)
    assert theirs[0] == pytest.approx(float(metrics.aggregate_iqm(SCORES)), rel=1e-15)
