"""Paired comparisons: pairing, divergence handling, worker invariance, specs, output files.

The policies here are tiny stand-ins defined in this module and named as ``test_compare:make_...``
(pytest puts ``tests/`` on ``sys.path``), so the tests do not depend on the baselines or the agents.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from benchmarks.compare import compare, rollout
from benchmarks.metrics import MetricOptions
from benchmarks.policies import build_policy, parse_policy_spec
from benchmarks.report import fmt
from benchmarks.scenarios import SCENARIOS, get_scenario, resolve_scenarios
from mjs_env import paper_plant
from mjs_ism.cli import main as cli_main

STEPS = 120  # 1.2 s episodes keep every test fast


class Linear:
    """``u = -k e`` (physical), optionally NaN after some steps, optionally needing the mode."""

    def __init__(self, config: Any, k: float = 0.0, nan_after: int | None = None, const: float | None = None,
                 need_mode: bool = False) -> None:
        if need_mode and not config.observe_mode:
            raise ValueError("Linear: needs the mode in the observation")
        self.config, self.k, self.nan_after, self.const = config, k, nan_after, const
        self.sl = config.obs_slices()
        self.last_h_hat: np.ndarray | None = None

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        obs = np.atleast_2d(obs)
        n = obs.shape[0]
        count = np.zeros(n) if state is None else np.asarray(state)
        count = np.where(np.asarray(episode_start, dtype=bool), 0, count) + 1
        e = obs[:, self.sl["e"]] * self.config.obs_scale
        a = np.clip(-self.k * e / self.config.u_max, -1, 1).astype(np.float32)
        if self.const is not None:
            a[:] = self.const
        if self.nan_after is not None:
            a[count > self.nan_after] = np.nan
        self.last_h_hat = np.zeros((n, self.config.plant.n_h))  # "estimate" 0: RMS = RMS of h
        return a, count


def make_zero(config: Any) -> Linear:
    return Linear(config)


def make_gain(config: Any) -> Linear:
    return Linear(config, k=0.5)


def make_nan(config: Any) -> Linear:
    return Linear(config, nan_after=5)


def make_push(config: Any) -> Linear:
    return Linear(config, const=1.0)  # full input forever: diverges after ~3 s


def make_nudge(config: Any) -> Linear:
    return Linear(config, const=0.05)


def make_needs_mode(config: Any) -> Linear:
    return Linear(config, need_mode=True)


class Raising(Linear):
    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        if state is not None and np.max(state) >= 3:
            raise ZeroDivisionError("bug in the user's policy")
        return super().predict(obs, state, episode_start, deterministic)


def make_raising(config: Any) -> Linear:
    return Raising(config)


NOT_A_POLICY = 3


def specs(*names: str) -> list[Any]:
    return [parse_policy_spec(n) for n in names]


def run(names: tuple[str, ...], scenarios: tuple[str, ...] = ("default",), seeds: int = 3,
        steps: int = STEPS, **kw: Any) -> Any:
    return compare(specs(*names), [get_scenario(s) for s in scenarios], list(range(1_000_000, 1_000_000 + seeds)),
                   reference=parse_policy_spec(names[0]).label, max_steps=steps, progress=False,
                   workers=kw.pop("workers", 1), **kw)


def test_pairing_same_modes_and_disturbances_across_policies() -> None:
    comp = run(("zero=test_compare:make_zero", "gain=test_compare:make_gain"), seeds=3,
               keep_traces=range(1_000_000, 1_000_003), batch_size=2)
    for seed in comp.seeds:
        a, b = comp.traces[("zero", "default")][seed], comp.traces[("gain", "default")][seed]
        np.testing.assert_array_equal(a.mode, b.mode)
        np.testing.assert_array_equal(a.jumps, b.jumps)
        np.testing.assert_array_equal(a.h, b.h)
        assert not np.array_equal(a.y, b.y)  # different policies, different outputs
    t0, t1 = (comp.traces[("zero", "default")][s] for s in comp.seeds[:2])
    assert not np.array_equal(t0.h, t1.h) or not np.array_equal(t0.mode, t1.mode)
    zero = next(r for r in comp.results if r["policy"] == "zero")
    gain = next(r for r in comp.results if r["policy"] == "gain")
    assert zero["cost_ratio_vs_expert"] == 1.0 and zero["cost_diff_vs_expert_mean"] == 0.0
    costs = {p: [e["cost"] for e in comp.episodes if e["policy"] == p] for p in ("zero", "gain")}
    assert gain["cost_ratio_vs_expert"] == pytest.approx(np.mean(costs["gain"]) / np.mean(costs["zero"]))
    assert gain["cost_diff_vs_expert_mean"] == pytest.approx(np.mean(np.subtract(costs["gain"], costs["zero"])))
    # The observer stand-in estimates 0, so its RMS is the RMS of h itself.
    tr = comp.traces[("zero", "default")][comp.seeds[0]]
    ep = next(e for e in comp.episodes if e["policy"] == "zero" and e["seed"] == comp.seeds[0])
    assert ep["h_rms"] == pytest.approx(np.sqrt(np.mean(np.sum(tr.h[:-1] ** 2, axis=1))))


def test_batched_rollout_equals_single_episodes() -> None:
    sc = get_scenario("default")
    policy = build_policy(parse_policy_spec("test_compare:make_gain"), sc.policy_config())
    batch = rollout(policy, sc, [1_000_000, 1_000_001], STEPS)
    for i, seed in enumerate([1_000_000, 1_000_001]):
        (single,) = rollout(policy, sc, [seed], STEPS)
        np.testing.assert_array_equal(single.y, batch[i].y)
        np.testing.assert_array_equal(single.u, batch[i].u)


def test_nan_and_divergence_are_reported_and_the_run_goes_on() -> None:
    comp = run(("zero=test_compare:make_zero", "nan=test_compare:make_nan", "push=test_compare:make_push"),
               seeds=2, steps=400)
    by = {r["policy"]: r for r in comp.results}
    assert by["zero"]["diverged"] == 0 and by["zero"]["status"] == "ok"
    assert by["nan"]["diverged"] == 2 and by["nan"]["status"] == "diverged"
    assert by["push"]["diverged"] >= 1 and by["push"]["divergence_rate"] == by["push"]["diverged"] / 2
    ends = {(e["policy"], e["end"]) for e in comp.episodes}
    assert ("nan", "non-finite action") in ends and ("push", "diverged") in ends
    nan_ep = [e for e in comp.episodes if e["policy"] == "nan"]
    assert all(e["steps"] == 5 and e["cost"] >= 1000.0 for e in nan_ep)  # charged the penalty
    assert by["push"]["cost_ratio_vs_expert"] > 1.0


def test_a_raising_policy_is_reported_and_the_run_goes_on() -> None:
    comp = run(("zero=test_compare:make_zero", "bad=test_compare:make_raising"), seeds=2, steps=20)
    by = {r["policy"]: r for r in comp.results}
    assert by["bad"]["status"] == "error" and "ZeroDivisionError: bug in the user's policy" in by["bad"]["reason"]
    assert by["zero"]["status"] == "ok" and by["zero"]["episodes"] == 2


def test_paired_interval_matches_scipy() -> None:
    from scipy import stats

    comp = run(("zero=test_compare:make_zero", "gain=test_compare:make_nudge"), seeds=5, steps=150,
               options=MetricOptions(transient=0.5))
    assert not any(e["diverged"] for e in comp.episodes)
    gain = next(r for r in comp.results if r["policy"] == "gain")
    ep = {(e["policy"], e["seed"]): e for e in comp.episodes}
    for name in ("cost", "iae", "mean_abs_e_after_transient"):
        d = np.array([ep[("gain", s)][name] - ep[("zero", s)][name] for s in comp.seeds])
        lo, hi = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
        assert gain[f"{name}_diff_vs_expert_mean"] == pytest.approx(d.mean(), rel=1e-12)
        assert gain[f"{name}_diff_vs_expert_ci95"] == pytest.approx([lo, hi], rel=1e-9)


def test_scenarios_change_what_they_say() -> None:
    def first_infos(name: str, seeds: range, steps: int = 1000) -> list[list[dict[str, Any]]]:
        env = get_scenario(name).make_env(steps)
        out = []
        for seed in seeds:
            _, info = env.reset(seed=seed)
            infos = [info]
            for _ in range(steps):
                *_, info = env.step(np.zeros(1, dtype=np.float32))
                infos.append(info)
            out.append(infos)
        return out

    jumps = {n: np.mean([sum(i["jumps"] for i in ep) for ep in first_infos(n, range(4))])
             for n in ("default", "fast-switching")}
    # 10 s at the stationary switching rate (about 1.25 jumps/s, times 5): far apart.
    assert jumps["fast-switching"] > 3 * jumps["default"]
    d = np.array([i["d"] for ep in first_infos("large-disturbance", range(2), 300) for i in ep[1:]])
    assert 1.0 < np.max(np.abs(d)) <= 3.0
    assert first_infos("y_h-10", range(1), 1)[0][0]["y_h"][0] == 10.0
    assert first_infos("y_h-50", range(1), 1)[0][0]["y_h"][0] == 50.0
    x0 = [ep[0]["x_bar"][:4] for ep in first_infos("random-x0", range(2), 1)]
    assert not np.array_equal(x0[0], x0[1]) and np.all(np.abs(x0[0] - paper_plant().x0) <= 10.0)
    assert get_scenario("mode-hidden").policy_config().obs_dim == 7


def test_results_do_not_depend_on_workers() -> None:
    names = ("zero=test_compare:make_zero", "gain=test_compare:make_gain")
    one = run(names, seeds=4, batch_size=2, workers=1, steps=60)
    two = run(names, seeds=4, batch_size=2, workers=2, steps=60)
    assert json.dumps(one.episodes) == json.dumps(two.episodes)  # NaN-aware, exact floats
    assert json.dumps(one.results, default=str) == json.dumps(two.results, default=str)


def test_mode_hidden_marks_policies_not_applicable() -> None:
    comp = run(("zero=test_compare:make_zero", "needs=test_compare:make_needs_mode"),
               scenarios=("default", "mode-hidden"), seeds=2, steps=30)
    by = {(r["policy"], r["scenario"]): r for r in comp.results}
    assert by[("needs", "default")]["status"] == "ok"
    assert by[("needs", "mode-hidden")]["status"] == "n/a"
    assert "needs the mode" in by[("needs", "mode-hidden")]["reason"]
    assert by[("zero", "mode-hidden")]["episodes"] == 2


def test_perturbed_plant_scenario_keeps_the_nominal_model() -> None:
    sc = get_scenario("perturbed-plant")
    env = sc.make_env(10)
    nominal = paper_plant()
    np.testing.assert_array_equal(sc.policy_config().plant.A, nominal.A)
    rel = (env.unwrapped.plant.A - nominal.A) / np.where(nominal.A == 0, 1, nominal.A)  # type: ignore[attr-defined]
    assert 0 < np.max(np.abs(rel)) <= 0.05
    assert np.all(env.unwrapped.plant.A[nominal.A == 0] == 0)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(sc.env_plant().B, sc.env_plant().B)  # deterministic
    fast = get_scenario("fast-switching")
    np.testing.assert_array_equal(fast.policy_config().plant.Pi, nominal.Pi)


def test_scenario_names() -> None:
    assert [s.name for s in resolve_scenarios(["all"])] == list(SCENARIOS)
    assert [s.name for s in resolve_scenarios(None)] == ["default"]
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        resolve_scenarios(["nope"])


@pytest.mark.parametrize(("spec", "exc", "match"), [
    ("no-such-policy", ValueError, "unknown policy 'no-such-policy'"),
    ("no_such_module_xyz:make", ValueError, "cannot import module 'no_such_module_xyz'"),
    ("test_compare:missing_factory", ValueError, "has no attribute 'missing_factory'"),
    ("test_compare:NOT_A_POLICY", TypeError, "expected a callable"),
    ("a:b:c", ValueError, "expected module:callable"),
    ("missing/dir/model.zip", FileNotFoundError, "no such file"),
])
def test_bad_specs_give_clear_errors(spec: str, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match):
        parse_policy_spec(spec)


def test_policy_object_spec_and_label() -> None:
    spec = parse_policy_spec("mine=test_compare:make_gain")
    assert (spec.label, spec.kind, spec.target) == ("mine", "callable", "test_compare:make_gain")
    with pytest.raises(ValueError, match="distinct labels"):
        run(("test_compare:make_zero", "test_compare:make_zero"))


def test_cli_files_parse_and_agree_with_console(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, js = tmp_path / "cmp", tmp_path / "r.json"
    argv = ["compare", "zero=test_compare:make_zero", "gain=test_compare:make_gain", "--reference", "zero",
            "--seeds", "3", "--max-steps", "250", "--workers", "1", "--no-progress", "--out", str(out),
            "--json", str(js)]
    assert cli_main(argv) == 0
    console = capsys.readouterr().out
    data = json.loads(js.read_text())
    required = {"policy", "scenario", "episodes", "diverged", "return_mean", "iae_mean", "iae_ci95",
                "mean_abs_e_after_transient", "peak_abs_u", "cost_ratio_vs_expert"}
    assert {r["policy"] for r in data["results"]} == {"zero", "gain"}
    for r in data["results"]:
        assert required <= set(r)
    assert data["meta"]["seeds"]["list"] == [1_000_000, 1_000_001, 1_000_002]
    assert data["meta"]["versions"]["numpy"] == np.__version__
    with (out / "summary.csv").open() as f:
        rows = {r["policy"]: r for r in csv.DictReader(f)}
    with (out / "episodes.csv").open() as f:
        eps = list(csv.DictReader(f))
    assert len(eps) == 6
    for r in data["results"]:
        row = rows[r["policy"]]
        assert float(row["iae_mean"]) == pytest.approx(r["iae_mean"], rel=1e-12)
        assert float(row["cost_ratio_vs_expert"]) == pytest.approx(r["cost_ratio_vs_expert"], rel=1e-12)
        line = next(ln for ln in console.splitlines() if ln.startswith(r["policy"] + " "))
        assert fmt(float(row["cost_mean"])) in line and fmt(float(row["iae_mean"])) in line
        iae = np.mean([float(e["iae"]) for e in eps if e["policy"] == r["policy"]])
        assert iae == pytest.approx(r["iae_mean"], rel=1e-12)
    assert "elapsed:" in console
    saved = json.loads((out / "results.json").read_text())
    assert saved["results"] == data["results"]
    assert (out / "summary.md").read_text().count("| zero |") >= 1
    for name in ("trajectories-default.png", "boxplots-default.png"):
        assert (out / name).stat().st_size > 1000
    # The folder exists now: a second run refuses without --force, and writes with it.
    assert cli_main(argv[:-2]) == 2
    assert "exists" in capsys.readouterr().err
    assert cli_main([*argv[:-2], "--force", "--no-plots"]) == 0


def test_module_entry_point_help() -> None:
    res = subprocess.run([sys.executable, "-m", "benchmarks.compare", "--help"], capture_output=True,
                         text=True, timeout=60, check=False)
    assert res.returncode == 0 and "--scenario" in res.stdout and "--force" in res.stdout


def test_metric_options_reach_the_metrics() -> None:
    short = run(("zero=test_compare:make_zero",), seeds=1, steps=150, options=MetricOptions(transient=0.5))
    long = run(("zero=test_compare:make_zero",), seeds=1, steps=150, options=MetricOptions(transient=1.0))
    a, b = short.episodes[0], long.episodes[0]
    assert a["cost_transient"] < b["cost_transient"]
    assert a["cost"] == b["cost"]


def test_saved_agent_by_path(tmp_path: Path) -> None:
    """A stable-baselines3 model zip (untrained: only the loading path matters) is compared by path."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("agents.load")
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", gym.make("MJS-ISM-v0"), n_steps=64, batch_size=32, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8]})
    model.save(tmp_path / "tiny.zip")
    comp = run(("zero=test_compare:make_zero", f"tiny={tmp_path / 'tiny.zip'}"),
               scenarios=("default", "mode-hidden"), seeds=2, steps=40)
    by = {(r["policy"], r["scenario"]): r for r in comp.results}
    assert by[("tiny", "default")]["status"] == "ok" and by[("tiny", "default")]["episodes"] == 2
    assert by[("tiny", "mode-hidden")]["status"] == "n/a"  # trained with the mode: 9 inputs, env gives 7
    assert parse_policy_spec(str(tmp_path / "tiny.zip")).kind == "agent"


def test_default_policy_set_and_reference(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("baselines.registry")
    import benchmarks.policies as policies
    from benchmarks.compare import DEFAULT_BASELINES, _resolve_policies

    monkeypatch.setattr(policies, "_pretrained_dir", lambda: tmp_path)
    specs_, ref, notes = _resolve_policies([], "ism")
    assert [s.label for s in specs_] == list(DEFAULT_BASELINES) and ref == "ism"
    assert any("ppo-pretrained skipped" in n for n in notes)  # absent: said so, not silently
    (tmp_path / "ppo-pretrained.zip").write_bytes(b"")
    specs_, _, notes = _resolve_policies([], "ism")
    assert specs_[-1].label == "ppo-pretrained" and specs_[-1].kind == "agent"
    (tmp_path / "bc-pretrained.zip").write_bytes(b"")  # every other shipped agent follows it
    specs_, _, notes = _resolve_policies([], "ism")
    assert [s.label for s in specs_[-2:]] == ["ppo-pretrained", "bc-pretrained"]
    # A reference that is not listed is added in front.
    specs_, ref, _ = _resolve_policies(["test_compare:make_zero"], "g=test_compare:make_gain")
    assert [s.label for s in specs_] == ["g", "test_compare:make_zero"] and ref == "g"


def test_also_vs_ratio_agrees_with_episode_costs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, js = tmp_path / "cmp", tmp_path / "r.json"
    argv = ["compare", "zero=test_compare:make_zero", "gain=test_compare:make_gain", "--reference", "zero",
            "--also-vs", "gain", "--seeds", "3", "--max-steps", "150", "--workers", "1", "--no-progress",
            "--no-plots", "--out", str(out), "--json", str(js)]
    assert cli_main(argv) == 0
    console = capsys.readouterr().out
    data = json.loads(js.read_text())
    with (out / "episodes.csv").open() as f:
        eps = list(csv.DictReader(f))
    cost = {p: np.mean([float(e["cost"]) for e in eps if e["policy"] == p]) for p in ("zero", "gain")}
    by = {r["policy"]: r for r in data["results"]}
    assert by["zero"]["cost_ratio_vs"]["gain"] == pytest.approx(cost["zero"] / cost["gain"], rel=1e-12)
    assert by["gain"]["cost_ratio_vs"]["gain"] == pytest.approx(1.0, rel=1e-12)
    lo, hi = by["zero"]["cost_ratio_vs_ci95"]["gain"]
    assert lo <= by["zero"]["cost_ratio_vs"]["gain"] <= hi
    assert "cost/gain" in console
    with (out / "summary.csv").open() as f:
        rows = {r["policy"]: r for r in csv.DictReader(f)}
    assert float(rows["zero"]["cost_ratio_vs_gain"]) == pytest.approx(by["zero"]["cost_ratio_vs"]["gain"])
    bad = [*argv[:-4], "--out", str(tmp_path / "bad")]
    bad[bad.index("gain", 6)] = "jump-lq"
    assert cli_main(bad) == 2
    assert "--also-vs 'jump-lq': expected one of the compared policies" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def _assert_traces(a: Any, b: Any, exact: bool) -> None:
    for name in ("t", "e", "y", "y_h", "u", "mode", "jumps", "reward", "h", "h_hat"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
        elif exact:
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-9 * max(1.0, float(np.max(np.abs(y)))),
                                       err_msg=name)
    assert (a.diverged, a.penalty, a.reason) == (b.diverged, b.penalty, b.reason)


@pytest.mark.parametrize("scenario", ["default", "perturbed-plant", "random-x0"])
def test_vector_env_rollout_equals_single_env_rollout(scenario: str) -> None:
    # The batched env gives the comparison the same episodes: bitwise in its bitwise mode, to rounding
    # in its default mode, with early ends (non-finite action at step 5, divergence under full input)
    # in the same batch as episodes that run to the time limit.
    from benchmarks.compare import rollout_vector

    sc = get_scenario(scenario)
    seeds = [1_000_000, 1_000_001, 1_000_002]
    for spec in ("test_compare:make_gain", "test_compare:make_nan", "test_compare:make_push", "jump-lq", "ism"):
        policy = build_policy(parse_policy_spec(spec), sc.policy_config())
        single = rollout(policy, sc, seeds, 400)
        for bitwise in (True, False):
            batched = rollout_vector(policy, sc, seeds, 400, bitwise=bitwise)
            for a, b in zip(batched, single, strict=True):
                _assert_traces(a, b, exact=bitwise)
    assert any(t.reason == "diverged" for t in rollout(build_policy(parse_policy_spec("test_compare:make_push"),
                                                                    sc.policy_config()), sc, seeds, 400))


def test_compare_env_option_gives_the_same_table() -> None:
    names = ("zero=test_compare:make_zero", "gain=test_compare:make_gain", "nan=test_compare:make_nan")
    single = run(names, seeds=4, batch_size=2)
    bitwise = run(names, seeds=4, batch_size=2, env="vector-bitwise")
    assert single.results == bitwise.results and single.episodes == bitwise.episodes
    with pytest.raises(ValueError, match="env: expected one of"):
        run(names, env="gpu")
