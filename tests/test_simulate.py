"""``mjs-ism simulate``: one seeded episode, its metrics and its plot."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mjs_env
from benchmarks.metrics import METRICS
from benchmarks.simulate import simulate
from mjs_ism.cli import main as cli_main

POLICY = "test_compare:make_gain"  # stand-in from tests/test_compare.py: u = -0.5 e


def test_metrics_match_an_independent_rollout() -> None:
    metrics, trace = simulate(POLICY, seed=7, max_steps=200)
    # Re-run the same episode by hand with the env and the same control law.
    env = gym.make(mjs_env.ENV_ID, max_episode_steps=200)
    obs, info = env.reset(seed=7)
    cfg = env.unwrapped.config  # type: ignore[attr-defined]
    e_sl = cfg.obs_slices()["e"]
    ret, ys = 0.0, [info["y"][0]]
    for _ in range(200):
        a = np.clip(-0.5 * obs[e_sl] * cfg.obs_scale / cfg.u_max, -1, 1).astype(np.float32)
        obs, r, terminated, truncated, info = env.step(a)
        ret += float(r)
        ys.append(info["y"][0])
        if terminated or truncated:
            break
    np.testing.assert_allclose(trace.y[:, 0], ys, rtol=0, atol=0)
    assert metrics["return"] == pytest.approx(ret, rel=1e-12)
    assert set(METRICS) <= set(metrics)


def test_cli_prints_saves_and_refuses_to_overwrite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png, js = tmp_path / "ep.png", tmp_path / "ep.json"
    argv = ["simulate", "--policy", POLICY, "--seed", "3", "--max-steps", "150", "--out", str(png)]
    assert cli_main([*argv, "--json", str(js)]) == 0
    out = capsys.readouterr().out
    data = json.loads(js.read_text())
    assert data["seed"] == 3 and data["metrics"]["steps"] == 150
    assert png.stat().st_size > 1000
    iae_line = next(line for line in out.splitlines() if line.strip().startswith("iae "))
    assert f"{data['metrics']['iae']:.4g}" in iae_line
    assert cli_main(argv) == 2  # the plot exists
    assert "exists" in capsys.readouterr().err
    assert cli_main([*argv, "--force", "--scenario", "large-disturbance"]) == 0


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="unknown scenario"):
        simulate(POLICY, scenario="nope")
    with pytest.raises(ValueError, match="unknown policy"):
        simulate("nope")


def test_default_policy_is_the_expert_or_a_clear_error(tmp_path: Path) -> None:
    registry = importlib.util.find_spec("baselines.registry")
    if registry is None:
        with pytest.raises(ValueError, match="baselines"):
            simulate("ism", max_steps=20)
    else:
        metrics, trace = simulate("ism", max_steps=20)
        assert metrics["steps"] == 20 and not trace.diverged


def test_negative_seed_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["simulate", "--policy", POLICY, "--seed", "-1", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "--seed: expected an int >= 0" in err and not (tmp_path / "x.png").exists()


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_module_entry_point_runs_without_the_cli(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), str(root / "tests")])}
    js = tmp_path / "r.json"
    js.write_text("{}")
    args = [sys.executable, "-m", "benchmarks.simulate", "--policy", POLICY, "--max-steps", "20", "--out",
            str(tmp_path / "ep.png"), "--json", str(js)]
    res = subprocess.run(args, capture_output=True, text=True, timeout=120, env=env, check=False)
    assert res.returncode == 2 and "--json" in res.stderr and not (tmp_path / "ep.png").exists()
    res = subprocess.run([*args, "--force"], capture_output=True, text=True, timeout=120, env=env, check=False)
    assert res.returncode == 0, res.stderr
    assert json.loads(js.read_text())["metrics"]["steps"] == 20
