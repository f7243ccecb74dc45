"""``mjs-ism tune``: its arguments; the run is :func:`agents.tune.tune` with a
:class:`agents.tune.TuneConfig`."""

from __future__ import annotations

import argparse
import sys
from typing import Any

# agents.tune (Optuna, SB3, torch) is imported when the study runs, not for the parser: --help stays fast
from agents.hyperparameters import ALGOS, PRUNERS, parse_env_kwargs
from mjs_env.protocol import VALIDATION_SEED0
from mjs_ism.commands._common import config_from

__all__ = ["add_arguments", "exit_code", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of the ``tune`` subcommand (``--json`` and ``--force`` are added by the CLI)."""
    parser.add_argument("--algo", default="ppo", help=f"algorithm: one of {ALGOS} (default ppo)")
    parser.add_argument("--trials", type=int, default=20,
                        help="complete + pruned trials the study should hold (default 20); a resumed "
                        "study runs only the missing ones")
    parser.add_argument("--timesteps", type=int, default=100_000, help="env steps per trial (default 100000)")
    parser.add_argument("--seed", type=int, default=0,
                        help="sampler seed and first training seed (trial n trains from seed + 1000 n)")
    parser.add_argument("--storage", default=None, metavar="URL",
                        help="Optuna storage (default sqlite:///runs/tune-<algo>.db)")
    parser.add_argument("--study-name", default=None, help="study name (default tune-<algo>)")
    parser.add_argument("--out", default=None, metavar="PATH",
                        help="best hyperparameters, rl-zoo3 YAML (default runs/tune-<algo>.yml)")
    parser.add_argument("--hyperparams", default=None, metavar="PATH",
                        help="base rl-zoo3 YAML file or folder (default agents/hyperparams)")
    parser.add_argument("--n-envs", type=int, default=None,
                        help="parallel training envs per trial (default: n_envs of the base YAML)")
    parser.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY=VALUE",
                        help="gym.make keywords, values as Python literals")
    parser.add_argument("--eval-freq", type=int, default=25_000, dest="validation_freq", metavar="EVAL_FREQ",
                        help="env steps between the validation scores the pruner sees (default 25000)")
    parser.add_argument("--eval-episodes", type=int, default=10, dest="validation_episodes",
                        metavar="EVAL_EPISODES",
                        help="validation episodes per score (default 10)")
    parser.add_argument("--eval-seed", type=int, default=VALIDATION_SEED0, dest="validation_seed",
                        metavar="EVAL_SEED",
                        help=f"first validation seed (default {VALIDATION_SEED0})")
    parser.add_argument("--pruner", choices=PRUNERS, default="median", help="pruner (default median)")
    parser.add_argument("--n-startup-trials", type=int, default=5,
                        help="trials completed before pruning starts (default 5)")
    parser.add_argument("--n-warmup-steps", type=int, default=None,
                        help="env steps of a trial before it may be pruned (default timesteps // 3)")
    parser.add_argument("--timeout", type=float, default=None, metavar="SECONDS",
                        help="start no new trial after this wall time (default: none)")
    parser.add_argument("--runs-dir", default=None, metavar="DIR",
                        help="folder of the trials' run folders (default runs/tune-<algo>)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Entry point of ``mjs-ism tune``: the flags are named like the fields of
    :class:`agents.tune.TuneConfig`."""
    from agents.tune import TuneConfig, tune

    return tune(config_from(
        TuneConfig, args, env_kwargs=parse_env_kwargs(args.env_kwargs),
        command=" ".join(getattr(args, "argv", None) or ["mjs-ism", *sys.argv[1:]]),
    ))


def exit_code(result: dict[str, Any]) -> int:
    """:func:`agents.tune.exit_code` of the study's result."""
    from agents.tune import exit_code as study_exit_code

    return int(study_exit_code(result))
