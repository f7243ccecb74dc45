"""The two-stage bootstrap of :func:`benchmarks.aggregate.clustered_bootstrap_ci` (training seeds, then
episodes): its estimate is the pooled statistic, and on a hierarchical model with a known mean its 95 %
interval covers that mean about as often as it should, where the stratified bootstrap of the pooled
episodes (runs treated as independent) covers it far less often."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.aggregate import aggregate_iqm, clustered_bootstrap_ci, stratified_bootstrap_ci


def _hierarchical(rng: np.random.Generator, tasks: int = 3, seeds: int = 5, episodes: int = 20,
                  mu: float = 1.0) -> list[np.ndarray]:
    """Scores = mu + a training seed's effect (shared by the tasks: one model plays them all) + an
    episode's effect (shared by the seeds: the same evaluation seed) + noise."""
    seed_effect = rng.normal(0.0, 0.5, size=(seeds, 1))
    return [mu + seed_effect + rng.normal(0.0, 0.3, size=(1, episodes))
            + rng.normal(0.0, 0.1, size=(seeds, episodes)) for _ in range(tasks)]


def test_estimate_is_the_pooled_statistic_and_the_interval_contains_it() -> None:
    data = _hierarchical(np.random.default_rng(0))
    out = clustered_bootstrap_ci(data, "iqm", n_boot=300, seed=1)
    assert out["estimate"] == aggregate_iqm([a.reshape(-1) for a in data])
    assert out["ci"][0] < out["estimate"] < out["ci"][1]
    assert out["n_clusters"] == 5 and out["n_runs"] == [100, 100, 100]
    # seeded: the same interval again; another seed, another one
    assert clustered_bootstrap_ci(data, "iqm", n_boot=300, seed=1)["ci"] == out["ci"]
    assert clustered_bootstrap_ci(data, "iqm", n_boot=300, seed=2)["ci"] != out["ci"]


@pytest.mark.slow  # 300 bootstraps of 200 resamples: ~10 s; .ci/run runs it
def test_coverage_on_a_hierarchical_model() -> None:
    """150 replications, 95 % intervals of the mean (the model's mean is mu = 1). Expected coverage:
    about 0.84 for the two-stage bootstrap (5 clusters: the bootstrap variance is 4/5 of the sample's,
    and the mean is t-distributed with 4 degrees of freedom: P(|T_4| < 1.96 sqrt(0.8)) = 0.85), about
    0.23 for the pooled one (its standard error omits the seed effect: 0.034 against 0.5 / sqrt 5).
    Binomial sd over 150 replications: 0.03 near 0.84, 0.035 near 0.23; the bounds are 3-6 sd out."""
    rng = np.random.default_rng(2026)
    hits_clustered = hits_pooled = 0
    reps = 150
    for r in range(reps):
        data = _hierarchical(rng)
        lo, hi = clustered_bootstrap_ci(data, "mean", n_boot=200, seed=r)["ci"]
        hits_clustered += lo <= 1.0 <= hi
        lo, hi = stratified_bootstrap_ci([a.reshape(-1) for a in data], "mean", n_boot=200, seed=r)["ci"]
        hits_pooled += lo <= 1.0 <= hi
    assert hits_clustered / reps >= 0.74  # 0.81 measured
    assert hits_pooled / reps <= 0.45  # 0.23 measured


def test_one_cluster_is_the_bootstrap_of_the_episodes() -> None:
    """With one training seed the draws are of the episodes alone: the interval matches the stratified
    bootstrap's to within the Monte Carlo error of 4000 resamples."""
    rng = np.random.default_rng(5)
    data = [rng.lognormal(0.0, 0.5, size=(1, 40)) for _ in range(4)]
    ours = clustered_bootstrap_ci(data, "iqm", n_boot=4000, seed=0)["ci"]
    ref = stratified_bootstrap_ci([a.reshape(-1) for a in data], "iqm", n_boot=4000, seed=0)["ci"]
    assert ours == pytest.approx(ref, abs=0.03)
    assert ours != ref  # not the same draws: an independent procedure


def test_nan_runs_and_degenerate_input() -> None:
    a = np.array([[1.0, np.nan, 3.0], [2.0, np.nan, 4.0]])
    out = clustered_bootstrap_ci([a], "mean", n_boot=100)
    assert out["estimate"] == 2.5 and out["n_runs"] == [4] and math.isfinite(out["ci"][0])
    single = clustered_bootstrap_ci([np.array([[0.7]])], "mean", n_boot=100)
    assert single["estimate"] == 0.7 and all(math.isnan(v) for v in single["ci"])
    empty = clustered_bootstrap_ci([np.full((2, 3), np.nan)], "iqm", n_boot=10)
    assert math.isnan(empty["estimate"])


@pytest.mark.parametrize("per_task, message", [
    ([np.ones(3)], r"per_task\[0\]: expected a 2-d array \(clusters, runs\), got shape \(3,\)"),
    ([np.ones((2, 3)), np.ones((3, 3))], r"per_task: expected the same clusters in every task, got \[2, 3\]"),
])
def test_bad_shapes_are_refused(per_task: list[np.ndarray], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        clustered_bootstrap_ci(per_task)
