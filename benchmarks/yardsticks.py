"""The causal yardstick of a task: the strongest causal model-based policy we have for it.

Every per-task ratio the suite and the gap split report is ``policy cost / yardstick cost`` on the same
seeds (DESIGN-NOTES 10). The yardstick depends only on what the policy may read: where the mode is
observed it is :data:`YARDSTICK` (``jump-lqg``: the jump-aware LQ on the plant extended with its
disturbance model, with a Kalman filter; docs/jump-lqg.md), where it is hidden :data:`YARDSTICK_HIDDEN`
(the same controller driven by the causal mode estimate).
"""

from __future__ import annotations

from mjs_env.settings import EnvConfig

__all__ = ["YARDSTICK", "YARDSTICK_HIDDEN", "yardstick_for"]

YARDSTICK = "jump-lqg"
YARDSTICK_HIDDEN = "jump-lqg-hidden"


def yardstick_for(config: EnvConfig) -> str:
    """The baseline name of the causal yardstick for an env with this (nominal) config."""
    if not isinstance(config, EnvConfig):
        raise TypeError(f"config: expected an mjs_env.EnvConfig, got {type(config).__name__}")
    return YARDSTICK if config.observe_mode else YARDSTICK_HIDDEN
