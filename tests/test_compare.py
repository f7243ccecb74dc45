"""Paired comparisons: pairing, divergence handling, worker invariance, specs, output files.

The policies here are tiny stand-ins defined in this module and named as ``test_compare:make_...``
(pytest puts ``tests/`` on ``sys.path``), so the tests do not depend on the baselines or the agents.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from benchmarks.compare import compare, rollout
from benchmarks.compare.report import fmt
from benchmarks.metrics import MetricOptions
from benchmarks.policies import build_policy, parse_policy_spec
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
        # the policy's rows of every part of the table (a narrow terminal splits it in several)
        line = " ".join(ln for ln in console.splitlines() if ln.startswith(r["policy"] + " "))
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
    import importlib.util

    import benchmarks.policies as policies
    from benchmarks.compare import DEFAULT_BASELINES, resolve_policies

    if any(importlib.util.find_spec(m) is None for m in ("torch", "stable_baselines3")):
        pytest.skip("the default run lists the shipped agents only where the RL extra is installed")

    monkeypatch.setattr(policies, "pretrained_dir", lambda: tmp_path)
    specs_, ref, notes = resolve_policies([], "ism")
    assert [s.label for s in specs_] == list(DEFAULT_BASELINES) and ref == "ism"
    assert any("ppo-pretrained skipped" in n for n in notes)  # absent: said so, not silently
    (tmp_path / "ppo-pretrained.zip").write_bytes(b"")
    specs_, _, notes = resolve_policies([], "ism")
    assert specs_[-1].label == "ppo-pretrained" and specs_[-1].kind == "agent"
    (tmp_path / "bc-pretrained.zip").write_bytes(b"")  # every other shipped agent follows it
    specs_, _, notes = resolve_policies([], "ism")
    assert [s.label for s in specs_[-2:]] == ["ppo-pretrained", "bc-pretrained"]
    # A reference that is not listed is added in front.
    specs_, ref, _ = resolve_policies(["test_compare:make_zero"], "g=test_compare:make_gain")
    assert [s.label for s in specs_] == ["g", "test_compare:make_zero"] and ref == "g"
    # An agent made for one scenario (its card's task) joins the default set only where it is compared.
    (tmp_path / "dd-agent.zip").write_bytes(b"")
    (tmp_path / "dd-agent.json").write_text('{"task": "disturbance-dominant"}')
    assert policies.shipped_task("dd-agent") == "disturbance-dominant"
    assert policies.shipped_task("bc-pretrained") is None  # no card: a general agent
    from benchmarks.scenarios import get_scenario

    specs_, _, notes = resolve_policies([], "ism", [get_scenario("default")])
    assert "dd-agent" not in [s.label for s in specs_]
    assert any("dd-agent (an agent for scenario 'disturbance-dominant')" in n for n in notes)
    specs_, _, _ = resolve_policies([], "ism", [get_scenario("default"), get_scenario("disturbance-dominant")])
    assert "dd-agent" in [s.label for s in specs_]


def test_the_default_reference_is_ism_or_the_yardstick_where_every_scenario_hides_the_mode() -> None:
    from benchmarks.compare.cli import default_reference
    from benchmarks.scenarios import get_scenario

    hidden, shown = get_scenario("mode-hidden"), get_scenario("default")
    assert default_reference(None, [hidden]) == "jump-lqg-hidden"
    assert default_reference(None, [hidden, shown]) == "ism" and default_reference(None, []) == "ism"
    assert default_reference("jump-lq", [hidden]) == "jump-lq"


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


# ------------------------------------------------------------------ issue 10: the package's shape
def test_package_keeps_every_public_name_and_imports_no_cli() -> None:
    import ast

    import benchmarks.compare as pkg

    for name in ["DEFAULT_BASELINES", "ENV_BACKENDS", "Comparison", "PolicyError",
                 "CompareRequest", "add_cost_ratios", "aggregate", "compare", "rollout", "rollout_vector",
                 "run", "Task", "run_task"]:
        assert hasattr(pkg, name), name
    root = Path(__file__).resolve().parents[1]
    library = [*sorted((root / "benchmarks" / "compare").glob("*.py")),
               root / "benchmarks" / "simulate.py", root / "benchmarks" / "policies.py",
               root / "benchmarks" / "paper.py"]
    for path in library:
        if path.name == "__main__.py":
            continue
        tree = ast.parse(path.read_text())
        # ``python -m`` entry points may call the CLI: skip an ``if __name__ == "__main__":`` block.
        tree.body = [n for n in tree.body if not (isinstance(n, ast.If) and "__main__" in ast.unparse(n.test))]
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n == "mjs_ism" or n.startswith("mjs_ism.") for n in names), path
    # report renders records; it does not import the package's front (no compare <-> report cycle).
    report_src = (root / "benchmarks" / "compare" / "report.py").read_text()
    assert "from benchmarks.compare import" not in report_src and "benchmarks.compare.cli" not in report_src


def test_a_scenario_given_in_python_runs_as_given() -> None:
    from benchmarks.scenarios import Scenario

    mine = Scenario("brand-new", "y_h = 20, a scenario no registry knows", {"y_h": 20.0})
    comp = compare(specs("zero=test_compare:make_zero"), [mine], [1_000_000], "zero", max_steps=20,
                   progress=False, workers=1, keep_traces=[1_000_000])
    assert comp.results[0]["scenario"] == "brand-new" and comp.results[0]["status"] == "ok"
    assert comp.traces[("zero", "brand-new")][1_000_000].y_h[0, 0] == 20.0
    # Same name, other content: its own env and config, not the cached ones of the first.
    other = Scenario("brand-new", "y_h = 40", {"y_h": 40.0})
    comp2 = compare(specs("zero=test_compare:make_zero"), [other], [1_000_000], "zero", max_steps=20,
                    progress=False, workers=1, keep_traces=[1_000_000])
    assert comp2.traces[("zero", "brand-new")][1_000_000].y_h[0, 0] == 40.0
    with pytest.raises(ValueError, match="distinct names"):
        compare(specs("zero=test_compare:make_zero"), [mine, other], [1_000_000], "zero", progress=False)
    with pytest.raises(ValueError, match="seeds: expected ints >= 0"):
        compare(specs("zero=test_compare:make_zero"), [mine], [-1], "zero", progress=False)


def test_designs_are_shared_per_plant_content() -> None:
    from benchmarks.compare.tasks import policy_config

    default, large = policy_config(get_scenario("default")), policy_config(get_scenario("large-disturbance"))
    assert default.plant is large.plant  # one plant object: the baselines' per-plant design cache hits
    assert policy_config(get_scenario("y_h-10")).plant is not default.plant  # another y_h, another plant


# ------------------------------------------------------------------ issue 11: through the CLI
def _cmp(tmp_path: Path, *extra: str, out: str = "cmp") -> list[str]:
    return ["compare", *extra, "--seeds", "2", "--max-steps", "30", "--workers", "1", "--no-progress",
            "--no-plots", "--transient", "0.1", "--out", str(tmp_path / out)]


def test_module_callable_from_the_current_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    pkg = tmp_path / "work" / "cwdpkg_for_compare"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "policies.py").write_text(
        "import numpy as np\n"
        "class Zero:\n"
        "    def predict(self, obs, state=None, episode_start=None, deterministic=True):\n"
        "        return np.zeros((np.atleast_2d(obs).shape[0], 1), dtype=np.float32), state\n"
        "def make(config):\n"
        "    return Zero()\n")
    monkeypatch.chdir(tmp_path / "work")
    # As the mjs-ism console script starts: neither '' nor the current folder on sys.path.
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path / "work"))])
    monkeypatch.delitem(sys.modules, "cwdpkg_for_compare", raising=False)
    assert cli_main(_cmp(tmp_path, "mine=cwdpkg_for_compare.policies:make", "--reference", "mine")) == 0
    assert "mine" in capsys.readouterr().out


def test_training_seeds_are_refused_for_agents_unless_asked(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    argv = _cmp(tmp_path, "zero=test_compare:make_zero", "--reference", "zero", "--seed0", "0")
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert "training range" in err and "--allow-training-seeds" in err and "zero" in err
    assert not (tmp_path / "cmp").exists()
    if "ppo-pretrained" in __import__("benchmarks.policies").policies.shipped_agents():
        assert cli_main(_cmp(tmp_path, "ppo-pretrained", "--reference", "ppo-pretrained", "--seed0", "0")) == 2
        assert "'ppo-pretrained'" in capsys.readouterr().err
    assert cli_main([*argv, "--allow-training-seeds"]) == 0
    assert "warning" in capsys.readouterr().err
    # Model-based baselines were trained on nothing: they may run on any seeds.
    assert cli_main(_cmp(tmp_path, "jump-lq", "--reference", "jump-lq", "--seed0", "0", out="b")) == 0
    # Validation seeds: allowed, with a warning.
    assert cli_main(_cmp(tmp_path, "zero=test_compare:make_zero", "--reference", "zero", "--seed0",
                         "2000000", out="v")) == 0
    assert "validation range" in capsys.readouterr().err


def test_negative_seed0_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(_cmp(tmp_path, "zero=test_compare:make_zero", "--reference", "zero", "--seed0", "-5")) == 2
    err = capsys.readouterr().err
    assert "--seed0: expected an int >= 0" in err and "Traceback" not in err


def test_force_removes_the_previous_runs_files_only(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    argv = ["compare", "zero=test_compare:make_zero", "--reference", "zero", "--seeds", "2", "--max-steps",
            "30", "--transient", "0.1", "--workers", "1", "--no-progress", "--out", str(out)]
    assert cli_main(argv) == 0
    assert (out / "trajectories-default.png").exists() and (out / "boxplots-default.png").exists()
    (out / "notes.txt").write_text("mine")
    (out / "trajectories-mine.png").write_bytes(b"mine")  # looks like a figure; no run of ours wrote it
    assert cli_main([*argv, "--force", "--no-plots"]) == 0
    assert not (out / "trajectories-default.png").exists() and not (out / "boxplots-default.png").exists()
    assert (out / "notes.txt").read_text() == "mine" and (out / "trajectories-mine.png").read_bytes() == b"mine"
    assert (out / "results.json").exists() and (out / "summary.csv").exists()


def test_out_and_json_are_checked_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "afile").write_text("x")
    argv = ["compare", "zero=test_compare:make_zero", "--reference", "zero", "--seeds", "2", "--max-steps",
            "30", "--workers", "1", "--no-progress"]
    assert cli_main([*argv, "--out", str(tmp_path / "afile" / "sub")]) == 2
    cap = capsys.readouterr()
    assert "--out: cannot create" in cap.err and "comparing" not in cap.out
    js = tmp_path / "r.json"
    js.write_text("{}")
    assert cli_main([*argv, "--out", str(tmp_path / "new"), "--json", str(js)]) == 2
    cap = capsys.readouterr()
    assert "--json" in cap.err and "exists" in cap.err and "comparing" not in cap.out
    assert not (tmp_path / "new").exists() and js.read_text() == "{}"


def test_a_policy_that_cannot_be_loaded_fails_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "garbage.zip").write_bytes(b"this is not a zip file")
    (tmp_path / "empty").mkdir()
    argv = _cmp(tmp_path, "zero=test_compare:make_zero", f"garbage={tmp_path / 'garbage.zip'}",
                f"empty={tmp_path / 'empty'}", "--reference", "zero", "--json", str(tmp_path / "r.json"))
    assert cli_main(argv) == 1
    cap = capsys.readouterr()
    assert "error: policy 'garbage'" in cap.err and "error: policy 'empty'" in cap.err
    assert any(line.startswith("zero ") for line in cap.out.splitlines())  # the others still print
    data = json.loads((tmp_path / "r.json").read_text())
    by = {r["policy"]: r for r in data["results"]}
    assert by["garbage"]["status"] == "error" and by["empty"]["status"] == "error"
    assert by["zero"]["status"] == "ok"


def test_episodes_shorter_than_the_transient_warn(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["compare", "zero=test_compare:make_zero", "--reference", "zero", "--seeds", "1", "--max-steps",
            "50", "--workers", "1", "--no-progress", "--no-plots", "--out", str(tmp_path / "c")]
    assert cli_main(argv) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "0.5 s" in err and "T_tr = 2 s" in err and "nan" in err


def test_env_kwargs_use_trains_syntax(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    js = tmp_path / "r.json"
    argv = _cmp(tmp_path, "zero=test_compare:make_zero", "needs=test_compare:make_needs_mode", "--reference",
                "zero", "--json", str(js), "--env-kwargs", "observe_mode=False", "x0_range=2")
    assert cli_main(argv) == 0
    data = json.loads(js.read_text())
    by = {r["policy"]: r for r in data["results"]}
    assert by["needs"]["status"] == "n/a" and by["zero"]["status"] == "ok"  # the mode is hidden
    assert data["meta"]["scenarios"][0]["env_kwargs"] == {"observe_mode": False, "x0_range": 2}
    # A keyword the scenario sets itself is refused, not silently overridden.
    assert cli_main([*_cmp(tmp_path, "zero=test_compare:make_zero", "--reference", "zero", "--scenario",
                           "y_h-10", out="c2"), "--env-kwargs", "y_h=20"]) == 2
    assert "scenario 'y_h-10' sets them itself" in capsys.readouterr().err
    assert cli_main([*_cmp(tmp_path, "zero=test_compare:make_zero", "--reference", "zero", out="c3"),
                     "--env-kwargs", "no-equals-sign"]) == 2
    assert "expected key=value" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["no", "'False'", "0", "1"])
def test_env_kwargs_bools_are_strict(value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main([*_cmp(tmp_path, "zero=test_compare:make_zero", "--reference", "zero"),
                     "--env-kwargs", f"observe_mode={value}"]) == 2
    err = capsys.readouterr().err
    assert "--env-kwargs observe_mode: expected a bool" in err and "comparing" not in err
    assert not (tmp_path / "cmp").exists()


SLOW_S = 0.05


class Slow(Linear):
    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        import time

        time.sleep(SLOW_S)
        return super().predict(obs, state, episode_start, deterministic)


def make_slow(config: Any) -> Linear:
    return Slow(config)


def _children(pid: int) -> set[int]:
    kids: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids |= {int(x) for x in (task / "children").read_text().split()}
        except OSError:
            pass
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_sigterm_leaves_no_worker_behind(tmp_path: Path) -> None:
    import os
    import signal
    import time

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), str(root / "tests")])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "mjs_ism", "compare", "slow=test_compare:make_slow", "--reference", "slow",
         "--seeds", "4", "--batch-size", "1", "--workers", "2", "--no-progress", "--no-plots",
         "--out", str(tmp_path / "c")], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    kids: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(kids) < 2:
            time.sleep(0.2)
            kids = {k for k in _children(proc.pid) if _alive(k)}
        assert len(kids) >= 2, "the workers never started"
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=30)
        assert code != 0
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(k) for k in kids):
            time.sleep(0.1)
        assert not any(_alive(k) for k in kids), "worker processes outlived compare"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for k in kids:  # a failing run must not leave them behind either
            if _alive(k):
                os.kill(k, signal.SIGKILL)


# ------------------------------------------------------------------ issue 12: what compare shows
SEEN_EPISODES: list[tuple[int, list[int]]] = []


class Seeded(Linear):
    """A stand-in for the hindsight reference: told each episode's seed and an env factory first."""

    needs_episode_seed = True

    def begin_episode(self, make_env: Any, seed: int) -> None:
        env = make_env()
        env.reset(seed=seed)
        modes, done = [], False
        while not done:  # the zero action's episode: this policy plays zeros, so it is the future
            _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
            modes.append(int(info["mode"]))
            done = terminated or truncated
        SEEN_EPISODES.append((seed, modes))


def make_seeded(config: Any) -> Linear:
    return Seeded(config)


@pytest.mark.parametrize("env", ["single", "vector"])
def test_a_policy_that_needs_the_seed_runs_one_episode_at_a_time(env: str) -> None:
    SEEN_EPISODES.clear()
    comp = run(("zero=test_compare:make_zero", "seeded=test_compare:make_seeded"), seeds=3, steps=60,
               batch_size=3, env=env, keep_traces=range(1_000_000, 1_000_003))
    assert [s for s, _ in SEEN_EPISODES] == comp.seeds  # begin_episode before each episode, in order
    for seed, modes in SEEN_EPISODES:
        tr = comp.traces[("seeded", "default")][seed]
        assert modes == tr.mode[1:].tolist()  # the factory's env is the scenario's, same time limit
    by = {r["policy"]: r for r in comp.results}
    # Both play zeros on the same seeds (zero on the batched env with --env vector: equal to rounding).
    assert by["seeded"]["cost_mean"] == pytest.approx(by["zero"]["cost_mean"], rel=1e-9 if env == "vector" else 0)


def test_every_metric_is_aggregated_and_the_cost_split_is_shown(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    from benchmarks.metrics import METRICS

    js = tmp_path / "r.json"
    argv = ["compare", "zero=test_compare:make_zero", "gain=test_compare:make_nudge", "--reference", "zero",
            "--seeds", "2", "--max-steps", "300", "--workers", "1", "--no-progress", "--no-plots",
            "--out", str(tmp_path / "c"), "--json", str(js)]
    assert cli_main(argv) == 0
    console = capsys.readouterr().out
    data = json.loads(js.read_text())
    for r in data["results"]:
        for name in METRICS:
            assert {f"{name}_mean", f"{name}_std", f"{name}_ci95", f"{name}_n"} <= set(r), name
    assert "h RMS t>=2s" in console  # the observer's error after the transient, its window named
    with (tmp_path / "c" / "summary.csv").open() as f:
        header = next(csv.reader(f))
    assert "h_rms_after_transient_mean" in header and "cost_transient_mean" in header
    if "cost_after_jumps" not in METRICS or "cost_rest" not in METRICS:
        pytest.skip("benchmarks.metrics has no cost_after_jumps / cost_rest yet")
    assert "cost jumps" in console and "cost rest" in console
    assert {"cost_after_jumps_mean", "cost_rest_mean"} <= set(header)
    for r in data["results"]:
        assert {"cost_after_jumps_mean", "cost_rest_mean", "cost_after_jumps_diff_vs_expert_mean"} <= set(r)
        # The three windows split the cost (the transient, after jumps, the rest).
        assert r["cost_transient_mean"] + r["cost_after_jumps_mean"] + r["cost_rest_mean"] == pytest.approx(
            r["cost_mean"], rel=1e-9)


def test_jump_window_reaches_the_metrics(tmp_path: Path) -> None:
    import dataclasses

    if "jump_window" not in {f.name for f in dataclasses.fields(MetricOptions)}:
        pytest.skip("benchmarks.metrics.MetricOptions has no jump_window yet")
    results = {}
    for w in ("0.1", "1.0"):
        js = tmp_path / f"r{w}.json"
        argv = ["compare", "zero=test_compare:make_zero", "--reference", "zero", "--seeds", "2",
                "--max-steps", "600", "--workers", "1", "--no-progress", "--no-plots", "--jump-window", w,
                "--out", str(tmp_path / f"c{w}"), "--json", str(js)]
        assert cli_main(argv) == 0
        data = json.loads(js.read_text())
        assert data["meta"]["options"]["jump_window"] == float(w)
        results[w] = data["results"][0]
    assert results["0.1"]["cost_mean"] == results["1.0"]["cost_mean"]
    assert results["0.1"]["cost_after_jumps_mean"] <= results["1.0"]["cost_after_jumps_mean"]


@pytest.mark.slow  # a compare run through the CLI on a scenario file
def test_scenario_file_runs_through_the_cli(tmp_path: Path) -> None:
    import benchmarks.scenarios as scenarios

    if not hasattr(scenarios, "load_scenario_file"):
        pytest.skip("benchmarks.scenarios has no load_scenario_file yet")
    f = tmp_path / "mine.yaml"
    f.write_text("name: my-y_h-20\ndescription: reference 20\nenv:\n  y_h: 20.0\n")
    js = tmp_path / "r.json"
    argv = ["compare", "zero=test_compare:make_zero", "jump-lq", "--reference", "zero", "--seeds", "2",
            "--max-steps", "60", "--workers", "1", "--no-progress", "--out", str(tmp_path / "c"),
            "--scenario-file", str(f), "--scenario", "default", "--json", str(js)]
    assert cli_main(argv) == 0
    data = json.loads(js.read_text())
    assert {r["scenario"] for r in data["results"]} == {"default", "my-y_h-20"}
    assert all(r["status"] == "ok" for r in data["results"])
    assert (tmp_path / "c" / "boxplots-my-y_h-20.png").exists()
    assert cli_main([*argv[:-2], "--force", "--scenario-file", str(f)]) == 2  # the same name twice


def test_hindsight_row_prints_with_the_ratios(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import importlib.util

    if importlib.util.find_spec("benchmarks.hindsight") is None:
        pytest.skip("benchmarks.hindsight is not there yet")
    js = tmp_path / "r.json"
    assert cli_main(["compare", "hindsight", "jump-lq", "--seeds", "2", "--max-steps", "200", "--workers",
                     "1", "--no-progress", "--no-plots", "--out", str(tmp_path / "c"), "--json", str(js)]) == 0
    console = capsys.readouterr().out
    by = {r["policy"]: r for r in json.loads(js.read_text())["results"]}
    assert by["hindsight"]["kind"] == "hindsight" and by["hindsight"]["status"] == "ok"
    assert by["hindsight"]["cost_ratio_vs_expert"] is not None and by["hindsight"]["cost_ratio_vs"]["jump-lq"]
    assert any(line.startswith("hindsight ") for line in console.splitlines()) and "cost/jump-lq" in console


def test_designs_follow_the_scenarios_own_plant() -> None:
    import dataclasses

    from benchmarks.compare.tasks import policy_config
    from benchmarks.scenarios import Scenario

    if "plant" not in {f.name for f in dataclasses.fields(Scenario)}:
        pytest.skip("benchmarks.scenarios.Scenario has no plant field yet")
    nominal = paper_plant()
    faster = nominal.replace(A=nominal.A * 1.01)
    a = Scenario("plant-a", "A x 1.01", plant=faster)
    b = Scenario("plant-b", "the same plant, another object", plant=nominal.replace(A=nominal.A * 1.01))
    import baselines.riccati
    from baselines.registry import design_cache_clear, make_baseline

    design_cache_clear()
    calls = []
    real = baselines.riccati.jump_lq_tracking
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(baselines.riccati, "jump_lq_tracking", lambda *a, **k: calls.append(1) or real(*a, **k))
        for sc in (a, b, a):
            make_baseline("jump-lq", policy_config(sc))
        assert len(calls) == 1  # equal plant content, two plant objects: one design for both
        make_baseline("jump-lq", policy_config(get_scenario("default")))
        assert len(calls) == 2  # another plant: its own design
    np.testing.assert_array_equal(policy_config(a).plant.A, faster.A)
    assert a.plant_key() == b.plant_key() != get_scenario("default").plant_key()
    comp = compare(specs("jump-lq"), [a, get_scenario("default")], [1_000_000], "jump-lq", max_steps=50,
                   progress=False, workers=1)
    assert all(r["status"] == "ok" for r in comp.results)


def test_a_baseline_name_wins_over_a_folder_of_that_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("baselines.registry")
    (tmp_path / "jump-lq").mkdir()
    monkeypatch.chdir(tmp_path)
    assert parse_policy_spec("jump-lq").kind == "baseline"
    assert parse_policy_spec("./jump-lq").kind == "agent"  # a path, spelled as one


def test_default_run_skips_agents_without_the_rl_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    import benchmarks.policies as policies

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "stable_baselines3" else real(name, *a))
    ok, why = policies.pretrained_available("ppo-pretrained")
    if "ppo-pretrained" in policies.shipped_agents():
        assert not ok and "stable_baselines3 not installed" in why


def test_json_layout_is_todays(tmp_path: Path) -> None:
    """The keys of a result entry, in order: the public contract, written by PolicyResult.to_dict alone."""
    from benchmarks.metrics import METRICS

    comp = run(("zero=test_compare:make_zero", "needs=test_compare:make_needs_mode"),
               scenarios=("default", "mode-hidden"), seeds=2, steps=30)
    by = {(r["policy"], r["scenario"]): r for r in comp.results}
    paired = [m for m in ("cost", "cost_transient", "cost_steady", "cost_after_jumps", "cost_rest", "iae",
                          "ise", "itae", "mean_abs_e_after_transient", "max_abs_e_after_transient",
                          "recovery_time", "peak_abs_u", "control_energy", "tv_u", "time_at_limit",
                          "frac_y_within_y_h") if m in METRICS]
    head = ["policy", "scenario", "kind", "spec", "status", "reason"]
    ran = [*head, "episodes", "diverged", "divergence_rate", "diverged_seeds",
           *[f"{m}_{s}" for m in METRICS for s in ("mean", "std", "ci95", "n")],
           "mean_abs_e_after_transient", "peak_abs_u", "cost_ratio_vs_expert", "cost_ratio_vs_expert_ci95"]
    # Keys added later come last, so every older key keeps its place (the gap split's only with gap=True).
    added = ["saturated", "saturated_time_s", "saturated_fraction", "warning"]
    assert list(by[("zero", "default")]) == [
        *ran, *[f"{m}_diff_vs_expert_{s}" for m in paired for s in ("mean", "ci95")], "paired_vs_expert", *added]
    assert list(by[("zero", "default")]["paired_vs_expert"]) == paired
    assert list(by[("needs", "mode-hidden")]) == [
        *head, "episodes", "diverged", "return_mean", "iae_mean", "iae_ci95", "mean_abs_e_after_transient",
        "peak_abs_u", "cost_ratio_vs_expert", *added]
    # The reference n/a in a scenario: no paired keys, a note instead.
    comp = run(("needs=test_compare:make_needs_mode", "zero=test_compare:make_zero"),
               scenarios=("mode-hidden",), seeds=2, steps=30)
    zero = next(r for r in comp.results if r["policy"] == "zero")
    assert list(zero) == [*ran, "reference_note", *added] and zero["cost_ratio_vs_expert"] is None
    assert list(comp.episodes[0])[:4] == ["policy", "scenario", "seed", "end"]


def test_remove_previous_outputs_needs_a_compare_results_json(tmp_path: Path) -> None:
    from benchmarks.compare.report import remove_previous_outputs

    (tmp_path / "summary.md").write_text("the user's own notes")
    (tmp_path / "boxplots-default.png").write_bytes(b"x")
    assert remove_previous_outputs(tmp_path) == []  # no results.json of ours: nothing is ours to remove
    (tmp_path / "results.json").write_text('{"something": "else"}')
    assert remove_previous_outputs(tmp_path) == []
    assert (tmp_path / "summary.md").exists() and (tmp_path / "boxplots-default.png").exists()


@pytest.mark.slow  # a default compare run on the mode-hidden scenario
def test_mode_hidden_default_run_has_a_model_based_yardstick(tmp_path: Path) -> None:
    """``mjs-ism compare --scenario mode-hidden`` with no policy named runs the experts that estimate the
    mode; on the paper plant the output equation identifies it, so they cost what the mode-observing
    experts cost on the same seeds of ``default`` (same episodes: the mode is not part of the episode)."""
    js = tmp_path / "r.json"
    argv = ["compare", "--scenario", "mode-hidden", "--scenario", "default", "--seeds", "2", "--max-steps", "300",
            "--workers", "1", "--no-progress", "--no-plots", "--out", str(tmp_path / "cmp"), "--json", str(js)]
    assert cli_main(argv) == 0
    data = json.loads(js.read_text())
    rows = {(r["policy"], r["scenario"]): r for r in data["results"]}
    for hidden, observed in (("jump-lq-hidden", "jump-lq"), ("ism-lq-hidden", "ism-lq")):
        assert rows[(hidden, "mode-hidden")]["cost_mean"] == pytest.approx(
            rows[(observed, "default")]["cost_mean"], rel=1e-9)
    assert rows[("jump-lq", "mode-hidden")]["status"] != "ok"  # needs the mode: not applicable there


@pytest.mark.parametrize("columns", [80, 60])
def test_console_fits_the_terminal_and_the_files_keep_the_full_width(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        columns: int) -> None:
    """COLUMNS=80: the default table (234 columns in one piece) is split, each part repeating the policy."""
    monkeypatch.setenv("COLUMNS", str(columns))
    monkeypatch.chdir(tmp_path)  # a short --out: a path is one word, never broken
    argv = [*_cmp(tmp_path, "zero=test_compare:make_zero", "gain=test_compare:make_gain", "--reference", "zero",
                  "--also-vs", "gain"), "--out", "cmp"]
    assert cli_main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert max(len(ln) for ln in lines) <= columns, [ln for ln in lines if len(ln) > columns]
    headers = [ln for ln in lines if ln.startswith("policy ")]
    assert len(headers) >= 4  # several parts, each headed by the policy column
    # the columns of both tables are all there
    text = "\n".join(lines)
    for header in ("cost/ref", "cost/gain", "dcost vs ref", "IAE", "max|e|>Ttr", "peak|u|", "h RMS t>=0.1s"):
        assert header in text
    # the files keep one row per policy with every column
    md = (tmp_path / "cmp" / "summary.md").read_text()
    row = next(ln for ln in md.splitlines() if ln.startswith("| zero |"))
    assert len(row) > 120 and "| policy | status | div | cost | cost/ref | cost/gain |" in md
    # unlimited width (a file or a pipe): one line per row, as before
    monkeypatch.delenv("COLUMNS")
    assert cli_main([*argv, "--force"]) == 0
    full = capsys.readouterr().out.splitlines()
    assert max(len(ln) for ln in full) > 120
    assert sum(ln.startswith("zero ") for ln in full) == 2  # first table and second table


def test_a_run_folder_says_which_of_its_models_is_scored(tmp_path: Path) -> None:
    # issue 20: a run folder is scored by best_model.zip when it has one; the note (printed by compare and
    # kept in results.json's notes) says so, and how to score the final model instead.
    from benchmarks.compare.cli import resolve_policies
    from benchmarks.policies import scored_model_note

    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes(b"")
    only_final = parse_policy_spec(f"r={run}")
    assert scored_model_note(only_final) == ("note: policy 'r' is a run folder, scored by model.zip (its final "
                                             "model; the run kept no best_model.zip)")
    (run / "best_model.zip").write_bytes(b"")
    note = scored_model_note(parse_policy_spec(f"r={run}"))
    assert note is not None and "scored by best_model.zip (its best model on the validation" in note
    assert f"name {run / 'model.zip'} to score that" in note
    # A zip, a baseline: nothing to say.
    assert scored_model_note(parse_policy_spec(str(run / "model.zip"))) is None
    assert scored_model_note(parse_policy_spec("jump-lq")) is None
    _, _, notes = resolve_policies([f"r={run}", "jump-lq"], "jump-lq")
    assert notes == [note]


def test_two_runs_cannot_write_into_one_out_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A run holds --out's lock while it works: a second one into the same folder, --force or not, is
    refused before any work (exit 2, the holder named); a run that fails before writing leaves no folder."""
    from benchmarks.output_lock import LOCK_NAME, OutputInUseError, OutputLock

    out = tmp_path / "cmp"
    with OutputLock(out):  # another run at work in it
        assert cli_main([*_cmp(tmp_path, "zero=test_compare:make_zero", "--reference", "zero"), "--force"]) == 2
        err = capsys.readouterr().err
        assert "is in use by another run" in err and f"pid {os.getpid()}" in err
        with pytest.raises(OutputInUseError):
            OutputLock(out)
    assert [p.name for p in out.iterdir()] == [LOCK_NAME]  # nothing written by the refused run
    assert cli_main([*_cmp(tmp_path, "zero=test_compare:make_zero", "--reference", "zero"), "--force"]) == 0
    assert (out / "results.json").is_file()
    # A run that fails after taking the lock, in a folder it created, leaves nothing behind.
    assert cli_main(_cmp(tmp_path, "no-such-policy", out="fresh")) == 2
    assert not (tmp_path / "fresh").exists()
