"""Training's periodic validation runs on the project's episode runner and scores exactly what SB3's
``evaluate_policy`` scores on the training stack (plain, frame-stacked, residual agents)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mjs_env.protocol import VALIDATION_SEED0

ENV_KW = {"max_episode_steps": 60}
N = 3


@pytest.mark.parametrize("frame_stack, residual", [(1, None), (2, None), (1, "jump-lq")])
def test_validation_equals_sb3_evaluate_policy(tmp_path: Path, frame_stack: int, residual: str | None) -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import sync_envs_normalization

    from agents.callbacks import ValidationCallback
    from agents.envs import make_eval_env, make_train_env
    from agents.load import current_policy
    from agents.residual import expert_config, make_expert_for

    venv = make_train_env(2, 0, ENV_KW, {"norm_obs": True, "norm_reward": False}, frame_stack=frame_stack,
                          residual=residual)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8]})
    model.learn(64)  # observation statistics away from (0, 1), weights away from the initialization
    expert = make_expert_for(residual, expert_config(ENV_KW)) if residual else None
    callback = ValidationCallback(lambda m: current_policy(m, frame_stack, expert),
                                  range(VALIDATION_SEED0, VALIDATION_SEED0 + N), ENV_KW, eval_freq=1,
                                  best_model_save_path=tmp_path, log_path=tmp_path / "eval")
    callback.init_callback(model)
    assert callback.on_step()

    reference = make_eval_env(N, VALIDATION_SEED0, ENV_KW, True, frame_stack=frame_stack, residual=residual)
    sync_envs_normalization(model.get_env(), reference)
    returns, lengths = evaluate_policy(model, reference, n_eval_episodes=N, deterministic=True,
                                       return_episode_rewards=True)
    # SB3's Monitor rounds each return to 6 decimals; the runner keeps the exact sum.
    np.testing.assert_allclose(callback.evaluations_results[0], returns, rtol=0, atol=6e-7)
    assert callback.evaluations_length[0] == list(lengths)
    with np.load(tmp_path / "eval" / "evaluations.npz") as log:
        assert log["timesteps"].tolist() == [model.num_timesteps]
        np.testing.assert_array_equal(log["results"], [callback.evaluations_results[0]])
    assert (tmp_path / "best_model.zip").is_file()
    assert callback.best_mean_reward == pytest.approx(np.mean(returns), abs=6e-7)


def test_validation_callback_keeps_the_best_and_skips_between(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Evaluations every ``eval_freq`` calls only; a worse one leaves the best model and score alone."""
    from agents.callbacks import ValidationCallback

    scores = iter([-2.0, -5.0])

    class Fixed:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):  # noqa: ANN001, ANN201
            return np.zeros((len(obs), 1), np.float32), None

    class FakeModel:
        num_timesteps = 0
        saved: list[str] = []
        logger = _NullLogger()

        def save(self, path: str) -> None:
            self.saved.append(path)

    model = FakeModel()
    calls: list[int] = []

    def policy_of(m: object) -> Fixed:
        calls.append(model.num_timesteps)
        return Fixed()

    callback = ValidationCallback(policy_of, [VALIDATION_SEED0], ENV_KW, eval_freq=2,
                                  best_model_save_path=tmp_path)
    callback.model = model
    import agents.callbacks as cb_mod

    real = cb_mod.run_episodes

    def fake_run(policy, seeds, env_kwargs):  # noqa: ANN001, ANN202
        done = real(policy, seeds, env_kwargs)
        return type(done)(**{**done.__dict__, "costs": np.array([-next(scores)])})

    monkeypatch.setattr(cb_mod, "run_episodes", fake_run)
    for step in range(1, 5):
        model.num_timesteps = step
        callback.on_step()
    assert calls == [2, 4]
    assert callback.evaluations_timesteps == [2, 4]
    assert callback.best_mean_reward == -2.0 and callback.last_mean_reward == -5.0
    assert len(model.saved) == 1


class _NullLogger:
    def record(self, *args: object, **kwargs: object) -> None:
        pass

    def dump(self, *args: object, **kwargs: object) -> None:
        pass
