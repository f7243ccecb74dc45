"""mjs-ism environment package: the plant, the exact simulator and the ``MJS-ISM-v0`` env.

Importing this package registers ``MJS-ISM-v0`` with Gymnasium.
"""

from mjs_env.disturbances import DISTURBANCES, Disturbance, make_disturbance
from mjs_env.env import MJSISMEnv
from mjs_env.episode import EpisodeStarts, draw_episode_starts
from mjs_env.markov import ModeChain, sample_path
from mjs_env.plant import MJSPlant, paper_plant, stationary_distribution, validate_generator
from mjs_env.protocol import ENV_ID, MAX_EPISODE_STEPS
from mjs_env.registration import register_envs
from mjs_env.settings import EnvConfig, EnvSettings, validate_settings
from mjs_env.simulator import JumpSimulator
from mjs_env.tables import StepTables, step_tables

__version__ = "0.1.0"

__all__ = [
    "DISTURBANCES",
    "ENV_ID",
    "MAX_EPISODE_STEPS",
    "Disturbance",
    "EnvConfig",
    "EnvSettings",
    "EpisodeStarts",
    "JumpSimulator",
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

register_envs()
