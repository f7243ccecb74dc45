"""``mjs-ism train`` (also ``python -m agents.train``): its arguments; the run is
:func:`agents.train.train` with a :class:`agents.train.TrainConfig`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from agents import train as library
from agents.config import ALGOS, parse_env_kwargs
from agents.envs import VEC_ENVS
from agents.frame_stack import MAX_FRAME_STACK
from agents.train import EVAL_SEED, TEST_SEED, exit_code
from mjs_ism.commands._common import config_from, json_tool

__all__ = ["add_arguments", "exit_code", "main", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of the ``train`` subcommand (``--json`` and ``--force`` are added by the CLI), named
    after the fields of :class:`agents.train.TrainConfig`."""
    parser.add_argument("--algo", default="ppo", help=f"algorithm: one of {ALGOS} (default ppo)")
    parser.add_argument("--timesteps", type=int, default=None,
                        help="total env steps (default: n_timesteps of the hyperparameter file)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--n-envs", type=int, default=None,
                        help="parallel training envs (default: n_envs of the hyperparameter file)")
    parser.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY=VALUE",
                        help="gym.make keywords, values as Python literals, e.g. x0_range=5 "
                        "disturbance=\"'sinusoid'\"")
    parser.add_argument("--eval-env-kwargs", nargs="*", default=None, metavar="KEY=VALUE",
                        help="keywords of the periodic and final evaluations' env (default: those of "
                        "--env-kwargs; given alone: the default env), e.g. train on "
                        "y_h_range='(5, 60)', evaluate on the task")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scenario", default=None, metavar="NAME",
                       help="train (and validate) on this scenario's env, its own or perturbed plant "
                       "included (mjs-ism compare --help lists them); --env-kwargs go on top")
    where.add_argument("--scenario-file", default=None, metavar="PATH",
                       help="the same for a scenario YAML file (docs/scenarios.md)")
    parser.add_argument("--reward-transform", default=None, metavar="SPEC",
                        help="training reward: 'none' (the env's) or 'log1p:K', -log(1 + K step_cost), e.g. "
                        "log1p:1e4 for SAC/TD3 (agents.reward_transform; default: the hyperparameter file's "
                        "reward_transform, else none); scores stay the env's cost")
    parser.add_argument("--hyperparams", default=None, metavar="PATH",
                        help="rl-zoo3 YAML file or folder (default: agents/hyperparams)")
    parser.add_argument("--params", nargs="*", default=None, metavar="KEY=VALUE",
                        help="override hyperparameters, e.g. n_steps=64 'policy_kwargs=dict(net_arch=[8])'")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default runs/<algo>-seed<seed>): run.json, models, checkpoints, "
                        "TensorBoard logs in DIR/tb (tensorboard --logdir DIR)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its latest checkpoint")
    parser.add_argument("--bc-warmstart", action="store_true",
                        help="PPO only: behaviour-clone the expert into the actor before training")
    parser.add_argument("--expert", default="ism", help="expert for --bc-warmstart (default ism)")
    parser.add_argument("--bc-episodes", type=int, default=16, help="expert episodes for cloning")
    parser.add_argument("--bc-epochs", type=int, default=30, help="cloning epochs")
    parser.add_argument("--bc-value-warmup", type=int, default=0, metavar="STEPS",
                        help="after cloning (or a --residual agent's zero start), env steps of PPO with "
                        "the actor frozen so the critic fits first (counted in --timesteps; default 0)")
    parser.add_argument("--residual", default=None, metavar="BASELINE",
                        help="PPO only: learn a residual on this expert's action (e.g. jump-lq), the "
                        "residual's mean started at 0 (agents.residual; docs/residual.md)")
    parser.add_argument("--bc-log-std", default="auto",
                        help="PPO's log_std after cloning: 'auto' (largest whose stochastic cost stays "
                        "within 25%% of the clone's), 'keep' (the YAML's log_std_init) or a float")
    parser.add_argument("--eval-freq", type=int, default=20_000,
                        help="env steps between validation evaluations (0: none; default 20000)")
    parser.add_argument("--eval-episodes", type=int, default=5, help="validation episodes (default 5)")
    parser.add_argument("--eval-seed", type=int, default=EVAL_SEED,
                        help=f"first validation seed (default {EVAL_SEED})")
    parser.add_argument("--final-eval-episodes", type=int, default=20,
                        help=f"test episodes on seeds {TEST_SEED}.. after training (default 20; 0: none)")
    parser.add_argument("--checkpoint-freq", type=int, default=50_000,
                        help="env steps between checkpoints (default 50000)")
    parser.add_argument("--vec-env", choices=VEC_ENVS, default=None,
                        help="training VecEnv: DummyVecEnv, SubprocVecEnv, or the batched "
                        "agents.vec_env.MJSISMSB3VecEnv (default: the hyperparameter file's vec_env, "
                        "else dummy)")
    parser.add_argument("--frame-stack", type=int, default=1, metavar="K",
                        help=f"stack the last K observations for the agent (1..{MAX_FRAME_STACK}; zeros "
                        "before an episode's start; default 1: none), e.g. for observe_mode=False")
    parser.add_argument("--init-model", default=None, metavar="PATH",
                        help="PPO only: start from this saved PPO-format model (run folder, .zip or shipped "
                        "name): its weights and VecNormalize statistics; --bc-log-std FLOAT sets its "
                        "log_std, then --bc-value-warmup (not with --bc-warmstart, --residual, --resume)")
    parser.add_argument("--freeze-obs-stats", action="store_true",
                        help="with --init-model: keep its VecNormalize observation statistics fixed")
    parser.add_argument("--no-progress-bar", action="store_true", help="no console progress bar")
    parser.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (default 0)")


def _log_std_arg(text: str) -> float | None:
    if text == "auto":
        return None
    if text == "keep":
        return float("nan")
    try:
        return float(text)
    except ValueError as exc:
        raise ValueError(f"bc_log_std: expected 'auto', 'keep' or a float, got {text!r}") from exc


def _scenario_env(args: argparse.Namespace) -> tuple[dict[str, Any] | None, dict[str, Any] | None, Any]:
    """``--env-kwargs`` on top of the ``--scenario``/``--scenario-file`` env's keywords, the record
    of the scenario (name, file, plant keys, its content and content key) and, where the scenario
    perturbs its env's plant, its nominal plant (a ``--residual`` expert is designed for it); or the
    ``--env-kwargs`` alone and None."""
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    name, path = getattr(args, "scenario", None), getattr(args, "scenario_file", None)
    if name is None and path is None:
        return env_kwargs, None, None
    from benchmarks.policies import dynamics_key
    from benchmarks.scenarios import get_scenario, load_scenario_file

    sc = get_scenario(name) if name is not None else load_scenario_file(str(path))
    record = {"name": sc.name, "file": None if path is None else str(path), "plant_key": sc.plant_key(),
              "dynamics_key": dynamics_key(sc.policy_config().plant), "content_key": sc.content_key(),
              "value": sc.to_dict()}
    nominal = sc.nominal() if sc.perturbation > 0 else None
    return {**sc.env_keywords(), **(env_kwargs or {})}, record, nominal


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Entry point of ``mjs-ism train``: the flags named like a field go as they are; these convert.
    ``TrainConfig`` and ``train`` are looked up when the command runs (tests replace the config)."""
    env_kwargs, scenario, nominal = _scenario_env(args)
    return library.train(config_from(
        library.TrainConfig, args, env_kwargs=env_kwargs, scenario=scenario,
        residual_plant=nominal if args.residual is not None else None,
        eval_env_kwargs=(None if args.eval_env_kwargs is None else parse_env_kwargs(args.eval_env_kwargs)),
        params=parse_env_kwargs(args.params) if args.params else None,
        bc_log_std=_log_std_arg(args.bc_log_std), progress_bar=not args.no_progress_bar,
        command=" ".join(getattr(args, "argv", None) or sys.argv),
    ))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.train``: the same arguments as ``mjs-ism train``."""
    return json_tool("python -m agents.train", (library.__doc__ or "").splitlines()[0], add_arguments, run,
                     argv, json_help="also write the result to PATH", force_help="replace existing outputs",
                     exit_code=exit_code)
