"""Registration of ``MJS-ISM-v0`` with Gymnasium."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from mjs_env.protocol import ENV_ID, MAX_EPISODE_STEPS

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "make", "register_envs"]


def register_envs() -> None:
    """Register the environments once (idempotent)."""
    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="mjs_env.env:MJSISMEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
        vector_entry_point="mjs_env.vector:MJSISMVectorEnv",
    )


def make(**kwargs: Any) -> gym.Env[Any, Any]:
    """``gym.make("MJS-ISM-v0", **kwargs)`` without Gymnasium's env checker, registering first."""
    register_envs()
    return gym.make(ENV_ID, disable_env_checker=True, **kwargs)
