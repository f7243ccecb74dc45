"""Frame-stacked agents (agents.frame_stack, agents.dagger): the pad rule, the stack rebuilt by the loaded
policy against SB3's VecFrameStack, a stacked run through load_policy, evaluate_policy and
``mjs-ism compare --scenario mode-hidden``, and the refusals. Tiny budgets: machinery, not learning."""

from __future__ import annotations

import json
from importlib.util import find_spec

import gymnasium as gym
import numpy as np
import pytest

if find_spec("stable_baselines3") is None or find_spec("torch") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3, torch)", allow_module_level=True)

import mjs_env  # noqa: E402,F401
from agents.evaluation import evaluate_cost  # noqa: E402
from agents.frame_stack import FrameStackPolicy, check_frame_stack, stack_episodes  # noqa: E402
from agents.load import load_policy  # noqa: E402
from agents.train import TrainConfig, train  # noqa: E402
from mjs_env.protocol import ENV_ID, VALIDATION_SEED0  # noqa: E402

TINY = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"}
HIDDEN = {"observe_mode": False, "max_episode_steps": 40}


class Recorder:
    """Inner policy that records the observations it is given and acts with a fixed pseudo-random rule."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        self.seen.append(obs.copy())
        a = np.tanh(obs.reshape(-1, obs.shape[-1]).sum(axis=1, keepdims=True)).astype(np.float32)
        return (a if obs.ndim == 2 else a[0]), None


def test_stacked_observation_at_episode_start_is_zero_padded_oldest_first():
    d, k = 3, 4
    obs = np.arange(1, 1 + 5 * d, dtype=np.float32).reshape(5, d)  # rows o_0..o_4, all nonzero
    episode = np.array([0, 0, 0, 1, 1])
    stacked = stack_episodes(obs, episode, k)
    assert stacked.shape == (5, k * d) and stacked.dtype == np.float32
    z = np.zeros(d, np.float32)
    # episode 0: o_0 alone, then o_0 o_1, then o_0 o_1 o_2 (newest last); episode 1 starts again at zeros
    np.testing.assert_array_equal(stacked[0], np.concatenate([z, z, z, obs[0]]))
    np.testing.assert_array_equal(stacked[2], np.concatenate([z, obs[0], obs[1], obs[2]]))
    np.testing.assert_array_equal(stacked[3], np.concatenate([z, z, z, obs[3]]))
    np.testing.assert_array_equal(stacked[4], np.concatenate([z, z, obs[3], obs[4]]))
    # the loaded policy's stack follows the same rule, and episode_start clears only its own row
    fs = FrameStackPolicy(Recorder(), k, d)
    s = fs.stack(obs[:2], None, np.array([True, True]))
    np.testing.assert_array_equal(s[1], np.concatenate([z, z, z, obs[1]]))
    s = fs.stack(obs[2:4], s, np.array([False, True]))
    np.testing.assert_array_equal(s[0], np.concatenate([z, z, obs[0], obs[2]]))
    np.testing.assert_array_equal(s[1], np.concatenate([z, z, z, obs[3]]))


def test_predict_rebuilds_the_training_stack_along_episodes():
    """FrameStackPolicy fed plain observations sees what VecFrameStack (the training wrapper) gives,
    step by step over two episodes of each of two envs (autoreset included); stack_episodes agrees."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    k = 3
    raw: list[list[np.ndarray]] = [[], []]

    class Tap(gym.Wrapper):  # records the plain observations each sub-env returns
        def __init__(self, env, i):
            super().__init__(env)
            self.i = i

        def reset(self, **kw):
            obs, info = self.env.reset(**kw)
            raw[self.i].append(obs.copy())
            return obs, info

        def step(self, action):
            out = self.env.step(action)
            raw[self.i].append(out[0].copy())
            return out

    venv = VecFrameStack(DummyVecEnv([lambda i=i: Tap(gym.make(ENV_ID, **HIDDEN), i) for i in range(2)]), k)
    venv.seed(VALIDATION_SEED0)
    stacked = venv.reset()
    inner = Recorder()
    policy = FrameStackPolicy(inner, k, 7)
    state, start = None, np.ones(2, dtype=bool)
    rng = np.random.default_rng(0)
    for _ in range(2 * HIDDEN["max_episode_steps"] + 5):
        plain = np.stack([raw[0][-1], raw[1][-1]])  # the newest plain observation of each env
        _, state = policy.predict(plain, state, start)
        np.testing.assert_array_equal(inner.seen[-1], stacked)
        stacked, _, done, _ = venv.step(rng.uniform(-1, 1, (2, 1)).astype(np.float32))
        start = done
    venv.close()
    # offline stacking of one env's recorded steps (episode boundaries at the resets) agrees too
    steps = np.stack([r[0] for r in inner.seen])
    T = len(steps)
    episode = np.arange(T) // HIDDEN["max_episode_steps"]
    np.testing.assert_array_equal(stack_episodes(steps[:, -7:], episode, k), steps)


@pytest.fixture(scope="module")
def stacked_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fs") / "run"
    train(timesteps=128, n_envs=2, params=TINY, env_kwargs=HIDDEN, frame_stack=3, validation_freq=0,
          test_episodes=0, progress_bar=False, out=out)
    return out


def test_stacked_run_records_k_and_scores_as_trained(stacked_run):
    """run.json says the stack size; load_policy rebuilds the stack; its costs equal SB3's evaluate_policy
    on the training stack (VecNormalize(VecFrameStack(...)) with the run's statistics)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.envs import make_eval_env

    assert json.loads((stacked_run / "run.json").read_text())["frame_stack"] == 3
    policy = load_policy(stacked_run)
    assert isinstance(policy, FrameStackPolicy) and (policy.k, policy.obs_dim) == (3, 7)
    ours = evaluate_cost(policy, 3, VALIDATION_SEED0, HIDDEN)
    venv = make_eval_env(3, VALIDATION_SEED0, HIDDEN, normalize=False, frame_stack=3)
    venv = VecNormalize.load(str(stacked_run / "model_vecnormalize.pkl"), venv)
    venv.training, venv.norm_reward = False, False
    returns, _ = evaluate_policy(PPO.load(stacked_run / "model.zip", device="cpu"), venv, n_eval_episodes=3,
                                 deterministic=True, return_episode_rewards=True)
    np.testing.assert_allclose(sorted(ours), sorted(-np.asarray(returns)), rtol=1e-5, atol=0)
    assert load_policy(stacked_run, frame_stack=1).__class__.__name__ == "SB3Policy"  # explicit k wins


def test_compare_scores_a_stacked_run_on_mode_hidden(stacked_run, tmp_path):
    from mjs_ism.cli import main as cli_main

    js = tmp_path / "c.json"
    assert cli_main(["compare", str(stacked_run), "jump-lq-hidden", "--reference", "jump-lq-hidden",
                     "--scenario", "mode-hidden", "--seeds", "2", "--seed0", str(VALIDATION_SEED0),
                     "--max-steps", "40", "--workers", "1", "--no-progress", "--no-plots",
                     "--out", str(tmp_path / "c"), "--json", str(js)]) == 0
    rows = json.loads(js.read_text())["results"]
    agent = next(r for r in rows if r["policy"] != "jump-lq-hidden")
    assert agent["status"] == "ok" and agent["kind"] == "agent"
    costs = evaluate_cost(load_policy(stacked_run), 2, VALIDATION_SEED0, HIDDEN)
    assert agent["cost_mean"] == pytest.approx(float(np.mean(costs)), rel=1e-6)


@pytest.mark.parametrize("bad", [0, -1, 65, 2.0, True, "4", None])
def test_bad_frame_stack_is_refused(bad):
    with pytest.raises((ValueError, TypeError), match="frame_stack"):
        TrainConfig(frame_stack=bad)
    with pytest.raises((ValueError, TypeError), match="frame_stack"):
        check_frame_stack(bad)


def test_bad_frame_stack_on_the_command_line_and_at_load(stacked_run, capsys):
    from mjs_ism.cli import main as cli_main

    assert cli_main(["train", "--frame-stack", "0", "--timesteps", "64", "--out", "/nonexistent/x"]) == 2
    assert "frame_stack" in capsys.readouterr().err
    with pytest.raises(ValueError, match="not a multiple of frame_stack 2"):
        load_policy(stacked_run, frame_stack=2)  # 21 inputs: not a stack of 2


def test_mode_hidden_observation_is_the_observed_one_without_the_mode():
    """What agents.dagger relies on: same seed and actions give observe_mode=False's observation as
    observe_mode=True's with the one-hot mode removed."""
    from agents.dagger import HideMode, student_columns

    full, hidden = gym.make(ENV_ID, max_episode_steps=60), gym.make(ENV_ID, **{**HIDDEN, "max_episode_steps": 60})
    keep = student_columns(full.unwrapped.config)
    assert keep.tolist() == list(range(7))
    o1, _ = full.reset(seed=VALIDATION_SEED0 + 3)
    o0, _ = hidden.reset(seed=VALIDATION_SEED0 + 3)
    rng = np.random.default_rng(1)
    modes = set()
    for _ in range(60):
        np.testing.assert_array_equal(o1[keep], o0)
        modes.add(int(np.argmax(o1[7:])))
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        o1, *_ = full.step(a)
        o0, *_ = hidden.step(a)
    rec = Recorder()
    HideMode(rec, keep).predict(np.ones((2, 9), np.float32))
    assert rec.seen[-1].shape == (2, 7)


def test_dagger_run_loads_as_a_stacked_policy(tmp_path):
    from agents.dagger import DaggerConfig, run_dagger

    short = {"max_episode_steps": 30}
    result = run_dagger(DaggerConfig(out=tmp_path / "d", frame_stack=2, episodes=2, iterations=1, epochs=2,
                                     env_kwargs=short, params={"policy_kwargs": "dict(net_arch=[8])"},
                                     validation_episodes=2, test_episodes=0))
    assert [h["iteration"] for h in result["iterations"]] == [0, 1]
    assert result["iterations"][1]["n_samples"] == 4 * 30  # the student's visited states were added
    best = min(result["iterations"], key=lambda h: h["validation_cost_mean"])
    assert result["best_iteration"] == best["iteration"]
    policy = load_policy(tmp_path / "d")
    assert isinstance(policy, FrameStackPolicy) and policy.k == 2
    costs = evaluate_cost(policy, 2, VALIDATION_SEED0, {**short, "observe_mode": False})
    assert np.mean(costs) == pytest.approx(best["validation_cost_mean"], rel=1e-6)
    with pytest.raises(ValueError, match="observe_mode"):
        DaggerConfig(out=tmp_path / "e", env_kwargs={"observe_mode": False})
    # A teacher with memory (ism-lq's observer) runs alongside the student (agents.dagger.ExpertAlongside).
    stateful = run_dagger(DaggerConfig(out=tmp_path / "f", expert="ism-lq", episodes=1, iterations=1, epochs=1,
                                       env_kwargs=short, validation_episodes=1, test_episodes=0))
    assert stateful["iterations"][1]["n_samples"] == 2 * 30


def test_shipped_stacked_model_keeps_its_stack_size_in_the_card(stacked_run, tmp_path):
    from agents.ship import ship

    card = ship(stacked_run, "fs-tiny", episodes=2, reference="jump-lq-hidden", dest=tmp_path)
    assert card["frame_stack"] == 3 and json.loads((tmp_path / "fs-tiny.json").read_text())["frame_stack"] == 3
    policy = load_policy(tmp_path / "fs-tiny.zip")  # no run.json beside it: the card says k
    assert isinstance(policy, FrameStackPolicy) and policy.k == 3
    from mjs_env.protocol import TEST_SEED0

    assert evaluate_cost(policy, 2, TEST_SEED0, HIDDEN) == pytest.approx(card["eval"]["costs"], rel=1e-9)
    assert card["eval"]["reference"]["name"] == "jump-lq-hidden" and "cost_mean" in card["eval"]["reference"]


def test_compare_calls_a_hidden_mode_agent_na_on_a_mode_observed_scenario(stacked_run, tmp_path):
    from mjs_ism.cli import main as cli_main

    js = tmp_path / "c.json"
    assert cli_main(["compare", str(stacked_run), "jump-lq", "--reference", "jump-lq", "--seeds", "1",
                     "--max-steps", "20", "--workers", "1", "--no-progress", "--no-plots",
                     "--out", str(tmp_path / "c"), "--json", str(js)]) == 0
    agent = next(r for r in json.loads(js.read_text())["results"] if r["policy"] != "jump-lq")
    assert agent["status"] == "n/a" and "observations of size 7" in json.dumps(agent)
