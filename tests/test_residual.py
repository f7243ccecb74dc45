"""Tests of residual RL on the jump-lq expert (agents.residual): the wrapper, training, reload, scoring.

Budgets are tiny (a few hundred env steps, 8-unit nets): the machinery, not the learning. The learning
results are measured by the commands in docs/residual.md.
"""

from __future__ import annotations

import json
from importlib.util import find_spec
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

if find_spec("stable_baselines3") is None or find_spec("torch") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3, torch)", allow_module_level=True)

import mjs_env  # noqa: E402,F401
from agents.evaluation import evaluate_cost  # noqa: E402
from agents.load import load_policy  # noqa: E402
from agents.residual import (  # noqa: E402
    ResidualEnvFactory,
    ResidualPolicy,
    ResidualWrapper,
    check_residual,
)
from agents.train import TrainConfig, train  # noqa: E402
from baselines.registry import make_baseline  # noqa: E402
from mjs_env.protocol import ENV_ID, TEST_SEED0, VALIDATION_SEED0  # noqa: E402

TINY = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "policy_kwargs": "dict(net_arch=[8], log_std_init=-3.0)"}
FAST = dict(n_envs=2, params=TINY, validation_freq=0, test_episodes=0, progress_bar=False,
            checkpoint_freq=10_000)


def _config() -> mjs_env.EnvConfig:
    env = gym.make(ENV_ID)
    config = env.unwrapped.config
    env.close()
    return config


def _episode(env: gym.Env, seed: int, action_fn) -> tuple[float, list[np.ndarray], list[np.ndarray]]:
    """Cost, observations and the infos' applied actions of one episode under ``action_fn(obs)``."""
    obs, _ = env.reset(seed=seed)
    cost, seen, applied = 0.0, [obs.copy()], []
    while True:
        obs, reward, terminated, truncated, info = env.step(action_fn(obs))
        cost -= reward
        seen.append(obs.copy())
        applied.append(info.get("applied_action"))
        if terminated or truncated:
            return cost, seen, applied


def test_zero_residual_is_jump_lq_action_by_action_and_in_cost() -> None:
    seed = VALIDATION_SEED0 + 3
    expert = make_baseline("jump-lq", _config())
    wrapped = ResidualWrapper(gym.make(ENV_ID), "jump-lq")
    cost_w, obs_w, applied = _episode(wrapped, seed, lambda o: np.zeros(1, np.float32))
    # The expert alone on a plain env, same seed: every action and the cost are the same.
    plain = gym.make(ENV_ID)
    actions: list[np.ndarray] = []

    def act(o: np.ndarray) -> np.ndarray:
        a, _ = expert.predict(o)
        actions.append(a)
        return a

    cost_e, obs_e, _ = _episode(plain, seed, act)
    assert len(applied) == len(actions) == 1000
    np.testing.assert_array_equal(np.array(applied), np.array(actions))
    np.testing.assert_array_equal(np.array(obs_w), np.array(obs_e))
    assert abs(cost_w - cost_e) <= 1e-12 * max(1.0, abs(cost_e))
    # And the same as the project's own rollout of jump-lq.
    assert cost_w == pytest.approx(evaluate_cost(expert, 1, seed)[0], rel=1e-12, abs=1e-12)


def test_residual_adds_to_the_expert_and_the_sum_is_clipped() -> None:
    expert = make_baseline("jump-lq", _config())
    wrapped = ResidualWrapper(gym.make(ENV_ID), "jump-lq")
    obs, _ = wrapped.reset(seed=VALIDATION_SEED0)
    a_exp, _ = expert.predict(obs)
    _, _, _, _, info = wrapped.step(np.array([0.25], np.float32))
    np.testing.assert_array_equal(info["expert_action"], a_exp)
    np.testing.assert_array_equal(info["applied_action"], np.clip(a_exp + np.float32(0.25), -1, 1))
    _, _, _, _, info = wrapped.step(np.array([-1.0], np.float32))
    _, _, _, _, info = wrapped.step(np.array([5.0], np.float32))  # a residual beyond the bounds
    assert info["applied_action"][0] == 1.0


class SpyExpert:
    """Records what ``predict`` receives; acts 0."""

    def __init__(self) -> None:
        self.calls: list[tuple[tuple, dict]] = []

    def predict(self, *args, **kwargs):
        self.calls.append((args, kwargs))
        return np.zeros(1, np.float32), None


def test_the_expert_sees_only_the_observations() -> None:
    spy = SpyExpert()
    env = ResidualWrapper(gym.make(ENV_ID), spy)
    obs0, info0 = env.reset(seed=VALIDATION_SEED0)
    seen = [obs0]
    for _ in range(5):
        obs, *_ = env.step(np.zeros(1, np.float32))
        seen.append(obs)
    assert len(spy.calls) == 5
    for k, (args, kwargs) in enumerate(spy.calls):
        # One positional argument, the observation the agent saw; keywords are SB3's predict protocol.
        assert len(args) == 1 and set(kwargs) == {"state", "episode_start", "deterministic"}
        np.testing.assert_array_equal(args[0], seen[k])
        assert args[0].shape == env.observation_space.shape
        assert kwargs["episode_start"].tolist() == [k == 0]
        assert not any(isinstance(v, dict) for v in (*args, *kwargs.values()))  # no info dict
    assert isinstance(info0, dict) and "mode" in info0  # the env has an info; the expert never got it


def test_stateful_expert_state_is_threaded_and_reset() -> None:
    # ism has an observer: in the wrapper it must act as in a plain rollout (its own action applied).
    seed = VALIDATION_SEED0 + 1
    expert = make_baseline("ism", _config())
    cost_w, _, _ = _episode(ResidualWrapper(gym.make(ENV_ID), "ism"), seed, lambda o: np.zeros(1, np.float32))
    assert cost_w == pytest.approx(evaluate_cost(expert, 1, seed)[0], rel=1e-12)


def test_factory_is_picklable_and_wraps() -> None:
    import pickle

    factory = pickle.loads(pickle.dumps(ResidualEnvFactory("jump-lq", {"max_episode_steps": 20})))
    env = factory()
    assert isinstance(env, ResidualWrapper)
    env.close()


def test_bad_inputs_give_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="residual: expected one of"):
        check_residual("jump_lq")
    with pytest.raises(TypeError, match="residual: expected a baseline name"):
        check_residual(3)
    with pytest.raises(TypeError, match="expert: expected a baseline name or an object with predict"):
        ResidualWrapper(gym.make(ENV_ID), object())
    with pytest.raises(RuntimeError, match="reset"):
        ResidualWrapper(gym.make(ENV_ID), "jump-lq").step(np.zeros(1, np.float32))
    with pytest.raises(ValueError, match="residual: expected one of"):
        TrainConfig(residual="nope")
    with pytest.raises(ValueError, match="residual: only implemented for ppo"):
        TrainConfig(algo="sac", residual="jump-lq")
    with pytest.raises(ValueError, match="bc_warmstart False"):
        TrainConfig(residual="jump-lq", bc_warmstart=True)
    with pytest.raises(ValueError, match="vec_env 'dummy' or 'subproc'"):
        TrainConfig(residual="jump-lq", vec_env="batched")
    with pytest.raises(ValueError, match="expected frame_stack 1, got 4"):
        TrainConfig(residual="jump-lq", frame_stack=4)
    # The mode-reading expert refuses an env without the mode, naming the baseline.
    with pytest.raises(ValueError, match="observe_mode"):
        ResidualWrapper(gym.make(ENV_ID, observe_mode=False), "jump-lq")


@pytest.fixture(scope="module")
def residual_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "res"
    result = train(timesteps=512, seed=5, out=out, residual="jump-lq", bc_value_warmup=128,
                   **{**FAST, "validation_freq": 256, "validation_episodes": 2, "test_episodes": 2})
    return out, result


def test_tiny_residual_run_records_loads_and_scores(residual_run) -> None:
    out, result = residual_run
    record = json.loads((out / "run.json").read_text())
    assert record["residual"] == "jump-lq" and record["status"] == "done"
    assert result["timesteps"] == 512
    policy = load_policy(out / "model.zip")
    assert isinstance(policy, ResidualPolicy) and policy.expert_name == "jump-lq"
    # The loaded policy is expert + residual: its action is the clipped sum of the two parts.
    obs = np.stack([gym.make(ENV_ID).reset(seed=VALIDATION_SEED0 + k)[0] for k in range(3)])
    a_exp, _ = make_baseline("jump-lq", _config()).predict(obs)
    a_res, _ = policy.residual.predict(obs)
    a, state = policy.predict(obs)
    np.testing.assert_array_equal(a, np.clip(a_exp + a_res, -1, 1))
    assert state is None
    # The train's own test-seed score is that of the loaded chosen model.
    chosen = load_policy(result["model_path"])
    costs = evaluate_cost(chosen, 2, TEST_SEED0)
    np.testing.assert_allclose(costs, result["eval_costs"], rtol=1e-12)
    # A checkpoint (in checkpoints/) finds the run's record too.
    ckpt = sorted((out / "checkpoints").glob("rl_model_*_steps.zip"))[-1]
    assert isinstance(load_policy(ckpt), ResidualPolicy)


def test_zero_started_residual_is_the_expert_before_training(tmp_path: Path) -> None:
    # Value warm-up only (the actor frozen): the saved model's deterministic action is the expert's.
    out = tmp_path / "warm"
    train(timesteps=200, seed=7, out=out, residual="jump-lq", bc_value_warmup=199, **FAST)
    policy = load_policy(out / "model.zip")
    seed = VALIDATION_SEED0 + 2
    expert = make_baseline("jump-lq", _config())
    assert evaluate_cost(policy, 1, seed)[0] == pytest.approx(evaluate_cost(expert, 1, seed)[0], rel=1e-12)


def test_compare_scores_a_residual_run(residual_run, tmp_path: Path) -> None:
    from mjs_ism.cli import main as cli_main

    out, _ = residual_run
    js = tmp_path / "r.json"
    argv = ["compare", f"res={out}", "jump-lq", "--reference", "jump-lq", "--seeds", "2", "--max-steps", "200",
            "--workers", "1", "--no-progress", "--no-plots", "--out", str(tmp_path / "cmp"), "--json", str(js)]
    assert cli_main(argv) == 0
    data = json.loads(js.read_text())
    rows = {r["policy"]: r for r in data["results"]}
    assert set(rows) == {"res", "jump-lq"}
    assert np.isfinite(rows["res"]["return_mean"])
    # compare's cost is the rollout's on the same seeds and horizon.
    policy = load_policy(out)
    costs = evaluate_cost(policy, 2, TEST_SEED0, {"max_episode_steps": 200})
    assert -rows["res"]["return_mean"] == pytest.approx(np.mean(costs), rel=1e-9)


def test_resume_keeps_the_residual_and_refuses_another(tmp_path: Path) -> None:
    out = tmp_path / "res"
    train(timesteps=256, seed=9, out=out, residual="jump-lq", **FAST)
    with pytest.raises(ValueError, match="residual 'jump-lq', got residual 'ism'"):
        train(timesteps=512, seed=9, out=out, resume=True, residual="ism", **FAST)
    result = train(timesteps=512, seed=9, out=out, resume=True, **FAST)  # residual read from the record
    assert result["timesteps"] == 512
    record = json.loads((out / "run.json").read_text())
    assert record["residual"] == "jump-lq" and record["status"] == "done" and record["resumed_from"]
    assert isinstance(load_policy(out / "model.zip"), ResidualPolicy)
