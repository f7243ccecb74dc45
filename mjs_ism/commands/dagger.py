"""``python -m agents.dagger --out DIR``: its arguments; the run is :func:`agents.dagger.run_dagger`
with a :class:`agents.dagger.DaggerConfig`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from agents.config import parse_env_kwargs
from agents.dagger import DaggerConfig, run_dagger
from mjs_ism.commands._common import add_output_flags, config_from, run_tool, tool_parser

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--teacher", default="jump-lq", help="memoryless mode-observing baseline")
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
    parser.add_argument("--validation-episodes", type=int, default=10)
    parser.add_argument("--final-eval-episodes", type=int, default=20)
    add_output_flags(parser, None, "replace an existing output folder")


def _run(args: argparse.Namespace) -> int:
    result = run_dagger(config_from(
        DaggerConfig, args, env_kwargs=parse_env_kwargs(args.env_kwargs),
        params=parse_env_kwargs(args.params) if args.params else None, command=" ".join(args.argv)))
    print(f"kept iteration {result['best_iteration']}: validation cost {result['validation_cost_mean']:.4g}; "
          f"test cost {result['eval_cost_mean']}; {result['wall_s']:.0f} s")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.dagger --out DIR``: DAgger a frame-stacked student of ``jump-lq``."""
    parser = tool_parser("python -m agents.dagger", main.__doc__, add_arguments)
    return run_tool(parser, argv, _run)
