"""Frame stacking: the last ``k`` observations side by side, for agents that must infer what one
observation does not show (the mode on ``mode-hidden``).

One rule everywhere, SB3's ``VecFrameStack`` on a flat observation (``channels_order="last"``):

* the stacked observation of step ``t`` is ``[o_{t-k+1}, ..., o_{t-1}, o_t]``: **oldest first, newest
  last**, ``k * obs_dim`` entries, float32 (the env's dtype);
* **pad rule**: at an episode's first step the ``k - 1`` older slots are **zeros** (SB3 zeroes the
  stack on reset and on ``done``), so step ``t < k - 1`` of an episode has ``k - 1 - t`` zero slots;
* the stack holds **raw** observations; ``VecNormalize`` sits outside it
  (``VecNormalize(VecFrameStack(env, k))``), so the saved statistics are those of the stacked
  observation (``k * obs_dim`` means and variances) and the zero padding is normalized like any value.
  (rl-zoo3 stacks *after* normalizing; its ``frame_stack`` YAML key stays refused by
  :mod:`agents.hyperparameters` for that reason.)

Training wraps the vector env with ``VecFrameStack`` (:func:`agents.envs.make_train_env`);
behaviour cloning stacks recorded episodes with :func:`stack_episodes`; a loaded model is wrapped in
:class:`FrameStackPolicy`, which rebuilds the stack from the observations it is given, the stack
carried in ``predict``'s ``state`` and reset by ``episode_start``. Tests check that the three agree
with ``VecFrameStack`` along whole episodes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjs_env._checks import as_int

__all__ = ["MAX_FRAME_STACK", "FrameStackPolicy", "check_frame_stack", "stack_episodes"]

MAX_FRAME_STACK = 64  # 64 x 0.01 s of history: far beyond what a mode or a jump needs; a typo guard


def check_frame_stack(value: Any, name: str = "frame_stack") -> int:
    """``value`` as a stack size, an int in ``[1, MAX_FRAME_STACK]`` (1: no stacking)."""
    return as_int(name, value, 1, MAX_FRAME_STACK)


def stack_episodes(obs: NDArray[Any], episode: NDArray[Any], k: int) -> NDArray[np.float32]:
    """Stacked observations of recorded episodes (``agents.evaluation.Rollouts`` layout).

    Parameters
    ----------
    obs : ndarray (T, obs_dim)
        Raw observations, episode after episode, in time order within each.
    episode : ndarray (T,)
        Episode index of each row (each episode's rows contiguous).
    k : int
        Stack size.

    Returns
    -------
    ndarray (T, k * obs_dim), float32
        Row ``t`` is what ``VecFrameStack`` shows at that step (zeros before the episode's start).
    """
    k = check_frame_stack(k, "k")
    obs = np.asarray(obs, dtype=np.float32)
    episode = np.asarray(episode)
    if obs.ndim != 2 or episode.shape != (obs.shape[0],):
        raise ValueError(f"obs, episode: expected (T, obs_dim) and (T,), got {obs.shape} and {episode.shape}")
    T, d = obs.shape
    start = np.ones(T, dtype=bool)
    start[1:] = episode[1:] != episode[:-1]
    first = np.maximum.accumulate(np.where(start, np.arange(T), 0))  # row of each row's episode start
    position = np.arange(T) - first
    out = np.zeros((T, k * d), dtype=np.float32)
    for lag in range(k):  # slot k - 1 - lag holds o_{t - lag}
        rows = position >= lag
        out[rows, (k - 1 - lag) * d:(k - lag) * d] = obs[np.flatnonzero(rows) - lag]
    return out


class FrameStackPolicy:
    """A policy trained on stacked observations, called with the env's plain observations.

    ``predict(observation, state, episode_start, deterministic)`` pushes ``observation`` into the
    stack carried in ``state`` (an array ``(n_envs, k * obs_dim)``; None starts every row afresh),
    zeroes the rows whose ``episode_start`` is true first (the pad rule of the module notes), and
    passes the stacked observation to the inner policy. Pass the returned state back on the next
    step, as SB3's ``evaluate_policy`` and ``benchmarks.compare`` do.

    Parameters
    ----------
    policy : object
        The inner policy (an :class:`agents.load.SB3Policy` on stacked observations, memoryless).
    k : int
        Stack size.
    obs_dim : int
        Size of one env observation.
    """

    stateful = True

    def __init__(self, policy: Any, k: int, obs_dim: int) -> None:
        self.policy = policy
        self.k = check_frame_stack(k)
        self.obs_dim = as_int("obs_dim", obs_dim, 1)
        self.action_dim = getattr(policy, "action_dim", None)
        self.source = getattr(policy, "source", "")

    @property
    def observation_space(self) -> Any:
        """The env observation it takes (one frame), so that ``mjs-ism compare`` reports a policy
        trained on ``mode-hidden`` as n/a on a mode-observed scenario rather than as an error."""
        from gymnasium import spaces

        return spaces.Box(-np.inf, np.inf, (self.obs_dim,), np.float32)

    def stack(self, observation: NDArray[Any], state: Any = None, episode_start: Any = None
              ) -> NDArray[np.float32]:
        """The stacked observations ``(n_envs, k * obs_dim)`` after pushing ``observation`` in."""
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.obs_dim:
            raise ValueError(f"observation: expected ({self.obs_dim},) or (n_envs, {self.obs_dim}), "
                             f"got {obs.shape}")
        obs = obs.reshape(-1, self.obs_dim)
        n, width = obs.shape[0], self.k * self.obs_dim
        if state is None:
            previous = np.zeros((n, width), dtype=np.float32)
        else:
            previous = np.asarray(state, dtype=np.float32)
            if previous.shape != (n, width):
                raise ValueError(f"state: expected the stack returned by the last predict, shape ({n}, "
                                 f"{width}), got {previous.shape}")
            if episode_start is not None:
                restart = np.asarray(episode_start, dtype=bool).reshape(-1)
                if restart.shape != (n,):
                    raise ValueError(f"episode_start: expected {n} flags, got shape {restart.shape}")
                previous = np.where(restart[:, None], np.float32(0.0), previous)
        stacked = np.empty((n, width), dtype=np.float32)
        stacked[:, :-self.obs_dim] = previous[:, self.obs_dim:]
        stacked[:, -self.obs_dim:] = obs
        return stacked

    def predict(self, observation: NDArray[Any], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Action(s) for raw observation(s) and the new stack: ``(p,)`` or ``(n_envs, p)``."""
        stacked = self.stack(observation, state, episode_start)
        single = np.asarray(observation).ndim == 1
        action, _ = self.policy.predict(stacked[0] if single else stacked, deterministic=deterministic)
        return np.asarray(action, dtype=np.float32), stacked

    def __repr__(self) -> str:
        return f"FrameStackPolicy({self.policy!r}, k={self.k})"
