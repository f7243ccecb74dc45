"""PPO started from a saved model (``TrainConfig.init_model``, ``mjs-ism train --init-model``): the weights
and statistics carried over exactly, the frozen observation statistics, the refusals, a run end to end.
Tiny budgets: machinery, not learning."""

from __future__ import annotations

import json
import math
import pickle
from importlib.util import find_spec

import numpy as np
import pytest

if find_spec("stable_baselines3") is None or find_spec("torch") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3, torch)", allow_module_level=True)

from agents.train import TrainConfig, build_model, resolve_plan, train  # noqa: E402

TINY = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"}
HIDDEN = {"observe_mode": False, "max_episode_steps": 40}
# A tiny stacked (k = 2) mode-hidden PPO run: the source model and the runs that start from it.
TINY_RUN = dict(timesteps=256, n_envs=2, params=TINY, env_kwargs=HIDDEN, frame_stack=2, validation_freq=0,
                test_episodes=0, progress_bar=False)


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """The model the others start from."""
    out = tmp_path_factory.mktemp("init") / "source"
    train(**TINY_RUN, out=out)
    return out


def _config(source, tmp_path, **kwargs):
    base = dict(TINY_RUN, out=tmp_path / "run", init_model=source / "model.zip")
    return TrainConfig(**{**base, **kwargs})


def _stats(path):
    with open(path, "rb") as f:
        return pickle.load(f)


def test_loaded_weights_and_statistics_equal_the_source_before_learning(source, tmp_path):
    from stable_baselines3 import PPO

    model, venv, checkpoint, record = build_model(resolve_plan(_config(source, tmp_path, bc_log_std=-2.5)))
    theirs = PPO.load(source / "model.zip", device="cpu").policy.state_dict()
    ours = model.policy.state_dict()
    assert checkpoint is None and set(ours) == set(theirs)
    for name, value in theirs.items():
        if name == "log_std":
            assert ours[name].tolist() == [-2.5] != value.tolist()  # set by bc_log_std
        else:
            assert ours[name].equal(value), name  # exact
    saved = _stats(source / "model_vecnormalize.pkl")
    np.testing.assert_array_equal(venv.obs_rms.mean, saved.obs_rms.mean)
    np.testing.assert_array_equal(venv.obs_rms.var, saved.obs_rms.var)
    assert venv.obs_rms.count == saved.obs_rms.count and venv.training
    assert record["init_model"] == str(source / "model.zip")
    venv.close()


def test_log_std_none_or_nan_keeps_the_sources(source, tmp_path):
    from stable_baselines3 import PPO

    theirs = PPO.load(source / "model.zip", device="cpu").policy.log_std.tolist()
    for keep in (None, math.nan):
        model, venv, _, _ = build_model(resolve_plan(_config(source, tmp_path, bc_log_std=keep)))
        assert model.policy.log_std.tolist() == theirs
        venv.close()


def test_mismatched_frame_stack_or_observation_is_refused(source, tmp_path):
    with pytest.raises(ValueError, match=r"frame_stack 2 .*the run has frame_stack 3"):
        build_model(resolve_plan(_config(source, tmp_path, frame_stack=3)))
    observed = {"observe_mode": True, "max_episode_steps": 40}  # 9 entries a step, the source saw 7
    with pytest.raises(ValueError, match=r"observation_space of shape \(14,\), the training env \(18,\)"):
        build_model(resolve_plan(_config(source, tmp_path, env_kwargs=observed)))
    with pytest.raises(ValueError, match="network differs"):
        build_model(resolve_plan(_config(source, tmp_path, params={**TINY, "policy_kwargs": "dict(net_arch=[4])"})))


@pytest.mark.parametrize(("field", "value"), [("bc_warmstart", True), ("resume", True), ("residual", "jump-lq")])
def test_init_model_refuses_other_starts(source, tmp_path, field, value):
    kwargs = {field: value, "frame_stack": 1} if field == "residual" else {field: value}
    with pytest.raises(ValueError, match=f"init_model: .*expected {field}"):
        _config(source, tmp_path, **kwargs)


def test_init_model_refuses_other_algos_types_and_a_lone_freeze(source, tmp_path):
    with pytest.raises(ValueError, match="init_model: only implemented for ppo"):
        _config(source, tmp_path, algo="sac")
    with pytest.raises(TypeError, match="init_model: expected a path"):
        TrainConfig(init_model=3)
    with pytest.raises(ValueError, match="freeze_obs_stats: .*expected init_model"):
        TrainConfig(freeze_obs_stats=True)


def test_command_line_run_end_to_end_with_frozen_statistics(source, tmp_path):
    """``mjs-ism train --init-model``: value warm-up, then PPO; the observation statistics stay the source's
    exactly (saved as SB3's plain RunningMeanStd), the reward's move; the record names the source."""
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    from agents.load import load_policy
    from mjs_ism.cli import main as cli_main

    out = tmp_path / "cli"
    assert cli_main(["train", "--init-model", str(source), "--frame-stack", "2", "--freeze-obs-stats",
                     "--bc-log-std", "-2", "--bc-value-warmup", "128", "--timesteps", "384", "--n-envs", "2",
                     "--env-kwargs", "observe_mode=False", "max_episode_steps=40", "--params", "n_steps=64",
                     "batch_size=64", "n_epochs=1", "policy_kwargs=dict(net_arch=[8])", "--eval-freq", "0",
                     "--final-eval-episodes", "0", "--no-progress-bar", "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "done" and record["init_model"] == str(source)
    assert record["frame_stack"] == 2 and record["result"]["timesteps"] == 384
    saved, start = _stats(out / "model_vecnormalize.pkl"), _stats(source / "model_vecnormalize.pkl")
    assert type(saved.obs_rms) is RunningMeanStd
    np.testing.assert_array_equal(saved.obs_rms.mean, start.obs_rms.mean)
    np.testing.assert_array_equal(saved.obs_rms.var, start.obs_rms.var)
    assert saved.ret_rms.count == pytest.approx(start.ret_rms.count + 384, abs=1e-9)
    policy = load_policy(out)
    assert policy.k == 2 and np.isfinite(policy.predict(np.zeros(7, np.float32))[0]).all()


def test_statistics_move_without_freeze(source, tmp_path):
    train(_config(source, tmp_path, timesteps=128))
    saved, start = _stats(tmp_path / "run" / "model_vecnormalize.pkl"), _stats(source / "model_vecnormalize.pkl")
    # 128 steps of 2 envs, and the 2 first observations at reset
    assert saved.obs_rms.count == pytest.approx(start.obs_rms.count + 128 + 2, abs=1e-9)
    assert not np.array_equal(saved.obs_rms.mean, start.obs_rms.mean)


def test_init_model_flag_parses():
    import argparse

    from mjs_ism.commands.train import add_arguments

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--init-model", "dagger-hidden", "--freeze-obs-stats"])
    assert (args.init_model, args.freeze_obs_stats) == ("dagger-hidden", True)
    args = parser.parse_args([])
    assert (args.init_model, args.freeze_obs_stats) == (None, False)


def test_shipped_ppo_hidden_is_ppo_from_dagger_hidden_within_its_floor():
    """``ppo-hidden`` (docs/hidden-mode-agents.md): PPO-trained from ``dagger-hidden`` on mode-hidden with K = 4;
    on its card's 20 test seeds within 1.05x ``jump-lq-hidden``, and on two test seeds recomputed now."""
    from agents.evaluation import evaluate_cost
    from agents.load import PRETRAINED_DIR, load_policy, pretrained_names
    from mjs_env.protocol import TEST_SEED0

    if "ppo-hidden" not in pretrained_names():
        pytest.skip("ppo-hidden is not shipped")
    card = json.loads((PRETRAINED_DIR / "ppo-hidden.json").read_text())
    assert card["algo"] == "ppo" and card["frame_stack"] == 4 and card["env_kwargs"] == {"observe_mode": False}
    assert "--init-model dagger-hidden" in card["command"] and "--freeze-obs-stats" in card["command"]
    reference = card["eval"]["reference"]
    assert reference["name"] == "jump-lq-hidden" and len(card["eval"]["costs"]) == 20
    assert reference["ratio_of_means"] <= 1.05
    costs = evaluate_cost(load_policy("ppo-hidden"), 2, TEST_SEED0, {"observe_mode": False})
    assert np.mean(costs) <= 1.05 * np.mean(reference["costs"][:2])
