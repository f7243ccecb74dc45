"""Seeded, lock-step rollouts of any policy with the project's predict interface, as the training side
reads them (:func:`mjs_env.rollout.run_episodes` runs the episodes)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjs_env.protocol import ENV_ID
from mjs_env.rollout import run_episodes

__all__ = ["ENV_ID", "Rollouts", "evaluate_cost", "rollout"]


@dataclass
class Rollouts:
    """Transitions of ``n`` episodes, concatenated episode after episode.

    Attributes
    ----------
    obs : ndarray (T, obs_dim)
        Raw observations the policy acted on.
    actions : ndarray (T, p)
        The actions it returned (before the env's clipping).
    episode : ndarray (T,)
        Episode index of each transition.
    costs : ndarray (n,)
        Episode costs (-return).
    """

    obs: NDArray[np.float32]
    actions: NDArray[np.float32]
    episode: NDArray[np.int64]
    costs: NDArray[np.float64]


def rollout(policy: Any, n_episodes: int, seed: int, env_kwargs: dict[str, Any] | None = None,
            record: bool = True, deterministic: bool = True) -> Rollouts:
    """Run ``n_episodes`` episodes side by side, episode ``k`` on seed ``seed + k``.

    One batched ``policy.predict`` per step over the episodes still running; a stateful policy's
    ``state`` is threaded through (``episode_start`` is True on the first step), and a finished
    episode's row keeps being predicted but not stepped, so the batch shape never changes.

    Parameters
    ----------
    policy : object
        ``predict(observation, state, episode_start, deterministic) -> (action, state)``.
    n_episodes : int
        Episodes (>= 1).
    seed : int
        Seed of the first episode.
    env_kwargs : dict, optional
        ``gym.make("MJS-ISM-v0", **env_kwargs)``.
    record : bool
        Keep the observations and actions (False: costs only, empty arrays).
    deterministic : bool
        Passed to ``predict``.
    """
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ValueError(f"n_episodes: expected an int >= 1, got {n_episodes!r}")
    done = run_episodes(policy, range(int(seed), int(seed) + int(n_episodes)), dict(env_kwargs or {}),
                        deterministic=deterministic, record=record)
    return Rollouts(done.obs, done.actions, done.episode, done.costs)


def evaluate_cost(policy: Any, n_episodes: int, seed: int,
                  env_kwargs: dict[str, Any] | None = None) -> list[float]:
    """Episode costs of ``policy`` (deterministic) on seeds ``seed .. seed + n_episodes - 1``."""
    return rollout(policy, n_episodes, seed, env_kwargs, record=False).costs.tolist()
