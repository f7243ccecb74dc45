"""Training-reward transforms: what the learner is trained on, never what it is scored on.

The env's reward is ``-c dt`` per step (``c`` in [0, 100], :class:`mjs_env.env.MJSISMEnv`), so a critic
must resolve steps of about 1e-4 on returns up to about 100. ``log1p:K`` trains on
``-log(1 + K * step_cost)`` with ``step_cost = -reward``: monotone in the step cost (the optimal
policy of a single step is unchanged; over an episode the transform weighs large costs less), and
of order one where ``step_cost`` is of order ``1/K``. Agents are always evaluated and compared on the
env's own cost: the evaluation envs, ``VecMonitor``'s episode returns and every score are untouched;
the transform sits between the training VecEnv and ``VecNormalize``, and ``run.json`` records it.

``RewardTransform.parse("log1p:1e4")``; ``"none"`` (or None) is the identity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

__all__ = ["REWARD_TRANSFORMS", "RewardTransform", "TransformedReward"]

REWARD_TRANSFORMS = ("none", "log1p")
"""The transform kinds: ``none`` and ``log1p:K`` (K > 0)."""


@dataclass(frozen=True)
class RewardTransform:
    """A training-reward transform (see the module docstring).

    Attributes
    ----------
    kind : {"none", "log1p"}
    scale : float
        ``K`` of ``log1p:K`` (1 for ``none``).
    """

    kind: str = "none"
    scale: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in REWARD_TRANSFORMS:
            raise ValueError(f"reward_transform: expected one of {REWARD_TRANSFORMS}, got {self.kind!r}")
        if not (isinstance(self.scale, (int, float)) and math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"reward_transform: expected a finite scale K > 0, got {self.scale!r}")

    @classmethod
    def parse(cls, text: str | RewardTransform | None) -> RewardTransform:
        """``None``/``"none"`` or ``"log1p:K"`` (K a positive number, e.g. ``1e4``)."""
        if isinstance(text, RewardTransform):
            return text
        if text is None or text == "none":
            return cls()
        if not isinstance(text, str):
            raise TypeError(f"reward_transform: expected a string such as 'log1p:1e4', got "
                            f"{type(text).__name__}")
        kind, sep, value = text.partition(":")
        if kind != "log1p" or not sep:
            raise ValueError(f"reward_transform: expected 'none' or 'log1p:K' (e.g. 'log1p:1e4'), "
                             f"got {text!r}")
        try:
            scale = float(value)
        except ValueError:
            raise ValueError(f"reward_transform: K of {text!r} is not a number") from None
        return cls("log1p", scale)

    @property
    def identity(self) -> bool:
        return self.kind == "none"

    def __str__(self) -> str:
        return "none" if self.identity else f"log1p:{self.scale:g}"

    def __call__(self, reward: NDArray[Any]) -> NDArray[np.float32]:
        """The training reward of the env's ``reward`` (any shape)."""
        r = np.asarray(reward, dtype=np.float64)
        if self.identity:
            return r.astype(np.float32)
        step_cost = np.maximum(-r, 0.0)  # the env's rewards are <= 0
        return (-np.log1p(self.scale * step_cost)).astype(np.float32)


class TransformedReward(VecEnvWrapper):
    """A VecEnv whose rewards are ``transform(reward)``; observations, dones and infos as they are."""

    def __init__(self, venv: VecEnv, transform: RewardTransform) -> None:
        super().__init__(venv)
        self.transform = RewardTransform.parse(transform)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, reward, done, infos = self.venv.step_wait()
        return obs, self.transform(reward), done, infos
