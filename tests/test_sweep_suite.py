"""The sweep on MJS-Bench (``evaluate.suite``): parsing and errors, the grid (stable keys, a task per
seed where the plant is drawn per seed), the summary that merges those seeds into one task, and the
suite's aggregate against ``mjs-ism bench``'s ``run_suite`` on the same real episodes."""

from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from benchmarks.aggregate import clustered_bootstrap_ci, stratified_bootstrap_ci
from benchmarks.bench.suite import get_suite
from benchmarks.sweep import DEFAULT_CONFIG, QUICK_CONFIG, run_sweep
from benchmarks.sweep.config import load_config, parse_config
from benchmarks.sweep.grid import config_digest, expand
from mjs_env.scenario import Scenario

SUITE = get_suite("1")
SEEDS = [1_000_000, 1_000_001]


def _suite_raw(out: Path | None = None, **evaluate: Any) -> dict[str, Any]:
    """configs/sweep-quick.yaml with its first agent (PPO, 512 steps) on suite v1's given tasks."""
    cfg = yaml.safe_load(QUICK_CONFIG.read_text())
    cfg["output"] = str(out) if out is not None else "runs/unused"
    cfg["train"]["agents"] = cfg["train"]["agents"][:1]
    ev = {"suite": "1", "baselines": ["jump-lqg", "jump-lqg-hidden", "ism", "zero"],
          "scenarios": ["default", "plant-family"], "seeds": list(SEEDS), "max_episode_steps": 100,
          "batch_size": 2, "transient": 0.5}
    ev.update(evaluate)
    cfg["evaluate"] = {k: v for k, v in ev.items() if v is not None}
    cfg["report"] = {"references": ["yardstick", "ism"], "n_boot": 200, "level": 0.95, "seed": 0}
    return cfg


# ------------------------------------------------------------------------------------ parsing
def test_suite_config_takes_the_suites_tasks_and_seeds() -> None:
    raw = _suite_raw(scenarios=None, seeds=None)
    raw["report"].pop("references")
    cfg = parse_config(raw)
    assert cfg.suite is not None and cfg.suite.version == "1"
    assert cfg.scenarios == tuple(t.name for t in SUITE.tasks) and len(cfg.scenarios) == 11
    assert cfg.test_seeds == SUITE.seeds and len(cfg.test_seeds) == 20
    # the first reference scores the aggregate: the yardstick, by default
    assert cfg.references == ("yardstick", "ism")
    hidden = {sc for sc in cfg.scenarios if cfg.reference_for("yardstick", sc) == "jump-lqg-hidden"}
    assert hidden == {"mode-hidden", "mode-hidden-equal-output"}
    # ism is left out of plant-family, with the suite's reason, unless evaluate.run_skipped names it
    (task, label, why), = cfg.suite.skipped
    assert (task, label) == ("plant-family", "ism") and why == dict(SUITE.task("plant-family").default_skip)["ism"]
    assert parse_config(_suite_raw(run_skipped=["ism"])).suite.skipped == ()  # type: ignore[union-attr]
    # a YAML int is the same version; evaluate.seeds still chooses the seeds
    assert parse_config(_suite_raw(suite=1)).test_seeds == tuple(SEEDS)


def test_suite_config_file_has_the_default_agents() -> None:
    cfg, default = load_config(DEFAULT_CONFIG.parent / "sweep-suite.yaml"), load_config(DEFAULT_CONFIG)
    assert cfg.agents == default.agents and cfg.train_seeds == default.train_seeds
    # the default sweep's baselines, and the clairvoyant bound of each task's episodes
    assert [b for b in cfg.baselines if b != "hindsight"] == list(default.baselines)
    assert "hindsight" in cfg.baselines and cfg.references == ("yardstick", "ism", "jump-lq")
    assert cfg.suite is not None and cfg.suite.version == "1" and cfg.test_seeds == SUITE.seeds
    assert cfg.scenarios == tuple(t.name for t in SUITE.tasks)


def test_small_suite_config_file_parses_and_expands() -> None:
    cfg = load_config(DEFAULT_CONFIG.parent / "sweep-suite-small.yaml")
    assert cfg.suite is not None and cfg.suite.version == "1" and cfg.test_seeds == SUITE.seeds
    assert [a.label for a in cfg.agents] == ["ppo-fast", "bc-lq", "bc-lq-rand"]
    assert cfg.train_seeds == (0, 1000, 2000) and cfg.references[0] == "yardstick"
    tasks = expand(cfg)
    assert sum(t.kind == "train" for t in tasks) == 9
    # plant-family: one task per (policy run, seed); ism is left out there, as in the suite's default run
    family = [t for t in tasks if "/plant-family/" in t.key]
    assert len(family) == (len(cfg.baselines) - 1 + 9) * len(SUITE.seeds)


@pytest.mark.parametrize(
    ("evaluate", "error", "message"),
    [
        ({"suite": "7"}, ValueError, r"evaluate\.suite: unknown suite version '7'; expected one of \['1'\]"),
        ({"suite": True}, TypeError, r"evaluate\.suite: expected a suite version as a string"),
        ({"scenarios": ["default", "moon"]}, ValueError,
         r"evaluate\.scenarios\[1\]: 'moon' is not a task of MJS-Bench v1"),
        ({"scenarios": []}, ValueError, r"evaluate\.scenarios: expected at least one task of MJS-Bench v1"),
        ({"scenario_files": ["x.yaml"]}, ValueError, r"evaluate\.scenario_files: not with evaluate\.suite"),
        ({"run_skipped": ["ism-lq"]}, ValueError,
         r"evaluate\.run_skipped\[0\]: 'ism-lq' is not an evaluated baseline"),
        ({"suite": None, "scenarios": ["default"], "run_skipped": ["ism"]}, ValueError,
         r"evaluate\.run_skipped: only meaningful with evaluate\.suite"),
        ({"scenarios": ["mode-hidden"], "baselines": ["jump-lqg", "ism"]}, ValueError,
         r"report\.references\[0\]: 'yardstick'.*\['jump-lqg-hidden'\]"),
    ],
)
def test_bad_suite_config_refused(evaluate: dict[str, Any], error: type[Exception], message: str) -> None:
    raw = _suite_raw(**evaluate)
    if evaluate.get("suite", "1") is None:
        raw["evaluate"].pop("suite", None)
    with pytest.raises(error, match=message):
        parse_config(raw)


def test_suite_needs_the_yardstick_as_first_reference() -> None:
    raw = _suite_raw()
    raw["report"]["references"] = ["ism", "yardstick"]
    with pytest.raises(ValueError, match=r"report\.references: with evaluate\.suite the first reference .* "
                                         r"must be 'yardstick', got \['ism', 'yardstick'\]"):
        parse_config(raw)


# ------------------------------------------------------------------------------------ grid
def test_suite_grid_keys_and_per_seed_plant_tasks() -> None:
    cfg = parse_config(_suite_raw(scenarios=["default", "plant-family", "mismatch-0.1"]))
    tasks = expand(cfg)
    ev = {t.key: t for t in tasks if t.kind == "eval" and "results_scenario" not in t.spec}
    # a task that is the built-in scenario of its name: the tasks of evaluate.scenarios: [default]
    named = parse_config({**_suite_raw(), "evaluate": {**_suite_raw()["evaluate"], "scenarios": ["default"],
                                                        "suite": None}})
    named_ev = {t.key: t.spec for t in expand(named)
                if t.kind == "eval" and t.spec["scenario"] == "default" and "results_scenario" not in t.spec}
    assert {k: t.spec for k, t in ev.items() if t.spec["scenario"] == "default"} == named_ev
    assert "eval/zero/-/default/b0" in named_ev
    # plant-family: one task per (policy run, seed), that seed's scenario carried as a value
    family = SUITE.task("plant-family")
    for label in ("zero", "jump-lqg", "ppo"):
        run = "seed0" if label == "ppo" else "-"
        for s in SEEDS:
            t = ev.pop(f"eval/{label}/{run}/plant-family/s{s}")
            assert t.spec["seeds"] == [s] and t.spec["scenario"] == "plant-family"
            value = Scenario.from_dict(t.spec["scenario_value"])
            assert value == family.scenario_for(s) and value.name == f"plant-family@{s}"
    plants = [Scenario.from_dict(t.spec["scenario_value"]).plant for t in tasks
              if t.key in (f"eval/zero/-/plant-family/s{s}" for s in SEEDS)]
    assert len(plants) == 2 and not np.allclose(plants[0].A, plants[1].A)  # type: ignore[union-attr]
    # ism is skipped on plant-family (no task), runs elsewhere; evaluate.run_skipped brings it back
    assert not any(k.startswith("eval/ism/-/plant-family") for k in ev) and "eval/ism/-/default/b0" in ev
    again = expand(parse_config(_suite_raw(scenarios=["default", "plant-family", "mismatch-0.1"],
                                           run_skipped=["ism"])))
    assert {f"eval/ism/-/plant-family/s{s}" for s in SEEDS} <= {t.key for t in again}
    # a suite task that is no built-in scenario: its scenario as a value, in batches
    mm = ev["eval/zero/-/mismatch-0.1/b0"].spec
    assert mm["seeds"] == SEEDS and Scenario.from_dict(mm["scenario_value"]) == SUITE.task("mismatch-0.1").scenario
    # stable: the same config expands to the same keys, specs and digest
    assert [(t.key, t.spec) for t in expand(cfg)] == [(t.key, t.spec) for t in tasks]
    assert config_digest(cfg) == config_digest(parse_config(_suite_raw(scenarios=["default", "plant-family",
                                                                                   "mismatch-0.1"])))


# ------------------------------------------------------------------------------------ summary (fake runs)
BASE = {"ppo": 30.0, "zero": 80.0, "jump-lqg": 20.0, "jump-lqg-hidden": 25.0, "ism": 40.0}


def fake_suite_cost(label: str, train_seed: int | None, scenario: str, seed: int) -> float:
    k = 0 if train_seed is None else 1 + train_seed // 1000
    return BASE[label] * (1 + 0.5 * k) * (2.0 if scenario.startswith("plant-family") else 1.0) * (
        1 + (seed - SEEDS[0]) * (0.5 if label == "jump-lqg" else 0.1))


def fake_suite_runner(task: dict[str, Any]) -> dict[str, Any]:
    spec = task["spec"]
    if task["kind"] == "train":
        return {"summary": {"algo": spec["algo"], "timesteps": spec["timesteps"]},
                "curve": [(0, 50.0, 0.0, 2)], "files": {"model.zip": b"fake"}}
    # a plant-family task names its seed's scenario: the costs follow it
    name = spec["scenario_value"]["name"] if spec.get("scenario_value") else spec["scenario"]
    if spec["scenario"] == "plant-family":
        assert name == f"plant-family@{spec['seeds'][0]}" and len(spec["seeds"]) == 1
    metrics = [{"cost": fake_suite_cost(spec["label"], spec["train_seed"], name, s), "diverged": 0.0}
               for s in spec["seeds"]]
    return {"status": "ok", "reason": "", "seeds": spec["seeds"], "metrics": metrics,
            "reasons": ["time limit"] * len(metrics)}


def test_summary_merges_the_plant_family_seeds_and_scores_the_suite(tmp_path: Path) -> None:
    from scipy import stats

    from benchmarks.sweep.report_files import headline_text

    raw = _suite_raw(tmp_path / "s")
    raw["train"]["seeds"] = [0, 1000]
    config = parse_config(raw)
    res = run_sweep(config, backend="serial", runner=fake_suite_runner, quiet=True)
    assert res["status"] == "complete"
    data = json.loads((tmp_path / "s" / "report.json").read_text())
    assert data["suite"]["version"] == "1" and data["suite"]["per_seed_tasks"] == ["plant-family"]
    assert data["suite"]["tasks"] == ["default", "plant-family"] and data["incomplete"] == []
    # the two seeds' plant-family tasks are one scenario of the tables
    zero = data["table"]["zero|plant-family"]
    assert zero["n_runs"] == 1 and zero["cost"]["median"] == pytest.approx(
        np.mean([fake_suite_cost("zero", None, "plant-family", s) for s in SEEDS]), rel=1e-12)
    ism = data["table"]["ism|plant-family"]
    assert ism["status"] == "skipped" and "minutes per plant" in ism["reason"] and ism["n_runs"] == 0
    assert data["suite"]["skipped"] == {"plant-family": {"ism": ism["reason"]}}
    # the aggregate per episode against the yardstick on the same seed, by hand
    for p in ("ppo", "zero", "ism", "jump-lqg"):
        runs = (0, 1000) if p == "ppo" else (None,)
        tasks = ["default"] if p == "ism" else ["default", "plant-family"]
        ratios = {sc: [fake_suite_cost(p, t, sc, s) / fake_suite_cost("jump-lqg", None, sc, s)
                       for t in runs for s in SEEDS] for sc in tasks}
        a = data["aggregate"][p]
        assert a["scenarios"] == tasks and a["score"] == "cost / yardstick" and a["iqm"]["n_runs"] == [
            2 * len(runs)] * len(tasks)
        pooled = [r for sc in tasks for r in ratios[sc]]
        assert a["iqm"]["estimate"] == pytest.approx(stats.trim_mean(pooled, 0.25), rel=1e-12)
        assert a["median"]["estimate"] == pytest.approx(np.median([np.mean(ratios[sc]) for sc in tasks]),
                                                        rel=1e-12)
        # the intervals: an agent's over its training seeds, then the episodes; a baseline's over episodes
        blocks = [np.reshape(ratios[sc], (len(runs), len(SEEDS))) for sc in tasks]
        if p == "ppo":
            assert a["runs"] == "episodes; intervals: training seeds, then episodes"
            for stat in ("iqm", "median"):
                assert a[stat]["ci"] == clustered_bootstrap_ci(blocks, stat, 200, 0.95, 0)["ci"]
            # wider than the pooled episodes' interval: its two seeds cost 1.5x and 2x the base
            lo, hi = stratified_bootstrap_ci([b.reshape(-1) for b in blocks], "iqm", 200, 0.95, 0)["ci"]
            assert a["iqm"]["ci"][1] - a["iqm"]["ci"][0] > 1.5 * (hi - lo)
        else:
            assert a["runs"] == "episodes"
            assert a["iqm"]["ci"] == stratified_bootstrap_ci([b.reshape(-1) for b in blocks], "iqm", 200,
                                                             0.95, 0)["ci"]
    # P(better), ppo on default: runs 45 x (1, 1.1) and 60 x (1, 1.1) against 20 and 30: never better;
    # zero: never; the yardstick against itself: ties, 1/2
    assert data["aggregate"]["ppo"]["prob_improvement"] == 0.0
    assert data["aggregate"]["jump-lqg"]["prob_improvement"] == pytest.approx(0.5)
    assert data["aggregate"]["jump-lqg"]["iqm"]["estimate"] == pytest.approx(1.0, rel=1e-15)
    md = (tmp_path / "s" / "report.md").read_text()
    assert "## Headline: MJS-Bench v1 (2 of its 11 tasks): cost / yardstick" in md
    assert "`ism` on `plant-family` (its guaranteed-cost LMI design" in md
    assert md.index("## Headline: MJS-Bench") < md.index("## Scenario `default`")
    assert "MJS-Bench v1 (2 of its 11 tasks)" in headline_text(tmp_path / "s" / "sweep.db", config)


def test_summary_without_a_suite_has_no_suite_key(tmp_path: Path) -> None:
    raw = _suite_raw(tmp_path / "s", scenarios=["default"])
    raw["evaluate"].pop("suite")
    run_sweep(parse_config(raw), backend="serial", runner=fake_suite_runner, quiet=True)
    data = json.loads((tmp_path / "s" / "report.json").read_text())
    assert "suite" not in data and "runs" not in data["aggregate"]["zero"]
    assert "## Headline: scenario `default`" in (tmp_path / "s" / "report.md").read_text()


# ------------------------------------------------------------------------------------ against run_suite
def test_suite_sweep_equals_run_suite_on_the_same_episodes(tmp_path: Path) -> None:
    """Real episodes of 3 baselines on 3 tasks (a built-in scenario, a plant per seed, a perturbed plant)
    x 2 seeds: the per-episode costs and the aggregate are those of benchmarks.bench.scoring.run_suite."""
    from benchmarks.bench.hindsight_cache import HindsightCache
    from benchmarks.bench.scoring import run_suite
    from benchmarks.policies import parse_policy_spec

    names = ["default", "plant-family", "mismatch-0.1"]
    baselines = ["jump-lqg", "jump-lq", "zero"]
    steps, n_boot = 60, 200
    raw = _suite_raw(tmp_path / "s", scenarios=names, baselines=baselines, max_episode_steps=steps,
                     transient=0.2)
    raw["train"]["agents"] = []
    raw["report"]["references"] = ["yardstick"]
    raw["report"]["n_boot"] = n_boot
    config = parse_config(raw)
    assert run_sweep(config, backend="serial", quiet=True)["status"] == "complete"
    data = json.loads((tmp_path / "s" / "report.json").read_text())
    con = sqlite3.connect(tmp_path / "s" / "sweep.db")

    suite = config.suite.suite()  # type: ignore[union-attr]
    cache = HindsightCache(None)  # hindsight is no part of the comparison: known, so not run
    for task in suite.tasks:
        for s in SEEDS:
            cache.put(cache.key(suite.name, suite.version, task.name, s, steps, task.scenario_for(s)), 1.0)
    specs = [parse_policy_spec(b) for b in baselines[1:]]
    bench = run_suite(suite, {t.name: list(specs) for t in suite.tasks}, {}, seeds=SEEDS, max_steps=steps,
                      workers=1, progress=False, cache=cache, n_boot=n_boot)
    for score in bench.tasks:
        assert score.status == "ok"
        for row in score.rows:
            stored = dict(con.execute("SELECT eval_seed, value FROM results WHERE policy = ? AND scenario = ? "
                                      "AND metric = 'cost'", (row.policy, score.task)).fetchall())
            assert [stored[s] for s in SEEDS] == row.costs  # exact: the same episodes
            assert data["table"][f"{row.policy}|{score.task}"]["cost"]["median"] == pytest.approx(
                row.cost_mean, rel=1e-12)
    got = {a.policy: a for a in bench.aggregate}
    assert sorted(got) == sorted(baselines)
    for p, a in got.items():
        mine = data["aggregate"][p]
        assert mine["scenarios"] == a.tasks == names
        assert mine["iqm"]["estimate"] == pytest.approx(a.iqm, rel=1e-12, abs=1e-15)
        assert mine["median"]["estimate"] == pytest.approx(a.median, rel=1e-12, abs=1e-15)
        assert mine["iqm"]["ci"] == pytest.approx(a.iqm_ci, rel=1e-12, abs=1e-15)
        assert mine["median"]["ci"] == pytest.approx(a.median_ci, rel=1e-12, abs=1e-15)
        assert mine["prob_improvement"] == a.prob_improvement
    # not a tautology: the policies differ, and zero is far from the yardstick
    assert got["jump-lqg"].iqm == pytest.approx(1.0) and got["zero"].iqm > 1.5
    assert math.isfinite(got["jump-lq"].iqm) and got["jump-lq"].iqm != got["zero"].iqm
    # the performance profiles are bench's (its figure's scores) on the report's tau grid
    from benchmarks.bench.stats import performance_profile
    from benchmarks.bench.suite_report import profile_scores

    prof = data["suite_profiles"]
    taus = np.asarray(prof["tau"])
    assert len(taus) == 120 and np.all(np.diff(taus) > 0) and taus[0] <= 0.5 and taus[-1] >= 2.0
    theirs = profile_scores(bench)
    for p in ("jump-lq", "zero"):
        assert prof["policies"][p]["tasks"] == names
        np.testing.assert_allclose(prof["policies"][p]["fraction"], performance_profile(theirs[p], taus),
                                   rtol=0, atol=1e-15)
    yard = prof["policies"]["jump-lqg"]["fraction"]  # the yardstick against itself: 0 below 1, 1 from 1
    assert all(f == (1.0 if t >= 1.0 else 0.0) for t, f in zip(taus, yard, strict=True))
    assert prof["policies"]["zero"]["fraction"][0] == 0.0 and prof["policies"]["zero"]["fraction"][-1] == 1.0
    # without hindsight among the baselines the task table has the yardstick and n/a for the bound
    for score in bench.tasks:
        row = data["suite_tasks"][score.task]
        assert row["yardstick"] == score.yardstick and row["hindsight_cost"] is None
        assert row["yardstick_cost"] == pytest.approx(score.yardstick_cost, rel=1e-12)
    assert "## The tasks: yardstick and hindsight bound" in (tmp_path / "s" / "report.md").read_text()
    assert (tmp_path / "s" / "performance_profile.png").stat().st_size > 10_000


def test_suite_sweep_runs_hindsight_as_bench_does(tmp_path: Path) -> None:
    """``hindsight`` among the baselines: the sweep stores the clairvoyant QP's cost of each episode,
    the very cost ``run_suite`` computes for its hindsight bound (a plant per seed included), and no
    causal policy's episode costs less; the report gives it a row of ratios below 1."""
    from benchmarks.bench.hindsight_cache import HindsightCache
    from benchmarks.bench.scoring import run_suite

    names, steps = ["default", "plant-family"], 60
    raw = _suite_raw(tmp_path / "s", scenarios=names, baselines=["jump-lqg", "hindsight", "zero"],
                     max_episode_steps=steps, transient=0.2)
    raw["train"]["agents"] = []
    raw["report"]["references"] = ["yardstick"]
    config = parse_config(raw)
    assert run_sweep(config, backend="serial", quiet=True)["status"] == "complete"
    con = sqlite3.connect(tmp_path / "s" / "sweep.db")

    def stored(policy: str, task: str) -> list[float]:
        got = dict(con.execute("SELECT eval_seed, value FROM results WHERE policy = ? AND scenario = ? "
                               "AND metric = 'cost'", (policy, task)).fetchall())
        return [got[s] for s in SEEDS]

    bench = run_suite(config.suite.suite(), {}, {}, seeds=SEEDS, max_steps=steps,  # type: ignore[union-attr]
                      workers=1, progress=False, cache=HindsightCache(None), n_boot=50)
    for score in bench.tasks:
        if score.task not in names:
            continue
        hindsight = stored("hindsight", score.task)
        assert hindsight == score.hindsight_costs  # exact: the same QP on the same episodes
        for policy in ("jump-lqg", "zero"):
            assert all(h < c for h, c in zip(hindsight, stored(policy, score.task), strict=True))
    data = json.loads((tmp_path / "s" / "report.json").read_text())
    assert data["aggregate"]["hindsight"]["scenarios"] == names
    assert 0 < data["aggregate"]["hindsight"]["median"]["estimate"] < 1
    # the task table: bench's yardstick, hindsight and their ratio (its yardstick/hindsight column)
    for score in bench.tasks:
        if score.task not in names:
            continue
        row = data["suite_tasks"][score.task]
        assert row["status"] == "ok" and row["yardstick"] == score.yardstick == "jump-lqg"
        assert row["hindsight_cost"] == pytest.approx(score.hindsight_cost, rel=1e-12)
        assert row["yardstick_cost"] == pytest.approx(np.mean(stored("jump-lqg", score.task)), rel=1e-12)
        assert score.yardstick_cost is not None and score.hindsight_cost is not None
        assert row["yardstick_over_hindsight"] == pytest.approx(score.yardstick_cost / score.hindsight_cost,
                                                                rel=1e-9)
        assert row["yardstick_over_hindsight"] > 1  # the clairvoyant bound is below the causal yardstick
    md = (tmp_path / "s" / "report.md").read_text()
    assert f"| `default` | `jump-lqg` | {data['suite_tasks']['default']['yardstick_cost']:.4g} |" in md
