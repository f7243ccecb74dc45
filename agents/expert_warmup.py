"""Off-policy warm-up on an expert: the first env steps act with a baseline, not uniformly at random.

SAC and TD3 fill their replay buffer with ``learning_starts`` steps of uniformly random actions before
the first gradient step. On this plant random actions drive the state far from the reference, so the
critic's first data lie where no good policy goes (docs/offpolicy.md). :class:`ExpertWarmup` makes
those steps the expert's instead (``jump-lq`` by default: the strongest causal model-based law),
with Gaussian noise in the normalized action units so that the critic sees actions beside the
expert's: the replay buffer then starts with the transitions of a good policy and its neighbourhood,
collected through SB3's own rollout (its terminal observations, the reward transform and the
VecNormalize statistics as for every other step). The steps count in the run's budget; learning
starts after them.

The expert reads only what a controller has: the observations the agent sees (``model._last_obs``, or
the raw ones under ``VecNormalize``) and the nominal model of the training env (its
:class:`mjs_env.EnvConfig`), never ``info``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from mjs_env._checks import as_float, as_int

__all__ = ["ExpertWarmup"]


class ExpertWarmup(BaseCallback):  # type: ignore[misc]
    """Act with ``expert`` (plus noise) for the first ``steps`` env steps of an off-policy run.

    Parameters
    ----------
    expert : object
        A policy with ``predict(observation, state, episode_start, deterministic)`` that takes a batch
        of observations, one per training env (the baselines of :mod:`baselines.registry` do).
    steps : int
        Env steps, summed over the envs, that act with the expert (>= 1). They replace the random
        warm-up: the model's ``learning_starts`` becomes ``steps``.
    noise_std : float
        Standard deviation of the Gaussian noise added to the expert's action in the normalized
        units of the action space ([-1, 1]), clipped to it (0: the expert's own actions).
    seed : int
        Seed of the noise.
    """

    def __init__(self, expert: Any, steps: int, noise_std: float = 0.1, seed: int = 0) -> None:
        super().__init__()
        if not hasattr(expert, "predict"):
            raise TypeError(f"expert: expected an object with predict(), got {expert!r}")
        self.expert = expert
        self.steps = as_int("steps", steps, 1)
        self.noise_std = as_float("noise_std", noise_std, low=0.0)
        self.rng = np.random.default_rng(as_int("seed", seed, 0))
        self.expert_steps = 0
        self._state: Any = None
        self._starts: np.ndarray | None = None
        self._original: Any = None

    def _on_training_start(self) -> None:
        from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

        model = self.model
        if not isinstance(model, OffPolicyAlgorithm):
            raise TypeError(f"ExpertWarmup: an off-policy model (SAC, TD3, TQC) expected, got "
                            f"{type(model).__name__}")
        if model.num_timesteps >= self.steps:  # a resumed run past its warm-up
            return
        if "_sample_action" in vars(model):  # two warm-ups would each restore the other's sampling
            raise ValueError("ExpertWarmup: the model already has a warm-up callback (the hyperparameter "
                             "file's expert_warmup and one passed in callbacks?); give one of them")
        self._original = model._sample_action
        model._sample_action = self._sample  # type: ignore[method-assign]
        # A save during the warm-up (a checkpoint, a best model) leaves both instance attributes out.
        excluded = model._excluded_save_params
        model._excluded_save_params = (  # type: ignore[method-assign]
            lambda: [*excluded(), "_sample_action", "_excluded_save_params"])
        model.learning_starts = self.steps
        self._starts = np.ones(model.n_envs, dtype=bool)

    def _sample(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
                ) -> tuple[np.ndarray, np.ndarray]:
        model = self.model
        if model.num_timesteps >= self.steps:  # the warm-up is over: SB3's own sampling from now on
            original = self._original
            self._on_training_end()
            return original(learning_starts, action_noise, n_envs)  # type: ignore[no-any-return]
        obs = model._last_original_obs if model._vec_normalize_env is not None else model._last_obs
        action, self._state = self.expert.predict(obs, state=self._state, episode_start=self._starts,
                                                  deterministic=True)
        scaled = model.policy.scale_action(np.asarray(action, dtype=np.float32).reshape(n_envs, -1))
        if self.noise_std > 0:
            scaled = scaled + self.rng.normal(0.0, self.noise_std, size=scaled.shape)
        scaled = np.clip(scaled, -1.0, 1.0).astype(np.float32)
        self.expert_steps += n_envs
        return model.policy.unscale_action(scaled), scaled

    def _on_step(self) -> bool:
        if self._starts is not None:
            self._starts = np.asarray(self.locals["dones"], dtype=bool).copy()
        return True

    def _on_training_end(self) -> None:
        if self._original is not None:  # the instance attributes go: the class's methods again
            delattr(self.model, "_sample_action")
            delattr(self.model, "_excluded_save_params")
            self._original = None
            self._starts = None
