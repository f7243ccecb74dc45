"""Tests of the RL layer: training, reload, resume, interruption, behaviour cloning, argument errors.

Budgets are tiny (a few hundred env steps, 8-unit nets): these tests check the machinery, not the
learning; the learning results are measured by the commands in docs/agents.md.
"""

from __future__ import annotations

import json
import os
import signal
from importlib.util import find_spec
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

if find_spec("stable_baselines3") is None or find_spec("torch") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3, torch)", allow_module_level=True)

import mjs_env  # noqa: E402,F401
from agents.bc import behaviour_clone, clone_into_ppo  # noqa: E402
from agents.evaluation import evaluate_cost, rollout  # noqa: E402
from agents.hyperparameters import linear_schedule, load_hyperparams, parse_env_kwargs  # noqa: E402
from agents.load import load_policy, pretrained_names, resolve_model_files  # noqa: E402
from agents.ship import task_env_kwargs  # noqa: E402
from agents.train import train  # noqa: E402
from mjs_env.protocol import TEST_SEED0, VALIDATION_SEED0  # noqa: E402
from mjs_ism.commands.train import main  # noqa: E402

TINY = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "policy_kwargs": "dict(net_arch=[8])"}
FAST = dict(n_envs=2, params=TINY, validation_freq=0, test_episodes=0, progress_bar=False,
            checkpoint_freq=10_000)

# The paper's printed state-feedback gains (Section 6), applied as u = -K_i x_bar (stable that way):
# a simple, stable, mode-dependent linear policy to clone, independent of the baselines package.
K_PRINTED = np.array([[-1.2344, -5.7755, -1.3298, -4.1037, -0.7188],
                      [-0.9829, -4.9555, -1.2187, -1.1060, -0.5233]])


class LinearExpert:
    """``u = -K_mode x_bar`` from the observation (x, xi, mode), memoryless."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation).astype(np.float64)
        x_bar = obs[:, :5] * 100.0  # x (4) and xi, scaled by obs_scale = 100
        mode = np.argmax(obs[:, 7:9], axis=1)
        u = -np.einsum("bj,bj->b", K_PRINTED[mode], x_bar)[:, None]
        a = np.clip(u / 100.0, -1.0, 1.0).astype(np.float32)
        return (a if np.ndim(observation) == 2 else a[0]), None


class ZeroExpert:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.atleast_2d(observation).shape[0], 1), np.float32), None


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "ppo"
    result = train(timesteps=256, seed=3, out=out, **FAST)
    return out, result


def _test_obs(n: int = 6) -> np.ndarray:
    env = gym.make("MJS-ISM-v0", x0_range=10.0)
    obs = [env.reset(seed=TEST_SEED0 + k)[0] for k in range(n)]
    return np.stack(obs)


def test_train_writes_a_loadable_model_with_its_normalization(trained_run):
    out, result = trained_run
    assert result["algo"] == "ppo" and result["timesteps"] == 256 and result["seed"] == 3
    assert Path(result["model_path"]) == out / "model.zip"  # no validation run: the last model
    for name in ("model.zip", "model_vecnormalize.pkl", "run.json", "checkpoints/rl_model_256_steps.zip",
                 "checkpoints/rl_model_vecnormalize_256_steps.pkl"):
        assert (out / name).is_file(), name
    assert any((out / "tb").rglob("events.out.tfevents.*"))
    record = json.loads((out / "run.json").read_text())
    assert record["result"]["timesteps"] == 256 and record["versions"]["stable_baselines3"]

    policy = load_policy(out)
    obs = _test_obs()
    # The policy applies the saved VecNormalize statistics: compare with the SB3 model fed by a
    # VecNormalize loaded independently.
    import pickle

    with open(out / "model_vecnormalize.pkl", "rb") as fh:
        vn = pickle.load(fh)
    expected, _ = policy.model.predict(vn.normalize_obs(obs.astype(np.float32)), deterministic=True)
    actions, state = policy.predict(obs)
    assert state is None and actions.shape == (6, 1)
    np.testing.assert_allclose(actions, expected, rtol=0, atol=1e-6)
    # Observation normalization is not the identity here, so the check above has teeth.
    raw, _ = policy.model.predict(obs, deterministic=True)
    assert not np.allclose(raw, expected, atol=1e-4)
    # Reload: identical deterministic actions; single observation equals the batch row.
    again, _ = load_policy(out / "model.zip").predict(obs)
    np.testing.assert_array_equal(actions, again)
    single, _ = policy.predict(obs[2])
    assert single.shape == (1,)
    np.testing.assert_allclose(single, actions[2], atol=1e-6)
    # SB3's evaluate_policy can score it, and agrees with our lock-step rollout on the same seed.
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    venv = make_vec_env("MJS-ISM-v0", n_envs=1, seed=TEST_SEED0)
    returns, _ = evaluate_policy(policy, venv, n_eval_episodes=1, return_episode_rewards=True)
    costs = evaluate_cost(policy, 1, TEST_SEED0)
    assert 0 < costs[0] <= 2000
    assert -returns[0] == pytest.approx(costs[0], rel=1e-5)


def test_resume_continues_the_step_count(trained_run, tmp_path):
    import shutil

    out = tmp_path / "resumed"
    shutil.copytree(trained_run[0], out)
    result = train(timesteps=512, out=out, resume=True, **FAST)
    assert result["timesteps"] == 512
    assert (out / "checkpoints" / "rl_model_512_steps.zip").is_file()
    record = json.loads((out / "run.json").read_text())
    assert record["seed"] == 3 and record["resumed_from"][0].endswith("rl_model_256_steps.zip")
    assert load_policy(out).model.num_timesteps == 512
    with pytest.raises(ValueError, match="already at 512 steps"):
        train(timesteps=300, out=out, resume=True, **FAST)


def test_sigterm_leaves_a_checkpoint_that_resumes(tmp_path):
    from stable_baselines3.common.callbacks import BaseCallback

    class KillAt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 128:
                os.kill(os.getpid(), signal.SIGTERM)
            return True

    out = tmp_path / "killed"
    result = train(timesteps=100_000, out=out, callbacks=[KillAt()], **FAST)
    assert result["interrupted"] and 128 <= result["timesteps"] < 1000
    n = result["timesteps"]
    assert (out / "checkpoints" / f"rl_model_{n}_steps.zip").is_file()
    assert signal.getsignal(signal.SIGTERM) is not None  # handler restored, not left ours
    resumed = train(timesteps=n + 128, out=out, resume=True, **FAST)
    assert resumed["timesteps"] == n + 128 and not resumed["interrupted"]


@pytest.mark.parametrize("algo", ["sac", "td3", "tqc"])
def test_off_policy_algorithms_train_and_load(algo, tmp_path):
    params = {"learning_starts": 50, "buffer_size": 1000, "batch_size": 32,
              "policy_kwargs": "dict(net_arch=[8])"}
    if algo == "tqc":  # its file's warm-up on the expert, shortened: gradient steps from step 50
        params.update(expert_warmup="jump-lq:50:0.1", n_envs=1, policy_kwargs="dict(net_arch=[8], n_quantiles=5)")
    result = train(algo=algo, timesteps=120, out=tmp_path / algo, n_envs=1, params=params, validation_freq=0,
                   test_episodes=0, progress_bar=False)
    assert result["timesteps"] == 120
    policy = load_policy(tmp_path / algo)
    assert type(policy.model).__name__ == algo.upper()
    actions, _ = policy.predict(_test_obs(3))
    assert actions.shape == (3, 1) and np.all(np.abs(actions) <= 1)


@pytest.mark.slow  # a training run with validation and a final evaluation
def test_validation_picks_a_best_model_and_final_eval_runs_on_test_seeds(tmp_path):
    out = tmp_path / "val"
    result = train(timesteps=256, out=out, n_envs=2, params=TINY, validation_freq=128, validation_episodes=1,
                   test_episodes=2, progress_bar=False)
    assert Path(result["model_path"]) == out / "best_model.zip"
    assert (out / "best_model_vecnormalize.pkl").is_file()
    with np.load(out / "eval" / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [128, 256]
    # eval_costs are the test-seed costs of the chosen model, reproducible with evaluate_cost.
    again = evaluate_cost(load_policy(out), 2, TEST_SEED0)
    np.testing.assert_allclose(result["eval_costs"], again, rtol=1e-9)
    assert result["eval_cost_mean"] == pytest.approx(np.mean(again))


def test_behaviour_cloning_lowers_the_loss_and_tracks_better_than_zero(tmp_path):
    import torch
    from stable_baselines3 import PPO

    from agents.envs import make_train_env
    from agents.runs import save_model as _save

    torch.manual_seed(0)
    venv = make_train_env(1, 0, {}, {"norm_obs": True, "norm_reward": True})
    model = PPO("MlpPolicy", venv, policy_kwargs={"net_arch": [32, 32]}, device="cpu", seed=0)
    info = clone_into_ppo(model, LinearExpert(), n_episodes=4, epochs=15, seed=0, set_log_std=False)
    assert info["loss_last"] < 0.05 * info["loss_first"]
    _save(model, tmp_path / "bc" / "model.zip")
    student = load_policy(tmp_path / "bc")
    seeds = dict(n_episodes=3, seed=TEST_SEED0)
    cost_student = np.mean(evaluate_cost(student, **seeds))
    cost_expert = np.mean(evaluate_cost(LinearExpert(), **seeds))
    cost_zero = np.mean(evaluate_cost(ZeroExpert(), **seeds))
    assert cost_expert < 0.2 * cost_zero  # the expert is worth cloning
    assert cost_student < 0.25 * cost_zero
    assert cost_student < 1.5 * cost_expert
    # The VecNormalize statistics are those of the expert data.
    data = rollout(LinearExpert(), 4, 0)
    np.testing.assert_allclose(student.obs_mean, data.obs.mean(axis=0), rtol=1e-5, atol=1e-7)


def test_behaviour_clone_fits_a_linear_map_closely():
    """On a linear target in the network's input, the fitted actor's MSE drops below 3% of the start."""
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(2000, 3)).astype(np.float32)
    target = (0.3 * obs[:, :1] - 0.2 * obs[:, 1:2]).astype(np.float32)
    policy = ActorCriticPolicy(spaces.Box(-10, 10, (3,)), spaces.Box(-1, 1, (1,)), linear_schedule(1e-3),
                               net_arch=[16])
    losses = behaviour_clone(policy, obs, target, epochs=40, seed=0)
    assert losses[-1] < 0.03 * losses[0]
    with pytest.raises(ValueError, match="expected"):
        behaviour_clone(policy, obs, target[:10])


def test_hyperparameter_files_parse():
    for algo in ("ppo", "sac", "td3"):
        hp = load_hyperparams(algo)
        assert hp.n_timesteps > 0 and hp.policy == "MlpPolicy" and hp.normalize["norm_obs"] is True
        assert isinstance(hp.algo_kwargs["policy_kwargs"], dict)
    assert load_hyperparams("td3").algo_kwargs["action_noise"] == ("normal", 0.1)
    tqc = load_hyperparams("tqc")  # sb3-contrib's TQC on the expert warm-up and the log reward
    assert tqc.expert_warmup == ("jump-lq", 5000, 0.1) and tqc.reward_transform == "log1p:10000"
    assert tqc.normalize is None and tqc.algo_kwargs["top_quantiles_to_drop_per_net"] == 2
    assert tqc.algo_kwargs["policy_kwargs"]["n_quantiles"] == 25
    hp = load_hyperparams("ppo", overrides={"learning_rate": "lin_1e-3", "n_envs": 3})
    assert hp.n_envs == 3 and hp.algo_kwargs["learning_rate"](0.5) == pytest.approx(5e-4)
    with pytest.raises(ValueError, match="not supported"):
        load_hyperparams("ppo", overrides={"frame_stack": 4})
    with pytest.raises(ValueError, match="policy_kwargs"):
        load_hyperparams("ppo", overrides={"policy_kwargs": "dict(net_arch=[64,"})


def test_env_kwargs_are_python_literals():
    assert parse_env_kwargs(["x0_range=5", "y_h_range=(20, 40)", "disturbance='sinusoid'",
                             "observation=output", "random_mode0=True"]) == {
        "x0_range": 5, "y_h_range": (20, 40), "disturbance": "sinusoid", "observation": "output",
        "random_mode0": True}
    with pytest.raises(ValueError, match="key=value"):
        parse_env_kwargs(["x0_range"])


def test_bad_arguments_give_clear_errors(trained_run, tmp_path, capsys):
    out = trained_run[0]
    with pytest.raises(ValueError, match="expected one of"):
        train(algo="dqn", out=tmp_path / "a", **FAST)
    with pytest.raises(ValueError, match="timesteps: expected an int >= 1, got -5"):
        train(timesteps=-5, out=tmp_path / "b", **FAST)
    with pytest.raises(FileExistsError, match="--force"):
        train(timesteps=64, out=out, **FAST)
    with pytest.raises(TypeError, match="env_kwargs"):
        train(timesteps=64, out=tmp_path / "c", env_kwargs={"no_such_kwarg": 1}, **FAST)
    with pytest.raises(FileNotFoundError, match="no model"):
        load_policy(tmp_path / "missing.zip")
    with pytest.raises(FileNotFoundError, match="holds no training run"):
        train(timesteps=64, out=tmp_path / "d", resume=True, **FAST)
    with pytest.raises(ValueError, match="only implemented for ppo"):
        train(algo="sac", bc_warmstart=True, out=tmp_path / "e", **FAST)
    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "precious.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="refusing"):
        train(timesteps=64, out=tmp_path / "user", force=True, **FAST)
    assert (tmp_path / "user" / "precious.txt").read_text() == "keep me"
    # The config check catches an env of another shape.
    config = gym.make("MJS-ISM-v0", observation="output").unwrapped.config
    with pytest.raises(ValueError, match="observations of size 9"):
        load_policy(out, config=config)
    # The script's own entry point reports errors and exits 2.
    assert main(["--algo", "a2c", "--out", str(tmp_path / "f")]) == 2
    assert "expected one of" in capsys.readouterr().err


@pytest.mark.slow  # every shipped model on its card's seed and scenarios
def test_shipped_models_reproduce_their_cards():
    names = pretrained_names()
    if not names:
        pytest.skip("no shipped models")
    for name in names:
        model_path, stats = resolve_model_files(name)
        assert stats is not None and model_path.stat().st_size < 1_000_000
        card = json.loads(model_path.with_suffix(".json").read_text())
        for key in ("command", "seed", "versions", "commit", "eval"):
            assert key in card, (name, key)
        # The first test seed's cost, recomputed now, equals the recorded one.
        policy = load_policy(name)
        task = task_env_kwargs(card.get("env_kwargs") or {})  # the card scores the task itself
        if card.get("task"):  # a scenario's agent (its plant is an object): the scenario's keywords
            from benchmarks.disturbance_agents import scenario_env_kwargs

            task = scenario_env_kwargs(card["task"])
        cost = evaluate_cost(policy, 1, TEST_SEED0, task)[0]
        # abs: a float32 network's output changes in its last bits with the batch size (the card scores
        # 20 episodes at once), which moves a cost of ~3e-5 (dagger-lqg-dd) by ~2e-10.
        assert cost == pytest.approx(card["eval"]["costs"][0], rel=1e-6, abs=1e-9)
        # So does each scenario's (its env keywords as recorded, and its own plant), and the
        # reference's on it.
        for scenario, entry in card.get("scenarios", {}).items():
            from benchmarks.scenarios import get_scenario

            kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in entry["env_kwargs"].items()}
            if get_scenario(scenario).env_plant() is not None:
                kwargs["plant"] = get_scenario(scenario).env_plant()
            cost = evaluate_cost(policy, 1, TEST_SEED0, kwargs)[0]
            assert cost == pytest.approx(entry["costs"][0], rel=1e-6, abs=1e-9), (name, scenario)
            assert len(entry["costs"]) == len(entry["reference"]["costs"]) == 20
            ratio = np.mean(entry["costs"]) / np.mean(entry["reference"]["costs"])
            assert entry["reference"]["ratio_of_means"] == pytest.approx(ratio, rel=1e-12)


def test_bc_warm_start_then_ppo_counts_every_env_step(tmp_path):
    out = tmp_path / "warm"
    result = train(timesteps=384, out=out, bc_warmstart=True, expert=LinearExpert(), bc_episodes=2,
                   bc_epochs=3, bc_value_warmup=128, bc_log_std=-2.5, **FAST)
    assert result["timesteps"] == 384  # warm-up steps (128) + PPO steps, one continued count
    record = json.loads((out / "run.json").read_text())
    assert record["bc"]["loss_last"] < record["bc"]["loss_first"] and record["bc"]["log_std"] == -2.5
    assert load_policy(out).model.num_timesteps == 384


# ------------------------------------------------------------------ issue 11: the CLI paths that crashed
CLI_TINY = ["--n-envs", "2", "--params", "n_steps=64", "batch_size=64", "n_epochs=2",
            "policy_kwargs=dict(net_arch=[8])", "--final-eval-episodes", "0"]


def _cli_train(*args: str) -> int:
    from mjs_ism.cli import main as cli_main

    return cli_main(["train", *args])


def test_rl_extra_installs_what_the_default_progress_bar_needs():
    """SB3's progress bar (on by default in ``mjs-ism train``) imports tqdm and rich."""
    import re

    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

    data = tomllib.loads((Path(__file__).resolve().parent.parent / "pyproject.toml").read_text())
    names = {re.split(r"[<>=!~\[ ]", r, maxsplit=1)[0].lower()
             for r in data["project"]["optional-dependencies"]["rl"] + data["project"]["dependencies"]}
    assert {"rich", "tqdm", "stable-baselines3"} <= names


def test_cli_train_with_its_default_progress_bar_and_a_crashed_run_can_be_rerun(tmp_path, monkeypatch, capsys):
    import stable_baselines3.common.callbacks as sb3_callbacks

    import agents.train

    monkeypatch.setattr(agents.train, "is_terminal", lambda *a: True)  # SB3's bar, as on a terminal
    out = tmp_path / "run"
    # The crash of a fresh install without rich: SB3's ProgressBarCallback raises ImportError.
    with monkeypatch.context() as m:
        m.setattr(sb3_callbacks, "tqdm", None)
        with pytest.raises(ImportError, match="rich"):
            _cli_train("--timesteps", "256", "--out", str(out), "--eval-freq", "0", *CLI_TINY)
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "crashed" and "ImportError" in record["error"]
    assert not list(out.rglob("*.zip"))
    # The rerun into the crashed run's folder needs no --force, and the progress bar (default) runs.
    with pytest.warns(UserWarning, match="crashed before saving any model"):
        assert _cli_train("--timesteps", "256", "--out", str(out), "--eval-freq", "128",
                          "--eval-episodes", "1", *CLI_TINY) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "done" and "error" not in record and record["result"]["timesteps"] == 256
    # A completed run is still never replaced without --force.
    assert _cli_train("--timesteps", "256", "--out", str(out), *CLI_TINY) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "model.zip").is_file()


@pytest.mark.slow  # a CLI training run per vector env, worker processes included
@pytest.mark.parametrize("vec_env", ["batched", "subproc"])
def test_cli_train_with_batched_and_subproc_envs_and_an_evaluation(vec_env, tmp_path):
    out = tmp_path / vec_env
    assert _cli_train("--timesteps", "256", "--out", str(out), "--vec-env", vec_env, "--eval-freq", "128",
                      "--eval-episodes", "2", "--no-progress-bar", *CLI_TINY) == 0
    with np.load(out / "eval" / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [128, 256]
        # Validation episodes are those of gym.make whatever the training VecEnv: the best
        # evaluation's costs equal evaluate_cost on the same seeds with the best model saved then.
        best = -data["results"][int(np.argmax(data["results"].mean(axis=1)))]

    again = evaluate_cost(load_policy(out / "best_model.zip"), 2, VALIDATION_SEED0)
    np.testing.assert_allclose(best, again, rtol=1e-5)
    assert load_policy(out).model.num_timesteps == 256
    assert json.loads((out / "run.json").read_text())["vec_env"] == vec_env


def test_cli_resume_falls_back_from_a_truncated_checkpoint(tmp_path):
    out = tmp_path / "run"
    assert _cli_train("--timesteps", "256", "--out", str(out), "--checkpoint-freq", "128", "--eval-freq", "0",
                      "--no-progress-bar", *CLI_TINY) == 0
    newest = out / "checkpoints" / "rl_model_256_steps.zip"
    assert (out / "checkpoints" / "rl_model_128_steps.zip").is_file() and newest.is_file()
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])  # a kill while writing it
    with pytest.warns(UserWarning, match=r"rl_model_256_steps.zip \(256 steps\) is unreadable"):
        assert _cli_train("--resume", "--timesteps", "384", "--out", str(out), "--eval-freq", "0",
                          "--no-progress-bar", *CLI_TINY) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["resumed_from"][-1].endswith("rl_model_128_steps.zip")
    assert load_policy(out).model.num_timesteps == 384


@pytest.mark.parametrize("text", ["observe_mode='no'", "observe_mode='False'", "random_mode0=1"])
def test_cli_train_refuses_non_bool_values_for_bool_env_keywords(text, tmp_path, capsys):
    assert _cli_train("--timesteps", "64", "--out", str(tmp_path / "r"), "--env-kwargs", text, *CLI_TINY) == 2
    err = capsys.readouterr().err
    assert text.split("=")[0] in err and "expected a bool" in err
    assert not (tmp_path / "r").exists()  # refused before any work


def test_train_config_names_the_field():
    from agents.train import TrainConfig

    with pytest.raises(ValueError, match=r"^timesteps: expected an int >= 1, got 0$"):
        TrainConfig(timesteps=0)
    with pytest.raises(TypeError, match=r"^n_envs: expected an int >= 1, got 3.0"):
        TrainConfig(n_envs=3.0)
    with pytest.raises(TypeError, match=r"^progress_bar: expected a bool"):
        TrainConfig(progress_bar="False")
    with pytest.raises(ValueError, match=r"^validation_seed: seeds 1000000..1000004 must lie in the validation"):
        TrainConfig(validation_seed=1_000_000)
    with pytest.raises(ValueError, match=r"^vec_env: expected one of"):
        TrainConfig(vec_env="ray")
    # Every keyword of train() is a field of TrainConfig, one docstring line each.
    import dataclasses

    names = [f.name for f in dataclasses.fields(TrainConfig) if f.init]
    assert [f.name for f in dataclasses.fields(TrainConfig) if not f.init] == ["start"]  # derived
    assert names == ["algo", "timesteps", "seed", "n_envs", "env_kwargs", "eval_env_kwargs", "scenario",
                     "reward_transform", "hyperparams", "params", "out", "force", "resume", "bc_warmstart",
                     "expert", "bc_episodes", "bc_epochs", "bc_value_warmup", "residual", "residual_plant",
                     "bc_log_std", "validation_freq", "validation_episodes", "validation_seed",
                     "test_episodes", "checkpoint_freq", "torch_threads", "vec_env", "frame_stack", "init_model",
                     "freeze_obs_stats", "progress_bar", "verbose", "command", "callbacks"]


# ------------------------------------------------------------------ issue 11: loading never scores wrong
def test_a_model_trained_with_normalization_is_refused_without_its_statistics(trained_run, tmp_path):
    import shutil

    from agents.load import MissingNormalizationError

    out = tmp_path / "run"
    shutil.copytree(trained_run[0], out)
    (out / "model_vecnormalize.pkl").unlink()
    with pytest.raises(MissingNormalizationError, match=r"trained with VecNormalize \(per .*run.json\)") as info:
        load_policy(out)
    assert info.value.model_path == out / "model.zip" and out / "model_vecnormalize.pkl" in info.value.looked_for
    # A bare zip: its own saved state (last observation seen != raw one) says it was normalized.
    bare = tmp_path / "bare" / "agent.zip"
    bare.parent.mkdir()
    shutil.copyfile(out / "model.zip", bare)
    with pytest.raises(MissingNormalizationError, match="saved last observations"):
        load_policy(bare)
    raw = load_policy(bare, stats=None)
    assert raw.obs_mean is None
    # stats=PATH applies those statistics: the same actions as the intact run.
    with_stats = load_policy(bare, stats=trained_run[0] / "model_vecnormalize.pkl")
    obs = _test_obs(4)
    np.testing.assert_array_equal(with_stats.predict(obs)[0], load_policy(trained_run[0]).predict(obs)[0])


def test_a_run_trained_without_normalization_loads_on_raw_observations(tmp_path):
    import shutil
    import warnings

    out = tmp_path / "raw"
    train(timesteps=128, out=out, **{**FAST, "params": {**TINY, "normalize": False}})
    assert not list(out.glob("*.pkl"))
    obs = _test_obs(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # known to be raw: no warning
        policy = load_policy(out)
        assert policy.obs_mean is None
        np.testing.assert_array_equal(policy.predict(obs)[0], policy.model.predict(obs, deterministic=True)[0])
        # Without its run.json, the model's own state says the same (last observation == raw one).
        bare = tmp_path / "bare.zip"
        shutil.copyfile(out / "model.zip", bare)
        assert load_policy(bare).obs_mean is None
    # A model whose learn() never ran and that has no record: raw observations, with a warning.
    from stable_baselines3 import PPO

    PPO("MlpPolicy", gym.make("MJS-ISM-v0"), policy_kwargs={"net_arch": [8]}, device="cpu").save(tmp_path / "u.zip")
    with pytest.warns(UserWarning, match="nothing says how it was trained"):
        assert load_policy(tmp_path / "u.zip").obs_mean is None


def test_rl_zoo3_layout_loads_with_its_vecnormalize(trained_run, tmp_path):
    """rl-zoo3 writes logs/ppo/<env>_1/{<env>.zip, best_model.zip, <env>/vecnormalize.pkl, <env>/config.yml}."""
    import collections
    import shutil

    import yaml

    from agents.load import MissingNormalizationError

    src = trained_run[0]
    run = tmp_path / "logs" / "ppo" / "MJS-ISM-v0_1"
    (run / "MJS-ISM-v0").mkdir(parents=True)
    shutil.copyfile(src / "model.zip", run / "MJS-ISM-v0.zip")
    shutil.copyfile(src / "model_vecnormalize.pkl", run / "MJS-ISM-v0" / "vecnormalize.pkl")
    hp = collections.OrderedDict([("n_envs", 2), ("normalize", "{'norm_obs': True, 'norm_reward': True}"),
                                  ("policy", "MlpPolicy")])
    (run / "MJS-ISM-v0" / "config.yml").write_text(yaml.dump(hp))  # rl-zoo3's own format (an OrderedDict)
    obs = _test_obs(5)
    expected = load_policy(src).predict(obs)[0]
    for target in (run, run / "MJS-ISM-v0.zip"):
        policy = load_policy(target)
        assert policy.obs_mean is not None
        np.testing.assert_array_equal(policy.predict(obs)[0], expected)
    shutil.copyfile(src / "model.zip", run / "best_model.zip")  # the folder then loads best_model.zip
    assert load_policy(run).source == str(run / "best_model.zip")
    np.testing.assert_array_equal(load_policy(run).predict(obs)[0], expected)
    # Its statistics gone: config.yml says it normalized, so it is refused.
    (run / "MJS-ISM-v0" / "vecnormalize.pkl").unlink()
    with pytest.raises(MissingNormalizationError, match="config.yml"):
        load_policy(run)


def _fake_zip(path: Path, module: str) -> Path:
    import zipfile

    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("data", json.dumps({"policy_class": {"__module__": module}}))
    return path


def test_sb3_contrib_models_load_or_are_refused_with_the_reason(tmp_path):
    import importlib.util

    from agents.load import algo_of

    with pytest.raises(ValueError, match="discrete actions"):
        algo_of(_fake_zip(tmp_path / "q.zip", "sb3_contrib.qrdqn.policies"))
    recurrent = _fake_zip(tmp_path / "r.zip", "sb3_contrib.common.recurrent.policies")
    if importlib.util.find_spec("sb3_contrib") is None:
        with pytest.raises(ValueError, match="install sb3-contrib"):
            algo_of(recurrent)
    else:
        assert algo_of(recurrent).__name__ == "RecurrentPPO"


def test_recurrent_ppo_threads_its_state_through_the_rollout(tmp_path):
    """With sb3-contrib installed: the rollout's costs equal SB3's evaluate_policy (which passes the state)."""
    sb3_contrib = pytest.importorskip("sb3_contrib")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    venv = make_vec_env("MJS-ISM-v0", n_envs=1, seed=0)
    model = sb3_contrib.RecurrentPPO("MlpLstmPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0,
                                     policy_kwargs={"net_arch": [8], "lstm_hidden_size": 8}, device="cpu")
    model.learn(32)
    model.save(tmp_path / "rppo.zip")
    policy = load_policy(tmp_path / "rppo.zip", stats=None)
    assert policy.stateful
    returns, _ = evaluate_policy(model, make_vec_env("MJS-ISM-v0", n_envs=1, seed=TEST_SEED0),
                                 n_eval_episodes=1, return_episode_rewards=True)
    assert evaluate_cost(policy, 1, TEST_SEED0)[0] == pytest.approx(-returns[0], rel=1e-5)


# ------------------------------------------------------------ issue 11: SB3 on Gymnasium's make_vec env
def test_sb3_learns_on_gym_make_vec_through_the_adapter():
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.vec_env import MJSISMSB3VecEnv, as_sb3_vec_env

    made = gym.make_vec("MJS-ISM-v0", num_envs=4, vectorization_mode="vector_entry_point", x0_range=5.0)
    with pytest.raises(ValueError, match="not a Gymnasium environment"):
        PPO("MlpPolicy", made)  # what users hit without the adapter
    venv = as_sb3_vec_env(made)
    assert isinstance(venv, MJSISMSB3VecEnv) and venv.num_envs == 4
    # Same configuration and the same episodes as SB3's DummyVecEnv over gym.make with those keywords.
    reference = make_vec_env("MJS-ISM-v0", n_envs=4, seed=7, env_kwargs={"x0_range": 5.0})
    venv.seed(7)
    np.testing.assert_allclose(venv.reset(), reference.reset(), rtol=1e-6, atol=1e-7)
    torch.manual_seed(0)
    model = PPO("MlpPolicy", VecMonitor(venv), n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8]})
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(256)
    assert model.num_timesteps == 256
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters(), strict=True))
    # Refused with the reason: another kind of vector env.
    sync = gym.make_vec("MJS-ISM-v0", num_envs=2, vectorization_mode="sync")
    with pytest.raises(TypeError, match="make_vec_env"):
        as_sb3_vec_env(sync)


# ------------------------------------------------------------------------- issue 10: one BC pipeline
@pytest.mark.slow  # two behaviour-cloning runs, one through the CLI
def test_bc_cli_and_run_bc_write_one_kind_of_run(tmp_path, capsys):
    from agents.bc import BCConfig, run_bc
    from mjs_ism.commands.bc import main as bc_main

    out = tmp_path / "bc-cli"
    assert bc_main(["--out", str(out), "--episodes", "2", "--epochs", "2", "--final-eval-episodes", "2"]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["algo"] == "bc" and record["status"] == "done" and record["command"].startswith("python -m agents.bc")
    assert len(record["bc"]["losses"]) == 3  # the loss before any update, then one per epoch
    np.testing.assert_allclose(record["result"]["eval_costs"], evaluate_cost(load_policy(out), 2, TEST_SEED0),
                               rtol=1e-9)
    assert bc_main(["--out", str(out), "--episodes", "2", "--epochs", "2"]) == 2  # a done run needs --force
    assert "--force" in capsys.readouterr().err
    # The sweep's BC-only run: the same pipeline, plus a step-0 learning-curve point on validation seeds.
    out2 = tmp_path / "bc-sweep"
    result = run_bc(BCConfig(out=out2, episodes=2, epochs=2, params={"policy_kwargs": "dict(net_arch=[8])"},
                             validation_episodes=2, test_episodes=0))
    assert result["algo"] == "bc" and result["timesteps"] == 0 and "losses" not in result["bc"]
    assert result["eval_cost_mean"] is None
    with np.load(out2 / "eval" / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [0]
        np.testing.assert_allclose(-data["results"][0], evaluate_cost(load_policy(out2), 2, VALIDATION_SEED0), rtol=1e-9)
    for name in ("model.zip", "model_vecnormalize.pkl", "run.json"):
        assert (out2 / name).is_file()
    with pytest.raises(ValueError, match=r"^seed: seeds 999999..1000000 must lie in the training range"):
        BCConfig(out=tmp_path / "x", seed=999_999, episodes=2)


def test_training_seeds_never_reach_the_test_seeds(tmp_path):
    with pytest.raises(ValueError, match=r"^seed: seeds 999999..1000000 must lie in the training range"):
        train(timesteps=64, seed=999_999, out=tmp_path / "s", **FAST)
    assert not (tmp_path / "s").exists()  # refused before any work


def test_agents_modules_import_no_cycle_and_not_the_cli():
    import subprocess
    import sys

    code = ("import sys, agents.bc, agents.envs, agents.runs, agents.load; "
            "bad = [m for m in ('agents.train', 'mjs_ism', 'mjs_ism.cli') if m in sys.modules]; "
            "assert not bad, bad; import agents.train; assert 'mjs_ism' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_the_run_record_takes_python_objects_in_params(tmp_path):
    out = tmp_path / "obj"
    params = {**TINY, "policy_kwargs": {"net_arch": [8], "activation_fn": __import__("torch").nn.Tanh}}
    train(timesteps=128, out=out, **{**FAST, "params": params})
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "done" and "Tanh" in record["params"]["policy_kwargs"]["activation_fn"]


def test_resume_of_a_run_that_crashed_before_it_started_says_so(tmp_path, capsys):
    out = tmp_path / "r"
    out.mkdir()
    (out / "run.json").write_text(json.dumps({"algo": "ppo", "status": "crashed", "error": "ImportError: x"}))
    assert _cli_train("--resume", "--timesteps", "64", "--out", str(out), *CLI_TINY) == 2
    err = capsys.readouterr().err
    assert "crashed" in err and "ImportError: x" in err and "without resume" in err


# ------------------------------------------------------------------------ issue 20: the fast PPO recipe
FAST_YML = Path(__file__).resolve().parent.parent / "agents" / "hyperparams" / "ppo-fast.yml"


def test_fast_ppo_recipe_loads_and_trains_on_the_batched_env_it_names(tmp_path):
    from agents.train import TrainConfig

    hp = load_hyperparams("ppo", FAST_YML)
    assert hp.vec_env == "batched" and hp.n_envs >= 32 and hp.algo_kwargs["batch_size"] >= 1024
    assert "vec_env" not in hp.algo_kwargs  # ours, not PPO's
    # A few hundred steps of the recipe itself (its network, epochs, schedule), on fewer copies, as the
    # README runs it (mjs-ism train --hyperparams ...: the file's batched env, the progress bar).
    tiny = {"n_steps": 64, "batch_size": 128}
    assert _cli_train("--hyperparams", str(FAST_YML), "--n-envs", "4", "--timesteps", "256", "--params",
                      "n_steps=64", "batch_size=128", "--out", str(tmp_path / "fast"), "--eval-freq", "0",
                      "--final-eval-episodes", "0") == 0
    record = json.loads((tmp_path / "fast" / "run.json").read_text())
    assert record["result"]["timesteps"] == 256 and record["vec_env"] == "batched"
    assert record["config"]["vec_env"] is None  # the file's choice, found again on resume
    assert hp.torch_threads == 2 and record["torch_threads"] == 2 and record["config"]["torch_threads"] is None
    import torch

    assert torch.get_num_threads() == 2  # the file's: what the run just used
    model = load_policy(tmp_path / "fast").model
    assert model.n_epochs == hp.algo_kwargs["n_epochs"]
    # its Adam is the fused one (the same update in one kernel per step: docs/agents.md, "Fast PPO"),
    # also once saved and loaded
    assert model.policy.optimizer.defaults["fused"] is True
    # The config's vec_env wins over the file's, and so does the file's key given in params.
    train(hyperparams=FAST_YML, n_envs=2, timesteps=128, params={**tiny, "vec_env": "dummy"}, out=tmp_path / "d",
          validation_freq=0, test_episodes=0, progress_bar=False, torch_threads=1)
    assert json.loads((tmp_path / "d" / "run.json").read_text())["vec_env"] == "dummy"
    assert json.loads((tmp_path / "d" / "run.json").read_text())["torch_threads"] == 1  # the config's wins
    assert torch.get_num_threads() == 1
    with pytest.raises(ValueError, match=r"torch_threads \(in .*ppo-fast.yml\): expected an int >= 1, got 0"):
        load_hyperparams("ppo", FAST_YML, overrides={"torch_threads": 0})
    with pytest.raises(ValueError, match=r"torch_threads: expected an int >= 1, got 0"):
        TrainConfig(torch_threads=0)
    with pytest.raises(ValueError, match=r"vec_env: expected one of"):
        load_hyperparams("ppo", FAST_YML, overrides={"vec_env": "ray"})
    # A residual agent needs one gym env per copy: refused before any work, naming the file.
    with pytest.raises(ValueError, match=r"ppo-fast.yml asks for vec_env 'batched'"):
        train(TrainConfig(hyperparams=FAST_YML, residual="jump-lq", out=tmp_path / "r"))
    assert not (tmp_path / "r").exists()
