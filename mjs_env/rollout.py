"""The episode loop: seeded episodes of any policy with SB3's ``predict``, side by side, typed results.

:func:`run_episodes` runs one env per seed in lockstep: one batched ``predict`` per step over every
row (a finished episode's row keeps its last observation and is predicted but not stepped, so the
batch shape never changes), a stateful policy's ``state`` threaded through, ``episode_start`` True on
the first step only. It returns :class:`Episodes` (costs, lengths and, on request, the transitions).
An ``observe`` callback sees each step's batch (e.g. to score a policy's mode estimate against the
env's ``info``, which the policy itself never reads).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from mjs_env.registration import make

__all__ = ["Episodes", "Policy", "StepView", "run_episodes"]


class Policy(Protocol):
    """What an episode needs of a policy: SB3's ``predict``."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = False) -> tuple[Any, Any]: ...


@dataclass(frozen=True)
class StepView:
    """One step of the lockstep batch, as the ``observe`` callback sees it.

    Attributes
    ----------
    policy : object
        The policy (after its ``predict`` of this step).
    active : ndarray (B,) of bool
        The rows still running (stepped this time).
    infos : list of dict
        Each row's latest ``info`` (of its reset, then of its last step).
    """

    policy: Any
    active: NDArray[np.bool_]
    infos: list[dict[str, Any]]


@dataclass(frozen=True)
class Episodes:
    """Episodes of one policy, one per seed.

    Attributes
    ----------
    seeds : tuple of int
        The episodes' seeds, in row order.
    costs : ndarray (B,)
        Episode costs (``-return``).
    lengths : ndarray (B,) of int
        Steps taken per episode.
    obs, actions : ndarray (T, obs_dim), (T, p)
        The observations the policy acted on and its actions (as float32, before the env's clipping),
        episode after episode (empty unless recorded).
    episode : ndarray (T,) of int
        Row of each recorded transition.
    """

    seeds: tuple[int, ...]
    costs: NDArray[np.float64]
    lengths: NDArray[np.int64]
    obs: NDArray[np.float32]
    actions: NDArray[np.float32]
    episode: NDArray[np.int64]


def run_episodes(policy: Policy, seeds: Sequence[int], env_kwargs: dict[str, Any] | None = None, *,
                 make_env: Callable[[], Any] | None = None, deterministic: bool = True, record: bool = False,
                 observe: Callable[[StepView], None] | None = None) -> Episodes:
    """Run one episode per seed in lockstep (see the module docstring).

    Parameters
    ----------
    policy : Policy
        ``predict(observation, state, episode_start, deterministic) -> (action, state)``.
    seeds : sequence of int
        One episode per seed (at least one).
    env_kwargs : dict, optional
        ``gym.make("MJS-ISM-v0", **env_kwargs)`` (``max_episode_steps`` included); not with ``make_env``.
    make_env : callable, optional
        Makes one env (e.g. :meth:`mjs_env.scenario.Scenario.make_env`).
    deterministic : bool
        Passed to ``predict``.
    record : bool
        Keep the observations and actions.
    observe : callable, optional
        Called after each step's ``predict`` with a :class:`StepView`.
    """
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("seeds: expected at least one seed, got none")
    if make_env is not None and env_kwargs is not None:
        raise ValueError("env_kwargs: give either env_kwargs or make_env, got both")
    maker = make_env if make_env is not None else (lambda: make(**(env_kwargs or {})))
    envs = [maker() for _ in seeds]
    B = len(seeds)
    first = [env.reset(seed=s) for env, s in zip(envs, seeds, strict=True)]
    obs = np.stack([o for o, _ in first])
    infos = [info for _, info in first]
    cost = np.zeros(B)
    lengths = np.zeros(B, dtype=np.int64)
    active = np.ones(B, dtype=bool)
    state, start = None, np.ones(B, dtype=bool)
    obs_log: list[NDArray[np.float32]] = []
    act_log: list[NDArray[np.float32]] = []
    ep_log: list[NDArray[np.int64]] = []
    try:
        while active.any():
            action, state = policy.predict(obs, state=state, episode_start=start, deterministic=deterministic)
            action = np.asarray(action, dtype=np.float32).reshape(B, -1)
            start = np.zeros(B, dtype=bool)
            rows = np.flatnonzero(active)
            if observe is not None:
                observe(StepView(policy, active.copy(), list(infos)))
            if record:
                obs_log.append(obs[rows].copy())
                act_log.append(action[rows].copy())
                ep_log.append(rows.copy())
            for k in rows:
                o, r, terminated, truncated, infos[k] = envs[k].step(action[k])
                cost[k] -= float(r)
                lengths[k] += 1
                obs[k] = o
                if terminated or truncated:
                    active[k] = False
    finally:
        for env in envs:
            env.close()
    if not record:
        return Episodes(seeds, cost, lengths, np.zeros((0, obs.shape[1]), np.float32),
                        np.zeros((0, 0), np.float32), np.zeros(0, np.int64))
    ep = np.concatenate(ep_log)
    order = np.argsort(ep, kind="stable")  # episode after episode, time order kept within each
    return Episodes(seeds, cost, lengths, np.concatenate(obs_log)[order], np.concatenate(act_log)[order],
                    ep[order])
