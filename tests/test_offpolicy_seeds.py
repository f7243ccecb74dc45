"""benchmarks.offpolicy_seeds at a tiny budget, and the log-reward hyperparameter files it is for."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.hyperparameters import DEFAULT_HYPERPARAMS_DIR, load_hyperparams

TINY = {"n_envs": 2, "learning_starts": 20, "batch_size": 16, "buffer_size": 500}


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_the_log_reward_files_ask_for_the_transform_raw_observations_and_batched_envs(algo):
    hp = load_hyperparams(algo, DEFAULT_HYPERPARAMS_DIR / f"{algo}-log.yml")
    assert (hp.reward_transform, hp.normalize, hp.vec_env) == ("log1p:10000", None, "batched")
    assert hp.n_timesteps == 200_000 and "reward_transform" not in hp.algo_kwargs
    with pytest.raises(ValueError, match="reward_transform.*sac-log.yml"):
        load_hyperparams(algo, DEFAULT_HYPERPARAMS_DIR / "sac-log.yml", overrides={"reward_transform": "log"})


def test_the_files_transform_is_recorded_and_the_configs_overrides_it(tmp_path):
    from agents.train import train

    hp = DEFAULT_HYPERPARAMS_DIR / "td3-log.yml"
    common = dict(algo="td3", hyperparams=hp, params=TINY, timesteps=64, validation_freq=0, test_episodes=0,
                  progress_bar=False)
    train(out=tmp_path / "a", **common)
    train(out=tmp_path / "b", reward_transform="none", **common)
    a, b = (json.loads((tmp_path / k / "run.json").read_text()) for k in "ab")
    assert (a["reward_transform"], b["reward_transform"]) == ("log1p:10000", "none")
    assert not (tmp_path / "a" / "model_vecnormalize.pkl").exists()  # normalize: False


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_seed_study_scores_the_final_models_against_jump_lq_on_the_test_seeds(tmp_path, capsys):
    """The ratios are the final models' mean test cost over jump-lq's on the same seeds, computed here
    independently with agents.evaluation; the median is the median of the seeds'."""
    from agents.evaluation import evaluate_cost
    from agents.load import load_policy
    from baselines.registry import make_baseline
    from benchmarks.offpolicy_seeds import format_table, seed_study
    from mjs_env import paper_plant  # noqa: F401  (the env's registration)
    from mjs_ism.commands.offpolicy_seeds import main

    out = tmp_path / "runs"
    result = seed_study("td3", DEFAULT_HYPERPARAMS_DIR / "td3-log.yml", seeds=(0, 3), out=out, timesteps=64,
                        params=TINY, eval_freq=32, eval_episodes=1, test_episodes=2)
    import gymnasium as gym

    env = gym.make("MJS-ISM-v0")
    jump_lq = make_baseline("jump-lq", env.unwrapped.config)  # type: ignore[attr-defined]
    ref = np.mean(evaluate_cost(jump_lq, 2, 1_000_000))
    assert result["reference_test_cost"] == pytest.approx(ref, rel=1e-9)
    ratios = []
    for row, seed in zip(result["runs"], (0, 3), strict=True):
        mine = np.mean(evaluate_cost(load_policy(out / f"seed{seed}" / "model.zip"), 2, 1_000_000))
        assert row["seed"] == seed and row["test_ratio"] == pytest.approx(mine / ref, rel=1e-6)
        assert row["timesteps"] == 64 and len(row["validation"]["steps"]) == 2
        ratios.append(mine / ref)
    assert result["median_test_ratio"] == pytest.approx(np.median(ratios), rel=1e-6)
    assert "median test ratio to jump-lq" in format_table(result)
    # --no-train scores the same folders again (nothing retrained), and an existing run is not replaced.
    assert main(["--algo", "td3", "--hyperparams", str(DEFAULT_HYPERPARAMS_DIR / "td3-log.yml"), "--seeds",
                 "0", "3", "--out", str(out), "--no-train", "--test-episodes", "2", "--eval-episodes", "1"]) == 0
    assert f"{result['median_test_ratio']:.3f}" in capsys.readouterr().out
    with pytest.raises(FileExistsError):
        seed_study("td3", DEFAULT_HYPERPARAMS_DIR / "td3-log.yml", seeds=(0,), out=out, timesteps=64,
                   params=TINY, eval_freq=0, test_episodes=1)
