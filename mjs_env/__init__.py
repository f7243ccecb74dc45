"""mjs-ism environment package: the plant, the exact simulator and the ``MJS-ISM-v0`` env.

Importing this package registers ``MJS-ISM-v0`` with Gymnasium (which imports nothing of the env
until ``gym.make`` builds one). The names below load their module on first use (PEP 562), so
``import mjs_env.plant`` or ``from mjs_env.protocol import ENV_ID`` costs only those modules, not the
env, the simulator and SciPy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from mjs_env.registration import register_envs

if TYPE_CHECKING:
    from mjs_env.disturbances import DISTURBANCES, Disturbance, make_disturbance
    from mjs_env.env import MJSISMEnv
    from mjs_env.episode import EpisodeStarts, draw_episode_starts
    from mjs_env.markov import ModeChain, sample_path
    from mjs_env.plant import MJSPlant, paper_plant, stationary_distribution, validate_generator
    from mjs_env.protocol import ENV_ID, MAX_EPISODE_STEPS
    from mjs_env.settings import EnvConfig, EnvSettings, validate_settings
    from mjs_env.simulator import JumpSimulator
    from mjs_env.tables import StepTables, step_tables

__version__ = "0.1.0"

# Each public name and the module that defines it (the TYPE_CHECKING imports above, for type checkers).
_HOMES = {
    "DISTURBANCES": "mjs_env.disturbances",
    "Disturbance": "mjs_env.disturbances",
    "make_disturbance": "mjs_env.disturbances",
    "MJSISMEnv": "mjs_env.env",
    "EpisodeStarts": "mjs_env.episode",
    "draw_episode_starts": "mjs_env.episode",
    "ModeChain": "mjs_env.markov",
    "sample_path": "mjs_env.markov",
    "MJSPlant": "mjs_env.plant",
    "paper_plant": "mjs_env.plant",
    "stationary_distribution": "mjs_env.plant",
    "validate_generator": "mjs_env.plant",
    "ENV_ID": "mjs_env.protocol",
    "MAX_EPISODE_STEPS": "mjs_env.protocol",
    "EnvConfig": "mjs_env.settings",
    "EnvSettings": "mjs_env.settings",
    "validate_settings": "mjs_env.settings",
    "JumpSimulator": "mjs_env.simulator",
    "StepTables": "mjs_env.tables",
    "step_tables": "mjs_env.tables",
}

__all__ = [
    "DISTURBANCES",
    "Disturbance",
    "ENV_ID",
    "EnvConfig",
    "EnvSettings",
    "EpisodeStarts",
    "JumpSimulator",
    "MAX_EPISODE_STEPS",
    "MJSISMEnv",
    "MJSPlant",
    "ModeChain",
    "StepTables",
    "draw_episode_starts",
    "make_disturbance",
    "paper_plant",
    "register_envs",
    "sample_path",
    "stationary_distribution",
    "step_tables",
    "validate_generator",
    "validate_settings",
]


def __getattr__(name: str) -> Any:
    """Load a public name's module on first access and cache the name here."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'mjs_env' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOMES})


register_envs()
