"""``python -m benchmarks.lqg_tuning``: its arguments; the run is :func:`benchmarks.lqg_tuning.table`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from benchmarks import lqg_tuning
from benchmarks.lqg_tuning import CANDIDATES, parse_base, table
from mjs_ism.commands._common import run_tool, tool_parser

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=10, help="validation seeds per scenario (default 10)")
    parser.add_argument("--scenario", action="append", help="scenario, repeatable (default: five)")
    parser.add_argument("--base", nargs="*", default=[], metavar="KEY=VALUE",
                        help="options the candidates vary around (default: the shipped defaults)")
    parser.add_argument("--param", action="append", choices=sorted(CANDIDATES),
                        help="only these parameters, repeatable (default: all)")


def main(argv: Sequence[str] | None = None) -> int:
    parser = tool_parser("python -m benchmarks.lqg_tuning",
                         (lqg_tuning.__doc__ or "").split("\n")[0], add_arguments)

    def body(args: argparse.Namespace) -> int:
        table(args.seeds, args.scenario, parse_base(args.base), args.param)
        return 0

    return run_tool(parser, argv, body, usage=True)
