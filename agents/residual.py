"""Residual RL on top of a model-based expert: the agent learns a correction to the expert's action.

The action applied to the plant is

    a = clip(a_expert(obs) + a_residual(obs), -1, 1)

in the env's normalized units, where ``a_expert`` is a baseline of :mod:`baselines.registry` (by
default ``jump-lq``) built for the env's *nominal* configuration and fed only the observations the
agent sees (never ``info``), and ``a_residual`` is what the RL policy outputs. With the residual's mean
initialised to exactly 0 (:func:`zero_residual_actor`), the deterministic agent *is* the expert at
step 0 of training, so PPO starts from the expert's cost instead of re-learning it; the exploration
noise and the learning rate are the knobs (docs/residual.md).

Pieces:

* :class:`ResidualWrapper`, a ``gymnasium.Wrapper`` whose action is the residual: SB3 trains it
  unchanged, one expert per env copy (the expert's internal state, if it has one, is threaded the way
  SB3's ``evaluate_policy`` threads it: ``episode_start`` True on each episode's first observation).
* :class:`ResidualEnvFactory`, a picklable ``gym.make`` + wrapper for the VecEnv stacks of
  :mod:`agents.envs`.
* :class:`ResidualPolicy`, expert + a trained residual behind the project's ``predict`` interface:
  what :func:`agents.load.load_policy` returns for a residual run (its ``run.json`` has
  ``"residual": "<expert name>"``).

A stateful expert (``ism``, whose observer integrates the applied input) is told its *own* clipped
action as the applied input (:meth:`baselines.policy.ModelPolicy.predict`), not the sum actually
applied; ``jump-lq`` has no state, so for it the two are the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from mjs_env.protocol import ENV_ID

__all__ = ["ResidualEnvFactory", "ResidualPolicy", "ResidualWrapper", "check_residual", "expert_config",
           "make_expert_for", "zero_residual_actor"]


def check_residual(name: Any) -> str:
    """``name`` if it is a baseline name of :data:`baselines.registry.BASELINES`, else raise.

    Raises
    ------
    TypeError
        ``name`` is not a string.
    ValueError
        Unknown baseline name (the message lists the valid ones).
    """
    from baselines.registry import BASELINES

    if not isinstance(name, str):
        raise TypeError(f"residual: expected a baseline name (str), e.g. 'jump-lq', got {name!r}")
    if name not in BASELINES:
        raise ValueError(f"residual: expected one of {sorted(BASELINES)}, got {name!r}")
    return name


def make_expert_for(name: str, config: Any) -> Any:
    """The baseline ``name`` built for ``config`` (an :class:`mjs_env.EnvConfig`: the nominal model)."""
    from baselines.registry import make_baseline

    return make_baseline(check_residual(name), config)


class ResidualWrapper(gym.Wrapper):  # type: ignore[type-arg]
    """The env seen by a residual agent: its action is added to the expert's before the env clips it.

    Parameters
    ----------
    env : gymnasium.Env
        An ``MJS-ISM-v0`` env (any wrapper around it).
    expert : str or object
        A baseline name (built for ``env.unwrapped.config``, the nominal model the env was made with)
        or an object with ``predict(observation, state, episode_start, deterministic)``.

    Notes
    -----
    The observation and action spaces are the env's. The expert sees exactly the observations the
    agent sees (``reset``'s and ``step``'s first return values), nothing from ``info``. ``info`` gains
    ``"expert_action"`` and ``"applied_action"`` (float32, normalized units) for diagnostics.
    """

    def __init__(self, env: gym.Env, expert: Any = "jump-lq") -> None:  # type: ignore[type-arg]
        super().__init__(env)
        if isinstance(expert, str):
            expert = make_expert_for(expert, env.unwrapped.config)  # type: ignore[attr-defined]
        elif not hasattr(expert, "predict"):
            raise TypeError(f"expert: expected a baseline name or an object with predict(), got {expert!r}")
        self.expert = expert
        self._obs: NDArray[Any] | None = None
        self._state: Any = None
        self._start = True

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs, self._state, self._start = np.array(obs, copy=True), None, True
        return obs, info

    def expert_action(self) -> NDArray[np.float32]:
        """The expert's action for the current observation (advances its state, once per step)."""
        if self._obs is None:
            raise RuntimeError("ResidualWrapper: call reset() before step()")
        action, self._state = self.expert.predict(self._obs, state=self._state,
                                                  episode_start=np.array([self._start]), deterministic=True)
        self._start = False
        return np.asarray(action, dtype=np.float32).reshape(self.action_space.shape)  # type: ignore[arg-type]

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        residual = np.asarray(action, dtype=np.float32).reshape(self.action_space.shape)  # type: ignore[arg-type]
        expert = self.expert_action()
        applied = np.clip(expert + residual, -1.0, 1.0).astype(np.float32)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        self._obs = np.array(obs, copy=True)
        info = dict(info)
        info["expert_action"], info["applied_action"] = expert, applied
        return obs, float(reward), terminated, truncated, info


def expert_config(env_kwargs: dict[str, Any], plant: Any = None) -> Any:
    """The :class:`mjs_env.EnvConfig` an expert is designed for: that of ``gym.make(ENV_ID,
    **env_kwargs)``, with ``plant`` in place of the env's own if given (the nominal model of an env
    that runs a perturbed plant: the expert keeps the model, the env runs the truth)."""
    import mjs_env  # noqa: F401  (registers the env)

    kwargs = dict(env_kwargs) if plant is None else {**env_kwargs, "plant": plant}
    env = gym.make(ENV_ID, **kwargs)
    config = env.unwrapped.config  # type: ignore[attr-defined]
    env.close()
    return config


@dataclass(frozen=True)
class ResidualEnvFactory:
    """``ResidualEnvFactory(expert, env_kwargs)()`` is ``ResidualWrapper(gym.make(ENV_ID, **env_kwargs),
    expert)``, in any process (it imports ``mjs_env`` itself, as :class:`agents.envs.EnvFactory`).

    ``expert_plant``: the plant the expert is designed for (:func:`expert_config`); None: the env's.
    """

    expert: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    expert_plant: Any = None

    def __call__(self) -> Any:
        import mjs_env  # noqa: F401  (registers the env: needed in worker processes)

        expert: Any = self.expert
        if self.expert_plant is not None:
            expert = make_expert_for(self.expert, expert_config(self.env_kwargs, self.expert_plant))
        return ResidualWrapper(gym.make(ENV_ID, **self.env_kwargs), expert)


def zero_residual_actor(model: Any) -> None:
    """Set the last layer of a PPO actor's mean (``action_net``) to 0: the residual's mean is exactly 0.

    The rest of the actor keeps its random initialization, so the gradient reaches the hidden layers
    as soon as ``action_net`` moves off zero.
    """
    import torch as th

    net = model.policy.action_net
    with th.no_grad():
        net.weight.zero_()
        if net.bias is not None:
            net.bias.zero_()


class ResidualPolicy:
    """An expert plus a trained residual, behind the SB3 ``predict`` interface.

    Parameters
    ----------
    expert : object
        The model-based policy (``predict(observation, state, episode_start, deterministic)``).
    residual : agents.load.SB3Policy
        The trained residual (its own observation normalization applied).
    expert_name : str
        For reports.

    Notes
    -----
    ``predict`` returns ``clip(expert + residual, -1, 1)`` and the expert's state (the residual is a
    memoryless MLP), so a caller that threads ``state`` and ``episode_start`` (``agents.evaluation``,
    SB3's ``evaluate_policy``, ``mjs-ism compare``) runs the expert exactly as the wrapper did in
    training.
    """

    def __init__(self, expert: Any, residual: Any, expert_name: str = "") -> None:
        self.expert, self.residual, self.expert_name = expert, residual, expert_name
        self.obs_dim, self.action_dim = residual.obs_dim, residual.action_dim
        self.source = getattr(residual, "source", "")
        self.stateful = bool(getattr(expert, "state_size", 0))

    def predict(self, observation: NDArray[Any], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], Any]:
        """Action(s) for raw observation(s): shape (p,) for one observation, (n_envs, p) for a batch."""
        a_expert, state = self.expert.predict(observation, state=state, episode_start=episode_start,
                                              deterministic=True)
        a_residual, _ = self.residual.predict(observation, deterministic=deterministic)
        action = np.clip(np.asarray(a_expert, dtype=np.float32) + np.asarray(a_residual, dtype=np.float32),
                         -1.0, 1.0)
        return action.astype(np.float32), state

    def __repr__(self) -> str:
        return f"ResidualPolicy(expert={self.expert_name!r}, residual={self.residual!r})"
