"""Seeded, lock-step rollouts of any policy with the project's predict interface."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjs_env.protocol import ENV_ID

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
    import gymnasium as gym

    import mjs_env  # noqa: F401  (registers the env)

    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ValueError(f"n_episodes: expected an int >= 1, got {n_episodes!r}")
    envs = [gym.make(ENV_ID, **(env_kwargs or {})) for _ in range(n_episodes)]
    obs = np.stack([env.reset(seed=int(seed) + k)[0] for k, env in enumerate(envs)])
    cost = np.zeros(n_episodes)
    active = np.ones(n_episodes, dtype=bool)
    state, start = None, np.ones(n_episodes, dtype=bool)
    obs_log: list[NDArray[np.float32]] = []
    act_log: list[NDArray[np.float32]] = []
    ep_log: list[NDArray[np.int64]] = []
    while active.any():
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=deterministic)
        action = np.asarray(action, dtype=np.float32).reshape(n_episodes, -1)
        start = np.zeros(n_episodes, dtype=bool)
        rows = np.flatnonzero(active)
        if record:
            obs_log.append(obs[rows].copy())
            act_log.append(action[rows].copy())
            ep_log.append(rows.copy())
        for k in rows:
            o, r, term, trunc, _ = envs[k].step(action[k])
            cost[k] -= float(r)
            obs[k] = o
            if term or trunc:
                active[k] = False
    for env in envs:
        env.close()
    if not record:
        dim = obs.shape[1]
        return Rollouts(np.zeros((0, dim), np.float32), np.zeros((0, 0), np.float32),
                        np.zeros(0, np.int64), cost)
    ep = np.concatenate(ep_log)
    order = np.argsort(ep, kind="stable")  # episode after episode, time order kept within each
    return Rollouts(np.concatenate(obs_log)[order], np.concatenate(act_log)[order], ep[order], cost)


def evaluate_cost(policy: Any, n_episodes: int, seed: int,
                  env_kwargs: dict[str, Any] | None = None) -> list[float]:
    """Episode costs of ``policy`` (deterministic) on seeds ``seed .. seed + n_episodes - 1``."""
    return rollout(policy, n_episodes, seed, env_kwargs, record=False).costs.tolist()
