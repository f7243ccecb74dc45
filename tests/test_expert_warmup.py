"""The off-policy warm-up on an expert (:mod:`agents.expert_warmup`): the replay buffer's first
transitions are the expert's own episodes, checked against an independent rollout of the expert and a
replay of the expert over the stored observations (a stateful expert, across an episode's end)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from agents.evaluation import rollout
from agents.residual import expert_config, make_expert_for
from agents.train import TrainConfig, train

if TYPE_CHECKING:
    from agents.expert_warmup import ExpertWarmup


@pytest.fixture(autouse=True)
def _sb3() -> None:
    """SB3 (and torch) only when a test runs, not at collection."""
    pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parent.parent
ENV = {"max_episode_steps": 12}  # 20 warm-up steps per env cross an episode's end
N_ENVS, WARM = 4, 80


def _train(tmp_path: Path, noise: float, expert: str = "jump-lqg", algo: str = "td3") -> ExpertWarmup:
    from agents.expert_warmup import ExpertWarmup

    warm = ExpertWarmup(make_expert_for(expert, expert_config(ENV)), steps=WARM, noise_std=noise, seed=3)
    hyperparams = {"td3": "td3-log.yml", "tqc": "tqc.yml"}[algo]
    train(TrainConfig(algo=algo, timesteps=96, n_envs=N_ENVS, seed=0, env_kwargs=dict(ENV),
                      hyperparams=str(ROOT / "agents" / "hyperparams" / hyperparams),
                      params={"batch_size": 16, "buffer_size": 200, "expert_warmup": "none"},
                      out=tmp_path / "run", validation_freq=0,
                      test_episodes=0, checkpoint_freq=10**9, progress_bar=False, callbacks=[warm]))
    return warm


def _expert_replay(expert: Any, obs: np.ndarray, dones: np.ndarray) -> np.ndarray:
    """The expert's actions on the stored observations of one env, its state reset at each episode."""
    out, state = [], None
    for t in range(len(obs)):
        start = t == 0 or bool(dones[t - 1])
        a, state = expert.predict(obs[t][None], state=state, episode_start=np.array([start]), deterministic=True)
        out.append(np.asarray(a, dtype=np.float32).reshape(-1))
    return np.array(out)


@pytest.mark.parametrize("algo", ["td3", "tqc"])
def test_the_warmup_transitions_are_the_experts(tmp_path: Path, algo: str) -> None:
    warm = _train(tmp_path, noise=0.0, algo=algo)
    model, rows = warm.model, WARM // N_ENVS
    buf = model.replay_buffer
    assert model.learning_starts == WARM and warm.expert_steps == WARM
    assert not {"_sample_action", "_excluded_save_params"} & set(vars(model))  # SB3's own after it
    # the first episode of env i is the expert's episode on training seed i, observation for observation
    # (the batched training env and a single env agree to float32 rounding)
    ref = rollout(make_expert_for("jump-lqg", expert_config(ENV)), N_ENVS, 0, ENV)
    for i in range(N_ENVS):
        np.testing.assert_allclose(buf.observations[:12, i], ref.obs[ref.episode == i][:12], rtol=1e-5, atol=1e-6)
    assert buf.dones[:rows].sum() == N_ENVS  # one episode end per env inside the warm-up
    # every warm-up action is the expert's on what was stored, across the episode's end (a fresh expert)
    fresh = make_expert_for("jump-lqg", expert_config(ENV))
    for i in range(N_ENVS):
        expert = _expert_replay(fresh, buf.observations[:rows, i], buf.dones[:rows, i])
        np.testing.assert_allclose(buf.actions[:rows, i], np.clip(expert, -1, 1), rtol=0, atol=1e-6)
    # after it, the agent's own actions (TD3 with its noise, TQC's sampled ones): not the expert's
    after = _expert_replay(fresh, buf.observations[:rows + 4, 0], buf.dones[:rows + 4, 0])[rows:]
    assert np.abs(buf.actions[rows:rows + 4, 0] - after).max() > 1e-3


def test_the_noise_has_its_standard_deviation(tmp_path: Path) -> None:
    warm = _train(tmp_path, noise=0.2, expert="jump-lq")
    buf, rows = warm.model.replay_buffer, WARM // N_ENVS
    fresh = make_expert_for("jump-lq", expert_config(ENV))
    diffs = np.concatenate([
        (buf.actions[:rows, i] - _expert_replay(fresh, buf.observations[:rows, i], buf.dones[:rows, i])).ravel()
        for i in range(N_ENVS)])
    inside = np.abs(buf.actions[:rows].ravel()) < 1  # clipped ones are not Gaussian
    d = diffs[inside]
    # 80 draws of N(0, 0.2): the sample sd within 25 % (about 3 standard errors of an sd, 0.016)
    assert len(d) > 40 and 0.15 < d.std() < 0.25 and abs(d.mean()) < 0.1


def test_only_for_off_policy_models_and_valid_arguments(tmp_path: Path) -> None:
    from agents.expert_warmup import ExpertWarmup

    expert = make_expert_for("jump-lq", expert_config(ENV))
    with pytest.raises(TypeError, match="expert: expected an object with predict"):
        ExpertWarmup(object(), 10)
    with pytest.raises(ValueError, match="steps: expected an int >= 1, got 0"):
        ExpertWarmup(expert, 0)
    with pytest.raises(ValueError, match="noise_std"):
        ExpertWarmup(expert, 10, noise_std=-0.1)
    with pytest.raises(TypeError, match="ExpertWarmup: an off-policy model"):
        train(TrainConfig(algo="ppo", timesteps=64, n_envs=2, env_kwargs=dict(ENV), params={"n_steps": 32,
                          "batch_size": 32}, out=tmp_path / "ppo", validation_freq=0, test_episodes=0,
                          progress_bar=False, callbacks=[ExpertWarmup(expert, 10)]))
    # the file's warm-up (tqc.yml has one) and another passed in: refused, not one undoing the other
    with pytest.raises(ValueError, match="already has a warm-up callback"):
        train(TrainConfig(algo="tqc", timesteps=32, n_envs=2, env_kwargs=dict(ENV), out=tmp_path / "tqc",
                          params={"batch_size": 16, "buffer_size": 200}, validation_freq=0, test_episodes=0,
                          progress_bar=False, callbacks=[ExpertWarmup(expert, 10)]))


def test_the_hyperparameter_key_runs_the_warmup_and_is_recorded(tmp_path: Path) -> None:
    """``expert_warmup: 'NAME:STEPS:NOISE'`` in a hyperparameter file (here as a ``params`` override, as
    ``mjs-ism train --params`` gives it) runs the same warm-up, on the nominal model, and run.json says so."""
    import json

    from stable_baselines3.common.callbacks import BaseCallback

    class Grab(BaseCallback):  # type: ignore[misc]
        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self.buffer = self.model.replay_buffer

    grab = Grab()
    train(TrainConfig(algo="td3", timesteps=96, n_envs=N_ENVS, seed=0, env_kwargs=dict(ENV),
                      hyperparams=str(ROOT / "agents" / "hyperparams" / "td3-log.yml"),
                      params={"batch_size": 16, "buffer_size": 200, "expert_warmup": f"jump-lqg:{WARM}:0"},
                      out=tmp_path / "run", validation_freq=0, test_episodes=0, checkpoint_freq=10**9,
                      progress_bar=False, callbacks=[grab]))
    rows, buf = WARM // N_ENVS, grab.buffer
    fresh = make_expert_for("jump-lqg", expert_config(ENV))
    expert = _expert_replay(fresh, buf.observations[:rows, 1], buf.dones[:rows, 1])
    np.testing.assert_allclose(buf.actions[:rows, 1], np.clip(expert, -1, 1), rtol=0, atol=1e-6)
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["expert_warmup"] == ["jump-lqg", WARM, 0.0]


@pytest.mark.parametrize("spec, algo, message", [
    ("jump-lq", "td3", r"expected 'EXPERT:STEPS' or 'EXPERT:STEPS:NOISE'"),
    ("jump-lq:many", "sac", r"expected 'EXPERT:STEPS'"),
    ("jump-lq:0", "td3", r"expected steps >= 1 and a noise std >= 0, got 'jump-lq:0'"),
    ("jump-lq:10:-1", "td3", r"noise std >= 0"),
    ("jump-lq:10", "ppo", r"fills a replay buffer; expected algo one of \('sac', 'td3', 'tqc'\), got 'ppo'"),
])
def test_bad_expert_warmup_specs(spec: str, algo: str, message: str) -> None:
    from agents.hyperparameters import load_hyperparams, parse_expert_warmup

    with pytest.raises(ValueError, match=message):
        parse_expert_warmup(spec, algo)
    assert parse_expert_warmup("jump-lq:10", "sac") == ("jump-lq", 10, 0.1)
    assert parse_expert_warmup("none", "ppo") is None
    with pytest.raises(ValueError, match=r"expert_warmup \(in .*td3-log\.yml\)"):
        load_hyperparams("td3", ROOT / "agents" / "hyperparams" / "td3-log.yml", overrides={"expert_warmup": "x"})


def test_a_model_saved_during_the_warmup_loads(tmp_path: Path) -> None:
    """A validation inside the warm-up saves a best model (and the final save comes before its end):
    the patched sampling is left out of the file, which loads as a plain TD3."""
    from stable_baselines3 import TD3

    from agents.expert_warmup import ExpertWarmup

    warm = ExpertWarmup(make_expert_for("jump-lq", expert_config(ENV)), steps=10_000)
    train(TrainConfig(algo="td3", timesteps=64, n_envs=2, seed=0, env_kwargs=dict(ENV),
                      hyperparams=str(ROOT / "agents" / "hyperparams" / "td3-log.yml"),
                      params={"batch_size": 16, "buffer_size": 200}, out=tmp_path / "run", validation_freq=32,
                      validation_episodes=1, test_episodes=0, checkpoint_freq=32, progress_bar=False,
                      callbacks=[warm]))
    for name in ("best_model.zip", "model.zip"):
        model = TD3.load(tmp_path / "run" / name, device="cpu")
        assert "_sample_action" not in vars(model)
    assert warm.expert_steps == 64 and not {"_sample_action", "_excluded_save_params"} & set(vars(warm.model))
