"""``python -m agents.dagger --out DIR``: its arguments; the run is :func:`agents.dagger.run_dagger`
with a :class:`agents.dagger.DaggerConfig`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from agents.dagger import FITS, DaggerConfig, run_dagger
from agents.hyperparameters import parse_env_kwargs
from mjs_ism.commands._common import add_output_flags, config_from, run_tool, tool_parser

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--teacher", dest="expert", metavar="TEACHER", default="jump-lq",
                        help="mode-observing baseline (default jump-lq); one with memory, such as jump-lqg, "
                        "runs alongside the student and is told its applied input")
    parser.add_argument("--frame-stack", type=int, default=4, metavar="K", help="stack size (default 4)")
    parser.add_argument("--episodes", type=int, default=16, help="episodes per iteration (default 16)")
    parser.add_argument("--iterations", type=int, default=6, help="DAgger iterations (default 6)")
    parser.add_argument("--epochs", type=int, default=30, help="epochs per fit (default 30)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY=VALUE",
                        help="env keywords other than observe_mode")
    parser.add_argument("--params", nargs="*", default=None, metavar="KEY=VALUE",
                        help="PPO hyperparameters replaced (network shape), e.g. "
                        "'policy_kwargs=dict(net_arch=[128, 128])'")
    parser.add_argument("--fit", choices=FITS, default="adam",
                        help="adam: the PPO actor trained by Adam; lstsq: a linear actor fitted exactly by "
                        "least squares (default adam)")
    parser.add_argument("--ridge", type=float, default=1e-9, help="ridge of --fit lstsq (default 1e-9)")
    parser.add_argument("--no-hide-mode", dest="hide_mode", action="store_false",
                        help="the student sees the mode too (the disturbance track; default: hidden)")
    parser.add_argument("--mode-gated", action="store_true",
                        help="a linear student per mode (agents.features.ModeGatedFeatures)")
    parser.add_argument("--scenario", default=None, metavar="NAME",
                        help="train and validate on this scenario's env and plant (not a perturbed one: the "
                        "teacher is designed for the env's plant), e.g. disturbance-dominant; --env-kwargs "
                        "go on top")
    parser.add_argument("--validation-episodes", type=int, default=10)
    parser.add_argument("--final-eval-episodes", type=int, default=20, dest="test_episodes",
                        metavar="FINAL_EVAL_EPISODES")
    add_output_flags(parser, None, "replace an existing output folder")


def _run(args: argparse.Namespace) -> int:
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    if args.scenario is not None:
        from benchmarks.disturbance_agents import scenario_env_kwargs

        env_kwargs = {**scenario_env_kwargs(args.scenario), **(env_kwargs or {})}
    result = run_dagger(config_from(
        DaggerConfig, args, env_kwargs=env_kwargs, task=args.scenario,
        params=parse_env_kwargs(args.params) if args.params else None, command=" ".join(args.argv)))
    print(f"kept iteration {result['best_iteration']}: validation cost {result['validation_cost_mean']:.4g}; "
          f"test cost {result['eval_cost_mean']}; {result['wall_s']:.0f} s")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.dagger --out DIR``: DAgger a frame-stacked student of ``jump-lq``."""
    parser = tool_parser("python -m agents.dagger", main.__doc__, add_arguments)
    return run_tool(parser, argv, _run)
