"""MJS-Bench: the statistics against hand-computed rliable values, the plant family, a tiny suite run
and the ``mjs-ism bench`` command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from benchmarks.aggregate import aggregate_iqm, aggregate_median, stratified_bootstrap_ci
from benchmarks.bench.hindsight_cache import HindsightCache
from benchmarks.bench.scoring import run_suite
from benchmarks.bench.stats import (
    aggregate_policy,
    normalized_scores,
    performance_profile,
    probability_of_improvement,
)
from benchmarks.bench.suite import SUITES, Suite, get_suite
from benchmarks.policies import parse_policy_spec
from benchmarks.yardsticks import YARDSTICK, yardstick_for
from mjs_env.plant_family import FAMILY_SEEDS, PBH_TOL, family_plant, pbh_margin
from mjs_env.protocol import TEST_SEED0

# ------------------------------------------------------------------------------------ statistics
# Two tasks of 4 runs (normalized scores). Pooled sorted: 0.5 0.8 0.9 1.0 | 1.1 1.2 2.0 4.0 (n = 8):
# IQM cuts floor(0.25 * 8) = 2 from each end: mean(0.9, 1.0, 1.1, 1.2) = 1.05. Per-task means:
# task a (0.5, 0.9, 1.1, 4.0) -> 1.625, task b (0.8, 1.0, 1.2, 2.0) -> 1.25; median of 2 = 1.4375.
TASK_A = [0.5, 0.9, 1.1, 4.0]
TASK_B = [0.8, 1.0, 1.2, 2.0]


def test_iqm_and_median_by_hand() -> None:
    assert aggregate_iqm([TASK_A, TASK_B]) == pytest.approx(1.05, abs=1e-12)
    assert aggregate_median([TASK_A, TASK_B]) == pytest.approx(1.4375, abs=1e-12)
    # As costs with a yardstick costing 2 on every seed: the per-seed ratios are the scores above.
    row = aggregate_policy("p", ["a", "b"], [2 * np.array(TASK_A), 2 * np.array(TASK_B)],
                           [[2.0] * 4, [2.0] * 4], n_boot=200)
    assert row.iqm == pytest.approx(1.05, abs=1e-12)
    assert row.median == pytest.approx(1.4375, abs=1e-12)
    assert row.iqm_ci[0] <= row.iqm <= row.iqm_ci[1]
    # Costs below the yardstick's 2: 0.5, 0.9, 1.1 (x2 = 1, 1.8, 2.2: two below) in a, 0.8, 1.0 in b
    # (1.6 below, 2.0 a tie): (2/4 + 1.5/4) / 2.
    assert row.prob_improvement == pytest.approx((0.5 + 0.375) / 2)


def test_stratified_bootstrap_reproducible_and_stratified() -> None:
    a = stratified_bootstrap_ci([TASK_A, TASK_B], "iqm", n_boot=500, seed=3)
    b = stratified_bootstrap_ci([TASK_A, TASK_B], "iqm", n_boot=500, seed=3)
    c = stratified_bootstrap_ci([TASK_A, TASK_B], "iqm", n_boot=500, seed=4)
    assert a["ci"] == b["ci"]
    assert a["ci"] != c["ci"]
    # Stratified: each resample keeps every task's run count, so with constant tasks (all 1 and all 3)
    # the mean of the pooled runs is 2 in every resample; a pooled resample would spread it.
    flat = stratified_bootstrap_ci([[1.0] * 5, [3.0] * 5], "mean", n_boot=300, seed=0)
    assert flat["ci"] == [pytest.approx(2.0, abs=1e-12), pytest.approx(2.0, abs=1e-12)]


def test_probability_of_improvement_by_hand() -> None:
    # Task 1: x = (1, 2), y = (2, 3): 1<2, 1<3, 2=2 (1/2), 2<3 -> 3.5 / 4. Task 2: x = (5,), y = (4, 6):
    # 5>4, 5<6 -> 1/2. Average 0.6875.
    assert probability_of_improvement([[1, 2], [5]], [[2, 3], [4, 6]]) == pytest.approx(0.6875)
    assert probability_of_improvement([[1, 1]], [[1, 1]]) == pytest.approx(0.5)
    assert probability_of_improvement([[np.nan]], [[1.0]]) != probability_of_improvement([[0]], [[1]])
    with pytest.raises(ValueError, match="same number of tasks"):
        probability_of_improvement([[1]], [[1], [2]])


def test_performance_profile_by_hand() -> None:
    # Task a: 2 of 4 runs <= 1.0 (0.5, 0.9); task b: 2 of 4 (0.8, 1.0): 0.5. At 2.0: 3/4 and 4/4: 0.875.
    prof = performance_profile([TASK_A, TASK_B], [0.1, 1.0, 2.0, 10.0])
    np.testing.assert_allclose(prof, [0.0, 0.5, 0.875, 1.0])


def test_normalized_scores_are_paired_per_seed() -> None:
    np.testing.assert_allclose(normalized_scores([1.0, 3.0], [2.0, 1.0]), [0.5, 3.0])
    with pytest.raises(ValueError, match=r"yardstick_costs: expected finite floats > 0, got 0.0 at index 1"):
        normalized_scores([1.0, 1.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="expected the same seeds"):
        normalized_scores([1.0], [1.0, 2.0])


# ---------------------------------------------------------------------------------- plant family
def test_plant_family_is_seeded() -> None:
    p, q, r = family_plant(TEST_SEED0), family_plant(TEST_SEED0), family_plant(TEST_SEED0 + 1)
    for name in ("A", "B", "C", "D", "Pi", "x0"):
        np.testing.assert_array_equal(getattr(p, name), getattr(q, name))
    assert not np.allclose(p.A, r.A)
    assert (p.n_modes, p.n_states, p.n_inputs, p.n_outputs, p.n_exo, p.n_h, p.n_d) == (2, 4, 1, 1, 2, 1, 1)


@pytest.mark.parametrize("seed", [0, 1, 999_999, *range(TEST_SEED0, TEST_SEED0 + 20), 2_999_999])
def test_every_family_plant_is_stabilizable(seed: int) -> None:
    plant = family_plant(seed)
    for i in range(plant.n_modes):
        assert pbh_margin(plant.A[i], plant.B[i]) >= PBH_TOL
        # An independent check: the uncontrollable part (the controllability matrix's orthogonal
        # complement) is stable. Rank of [B, AB, A^2 B, A^3 B] = 4 means controllable, a fortiori.
        A, B = plant.A[i], plant.B[i]
        ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(4)])
        rank = np.linalg.matrix_rank(ctrb, tol=1e-9 * np.linalg.norm(ctrb))
        if rank < 4:
            U, _, _ = np.linalg.svd(ctrb)
            N = U[:, rank:]
            assert np.all(np.linalg.eigvals(N.T @ A @ N).real < 0)


def test_pbh_margin_sees_an_unstabilizable_pair() -> None:
    A = np.diag([1.0, -1.0])
    assert pbh_margin(A, np.array([[0.0], [1.0]])) == pytest.approx(0.0, abs=1e-12)  # unstable, no input
    assert pbh_margin(A, np.array([[1.0], [0.0]])) > PBH_TOL  # the stable state needs none


@pytest.mark.parametrize("seed", [-1, FAMILY_SEEDS.stop, 10**12])
def test_plant_family_seed_out_of_range(seed: int) -> None:
    with pytest.raises(ValueError, match=rf"seed: expected an int in \[0, 3000000\).*got {seed}"):
        family_plant(seed)


def test_plant_family_seed_type() -> None:
    with pytest.raises(TypeError, match="seed: expected an int"):
        family_plant(1.0)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------- the suite
def test_suite_v1_has_the_required_tasks() -> None:
    suite = get_suite("1")
    names = {t.name for t in suite.tasks}
    assert {"default", "fast-switching", "disturbance-dominant", "disturbance-switching", "mode-hidden",
            "mode-hidden-equal-output", "mismatch-0.1", "mismatch-0.2", "output-feedback",
            "plant-family"} <= names
    assert len(suite.tasks) >= 8
    assert suite.seeds == tuple(range(TEST_SEED0, TEST_SEED0 + 20))
    eq = suite.task("mode-hidden-equal-output").scenario
    assert not eq.policy_config().observe_mode
    assert eq.plant is not None and np.array_equal(eq.plant.D[0], eq.plant.D[1])
    with pytest.raises(ValueError, match="suite version '0': expected one of"):
        get_suite("0")
    assert get_suite() is SUITES[max(SUITES, key=int)]


def _tiny(*names: str) -> Suite:
    suite = get_suite("1")
    return Suite(suite.name, suite.version, tuple(suite.task(n) for n in names), suite.seeds[:2])


def test_tiny_run_json_and_ratios(tmp_path) -> None:
    suite = _tiny("default", "plant-family")
    specs = [parse_policy_spec(YARDSTICK), parse_policy_spec("zero")]
    cache = HindsightCache(tmp_path / "h.json")
    res = run_suite(suite, {t.name: specs for t in suite.tasks}, {}, max_steps=30, workers=1,
                    progress=False, cache=cache, n_boot=50)
    cache.save()
    data = json.loads(json.dumps(res.to_dict()))
    assert data["suite"]["name"] == "MJS-Bench" and data["suite"]["version"] == "1"
    assert [t["task"] for t in data["tasks"]] == ["default", "plant-family"]
    for t, task in zip(data["tasks"], suite.tasks, strict=True):
        assert {"task", "yardstick", "yardstick_cost", "hindsight_cost", "rows"} <= set(t)
        assert t["yardstick"] == yardstick_for(task.scenario_for(suite.seeds[0]).policy_config())
        assert t["status"] == "ok" and t["hindsight_cost"] <= t["yardstick_cost"]
        for row in t["rows"]:
            assert {"policy", "kind", "status", "cost_mean", "ratio_to_yardstick"} <= set(row)
            assert row["ratio_to_yardstick"] == pytest.approx(row["cost_mean"] / t["yardstick_cost"],
                                                              rel=1e-12)
    agg = {a["policy"]: a for a in data["aggregate"]}
    assert set(agg) == {YARDSTICK, "zero"}
    for a in agg.values():
        assert {"policy", "iqm", "iqm_ci", "median", "median_ci", "prob_improvement"} <= set(a)
    assert agg[YARDSTICK]["prob_improvement"] == pytest.approx(0.5)
    assert agg[YARDSTICK]["iqm"] == pytest.approx(1.0) and agg[YARDSTICK]["iqm_ci"] == [1.0, 1.0]
    # The second run takes every hindsight cost from the file.
    again = run_suite(suite, {t.name: specs[:1] for t in suite.tasks}, {}, max_steps=30, workers=1,
                      progress=False, cache=HindsightCache(tmp_path / "h.json"), n_boot=50)
    assert again.hindsight_cached == 4
    assert [t.hindsight_cost for t in again.tasks] == [t.hindsight_cost for t in res.tasks]


def test_yardstick_that_does_not_apply_is_a_task_status(monkeypatch: pytest.MonkeyPatch) -> None:
    import benchmarks.bench.scoring as runner

    suite = Suite("MJS-Bench", "1", (get_suite("1").task("output-feedback"),), (TEST_SEED0,))
    # jump-lqg estimates the state and runs on observation="output" ...
    (t,) = run_suite(suite, {"output-feedback": [parse_policy_spec("zero")]}, {}, max_steps=10,
                     workers=1, progress=False, n_boot=10).tasks
    assert t.status == "ok" and t.yardstick == YARDSTICK and t.yardstick_cost is not None
    # ... a yardstick that needs the state does not: the task says so instead of failing.
    monkeypatch.setattr(runner, "yardstick_for", lambda config: "jump-lq")
    res = run_suite(suite, {"output-feedback": [parse_policy_spec("zero")]}, {}, max_steps=10,
                    workers=1, progress=False, n_boot=10)
    (t,) = res.tasks
    assert t.status == "yardstick n/a" and t.yardstick_cost is None
    assert t.row("zero") is not None and t.row("zero").status == "ok"  # type: ignore[union-attr]
    assert t.row("zero").ratio_to_yardstick is None  # type: ignore[union-attr]
    assert res.aggregate == []


def test_default_policies_per_task() -> None:
    from benchmarks.bench.cli import DEFAULT_EXPERTS, default_policies
    from benchmarks.compare.cli import HIDDEN_MODE_BASELINES

    policies, skipped, _ = default_policies(get_suite("1"))
    labels = {task: [s.label for s in specs] for task, specs in policies.items()}
    assert set(DEFAULT_EXPERTS) <= set(labels["default"])
    assert set(HIDDEN_MODE_BASELINES) <= set(labels["mode-hidden-equal-output"])
    assert "ism" not in labels["plant-family"] and "ism" in skipped["plant-family"]
    # A shipped agent made for one task (its card's task) is scored on that task only.
    from benchmarks.policies import shipped_agents, shipped_task

    for name in shipped_agents():
        task = shipped_task(name)
        if task is not None and any(name in ls for ls in labels.values()):
            assert [t for t, ls in labels.items() if name in ls] == [task]


# ---------------------------------------------------------------------------------- the command
def test_cli_help(capsys) -> None:
    from mjs_ism.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["bench", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--suite-version", "--recompute-hindsight", "--max-steps", "--task"):
        assert flag in out


def test_cli_tiny_run(tmp_path, capsys) -> None:
    from mjs_ism.cli import main

    out, js = tmp_path / "out", tmp_path / "b.json"
    code = main(["bench", "jump-lq", "--task", "default", "--seeds", "2", "--max-steps", "20",
                 "--workers", "1", "--n-boot", "20", "--no-progress", "--out", str(out),
                 "--hindsight-cache", str(tmp_path / "h.json"), "--json", str(js)])
    assert code == 0
    data = json.loads(js.read_text())
    assert data["suite"]["version"] == "1" and data["tasks"][0]["task"] == "default"
    assert (out / "bench.json").is_file() and (out / "performance_profile.png").is_file()
    assert math.isfinite(data["aggregate"][0]["iqm"])
    assert main(["bench", "--seeds", "0", "--out", str(tmp_path / "o2")]) == 2
    assert "--seeds: expected an int in [1, 20], got 0" in capsys.readouterr().err
