"""Tests of the sweep: grid expansion, config validation, the store's resume semantics (a real killed
subprocess), the report against the raw results, the statistics of benchmarks.aggregate, Ray."""

from __future__ import annotations

import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.aggregate import iqm, median_iqr, stratified_bootstrap_ci
from benchmarks.sweep import DEFAULT_CONFIG, QUICK_CONFIG, run_sweep
from benchmarks.sweep.config import load_config, parse_config
from benchmarks.sweep.grid import expand
from benchmarks.sweep.report_files import collect, headline_text, write_report
from benchmarks.sweep.store import SweepLockedError, SweepStore
from benchmarks.sweep.summary import TIME_TO_QUALITY_FACTOR, time_to_quality

ROOT = Path(__file__).resolve().parent.parent

SLEEPY = '''
import time
import numpy as np

class Sleepy:
    """u = 0, slowly: a stand-in for a long task."""
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        time.sleep(0.01)
        obs = np.asarray(observation)
        shape = (obs.shape[0], 1) if obs.ndim == 2 else (1,)
        return np.zeros(shape, dtype=np.float32), None

def make(config):
    return Sleepy()
'''


# ------------------------------------------------------------------------------------ aggregate
def test_iqm_hand_computed() -> None:
    # n = 8: floor(0.25 * 8) = 2 cut from each end of 1..7, 100 -> mean(3, 4, 5, 6)
    assert iqm([1, 2, 3, 4, 100, 5, 6, 7]) == 4.5
    # n = 5: floor(1.25) = 1 cut each side -> mean(2, 3, 4)
    assert iqm([5, 1, 4, 2, 3]) == 3.0
    # n = 3: nothing cut
    assert iqm([1.0, 2.0, 9.0]) == 4.0
    assert iqm([1.0, math.nan, 2.0, 9.0]) == 4.0  # NaN (not applicable) dropped
    assert math.isnan(iqm([]))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=40))
def test_iqm_matches_scipy_trim_mean(values: list[float]) -> None:
    from scipy import stats

    assert iqm(values) == pytest.approx(stats.trim_mean(values, 0.25), rel=1e-12, abs=1e-9)


def test_median_iqr_hand_computed() -> None:
    s = median_iqr([4, 1, 3, 2])
    assert (s["median"], s["q25"], s["q75"], s["n"]) == (2.5, 1.75, 3.25, 4)
    assert median_iqr([math.nan])["n"] == 0


def test_stratified_bootstrap_hand_computed() -> None:
    # Task A has runs (0, 1), task B the single run 5. A stratified resample keeps one run of B and two
    # of A, so the pooled mean is (a1 + a2 + 5) / 3 in {5/3, 2, 7/3} with probabilities 1/4, 1/2, 1/4:
    # the 2.5% and 97.5% quantiles are 5/3 and 7/3. Pooling the runs without strata would reach 5.
    out = stratified_bootstrap_ci([[0.0, 1.0], [5.0]], "mean", n_boot=4000, level=0.95, seed=1)
    assert out["estimate"] == pytest.approx(2.0)
    assert out["ci"] == pytest.approx([5 / 3, 7 / 3])
    assert out["n_runs"] == [2, 1]
    # a constant task gives a degenerate interval; a single run per task gives none
    assert stratified_bootstrap_ci([[3.0, 3.0, 3.0]], "iqm", n_boot=50)["ci"] == [3.0, 3.0]
    assert all(math.isnan(x) for x in stratified_bootstrap_ci([[1.0], [2.0]], "iqm")["ci"])
    # deterministic for a seed
    a = stratified_bootstrap_ci([[1, 2, 3, 10], [4, 5]], "iqm", n_boot=300, seed=7)
    b = stratified_bootstrap_ci([[1, 2, 3, 10], [4, 5]], "iqm", n_boot=300, seed=7)
    assert a == b
    with pytest.raises(ValueError, match="statistic"):
        stratified_bootstrap_ci([[1.0]], "mode")
    with pytest.raises(ValueError, match="n_boot"):
        stratified_bootstrap_ci([[1.0]], "iqm", n_boot=0)


def test_stratified_bootstrap_coverage() -> None:
    # The 90% interval of the mean of N(0, 1) samples (2 tasks x 30 runs) covers 0 about 90% of the time.
    rng = np.random.default_rng(0)
    hits = 0
    trials = 200
    for i in range(trials):
        data = [rng.normal(size=30), rng.normal(size=30)]
        lo, hi = stratified_bootstrap_ci(data, "mean", n_boot=200, level=0.9, seed=i)["ci"]
        hits += lo <= 0.0 <= hi
    # binomial(200, ~0.88) (percentile intervals undercover slightly at n = 60): 4-sigma band
    assert 0.78 <= hits / trials <= 0.97


# ------------------------------------------------------------------------------------ config
def _base_config(**changes: Any) -> dict[str, Any]:
    cfg = yaml.safe_load(QUICK_CONFIG.read_text())
    for path, value in changes.items():
        node = cfg
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node[k]
        if isinstance(node, list):
            node[int(keys[-1])] = value
        else:
            node[keys[-1]] = value
    return cfg


def test_default_config_grid() -> None:
    from mjs_env.protocol import VALIDATION_SEED0

    cfg = load_config(DEFAULT_CONFIG)
    labels = [a.label for a in cfg.agents]
    assert {"ppo", "ppo-tuned", "bc", "bc-lq", "bc-lq+ppo", "residual-lq", "bc-lq+ppo-rand", "dagger-hidden"} <= set(labels)
    assert {"ism", "ism-printed", "jump-lq", "lqr-per-mode", "zero"} <= set(cfg.baselines)
    assert len(cfg.train_seeds) >= 3 and "default" in cfg.scenarios and len(cfg.scenarios) >= 4
    tasks = expand(cfg)
    train = [t for t in tasks if t.kind == "train"]
    ev = [t for t in tasks if t.kind == "eval" and "results_scenario" not in t.spec]
    # the references again on the validation episodes of the learning curves (agents.train's seeds)
    val = [t for t in tasks if t.kind == "eval" and "results_scenario" in t.spec]
    assert sorted(t.spec["label"] for t in val) == sorted({cfg.reference_for(r, "validation") for r in cfg.references})
    assert cfg.references[0] == "yardstick" and cfg.reference_for("yardstick", "mode-hidden") == "jump-lqg-hidden"
    assert all(t.spec["seeds"][0] == VALIDATION_SEED0 and len(t.spec["seeds"]) == cfg.validation_episodes for t in val)
    n_batches = math.ceil(len(cfg.test_seeds) / cfg.batch_size)
    assert len(train) == len(cfg.agents) * len(cfg.train_seeds)
    assert len(ev) == len(cfg.scenarios) * n_batches * (len(cfg.agents) * len(cfg.train_seeds) + len(cfg.baselines))
    assert len({t.key for t in tasks}) == len(tasks)  # keys unique
    train_keys = {t.key for t in train}
    for t in ev:
        if t.spec["policy_kind"] == "agent":
            assert t.deps == (f"train/{t.spec['label']}/seed{t.spec['train_seed']}",) and t.deps[0] in train_keys
        else:
            assert t.deps == ()
    # every evaluation seed appears exactly once per (policy, train seed, scenario)
    assert len(tasks) == len(train) + len(ev) + len(val)
    per_run: dict[tuple[Any, ...], list[int]] = {}
    for t in ev:
        per_run.setdefault((t.spec["label"], t.spec["train_seed"], t.spec["scenario"]), []).extend(t.spec["seeds"])
    assert all(sorted(s) == sorted(cfg.test_seeds) for s in per_run.values())
    bc = next(t for t in train if t.spec["label"] == "bc-lq+ppo")
    assert bc.spec["start"] == "bc" and bc.spec["timesteps"] > 0


def test_offpolicy_config_is_the_default_protocol_for_sac_and_td3() -> None:
    # configs/sweep-offpolicy.yaml: SAC and TD3 from scratch at their own budget, scored on the default
    # sweep's training seeds, validation curves, test seeds and references (so the tables compare).
    default = load_config(DEFAULT_CONFIG)
    cfg = load_config(DEFAULT_CONFIG.parent / "sweep-offpolicy.yaml")
    assert sorted(a.algo for a in cfg.agents) == ["sac", "td3"]
    assert all(a.start == "scratch" and a.timesteps >= 100_000 for a in cfg.agents)
    for key in ("train_scenario", "train_seeds", "train_max_episode_steps", "validation_freq",
                "validation_episodes", "test_seeds", "test_max_episode_steps", "transient"):
        assert getattr(cfg, key) == getattr(default, key), key
    # its report (docs/sweep-offpolicy-report.md) predates the yardstick: the default's other references
    assert cfg.references == tuple(r for r in default.references if r != "yardstick")
    resolved = {cfg.reference_for(r, sc) for r in cfg.references for sc in cfg.scenarios}
    assert resolved <= set(cfg.baselines) and "default" in cfg.scenarios
    train = [t for t in expand(cfg) if t.kind == "train"]
    assert len(train) == 2 * len(default.train_seeds)


def test_offpolicy_log_config_is_the_offpolicy_protocol_with_the_log_reward_files() -> None:
    # configs/sweep-offpolicy-log.yaml: the same protocol as sweep-offpolicy.yaml, with sac-log.yml and
    # td3-log.yml (whose reward_transform the training reads from the file) at 200k steps.
    from agents.hyperparameters import load_hyperparams

    base = load_config(DEFAULT_CONFIG.parent / "sweep-offpolicy.yaml")
    cfg = load_config(DEFAULT_CONFIG.parent / "sweep-offpolicy-log.yaml")
    assert sorted((a.algo, Path(a.train["hyperparams"] or "").name, a.timesteps) for a in cfg.agents) == [
        ("sac", "sac-log.yml", 200_000), ("td3", "td3-log.yml", 200_000)]
    for a in cfg.agents:
        assert load_hyperparams(a.algo, a.train["hyperparams"]).reward_transform == "log1p:10000"
    for key in ("train_scenario", "train_seeds", "train_max_episode_steps", "validation_freq",
                "validation_episodes", "test_seeds", "test_max_episode_steps", "transient", "references", "baselines", "scenarios"):
        assert getattr(cfg, key) == getattr(base, key), key


def test_offpolicy_suite_config_is_the_suite_protocol_for_the_expert_warmup_files() -> None:
    # configs/sweep-offpolicy-suite.yaml: SAC, TD3, TQC and TD3 with layer norm, their expert warm-up files
    # at 200k steps, on the suite sweep's training seeds and test seeds, scored against each task's yardstick.
    from agents.hyperparameters import load_hyperparams

    suite = load_config(DEFAULT_CONFIG.parent / "sweep-suite.yaml")
    cfg = load_config(DEFAULT_CONFIG.parent / "sweep-offpolicy-suite.yaml")
    assert sorted((a.algo, Path(a.train["hyperparams"] or "").name, a.timesteps) for a in cfg.agents) == [
        ("sac", "sac-expert.yml", 200_000), ("td3", "td3-expert.yml", 200_000), ("td3", "td3-ln.yml", 200_000),
        ("tqc", "tqc.yml", 200_000)]
    for a in cfg.agents:
        hp = load_hyperparams(a.algo, a.train["hyperparams"])
        assert hp.expert_warmup == ("jump-lq", 5000, 0.1) and hp.reward_transform == "log1p:10000"
    for key in ("train_scenario", "train_seeds", "train_max_episode_steps", "validation_episodes", "test_seeds",
                "test_max_episode_steps", "transient", "scenarios"):
        assert getattr(cfg, key) == getattr(suite, key), key
    assert cfg.suite is not None and cfg.references == ("yardstick", "jump-lq")
    assert {"jump-lqg", "jump-lqg-hidden", "hindsight", "jump-lq"} <= set(cfg.baselines)
    assert sum(t.kind == "train" for t in expand(cfg)) == 20


def test_ppo_fast_suite_config_is_the_suite_protocol_for_both_fast_recipes() -> None:
    # configs/sweep-ppo-fast-suite.yaml: ppo-fast.yml and ppo-fast-64.yml from scratch at 1M steps, on the
    # suite sweep's training seeds, test seeds and tasks; the old recipe as the suite sweep trains it.
    suite = load_config(DEFAULT_CONFIG.parent / "sweep-suite.yaml")
    cfg = load_config(DEFAULT_CONFIG.parent / "sweep-ppo-fast-suite.yaml")
    rows = {a.label: (a.algo, Path(a.train["hyperparams"] or "").name, a.timesteps) for a in cfg.agents}
    assert rows == {"ppo-fast": ("ppo", "ppo-fast.yml", 1_000_000), "ppo-fast-64": ("ppo", "ppo-fast-64.yml", 1_000_000)}
    (old,) = [a for a in suite.agents if a.label == "ppo-fast"]
    (same,) = [a for a in cfg.agents if a.label == "ppo-fast-64"]
    assert Path(old.train["hyperparams"] or "").resolve() == Path(same.train["hyperparams"] or "").resolve()
    for key in ("train_scenario", "train_seeds", "train_max_episode_steps", "validation_episodes", "test_seeds",
                "test_max_episode_steps", "transient", "scenarios"):
        assert getattr(cfg, key) == getattr(suite, key), key
    assert cfg.suite is not None and cfg.references == ("yardstick", "jump-lq")
    assert sum(t.kind == "train" for t in expand(cfg)) == 10


def test_per_agent_expert_overrides_train_expert() -> None:
    cfg = parse_config(_base_config(**{"train.agents.1.expert": "jump-lq"}))
    experts = {t.spec["label"]: t.spec["expert"] for t in expand(cfg) if t.kind == "train"}
    assert experts["bc"] == "jump-lq" and experts["bc+ppo"] == cfg.expert == "ism"


def test_quick_config_grid_is_tiny() -> None:
    cfg = load_config(QUICK_CONFIG)
    assert all(a.timesteps <= 1024 for a in cfg.agents)
    assert cfg.test_max_episode_steps is not None and cfg.test_max_episode_steps <= 200
    assert len(cfg.test_seeds) == 2


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"train.agents.0.algo": "dqn"}, r"train\.agents\[0\]\.algo: unknown algorithm 'dqn'"),
        ({"evaluate.scenarios": ["default", "moon"]}, r"evaluate\.scenarios\[1\]: unknown scenario 'moon'"),
        ({"train.agents.0.timesteps": -5}, r"train\.agents\[0\]\.timesteps: expected an int >= 0, got -5"),
        ({"evaluate.baselines": ["ism", "nope"]}, r"evaluate\.baselines\[1\]: unknown policy 'nope'"),
        ({"train.agents.3.start": "bc"}, r"bc warm start is implemented for ppo only"),
        ({"train.agents.0.timesteps": 0}, r"0 is only meaningful with start: bc"),
        ({"train.seeds": [0, 0]}, r"train\.seeds: duplicate seeds \[0\]"),
        ({"evaluate.seeds": [5]}, r"evaluate\.seeds: expected held-out seeds >= 1000000"),
        ({"evaluate.seeds": {"first": 1_999_990, "count": 20}},
         r"evaluate\.seeds: expected test seeds below 2000000 \(the validation seeds start there\), got 2000009"),
        ({"report.references": ["ppo"]}, r"report\.references\[0\]: 'ppo' is not an evaluated baseline"),
        ({"evaluate.colour": 3}, r"evaluate: unknown key\(s\) \['colour'\]"),
        ({"train.scenario": "mars"}, r"train\.scenario: unknown scenario 'mars'"),
        ({"train.scenario": "disturbance-dominant"}, r"train\.scenario: 'disturbance-dominant' runs its own plant"),
        ({"train.agents.1.expert": "oracle"}, r"train\.agents\[1\]\.expert: unknown policy 'oracle'"),
        ({"train.agents.0.expert": "jump-lq"}, r"train\.agents\[0\]\.expert: only meaningful with start: bc"),
    ],
)
def test_bad_config_refused(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_config(_base_config(**changes))


def test_bad_config_refused_by_cli_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mjs_ism.cli import main

    out = tmp_path / "sweep-out"
    cfg = _base_config(**{"train.agents.1.timesteps": -1, "output": str(out)})
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["sweep", str(path)]) == 2
    assert "train.agents[1].timesteps: expected an int >= 0, got -1" in capsys.readouterr().err
    assert not out.exists()  # nothing was created
    with pytest.raises(TypeError, match=r"train\.seeds\[0\]: expected an int, got 'a'"):
        parse_config(_base_config(**{"train.seeds": ["a"]}))


# ------------------------------------------------------------------------------------ fake runner
def fake_cost(label: str, train_seed: int | None, scenario: str, eval_seed: int) -> float:
    base = {"ppo": 40.0, "bc": 55.0, "ism": 50.0, "zero": 80.0, "jump-lqg": 45.0, "jump-lqg-hidden": 49.0}[label]
    k = 0 if train_seed is None else (1 + train_seed // 1000)
    return base * (1 + 0.1 * k) * (1.5 if scenario == "fast-switching" else 1.0) + (eval_seed - 1_000_000)


def fake_runner(task: dict[str, Any]) -> dict[str, Any]:
    """Deterministic stand-in results, so the report can be checked against hand computations."""
    spec = task["spec"]
    if task["kind"] == "train":
        curve = [(t, 100.0 / (1 + t / 100 + spec["seed"] / 1000), 0.0, 2) for t in (0, 100, 200)]
        return {"summary": {"algo": spec["algo"], "timesteps": spec["timesteps"], "env_steps_per_s": 10.0},
                "curve": curve, "files": {"model.zip": b"fake " + spec["label"].encode()}}
    assert task["payload"].get("files", {}).get("model.zip", b"fake").startswith(b"fake")
    metrics = []
    for s in spec["seeds"]:
        c = fake_cost(spec["label"], spec["train_seed"], spec["scenario"], s)
        diverged = spec["label"] == "ppo" and spec["train_seed"] == 1000 and s == 1_000_001
        metrics.append({"cost": c, "cost_transient": 0.25 * c, "cost_steady": 0.75 * c,
                        "mean_abs_e_after_transient": 1e9 if diverged else c / 10,
                        "peak_abs_u": 100.0 if diverged else 10.0 + s - 1_000_000, "diverged": float(diverged)})
    return {"status": "ok", "reason": "", "seeds": spec["seeds"], "metrics": metrics,
            "reasons": ["time limit"] * len(spec["seeds"])}


def _fake_raw(out: Path) -> dict[str, Any]:
    cfg = _base_config(output=str(out))
    cfg["train"]["seeds"] = [0, 1000, 2000]
    cfg["train"]["agents"] = [cfg["train"]["agents"][0], cfg["train"]["agents"][1]]  # ppo, bc
    cfg["evaluate"]["baselines"] = ["ism", "zero"]
    cfg["evaluate"]["batch_size"] = 1
    cfg["report"]["references"] = ["ism"]
    return cfg


def _fake_config(out: Path) -> Any:
    return parse_config(_fake_raw(out))


def test_report_agrees_with_raw_results(tmp_path: Path) -> None:
    from scipy import stats

    config = _fake_config(tmp_path / "s")
    res = run_sweep(config, backend="serial", runner=fake_runner, quiet=True)
    assert res["status"] == "complete" and res["counts"]["done"] == len(expand(config))
    data = json.loads((tmp_path / "s" / "report.json").read_text())
    con = sqlite3.connect(tmp_path / "s" / "sweep.db")

    def per_seed(policy: str, scenario: str, metric: str, skip_diverged: bool) -> dict[Any, float]:
        q = ("SELECT r.train_seed, AVG(r.value) FROM results r JOIN results d ON d.task_key = r.task_key AND "
             "d.eval_seed = r.eval_seed AND d.metric = 'diverged' WHERE r.policy = ? AND r.scenario = ? AND "
             "r.metric = ?" + (" AND d.value = 0" if skip_diverged else "") + " GROUP BY r.train_seed")
        return dict(con.execute(q, (policy, scenario, metric)).fetchall())

    for sc in ("default", "fast-switching"):
        ism = per_seed("ism", sc, "cost", False)[None]
        assert ism == pytest.approx(np.mean([fake_cost("ism", None, sc, s) for s in config.test_seeds]))
        for p in ("ppo", "bc"):
            e = data["table"][f"{p}|{sc}"]
            cost = per_seed(p, sc, "cost", False)
            assert sorted(cost) == [0, 1000, 2000]
            v = np.array([cost[s] for s in (0, 1000, 2000)])
            assert e["cost"]["median"] == pytest.approx(np.median(v))
            assert [e["cost"]["q25"], e["cost"]["q75"]] == pytest.approx(np.quantile(v, [0.25, 0.75]))
            ratio = v / ism
            assert e["ratio_to_ism"]["median"] == pytest.approx(np.median(ratio))
            mae = per_seed(p, sc, "mean_abs_e_after_transient", True)
            assert e["mean_abs_e_after_transient"]["median"] == pytest.approx(np.median(list(mae.values())))
            div = per_seed(p, sc, "diverged", False)
            assert e["diverged"]["median"] == pytest.approx(np.median(list(div.values())))
    # the diverged episode is out of mean |e| (1e9 would dominate) but in the divergence rate
    assert data["table"]["ppo|default"]["per_run"]["1000"]["mean_abs_e_after_transient"] < 100
    assert data["table"]["ppo|default"]["per_run"]["1000"]["diverged"] == 0.5
    # aggregate: IQM of the pooled per-run ratios over both scenarios, by hand
    pooled = [r for sc in ("default", "fast-switching") for r in data["table"][f"ppo|{sc}"]["ratio_to_ism_per_run"]]
    assert data["aggregate"]["ppo"]["iqm"]["estimate"] == pytest.approx(stats.trim_mean(pooled, 0.25))
    # learning curves: median over seeds at each step
    lc = data["learning_curves"]["ppo"]
    assert lc["timesteps"] == [0, 100, 200]
    assert lc["median"][1] == pytest.approx(np.median([100.0 / (2 + s / 1000) for s in (0, 1000, 2000)]))
    # the learning-curve reference line: ism on the validation episodes (mjs_env.protocol.VALIDATION_SEED0..)
    val = con.execute("SELECT AVG(value), MIN(eval_seed) FROM results WHERE policy = 'ism' AND "
                      "scenario = 'validation' AND metric = 'cost'").fetchone()
    assert val[1] == 2_000_000 and data["learning_references"]["ism"] == pytest.approx(val[0])
    md = (tmp_path / "s" / "report.md").read_text()
    assert "| ppo | 3 |" in md and (tmp_path / "s" / "learning_curves.png").stat().st_size > 1000
    # a second run finds everything done and does nothing
    again = run_sweep(config, backend="serial", runner=fake_runner, quiet=True)
    assert again["done_now"] == [] and again["status"] == "complete"


def test_report_aggregates_as_rliable_does(tmp_path: Path) -> None:
    from scipy import stats

    raw = _fake_raw(tmp_path / "s")
    scen = ("default", "fast-switching", "y_h-10")
    raw["evaluate"]["scenarios"] = list(scen)
    run_sweep(parse_config(raw), backend="serial", runner=aggregate_runner, quiet=True)
    data = json.loads((tmp_path / "s" / "report.json").read_text())
    for p in ("ppo", "bc", "zero"):
        per_run = {sc: data["table"][f"{p}|{sc}"]["ratio_to_ism_per_run"] for sc in scen}
        # rliable's aggregate_median: the median over scenarios of each scenario's mean over runs
        assert data["aggregate"][p]["median"]["estimate"] == pytest.approx(
            np.median([np.mean(per_run[sc]) for sc in scen]), rel=1e-12)
        pooled = [r for sc in scen for r in per_run[sc]]
        assert data["aggregate"][p]["iqm"]["estimate"] == pytest.approx(stats.trim_mean(pooled, 0.25), rel=1e-12)
    # the median of the 9 pooled runs is another number: the report uses rliable's
    ppo = {sc: data["table"][f"ppo|{sc}"]["ratio_to_ism_per_run"] for sc in scen}
    assert data["aggregate"]["ppo"]["median"]["estimate"] == pytest.approx(np.median([0.8, 1.2, 2.5]))
    assert np.median([r for sc in scen for r in ppo[sc]]) == pytest.approx(1.0)


def test_yardstick_reference_is_each_scenarios_own(tmp_path: Path) -> None:
    # report.references: [yardstick] divides by jump-lqg where the mode is seen and by jump-lqg-hidden
    # where it is hidden; the aggregate's P(better) is rliable's P(run cost < reference cost), averaged
    # over the scenarios (one reference run each), computed here by hand.
    raw = _fake_raw(tmp_path / "s")
    raw["evaluate"]["scenarios"] = ["default", "mode-hidden"]
    raw["evaluate"]["baselines"] = ["jump-lqg", "jump-lqg-hidden", "ism"]
    raw["report"]["references"] = ["yardstick", "ism"]
    config = parse_config(raw)
    assert dict(config.yardsticks) == {"default": "jump-lqg", "mode-hidden": "jump-lqg-hidden",
                                       "validation": "jump-lqg"}
    run_sweep(config, backend="serial", runner=fake_runner, quiet=True)
    data = json.loads((tmp_path / "s" / "report.json").read_text())
    mean = {(p, sc): np.mean([fake_cost(p, t, sc, s) for s in config.test_seeds])
            for p in ("ppo", "jump-lqg", "jump-lqg-hidden") for sc in ("default", "mode-hidden")
            for t in ((0, 1000, 2000) if p == "ppo" else (None,))}
    ppo = {sc: [np.mean([fake_cost("ppo", t, sc, s) for s in config.test_seeds]) for t in (0, 1000, 2000)]
           for sc in ("default", "mode-hidden")}
    for sc, ref in (("default", "jump-lqg"), ("mode-hidden", "jump-lqg-hidden")):
        got = data["table"][f"ppo|{sc}"]["ratio_to_yardstick_per_run"]
        assert got == pytest.approx([c / mean[(ref, sc)] for c in ppo[sc]], rel=1e-12)
    # ppo's runs cost 40 x (1.1, 1.2, 1.3) + 0.5 (the mean offset of the two seeds): below jump-lqg's
    # 45.5 for the first run only, and below jump-lqg-hidden's 49.5 for the first two
    assert data["aggregate"]["ppo"]["prob_improvement"] == pytest.approx(np.mean([1 / 3, 2 / 3]))
    assert data["aggregate"]["ppo"]["score"] == "cost / yardstick"
    assert data["learning_references"].keys() == {"jump-lqg", "ism"}
    assert "P(better)" in (tmp_path / "s" / "report.md").read_text()
    # the yardsticks must be evaluated
    raw["evaluate"]["baselines"] = ["jump-lqg", "ism"]
    with pytest.raises(ValueError, match=r"report\.references\[0\]: 'yardstick'.*\['jump-lqg-hidden'\]"):
        parse_config(raw)


def aggregate_runner(task: dict[str, Any]) -> dict[str, Any]:
    """fake_runner with ppo's cost ratios to ism per scenario fixed: (0.2, 0.4, 1.8) in default,
    (1.0, 1.2, 1.4) in fast-switching, (0.9, 1.0, 5.6) in y_h-10 (means 0.8, 1.2, 2.5; pooled median 1.0)."""
    out = fake_runner(task)
    spec = task["spec"]
    if task["kind"] == "eval":
        if spec["label"] == "ism":
            for m in out["metrics"]:
                m["cost"] = 10.0
        elif spec["label"] == "ppo":
            table = {"default": (0.2, 0.4, 1.8), "fast-switching": (1.0, 1.2, 1.4), "y_h-10": (0.9, 1.0, 5.6)}
            for m in out["metrics"]:
                m["cost"] = 10.0 * table[spec["scenario"]][spec["train_seed"] // 1000]
    return out


# ------------------------------------------------------------------------------------ time to quality
# Validation curves {timesteps: mean cost} per (agent, training seed); jump-lq costs 10 on every
# episode, so the threshold is 2 x 10 = 20. RL runs take 400 steps in all (PPO rounds its budget up).
TTQ_CURVES: dict[str, dict[int, dict[int, float]]] = {
    "ppo": {0: {100: 50.0, 200: 30.0, 300: 20.0},  # reaches it at its 3rd point (equality counts)
            1000: {100: 25.0, 200: 19.5, 300: 15.0},  # at its 2nd
            2000: {100: 80.0, 200: math.nan, 300: 40.0}},  # never (a NaN point never qualifies)
    "bc": {0: {0: 15.0}, 1000: {0: 18.0}, 2000: {0: 30.0}},  # cloning alone: one point at step 0
    "slow": {0: {100: 19.0, 200: 5.0, 300: 1.0}, 1000: {100: 21.0, 200: 25.0, 300: 20.5},
             2000: {100: 100.0, 200: 90.0, 300: 80.0}},  # 1 run of 3 gets there: the median is never
}
TTQ_WALL = {"ppo": (40.0, 80.0, 100.0), "bc": (5.0, 9.0, 7.0), "slow": (60.0, 70.0, 80.0)}


def ttq_runner(task: dict[str, Any]) -> dict[str, Any]:
    spec = task["spec"]
    if task["kind"] == "train":
        curve = [(t, c, 0.0, 2) for t, c in TTQ_CURVES[spec["label"]][spec["seed"]].items()]
        return {"summary": {"algo": spec["algo"], "timesteps": 400 if spec["timesteps"] else 0},
                "curve": curve, "files": {"model.zip": b"fake"}}
    cost = {"jump-lq": 10.0, "zero": 80.0}.get(spec["label"], 40.0)
    metrics = [{"cost": cost, "cost_transient": 0.25 * cost, "cost_steady": 0.75 * cost,
                "mean_abs_e_after_transient": 1.0, "peak_abs_u": 1.0, "diverged": 0.0} for _ in spec["seeds"]]
    return {"status": "ok", "reason": "", "seeds": spec["seeds"], "metrics": metrics,
            "reasons": ["time limit"] * len(spec["seeds"])}


def _ttq_sweep(tmp_path: Path) -> tuple[Any, Path]:
    raw = _base_config(output=str(tmp_path / "s"))
    raw["train"]["seeds"] = [0, 1000, 2000]
    ppo = dict(raw["train"]["agents"][0], timesteps=300, eval_freq=100)
    raw["train"]["agents"] = [ppo, {"label": "bc", "algo": "ppo", "start": "bc", "timesteps": 0},
                              dict(ppo, label="slow")]
    raw["evaluate"]["baselines"] = ["jump-lq", "zero"]
    raw["evaluate"]["scenarios"] = ["default"]
    raw["report"]["references"] = ["jump-lq"]
    config = parse_config(raw)
    run_sweep(config, backend="serial", runner=ttq_runner, quiet=True)
    db = tmp_path / "s" / "sweep.db"
    con = sqlite3.connect(db)  # the training tasks' wall times, fixed (the driver measured real ones)
    with con:
        for label, walls in TTQ_WALL.items():
            for seed, wall in zip((0, 1000, 2000), walls, strict=True):
                con.execute("UPDATE tasks SET wall_s = ? WHERE key = ?", (wall, f"train/{label}/seed{seed}"))
    con.close()
    return config, db


def test_time_to_quality_from_hand_made_curves(tmp_path: Path) -> None:
    config, db = _ttq_sweep(tmp_path)
    assert TIME_TO_QUALITY_FACTOR == 2.0
    q = collect(db, config)["time_to_quality"]
    assert (q["status"], q["reference"], q["reference_cost"], q["threshold"]) == ("ok", "jump-lq", 10.0, 20.0)
    ppo = q["agents"]["ppo"]
    # seed 0: 300 steps, 40 s x 300 / 400 = 30 s; seed 1000: 200 steps, 80 x 200 / 400 = 40 s; seed 2000 never
    assert [(r["steps"], r["wall_s"]) for r in ppo["per_run"].values()] == [(300, 30.0), (200, 40.0),
                                                                            ("never", "never")]
    assert (ppo["n_runs"], ppo["n_reached"], ppo["steps"], ppo["wall_s"]) == (3, 2, 300.0, 40.0)
    assert ppo["per_run"]["0"]["cost"] == 20.0 and ppo["per_run"]["0"]["total_steps"] == 400
    bc = q["agents"]["bc"]  # cloning alone: the whole task's wall time when its step-0 point qualifies
    assert [(r["steps"], r["wall_s"]) for r in bc["per_run"].values()] == [(0, 5.0), (0, 9.0), ("never", "never")]
    assert (bc["n_reached"], bc["steps"], bc["wall_s"]) == (2, 0.0, 9.0)
    slow = q["agents"]["slow"]  # the first qualifying point (100 steps), not the best; 2 of 3 never
    assert slow["per_run"]["0"]["steps"] == 100 and slow["per_run"]["0"]["wall_s"] == 15.0
    assert (slow["n_reached"], slow["steps"], slow["wall_s"]) == (1, "never", "never")

    write_report(db, config, tmp_path / "s")
    md = (tmp_path / "s" / "report.md").read_text()
    assert "## Time to quality" in md and "pro rata" in md
    assert "| ppo | 2 of 3 | 300 | 40.0 | 300, 200, never |" in md
    assert "| bc | 2 of 3 | 0 | 9.0 | 0, 0, never |" in md
    assert "| slow | 1 of 3 | never | never | 100, never, never |" in md
    js = json.loads((tmp_path / "s" / "report.json").read_text())["time_to_quality"]
    assert js["agents"]["ppo"]["wall_s"] == 40.0 and js["agents"]["ppo"]["per_run"]["2000"]["steps"] == "never"
    assert js["agents"]["slow"]["steps"] == "never" and js["factor"] == 2.0
    text = headline_text(db, config)
    assert "time to quality (validation cost <= 2 x jump-lq" in text and "2 of 3" in text

    # jump-lq not a reference: n/a, said so in the report
    raw = config.raw | {"report": dict(config.raw["report"], references=["zero"])}
    na = collect(db, parse_config(raw))["time_to_quality"]
    assert na["status"] == "n/a" and na["agents"] == {} and na["reason"] == "jump-lq is not a reference of this sweep"
    (tmp_path / "na").mkdir()
    write_report(db, parse_config(raw), tmp_path / "na")
    assert "## Time to quality\n\nn/a: jump-lq is not a reference of this sweep." in (
        tmp_path / "na" / "report.md").read_text()


def test_time_to_quality_median_counts_never_as_infinite() -> None:
    curves = {1: {10: 5.0}, 2: {10: 50.0, 20: 1.0}, 3: {10: 99.0}, 4: {10: 99.0}}
    runs = {1: (10.0, 20), 2: (30.0, 20), 3: (1.0, 20), 4: (1.0, 20)}
    # seeds 1, 2 reach 2 x 3 = 6 at 10 and 20 steps; 3 and 4 never: half of an even count never -> never
    out = time_to_quality(curves, runs, reference_cost=3.0)
    assert (out["n_runs"], out["n_reached"], out["steps"], out["wall_s"]) == (4, 2, "never", "never")
    assert out["per_run"]["2"]["wall_s"] == 30.0 and out["per_run"]["1"]["wall_s"] == 5.0
    # without seed 4, the median of (10, 20, never) is 20 steps and of (5 s, 30 s, never) 30 s
    del runs[4]
    out = time_to_quality(curves, runs, reference_cost=3.0)
    assert (out["n_runs"], out["n_reached"], out["steps"], out["wall_s"]) == (3, 2, 20.0, 30.0)
    # a run with no training task record counts for nothing; no runs at all: n/a (None)
    assert time_to_quality(curves, {}, reference_cost=3.0)["steps"] is None
    # factor 20: seed 3's 99 > 60 still never, seed 2 now qualifies at its first point
    assert time_to_quality(curves, runs, 3.0, factor=20.0)["per_run"]["2"]["steps"] == 10


def test_changed_config_and_second_driver_refused(tmp_path: Path) -> None:
    config = _fake_config(tmp_path / "s")
    run_sweep(config, backend="serial", runner=fake_runner, quiet=True, max_tasks=2, report=False)
    raw = dict(config.raw)
    raw["train"] = dict(raw["train"], bc_epochs=7)
    with pytest.raises(ValueError, match="exists with a different spec"):
        run_sweep(parse_config(raw), backend="serial", runner=fake_runner, quiet=True)
    with SweepStore(tmp_path / "s" / "sweep.db"), pytest.raises(SweepLockedError, match="another sweep driver"):
        SweepStore(tmp_path / "s" / "sweep.db")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "precious.txt").write_text("x")
    with pytest.raises(FileExistsError, match="not a sweep folder"):
        run_sweep(config, out=tmp_path / "other", backend="serial", runner=fake_runner, quiet=True)


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_failed_training_blocks_its_evaluations(tmp_path: Path) -> None:
    config = _fake_config(tmp_path / "s")
    res = run_sweep(config, backend="serial", runner=failing_runner, quiet=True)
    assert res["status"] == "complete with failures"
    with SweepStore(tmp_path / "s" / "sweep.db", lock=False) as store:
        rows = {r["key"]: r for r in store.task_rows()}
    assert "boom" in rows["train/bc/seed1000"]["error"]
    assert rows["eval/bc/seed1000/default/b0"]["status"] == "failed"
    assert "dependency train/bc/seed1000 failed" in rows["eval/bc/seed1000/default/b0"]["error"]
    assert rows["eval/bc/seed0/default/b0"]["status"] == "done"
    again = run_sweep(config, backend="serial", runner=fake_runner, quiet=True, retry_failed=True)
    assert again["status"] == "complete" and "train/bc/seed1000" in again["done_now"]


def failing_runner(task: dict[str, Any]) -> dict[str, Any]:
    if task["key"] == "train/bc/seed1000":
        raise RuntimeError("boom")
    return fake_runner(task)


# ------------------------------------------------------------------------------------ through the CLI
def _cli_config(tmp_path: Path, raw: dict[str, Any], name: str = "sweep.yaml") -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(raw))
    return str(path)


def _cli_runner(monkeypatch: pytest.MonkeyPatch, runner: Any) -> None:
    """``mjs-ism sweep`` with a substitute task function (the CLI's driver call, not its arguments)."""
    import functools

    import benchmarks.sweep.cli as sweep_cli

    monkeypatch.setattr(sweep_cli, "run_sweep", functools.partial(run_sweep, runner=runner))


def _fake_cli_sweep(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, runner: Any = None) -> tuple[Path, str]:
    """The fake sweep's config written under ``tmp_path`` and ``mjs-ism sweep`` running ``runner``
    (default :func:`fake_runner`): its output folder and the config's path."""
    out = tmp_path / "s"
    _cli_runner(monkeypatch, fake_runner if runner is None else runner)
    return out, _cli_config(tmp_path, _fake_raw(out))


def test_restart_deletes_only_what_the_sweep_created(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mjs_ism.cli import main

    out, path = _fake_cli_sweep(tmp_path, monkeypatch)
    assert main(["sweep", path, "--backend", "serial", "--quiet"]) == 0
    runs = out / "runs"
    made = sorted(p.name for p in runs.iterdir())
    assert made == sorted(f"{a}-seed{s}" for a in ("ppo", "bc") for s in (0, 1000, 2000))
    # the user's own things beside the sweep's, and a stale file inside a folder of the sweep
    (runs / "my-run").mkdir()
    (runs / "my-run" / "model.zip").write_bytes(b"precious")
    (runs / "notes.txt").write_text("precious")
    (out / "notes.md").write_text("precious")
    (runs / "ppo-seed0" / "stale.txt").write_text("left by the earlier sweep")
    capsys.readouterr()
    assert main(["sweep", path, "--backend", "serial", "--quiet", "--restart"]) == 0
    printed = capsys.readouterr().err  # a warning: on stderr, said even with --quiet
    assert (runs / "my-run" / "model.zip").read_bytes() == b"precious"
    assert (runs / "notes.txt").read_text() == "precious" and (out / "notes.md").read_text() == "precious"
    assert not (runs / "ppo-seed0" / "stale.txt").exists()  # the sweep's folder was deleted, then remade
    assert (runs / "ppo-seed0" / "model.zip").read_bytes() == b"fake ppo"
    assert "kept 2 entries" in printed and "my-run" in printed and "notes.txt" in printed
    with SweepStore(out / "sweep.db", lock=False) as store:
        assert store.counts()["done"] == len(expand(_fake_config(out)))
        assert len(store.invocations()) == 1  # a new database: the first one was deleted


def test_force_overwrites_the_json_and_resumes_the_sweep(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--force`` is the CLI's "overwrite the --json file": on a sweep it resumes the folder, deleting
    nothing (starting over is ``--restart``, asked for apart)."""
    from mjs_ism.cli import build_parser, main

    out, path = _fake_cli_sweep(tmp_path, monkeypatch)
    summary = tmp_path / "summary.json"
    assert main(["sweep", path, "--backend", "serial", "--quiet", "--max-tasks", "2",
                 "--json", str(summary)]) == 0
    first = json.loads(summary.read_text())
    made = {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}
    capsys.readouterr()
    # without --force the existing --json file is refused before anything runs
    assert main(["sweep", path, "--backend", "serial", "--quiet", "--json", str(summary)]) == 2
    assert "--force" in capsys.readouterr().err and json.loads(summary.read_text()) == first
    assert main(["sweep", path, "--backend", "serial", "--quiet", "--json", str(summary), "--force"]) == 0
    second = json.loads(summary.read_text())
    assert second["status"] == "complete" and second["kept"] == []
    with SweepStore(out / "sweep.db", lock=False) as store:
        assert store.counts()["done"] == len(expand(_fake_config(out)))
        assert len(store.invocations()) == 2  # the same database, resumed
    # the run folders of the first invocation are untouched
    assert {n: t for n, t in ((p.name, p.stat().st_mtime_ns) for p in (out / "runs").iterdir())
            if n in made} == made
    assert len(second["done_now"]) == len(expand(_fake_config(out))) - 2
    capsys.readouterr()
    with pytest.raises(SystemExit):
        build_parser("sweep").parse_args(["sweep", "--help"])
    helps = " ".join(capsys.readouterr().out.split())
    assert "--force overwrite the --json file if it exists (the sweep's folder is resumed; --restart" in helps
    assert "--restart start the sweep over" in helps


def test_second_driver_gets_the_message_alone(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mjs_ism.cli import main

    out, path = _fake_cli_sweep(tmp_path, monkeypatch)
    assert main(["sweep", path, "--backend", "serial", "--quiet", "--max-tasks", "2"]) == 0
    capsys.readouterr()
    with SweepStore(out / "sweep.db"):  # another driver holds the lock
        for extra in ([], ["--restart"]):
            assert main(["sweep", path, "--backend", "serial", "--quiet", *extra]) == 2
            err = capsys.readouterr().err
            assert err.startswith("mjs-ism sweep: error: ") and "another sweep driver is running" in err
            assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    # --restart did not delete the database from under the running driver
    with SweepStore(out / "sweep.db", lock=False) as store:
        assert store.counts()["done"] == 2
    try:
        with SweepStore(out / "sweep.db"):
            with SweepStore(out / "sweep.db"):
                pass
    except SweepLockedError as exc:
        assert exc.path == out / "sweep.db" and exc.holder.startswith(f"pid {os.getpid()} on ")
    else:
        pytest.fail("the second lock was granted")


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_sweep_exits_1_when_tasks_failed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mjs_ism.cli import main

    out, path = _fake_cli_sweep(tmp_path, monkeypatch, failing_runner)
    js = tmp_path / "result.json"
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", path, "--backend", "serial", "--quiet", "--json", str(js)])
    assert exit_info.value.code == 1
    # train/bc/seed1000 and its evaluations: 2 scenarios x 2 evaluation seeds in batches of 1
    n_failed = 1 + 2 * 2
    total = len(expand(_fake_config(out)))
    assert f"{n_failed} of {total} tasks failed" in capsys.readouterr().err
    data = json.loads(js.read_text())
    assert len(data["failed"]) == n_failed and "train/bc/seed1000" in data["failed"]
    # a rerun that does not redo them still fails; --retry-failed with a working runner succeeds
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", path, "--backend", "serial", "--quiet"])
    assert exit_info.value.code == 1
    _cli_runner(monkeypatch, fake_runner)
    assert main(["sweep", path, "--backend", "serial", "--quiet", "--retry-failed"]) == 0


def test_unknown_hyperparameter_fails_dry_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stable_baselines3")
    from mjs_ism.cli import main

    out = tmp_path / "s"
    raw = _base_config(output=str(out))
    raw["train"]["agents"][0]["params"]["n_stepz"] = 64
    assert main(["sweep", _cli_config(tmp_path, raw), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "train.agents[0].params: unknown hyperparameter(s) ['n_stepz'] for ppo" in err
    assert not out.exists()
    # SAC's own keys pass for SAC and fail for PPO
    assert parse_config(_base_config(**{"train.agents.3.params": {"tau": 0.01, "learning_starts": 10}}))
    with pytest.raises(ValueError, match=r"train\.agents\[0\]\.params: unknown hyperparameter\(s\) \['tau'\]"):
        parse_config(_base_config(**{"train.agents.0.params": {"tau": 0.01}}))
    # sb3-contrib's TQC: its own keys pass, SAC's unknown ones are named with TQC's list
    from benchmarks.sweep.agent_rows import check_params

    check_params("tqc", {"top_quantiles_to_drop_per_net": 3, "tau": 0.01}, "row.params", None)
    with pytest.raises(ValueError, match=r"row\.params: unknown hyperparameter\(s\) \['n_stepz'\] for tqc \(TQC"):
        check_params("tqc", {"n_stepz": 3}, "row.params", None)
    # keys the sweep sets itself, and values the loader refuses, name the key too
    with pytest.raises(ValueError, match=r"train\.agents\[0\]\.params\.seed: set by the sweep"):
        parse_config(_base_config(**{"train.agents.0.params": {"seed": 3}}))
    with pytest.raises(ValueError, match=r"train\.agents\[0\]\.params\.n_timesteps: the budget"):
        parse_config(_base_config(**{"train.agents.0.params": {"n_timesteps": 3000}}))
    with pytest.raises(ValueError, match=r"train\.agents\[0\]\.params: learning_rate: expected a float"):
        parse_config(_base_config(**{"train.agents.0.params": {"learning_rate": "fast"}}))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        # the quick config's evaluation episodes: 100 steps x 10 ms = 1 s
        ({"evaluate.transient": 1.0}, r"evaluate\.transient: expected less than an evaluation episode, 100 steps "
         r"\(evaluate\.max_episode_steps\) x dt 0\.01 s = 1 s in scenario 'default', got 1 s"),
        ({"evaluate.transient": 12.0, "evaluate.max_episode_steps": None},
         r"evaluate\.transient: .* 1000 steps \(the env's time limit\) x dt 0\.01 s = 10 s"),
    ],
)
def test_transient_longer_than_the_episode_refused(
    changes: dict[str, Any], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mjs_ism.cli import main

    with pytest.raises(ValueError, match=message):
        parse_config(_base_config(**changes))
    path = _cli_config(tmp_path, _base_config(**changes))
    assert main(["sweep", path, "--dry-run"]) == 2
    assert "evaluate.transient: expected less than an evaluation episode" in capsys.readouterr().err
    assert parse_config(_base_config(**{"evaluate.transient": 0.99})).transient == 0.99


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"train.agents.0.timesteps": 512.0}, r"train\.agents\[0\]\.timesteps: expected an int, got 512\.0"),
        ({"evaluate.seeds": {"first": 1_000_000, "count": 2.0}}, r"evaluate\.seeds\.count: expected an int, got 2\.0"),
        ({"report.n_boot": True}, r"report\.n_boot: expected an int, got True"),
        ({"train.seeds": [0, 1000.0]}, r"train\.seeds\[1\]: expected an int, got 1000\.0"),
        ({"train.agents.0.n_envs": "2"}, r"train\.agents\[0\]\.n_envs: expected an int, got '2'"),
    ],
)
def test_integer_fields_refuse_floats_as_train_does(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(TypeError, match=message):
        parse_config(_base_config(**changes))


def test_seed_ranges_come_from_the_protocol() -> None:
    from mjs_env.protocol import TEST_SEED0, VALIDATION_SEED0

    cfg = parse_config(_base_config(**{"evaluate.seeds": {"count": 3}}))
    assert cfg.test_seeds == (TEST_SEED0, TEST_SEED0 + 1, TEST_SEED0 + 2)
    val = [t for t in expand(cfg) if t.spec.get("results_scenario") == "validation"]
    assert val and all(t.spec["seeds"][0] == VALIDATION_SEED0 for t in val)
    with pytest.raises(ValueError, match=rf"train\.seeds: expected seeds below {TEST_SEED0}"):
        parse_config(_base_config(**{"train.seeds": [TEST_SEED0]}))


def test_backend_errors_name_the_parameter() -> None:
    from benchmarks.sweep.backends import make_backend

    with pytest.raises(ValueError, match=r"^backend: expected one of \('local', 'ray', 'serial'\), got 'x'"):
        make_backend("x", fake_runner)
    with pytest.raises(ValueError, match=r"^workers: expected an int >= 1, got 0"):
        make_backend("local", fake_runner, 0)
    with pytest.raises(TypeError, match=r"^workers: expected an int >= 1, got 2\.0"):
        make_backend("local", fake_runner, 2.0)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------ scenario files
SCENARIO_FILE = """
name: y_h-10-file
description: the named scenario y_h-10, from a file
env: {y_h: 10.0}
"""


def _scenario_file_config(tmp_path: Path, out: Path, files: list[str]) -> dict[str, Any]:
    return {"name": "files", "output": str(out), "train": {"agents": []},
            "evaluate": {"baselines": ["zero", "printed-gains"], "scenarios": ["y_h-10"], "scenario_files": files,
                         "seeds": {"first": 1_000_000, "count": 2}, "batch_size": 2, "max_episode_steps": 30,
                         "transient": 0.1},
            "report": {"references": ["zero"], "n_boot": 20}}


def test_scenario_file_missing_is_refused_naming_the_key(tmp_path: Path) -> None:
    raw = _scenario_file_config(tmp_path, tmp_path / "s", ["nope.yaml"])
    path = tmp_path / "cfg" / "sweep.yaml"
    path.parent.mkdir()
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(FileNotFoundError, match=r"evaluate\.scenario_files\[0\]: no file .*cfg/nope\.yaml"):
        load_config(path)


def test_scenario_files_are_evaluated_like_named_scenarios(tmp_path: Path) -> None:
    import benchmarks.scenarios

    if not hasattr(benchmarks.scenarios, "load_scenario_file"):
        pytest.skip("benchmarks.scenarios.load_scenario_file is not there yet")
    cfg_dir = tmp_path / "cfg"
    (cfg_dir / "scen").mkdir(parents=True)
    (cfg_dir / "scen" / "y10.yaml").write_text(SCENARIO_FILE)
    path = cfg_dir / "sweep.yaml"
    out = tmp_path / "s"
    path.write_text(yaml.safe_dump(_scenario_file_config(tmp_path, out, ["scen/y10.yaml"])))
    config = load_config(path)  # the file's path is relative to the config file, not the working folder
    assert config.scenarios == ("y_h-10", "y_h-10-file")
    assert config.scenario_file("y_h-10-file") == str((cfg_dir / "scen" / "y10.yaml").resolve())
    res = run_sweep(config, backend="serial", quiet=True)
    assert res["status"] == "complete", res
    with sqlite3.connect(out / "sweep.db") as c:
        def costs(scenario: str) -> list[tuple[Any, ...]]:
            return c.execute("SELECT policy, eval_seed, value FROM results WHERE scenario = ? AND metric = 'cost' "
                             "ORDER BY policy, eval_seed", (scenario,)).fetchall()
        named, from_file = costs("y_h-10"), costs("y_h-10-file")
    assert len(named) == 4 and from_file == named  # the same env, the same seeds: the same episodes
    data = json.loads((out / "report.json").read_text())
    assert data["table"]["printed-gains|y_h-10-file"]["n_runs"] == 1
    # a name already taken is refused, naming the key
    (cfg_dir / "scen" / "dup.yaml").write_text(SCENARIO_FILE.replace("y_h-10-file", "default"))
    with pytest.raises(ValueError, match=r"evaluate\.scenario_files\[1\] .*name: 'default' is a built-in scenario's name"):
        parse_config(_scenario_file_config(tmp_path, out, ["scen/y10.yaml", "scen/dup.yaml"]), cfg_dir)
    # an edited file is a changed config: refused on the existing database
    (cfg_dir / "scen" / "y10.yaml").write_text(SCENARIO_FILE.replace("10.0", "11.0"))
    with pytest.raises(ValueError, match="exists with a different spec"):
        run_sweep(load_config(path), backend="serial", quiet=True)


# ------------------------------------------------------------------------------------ kill and resume
def _sleepy_config(tmp_path: Path, out: Path) -> dict[str, Any]:
    (tmp_path / "sleepy_policy.py").write_text(SLEEPY)
    return {"name": "kill-test", "output": str(out), "train": {"agents": []},
            "evaluate": {"baselines": ["slow=sleepy_policy:make"], "scenarios": ["default", "y_h-10", "y_h-50"],
                         "seeds": {"first": 1_000_000, "count": 4}, "batch_size": 1, "max_episode_steps": 25,
                         "transient": 0.1},
            "report": {"references": ["slow"], "n_boot": 50}}


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_killed_sweep_resumes_without_redoing_or_losing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "s"
    cfg = _sleepy_config(tmp_path, out)
    path = tmp_path / "kill.yaml"
    path.write_text(yaml.safe_dump(cfg))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "mjs_ism", "sweep", str(path), "--workers", "1", "--quiet"],
                            cwd=tmp_path, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    db = out / "sweep.db"
    try:
        deadline = time.time() + 45
        n_done = 0
        while time.time() < deadline and proc.poll() is None:
            time.sleep(0.2)
            if db.exists():
                try:
                    with sqlite3.connect(db, timeout=1) as c:
                        n_done = c.execute("SELECT COUNT(*) FROM tasks WHERE status = 'done'").fetchone()[0]
                except sqlite3.OperationalError:
                    continue
                if n_done >= 3:
                    break
        assert proc.poll() is None, f"the sweep ended before it could be killed: {proc.stderr.read()!r}"
        assert n_done >= 3, "the sweep did not make progress in time"
        proc.send_signal(signal.SIGKILL)  # the driver only, no chance to clean up
        proc.wait(timeout=10)
        # its orphaned worker notices and exits: the process group empties
        for _ in range(50):
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.2)
        else:
            pytest.fail("a worker outlived its killed driver")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    with sqlite3.connect(db) as c:
        before = {k: (s, a, f) for k, s, a, f in c.execute("SELECT key, status, attempts, finished_at FROM tasks")}
        n_rows_before = c.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    done_before = {k for k, v in before.items() if v[0] == "done"}
    running_before = {k for k, v in before.items() if v[0] == "running"}
    assert len(done_before) >= 3 and len(before) == 12
    assert n_rows_before > 0

    res = run_sweep(parse_config(cfg), backend="serial", quiet=True)
    assert res["status"] == "complete"
    assert set(res["recovered"]) == running_before
    assert set(res["done_now"]) == set(before) - done_before  # nothing finished was redone
    with sqlite3.connect(db) as c:
        after = {k: (s, a, f) for k, s, a, f in c.execute("SELECT key, status, attempts, finished_at FROM tasks")}
        n_metrics = c.execute("SELECT COUNT(DISTINCT metric) FROM results").fetchone()[0]
        n_rows = c.execute("SELECT COUNT(*) FROM results").fetchone()[0]
        per_task = c.execute("SELECT COUNT(DISTINCT task_key), COUNT(DISTINCT eval_seed) FROM results").fetchone()
    for k in done_before:
        assert after[k] == before[k]  # same attempt, same finish time: kept, not redone
    for k in running_before:
        assert after[k][0] == "done" and after[k][1] == 2
    assert all(v[0] == "done" for v in after.values())
    assert per_task == (12, 4) and n_rows == 12 * n_metrics  # one episode per task, every metric
    assert (out / "report.md").is_file()


# ------------------------------------------------------------------------------------ real end to end
@pytest.mark.slow  # a sweep with real training runs
def test_quick_sweep_end_to_end_real_training(tmp_path: Path, serial_sweep: Any) -> None:
    """A slice of configs/sweep-quick.yaml with real training (PPO from scratch, BC) and evaluation."""
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    import mjs_env
    from agents.load import load_policy
    from baselines.registry import make_baseline

    cfg = _base_config(output=str(tmp_path / "q"))
    cfg["train"]["agents"] = cfg["train"]["agents"][:2]  # ppo (512 steps), bc
    cfg["evaluate"]["baselines"] = ["ism", "zero"]
    cfg["evaluate"]["scenarios"] = ["default"]
    cfg["report"]["references"] = ["ism"]
    config, out, data = serial_sweep(cfg)
    for label in ("ppo", "bc"):
        for seed in config.train_seeds:
            run_dir = out / "runs" / f"{label}-seed{seed}"
            assert (run_dir / "model.zip").is_file() and (run_dir / "train.log").is_file()
            assert not (run_dir / "best_model.zip").exists()  # only the final model is kept
    assert data["table"]["ppo|default"]["n_runs"] == 2
    assert len(data["learning_curves"]["ppo"]["timesteps"]) >= 2  # eval_freq 256 over 512 steps

    # The stored costs are those of independent rollouts: the final PPO model and the ISM expert.
    mjs_env.register_envs()
    seed = config.test_seeds[0]

    def episode_cost(policy: Any) -> float:
        env = gym.make("MJS-ISM-v0", max_episode_steps=config.test_max_episode_steps)
        obs, _ = env.reset(seed=seed)
        state, start, total, done = None, np.ones(1, dtype=bool), 0.0, False
        while not done:
            a, state = policy.predict(obs[None], state=state, episode_start=start, deterministic=True)
            start = np.zeros(1, dtype=bool)
            obs, r, term, trunc, _ = env.step(np.asarray(a, dtype=np.float32).reshape(-1))
            total -= float(r)
            done = term or trunc
        return total

    con = sqlite3.connect(out / "sweep.db")

    def stored(policy: str, train_seed: Any) -> float:
        q = ("SELECT value FROM results WHERE policy = ? AND train_seed IS ? AND scenario = 'default' "
             "AND eval_seed = ? AND metric = 'cost'")
        return float(con.execute(q, (policy, train_seed, seed)).fetchone()[0])

    ppo = load_policy(out / "runs" / "ppo-seed0" / "model.zip")
    # float32 network: a batch of 2 and a single observation round differently (~1e-8 relative)
    assert stored("ppo", 0) == pytest.approx(episode_cost(ppo), rel=1e-6)
    env = gym.make("MJS-ISM-v0")
    ism = make_baseline("ism", env.unwrapped.config)
    assert stored("ism", None) == pytest.approx(episode_cost(ism), rel=1e-9)
    ism_mean = np.mean([float(v) for (v,) in con.execute(
        "SELECT value FROM results WHERE policy = 'ism' AND scenario = 'default' AND metric = 'cost'")])
    assert data["table"]["ism|default"]["cost"]["median"] == pytest.approx(ism_mean)


@pytest.mark.slow
def test_quick_config_full(tmp_path: Path) -> None:
    """The whole configs/sweep-quick.yaml through the CLI (a few minutes on a busy 2-core machine)."""
    from mjs_ism.cli import main

    assert main(["sweep", "--quick", "--out", str(tmp_path / "q"), "--quiet"]) == 0
    data = json.loads((tmp_path / "q" / "report.json").read_text())
    assert data["tasks"]["counts"] == {"done": len(expand(load_config(QUICK_CONFIG)))}


# ------------------------------------------------------------------------------------ Ray
@pytest.mark.slow  # starts a Ray cluster (its processes are not ours: tens of seconds)
def test_ray_backend_matches_local(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    cfg = {"name": "ray-test", "output": str(tmp_path / "ray"), "train": {"agents": []},
           "evaluate": {"baselines": ["zero", "printed-gains"], "scenarios": ["default", "y_h-10"],
                        "seeds": {"first": 1_000_000, "count": 2}, "batch_size": 1, "max_episode_steps": 20,
                        "transient": 0.1},
           "report": {"references": ["zero"], "n_boot": 20}}
    config = parse_config(cfg)
    res = run_sweep(config, backend="ray", workers=2, quiet=True)
    assert res["status"] == "complete" and res["counts"]["done"] == 8, res
    ref = run_sweep(config, out=tmp_path / "serial", backend="serial", quiet=True)
    assert ref["status"] == "complete", ref

    def rows(db: Path) -> list[tuple[Any, ...]]:
        with sqlite3.connect(db) as c:
            return c.execute("SELECT task_key, eval_seed, metric, value FROM results ORDER BY 1, 2, 3").fetchall()

    a, b = rows(tmp_path / "ray" / "sweep.db"), rows(tmp_path / "serial" / "sweep.db")
    assert [r[:3] for r in a] == [r[:3] for r in b]
    # same episodes; BLAS may round the last bits differently in another process
    va = np.array([np.nan if r[3] is None else r[3] for r in a], dtype=float)
    vb = np.array([np.nan if r[3] is None else r[3] for r in b], dtype=float)
    np.testing.assert_allclose(va, vb, rtol=1e-9, atol=1e-12)
    with SweepStore(tmp_path / "ray" / "sweep.db", lock=False) as store:
        assert store.invocations()[0]["backend"] == "ray"
    assert collect(tmp_path / "ray" / "sweep.db", config)["table"]["zero|default"]["n_runs"] == 1


def test_failed_sweep_writes_its_result_to_json_stdout(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mjs_ism.cli import main

    _, path = _fake_cli_sweep(tmp_path, monkeypatch, failing_runner)
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", path, "--backend", "serial", "--quiet", "--json", "-"])
    assert exit_info.value.code == 1
    captured = capsys.readouterr()
    assert "train/bc/seed1000" in json.loads(captured.out)["failed"]  # stdout: the JSON alone
    assert "tasks failed" in captured.err


def test_sweep_on_a_full_disk_exits_1_and_points_at_the_database(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, full_disk: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    """Writing the report fails (a full disk): exit 1 naming the file, the database kept, no .tmp."""
    from mjs_ism.cli import main

    out, path = _fake_cli_sweep(tmp_path, monkeypatch)
    full_disk("report.md")
    assert main(["sweep", path, "--backend", "serial", "--quiet", "--json", "-"]) == 1
    cap = capsys.readouterr()
    assert f"could not write {out / 'report.md'}" in cap.err and "--report-only" in cap.err
    assert json.loads(cap.out)["status"] == "complete"
    assert (out / "sweep.db").is_file() and list(tmp_path.rglob("*.tmp")) == []


def test_driver_lock_is_the_output_lock_with_the_sweeps_error(tmp_path: Path) -> None:
    from benchmarks.output_lock import OutputInUseError, OutputLock
    from benchmarks.sweep.store import DriverLock

    db = tmp_path / "s" / "sweep.db"
    lock = DriverLock(db)
    try:
        assert isinstance(lock, OutputLock) and lock.path == tmp_path / "s" / "sweep.db.lock"
        assert f"pid {os.getpid()}" in lock.path.read_text()
        with pytest.raises(SweepLockedError, match="another sweep driver") as info:
            DriverLock(db)
        assert not isinstance(info.value, OutputInUseError) and info.value.path == db
        OutputLock(tmp_path / "s").release()  # the folder's own lock is another file
    finally:
        lock.release()
    DriverLock(db).release()  # released: free again
