"""The SB3 env stacks of training and evaluation, and the check of ``env_kwargs`` before any work.

Training stack (:func:`make_train_env`), by ``vec_env``:

=========== ===========================================================================
``dummy``   ``VecNormalize(DummyVecEnv([Monitor(gym.make(...)) x n]))`` (SB3's ``make_vec_env``)
``subproc`` the same over ``SubprocVecEnv`` (one worker process per env)
``batched`` ``VecNormalize(VecMonitor(MJSISMSB3VecEnv(n)))``: one batched step for all copies
=========== ===========================================================================

(``VecNormalize`` only when the hyperparameters ask for it; with ``frame_stack`` k > 1 a
``VecFrameStack(., k)`` layer sits just inside it, see :mod:`agents.frame_stack`.) The evaluation stack
(:func:`make_eval_env`) has the same layers of ``VecEnvWrapper`` as the training stack, because SB3's
``sync_envs_normalization`` walks both stacks in step and fails if they differ; it steps the single
env (``DummyVecEnv``) in every mode, so validation episodes are those of ``gym.make`` whatever the
training ``vec_env``.

Env construction goes through :class:`EnvFactory`, a module-level picklable callable that imports
``mjs_env`` itself: ``SubprocVecEnv`` workers (forkserver or spawn) start without the parent's
imports, and ``gym.make("MJS-ISM-v0")`` needs the registration that importing ``mjs_env`` does.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mjs_env._checks import as_bool, as_int, one_of
from mjs_env.protocol import ENV_ID, check_seed_block

__all__ = ["VEC_ENVS", "EnvFactory", "check_env_kwargs", "make_eval_env", "make_train_env"]

VEC_ENVS = ("dummy", "subproc", "batched")


@dataclass(frozen=True)
class EnvFactory:
    """``EnvFactory(env_kwargs)()`` is ``gym.make("MJS-ISM-v0", **env_kwargs)``, in any process."""

    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __call__(self) -> Any:
        import gymnasium as gym

        import mjs_env  # noqa: F401  (registers the env: needed in worker processes)

        return gym.make(ENV_ID, **self.env_kwargs)


# Keywords that gym.make itself takes (the time limit), beside the env's own.
GYM_MAKE_KEYWORDS = ("max_episode_steps",)


def check_env_kwargs(env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """``env_kwargs`` checked against ``MJSISMEnv``'s keywords, then by building the env once.

    Unknown keywords raise TypeError; a keyword whose default is a bool takes only a bool
    (``observe_mode="no"`` would otherwise be truthy and observe the mode); every other check is
    the env's own. Errors name ``env_kwargs`` and the keyword.
    """
    from mjs_env.env import MJSISMEnv

    if env_kwargs is None:
        return {}
    if not isinstance(env_kwargs, dict):
        raise TypeError(f"env_kwargs: expected a dict of gym.make keywords, got {env_kwargs!r}")
    params = inspect.signature(MJSISMEnv.__init__).parameters
    allowed = [n for n in params if n != "self"] + list(GYM_MAKE_KEYWORDS)
    for key, value in env_kwargs.items():
        if key in GYM_MAKE_KEYWORDS:
            if key == "max_episode_steps":
                as_int(f"env_kwargs[{key!r}]", value, low=1)
            continue
        if key not in params or key == "self":
            raise TypeError(f"env_kwargs: unknown keyword {key!r}; expected some of {allowed}")
        if isinstance(params[key].default, bool):
            as_bool(f"env_kwargs[{key!r}]", value)
    try:
        EnvFactory(dict(env_kwargs))().close()
    except TypeError as exc:
        raise TypeError(f"env_kwargs: {exc}") from exc
    except ValueError as exc:
        raise ValueError(f"env_kwargs: {exc}") from exc
    return dict(env_kwargs)


def _stacked(venv: Any, frame_stack: int) -> Any:
    """``VecFrameStack(venv, frame_stack)`` (the layer inside ``VecNormalize``); ``venv`` itself for 1."""
    from stable_baselines3.common.vec_env import VecFrameStack

    from agents.frame_stack import check_frame_stack

    k = check_frame_stack(frame_stack)
    return venv if k == 1 else VecFrameStack(venv, k, channels_order="last")


def _factory(env_kwargs: dict[str, Any], residual: str | None, residual_plant: Any = None) -> Any:
    """``gym.make`` of the env, in :class:`agents.residual.ResidualWrapper` if ``residual`` names one
    (its expert designed for ``residual_plant``, None: the env's plant)."""
    if residual is None:
        return EnvFactory(dict(env_kwargs))
    from agents.residual import ResidualEnvFactory, check_residual

    return ResidualEnvFactory(check_residual(residual), dict(env_kwargs), residual_plant)


def make_train_env(n_envs: int, seed: int, env_kwargs: dict[str, Any], normalize: dict[str, Any] | None,
                   vec_env: str = "dummy", stats_path: Path | None = None, frame_stack: int = 1,
                   residual: str | None = None, reward_transform: str | None = None,
                   residual_plant: Any = None) -> Any:
    """The training VecEnv, its env ``i`` seeded ``seed + i`` (training seeds only).

    Parameters
    ----------
    n_envs, seed : int
        Copies and the seed of the first; ``seed .. seed + n_envs - 1`` must be training seeds.
    env_kwargs : dict
        ``gym.make`` keywords.
    normalize : dict or None
        ``VecNormalize`` keywords (None: no normalization).
    vec_env : {"dummy", "subproc", "batched"}
        See the module notes.
    stats_path : Path, optional
        Saved ``VecNormalize`` statistics to continue from (a resumed run).
    frame_stack : int
        Observations stacked (``VecFrameStack``, inside ``VecNormalize``; 1: none).
    residual : str, optional
        A baseline name: each env copy is wrapped in :class:`agents.residual.ResidualWrapper` with that
        expert (the agent's action is a residual on the expert's); not with ``vec_env="batched"``.
    reward_transform : str, optional
        :class:`agents.reward_transform.RewardTransform` text (``"log1p:1e4"``) for the rewards the
        learner sees, applied inside ``VecNormalize`` and outside ``VecMonitor`` (whose episode returns
        stay the env's own); None or ``"none"``: the env's reward.
    residual_plant : MJSPlant, optional
        The model the residual's expert is designed for (None: the env's plant); e.g. the nominal plant
        of a scenario whose env runs a perturbed one.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor, VecNormalize

    one_of("vec_env", vec_env, VEC_ENVS)
    check_seed_block(seed, n_envs, "training", "seed")
    if residual is not None and vec_env == "batched":
        raise ValueError("vec_env: the residual wrapper needs one gym env per copy (dummy or subproc), "
                         "got 'batched'")
    if vec_env == "batched":  # one batched step for all copies (agents.vec_env)
        from agents.vec_env import MJSISMSB3VecEnv

        venv: Any = VecMonitor(MJSISMSB3VecEnv(num_envs=n_envs, **env_kwargs))
        venv.seed(seed)
    else:
        cls = SubprocVecEnv if vec_env == "subproc" else DummyVecEnv
        venv = make_vec_env(_factory(env_kwargs, residual, residual_plant), n_envs=n_envs, seed=seed,
                            vec_env_cls=cls)
    venv = _stacked(venv, frame_stack)
    from agents.reward_transform import RewardTransform, TransformedReward

    transform = RewardTransform.parse(reward_transform)
    if not transform.identity:
        venv = TransformedReward(venv, transform)
    if stats_path is not None:
        return VecNormalize.load(str(stats_path), venv)
    if normalize is not None:
        return VecNormalize(venv, **normalize)
    return venv


def make_eval_env(n_episodes: int, seed: int, env_kwargs: dict[str, Any], normalize: bool,
                  vec_env: str = "dummy", frame_stack: int = 1, residual: str | None = None,
                  residual_plant: Any = None) -> Any:
    """One sub-env per episode, seeded ``seed, seed + 1, ...``; normalization frozen, rewards raw.

    ``vec_env`` and ``frame_stack`` are the training stack's: with ``"batched"`` a ``VecMonitor``
    layer is added so that the wrapper layers match the training stack's (see the module notes).
    ``residual``, ``residual_plant``: as in :func:`make_train_env` (the evaluated agent acts on the same
    residual env it trains on).
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    one_of("vec_env", vec_env, VEC_ENVS)
    if vec_env == "batched":
        venv: Any = VecMonitor(DummyVecEnv([_factory(env_kwargs, residual, residual_plant)] * n_episodes))
    else:
        from stable_baselines3.common.env_util import make_vec_env

        venv = make_vec_env(_factory(env_kwargs, residual, residual_plant), n_envs=n_episodes, seed=seed)
    venv.seed(seed)
    venv = _stacked(venv, frame_stack)
    if normalize:
        venv = VecNormalize(venv, training=False, norm_reward=False)
    return venv
