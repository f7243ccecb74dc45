"""Shared machinery of the model-based policies: observation decoding, batching and internal state.

Every policy here follows the SB3 predictor protocol::

    action, state = policy.predict(observation, state=None, episode_start=None, deterministic=True)

so :func:`stable_baselines3.common.evaluation.evaluate_policy` scores it like any agent. A subclass only
writes :meth:`ModelPolicy._control`, the physical input for a batch of decoded observations, and, if it
has memory, :meth:`ModelPolicy._state_size` and :meth:`ModelPolicy._reset_rows`.

What a policy reads
-------------------
Only the observation vector and the :class:`~mjs_env.settings.EnvConfig` given at construction:

* from the observation, through ``config.obs_slices()``: ``x`` (times ``obs_scale``), ``xi`` (times
  ``obs_scale``), ``y_h`` (times ``obs_scale``) and, where a policy needs it, the one-hot ``mode``
  (its arg-max). ``e`` is not read (it is ``D_i x - y_h``, redundant with ``x`` and ``y_h``);
* from the config: ``plant`` (the nominal model), ``dt``, ``u_max``, ``obs_scale``, ``observation`` and
  ``observe_mode``.

The action is the physical input clipped to ``[-u_max, u_max]`` and divided by ``u_max`` (the env's
normalized units), as float32. Policies with memory see the applied (clipped) input at the next step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjs_env.settings import EnvConfig

__all__ = ["Decoded", "ModelPolicy", "check_config"]

FloatArray = NDArray[np.float64]


def check_config(config: object, need_state: bool = True, need_mode: bool = True,
                 who: str = "policy") -> EnvConfig:
    """Return ``config`` if it is an :class:`EnvConfig` that gives what the policy needs, else raise.

    Parameters
    ----------
    config : object
        Should be ``env.unwrapped.config``.
    need_state : bool
        The policy reads the plant state ``x``, so the env must use ``observation="state"``.
    need_mode : bool
        The policy reads the mode, so the env must use ``observe_mode=True``.
    who : str
        Name used in the messages.
    """
    if not isinstance(config, EnvConfig):
        raise TypeError(f"{who}: config: expected an mjs_env.EnvConfig (env.unwrapped.config), "
                        f"got {type(config).__name__}")
    if need_state and config.observation != "state":
        raise ValueError(f"{who}: needs the plant state in the observation: expected an env made with "
                         f"observation='state', got observation={config.observation!r}")
    if need_mode and not config.observe_mode:
        raise ValueError(f"{who}: needs the mode in the observation (its gains are mode-dependent): "
                         "expected an env made with observe_mode=True, got observe_mode=False")
    return config


@dataclass
class Decoded:
    """A batch of observations in physical units.

    Attributes
    ----------
    x_bar : (n_envs, n + n_y) augmented state ``[x, xi]`` (zeros for ``x`` with ``observation="output"``).
    y_h : (n_envs, n_y) reference.
    mode : (n_envs,) 0-based mode (zeros when the mode is not observed).
    """

    x_bar: FloatArray
    y_h: FloatArray
    mode: NDArray[np.int64]


class ModelPolicy:
    """Base class: batching, shape checks, state handling and clipping for model-based policies.

    Parameters
    ----------
    config : EnvConfig
        The env's configuration (``env.unwrapped.config``).
    need_state, need_mode : bool
        What the subclass reads (checked against the config at construction).

    Attributes
    ----------
    config : EnvConfig
    plant : MJSPlant
    u_max : float
    """

    name = "model"

    def __init__(self, config: EnvConfig, need_state: bool = True, need_mode: bool = True) -> None:
        self.config = check_config(config, need_state, need_mode, who=type(self).__name__)
        self.plant = self.config.plant
        self.u_max = float(self.config.u_max)
        self.dt = float(self.config.dt)
        sl = self.config.obs_slices()
        self._sl = sl
        self._obs_dim = self.config.obs_dim
        self._scale = float(self.config.obs_scale)
        self._n_aug = self.plant.n_aug

    # ------------------------------------------------------------ subclass API
    def _state_size(self) -> int:
        """Number of floats of internal state per env (0 for memoryless policies)."""
        return 0

    def _reset_rows(self, state: FloatArray, rows: NDArray[np.bool_], obs: Decoded) -> None:
        """Reset the internal state of the envs ``rows`` (in place) from their first observation."""

    def _control(self, state: FloatArray, obs: Decoded) -> FloatArray:
        """Physical input (n_envs, p) for decoded observations; update ``state`` in place."""
        raise NotImplementedError

    def _applied_input(self, state: FloatArray, u: FloatArray) -> None:
        """Told the input the env will apply (clipped, float32-rounded), to store it in ``state``."""

    # ------------------------------------------------------------- public API
    @property
    def state_size(self) -> int:
        """Floats of internal state per env."""
        return self._state_size()

    def with_applied(self, state: FloatArray | None, action: NDArray[Any]) -> FloatArray | None:
        """``state`` (as ``predict`` returned it) told that the env applied ``action`` instead of the
        policy's own: a copy whose remembered input is ``clip(action, -1, 1) * u_max``, exactly what
        the env applies. For an expert run alongside another policy (DAgger with ``jump-lqg``: its
        filter must see the input that was applied). Memoryless policies: ``state`` as given."""
        if self._state_size() == 0 or state is None:
            return state
        st = np.array(state, dtype=np.float64)
        a = np.asarray(action, dtype=np.float32).astype(np.float64).reshape(st.shape[0], -1)
        self._applied_input(st, np.clip(a, -1.0, 1.0) * self.u_max)
        return st

    def decode(self, obs: FloatArray) -> Decoded:
        """Physical ``x_bar``, ``y_h`` and mode of a batch of observations (n_envs, obs_dim)."""
        sl, sc = self._sl, self._scale
        n_envs = obs.shape[0]
        x_bar = np.zeros((n_envs, self._n_aug))
        if "x" in sl:
            x_bar[:, : self.plant.n_states] = obs[:, sl["x"]] * sc
        x_bar[:, self.plant.n_states :] = obs[:, sl["xi"]] * sc
        y_h = obs[:, sl["y_h"]] * sc
        if "mode" in sl:
            mode = np.argmax(obs[:, sl["mode"]], axis=1).astype(np.int64)
        else:
            mode = np.zeros(n_envs, dtype=np.int64)
        return Decoded(x_bar=x_bar, y_h=y_h, mode=mode)

    def predict(
        self,
        observation: NDArray[Any],
        state: NDArray[Any] | tuple[NDArray[Any], ...] | None = None,
        episode_start: NDArray[Any] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], FloatArray | None]:
        """Action for one observation (obs_dim,) or a batch (n_envs, obs_dim), SB3 style.

        Parameters
        ----------
        observation : array_like
            As returned by the env (or a VecEnv).
        state : ndarray (n_envs, state_size) or None
            The state returned by the previous call; None starts every env afresh.
        episode_start : bool array (n_envs,) or None
            True where an episode starts with this observation (resets that env's state).
        deterministic : bool
            Ignored: the policies are deterministic.

        Returns
        -------
        action : float32 ndarray (p,) or (n_envs, p)
            Normalized action in [-1, 1].
        state : ndarray (n_envs, state_size) or None
            The new internal state (None for memoryless policies).
        """
        del deterministic
        obs, single, st, starts = self._predict_inputs(observation, state, episode_start, self._state_size())
        action, out_state = self._act(obs, st, starts)
        if single:
            return action[0], out_state
        return action, out_state

    def _act(self, obs: FloatArray, st: FloatArray, starts: NDArray[np.bool_]
             ) -> tuple[NDArray[np.float32], FloatArray | None]:
        """Normalized actions (n_envs, p) for a checked batch (see :meth:`_predict_inputs`) and the new
        state (None for memoryless policies); ``st`` is updated in place."""
        data = self.decode(obs)
        k = st.shape[1]
        if k and np.any(starts):
            self._reset_rows(st, starts, data)
        u = self._control(st, data)
        action = (np.clip(u, -self.u_max, self.u_max) / self.u_max).astype(np.float32)
        if k:
            # Exactly what the env applies: clip(a, -1, 1) * u_max of the float32 action.
            self._applied_input(st, np.clip(action.astype(np.float64), -1.0, 1.0) * self.u_max)
        return action, st if k else None

    def _predict_inputs(self, observation: Any, state: Any, episode_start: Any, k: int
                        ) -> tuple[FloatArray, bool, FloatArray, NDArray[np.bool_]]:
        """The checked batch of a ``predict`` call: ``(obs (n_envs, obs_dim), single, state (n_envs, k),
        starts (n_envs,))``; ``state`` is a copy (the caller's stays untouched), and rows start afresh
        where ``episode_start`` is True or when ``state`` is None."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        if single:
            obs = obs[None, :]
        if obs.ndim != 2 or obs.shape[1] != self._obs_dim:
            raise ValueError(f"observation: expected shape ({self._obs_dim},) or (n_envs, {self._obs_dim}), "
                             f"got {np.shape(observation)}")
        if not np.all(np.isfinite(obs)):
            raise ValueError("observation: expected finite values, found NaN or inf")
        n_envs = obs.shape[0]
        starts = np.zeros(n_envs, dtype=bool)
        if episode_start is not None:
            es = np.asarray(episode_start, dtype=bool).reshape(-1)
            if es.shape != (n_envs,):
                raise ValueError(f"episode_start: expected shape ({n_envs},), got {np.shape(episode_start)}")
            starts |= es
        st: FloatArray
        if k == 0:
            st = np.zeros((n_envs, 0))
        elif state is None:
            st = np.zeros((n_envs, k))
            starts[:] = True
        else:
            st = np.array(state, dtype=np.float64)  # a copy: the caller's state stays untouched
            if st.shape != (n_envs, k):
                raise ValueError(f"state: expected shape ({n_envs}, {k}) (None to start afresh), "
                                 f"got {st.shape}")
        return obs, single, st, starts

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"
