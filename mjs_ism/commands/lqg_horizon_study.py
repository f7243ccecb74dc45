"""``python -m benchmarks.lqg_horizon_study``: its arguments; the run is
:func:`benchmarks.lqg_horizon_study.study`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from benchmarks import lqg_horizon_study
from benchmarks.lqg_horizon_study import study
from mjs_ism.commands._common import run_tool, tool_parser

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=4, help="validation seeds (default 4)")
    parser.add_argument("--long-steps", type=int, default=6000,
                        help="length of the long episodes, steps (default 6000 = 60 s)")
    parser.add_argument("--scenario", default="fast-switching", help="scenario (default fast-switching)")


def main(argv: Sequence[str] | None = None) -> int:
    parser = tool_parser("python -m benchmarks.lqg_horizon_study",
                         (lqg_horizon_study.__doc__ or "").split("\n")[0], add_arguments)

    def body(args: argparse.Namespace) -> int:
        if args.seeds < 1 or args.long_steps < 1000:
            parser.error(f"--seeds: expected >= 1, got {args.seeds}; --long-steps: expected >= 1000, "
                         f"got {args.long_steps}")
        study(args.seeds, args.long_steps, args.scenario)
        return 0

    return run_tool(parser, argv, body, usage=True)
