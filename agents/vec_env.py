"""Stable-Baselines3 ``VecEnv`` over the batched :class:`~mjs_env.vector.MJSISMVectorEnv`.

SB3 trains on it directly, like on ``DummyVecEnv`` of the single env but without a Python loop over
the copies::

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor
    from agents.vec_env import MJSISMSB3VecEnv

    venv = VecMonitor(MJSISMSB3VecEnv(num_envs=64))
    PPO("MlpPolicy", venv, seed=0).learn(100_000)

SB3 conventions are those of ``DummyVecEnv``: ``step_wait`` returns ``(obs, rewards, dones, infos)``
with ``dones = terminated | truncated``; the observation of a finished copy is already the first one
of its next episode, its last observation is ``infos[i]["terminal_observation"]``, and
``infos[i]["TimeLimit.truncated"]`` is True when the episode ended by the time limit and not by
divergence; ``reset_infos[i]`` holds the reset info. ``seed(s)`` makes the next ``reset()`` seed copy
``i`` with ``s + i``, as ``DummyVecEnv`` does, so both see the same episodes for the same seed. Wrap
in ``VecMonitor`` for episode statistics (``evaluate_policy`` and the SB3 logger read them).

SB3 does not take a Gymnasium ``VectorEnv`` (its algorithms check for its own ``VecEnv`` class and
need the reset observation in the step that ends an episode). :func:`as_sb3_vec_env` adapts the
batched env as Gymnasium makes it::

    venv = as_sb3_vec_env(gym.make_vec("MJS-ISM-v0", num_envs=64, vectorization_mode="vector_entry_point"))
    PPO("MlpPolicy", VecMonitor(venv)).learn(100_000)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from mjs_env.vector import INFO_KEYS, MJSISMVectorEnv

__all__ = ["MJSISMSB3VecEnv", "as_sb3_vec_env"]

# Methods of the single env that would act on an episode: the copies' episodes live in the batched
# arrays, not in env objects, so these are refused rather than run on a detached template.
_STATEFUL = frozenset({"reset", "step", "render", "close"})


class MJSISMSB3VecEnv(VecEnv):
    """SB3 vectorized env stepping all copies of ``MJS-ISM-v0`` in one batched call.

    Parameters
    ----------
    num_envs : int
        Number of copies (ignored when ``venv`` is given).
    venv : MJSISMVectorEnv, optional
        An existing batched env built with ``autoreset_mode=SAME_STEP`` (SB3 resets in the step that
        ends an episode). Default: one is built from ``num_envs`` and ``kwargs``.
    full_info : bool
        True: every copy's info dict carries all the single env's keys (``t``, ``mode``, ``e``, ...,
        as with ``DummyVecEnv``). False (default): only ``TimeLimit.truncated`` for running copies,
        and the full final info for finished ones; building N dicts of 14 arrays per step would cost
        more than the step itself at large N, and SB3's learners read only these keys.
    **kwargs
        Keywords of :class:`~mjs_env.vector.MJSISMVectorEnv` (and so of the single env).

    Notes
    -----
    ``get_attr(name)`` reads the configuration the copies share from the single env the batched env
    was built from (``config``, ``plant``, ``dt``, ``u_max``, ``render_mode``, ...); ``env_method``
    runs such read-only methods there. Per-copy episode state is not held in env objects, so
    ``set_attr`` and stateful methods (``reset``, ``step``, ``render``, ``close``) raise.
    """

    def __init__(self, num_envs: int = 1, venv: MJSISMVectorEnv | None = None,
                 full_info: bool = False, **kwargs: Any) -> None:
        if venv is None:
            venv = MJSISMVectorEnv(num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP,
                                   **kwargs)
        elif not isinstance(venv, MJSISMVectorEnv):
            raise TypeError(f"venv: expected an MJSISMVectorEnv or None, got {type(venv).__name__}")
        elif venv.autoreset_mode is not AutoresetMode.SAME_STEP:
            raise ValueError("venv: expected autoreset_mode=SAME_STEP (SB3 resets in the step that "
                             f"ends an episode), got {venv.autoreset_mode}")
        self.venv = venv
        self.full_info = bool(full_info)
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    # ----------------------------------------------------------------------------------- stepping
    def reset(self) -> VecEnvObs:
        seeds = self._seeds
        seed: list[int | None] | None = None if all(s is None for s in seeds) else list(seeds)
        obs, info = self.venv.reset(seed=seed)
        self.reset_infos = self._split(info, range(self.num_envs))
        # Seeds and options are used once, as in DummyVecEnv (the env takes no reset options).
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("MJSISMSB3VecEnv: step_async() must come before step_wait()")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        time_limit = (truncated & ~terminated).tolist()
        if self.full_info:
            infos = self._split(info, range(self.num_envs))
            for i, d in enumerate(infos):
                d["TimeLimit.truncated"] = time_limit[i]
        else:
            infos = [{"TimeLimit.truncated": v} for v in time_limit]
        if dones.any():
            ix = np.flatnonzero(dones).tolist()
            final = self._split(info["final_info"], ix)
            resets = self._split(info, ix)
            for j, i in enumerate(ix):
                final[j]["TimeLimit.truncated"] = time_limit[i]
                final[j]["terminal_observation"] = info["final_obs"][i]
                infos[i] = final[j]
                self.reset_infos[i] = resets[j]
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds ``seed, seed + 1, ...`` for the next ``reset()``; None leaves the copies' streams."""
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise TypeError(f"seed: expected an int or None, got {seed!r}")
        self._seeds = [int(seed) + i for i in range(self.num_envs)]
        return self._seeds

    # -------------------------------------------------------------------------------- attributes
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv.single_env, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"set_attr({attr_name!r}): the copies share one configuration held by the batched env; "
            "build a new MJSISMSB3VecEnv with the changed keyword instead")

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        if method_name in _STATEFUL:
            raise ValueError(f"env_method({method_name!r}): the copies' episodes live in the batched "
                             "arrays; use the VecEnv's own reset/step")
        method = getattr(self.venv.single_env, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
                       ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]

    # ---------------------------------------------------------------------------------- helpers
    @staticmethod
    def _split(info: dict[str, Any], ix: Sequence[int] | range) -> list[dict[str, Any]]:
        """Per-copy info dicts (the single env's keys) for copies ``ix`` of a batched info."""
        cols = [(key, info[key]) for key in INFO_KEYS if key in info]
        out = []
        for i in ix:
            d: dict[str, Any] = {}
            for key, arr in cols:
                v = arr[i]
                d[key] = v.item() if arr.ndim == 1 else v.copy()
            out.append(d)
        return out


def as_sb3_vec_env(vector_env: Any, full_info: bool = False) -> VecEnv:
    """An SB3 ``VecEnv`` stepping the same copies as the Gymnasium vector env ``vector_env``.

    Parameters
    ----------
    vector_env : MJSISMVectorEnv or VecEnv
        The batched env, e.g. ``gym.make_vec("MJS-ISM-v0", num_envs=N,
        vectorization_mode="vector_entry_point", **env_kwargs)``. An SB3 ``VecEnv`` is returned as is.
    full_info : bool
        As in :class:`MJSISMSB3VecEnv`.

    Returns
    -------
    VecEnv
        ``MJSISMSB3VecEnv`` over ``vector_env`` itself if it resets in the same step
        (``autoreset_mode=SAME_STEP``, SB3's convention). ``gym.make_vec``'s default mode is
        ``NEXT_STEP``, which SB3 cannot use (the step after an episode would become a reward-0
        transition of the next one): then a new batched env of the same configuration (number of
        copies, episode length and keywords, read from ``vector_env.spec``) is built in SAME_STEP
        mode, and ``vector_env`` is not used further.

    Raises
    ------
    TypeError
        For another vector env, or a wrapped one (its wrappers would be dropped): build those with
        SB3's ``make_vec_env`` over ``gym.make`` instead.
    ValueError
        A NEXT_STEP / DISABLED env without a spec to rebuild it from (one built directly): build it
        with ``autoreset_mode=AutoresetMode.SAME_STEP``.
    """
    if isinstance(vector_env, VecEnv):
        return vector_env
    if not isinstance(vector_env, MJSISMVectorEnv):
        inner = getattr(vector_env, "unwrapped", None)
        wrapped = isinstance(inner, MJSISMVectorEnv)
        what = type(vector_env).__name__
        if wrapped:
            what = "a wrapped MJSISMVectorEnv (its wrappers would be dropped)"
        raise TypeError(f"vector_env: expected an MJSISMVectorEnv (gym.make_vec(..., vectorization_mode="
                        f"'vector_entry_point')) or an SB3 VecEnv, got {what}; for other envs use SB3's "
                        "make_vec_env")
    if vector_env.autoreset_mode is AutoresetMode.SAME_STEP:
        return MJSISMSB3VecEnv(venv=vector_env, full_info=full_info)
    spec = getattr(vector_env, "spec", None)
    if spec is None or not isinstance(spec.kwargs, dict):
        mode = vector_env.autoreset_mode.value
        raise ValueError(f"vector_env: autoreset_mode {mode} cannot be used by SB3 "
                         "(it resets a copy in the step that ends its episode) and the env has no spec to "
                         "rebuild it from; build it with autoreset_mode=AutoresetMode.SAME_STEP")
    kwargs = {k: v for k, v in spec.kwargs.items() if k not in ("vectorization_mode", "autoreset_mode")}
    kwargs["num_envs"] = vector_env.num_envs
    kwargs["max_episode_steps"] = vector_env.max_episode_steps
    return MJSISMSB3VecEnv(full_info=full_info, **kwargs)
