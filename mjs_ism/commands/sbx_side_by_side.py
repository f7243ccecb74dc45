"""``python -m benchmarks.speed.sbx_side_by_side``: its arguments; the run is
:func:`benchmarks.speed.sbx_side_by_side.side_by_side`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from benchmarks.speed import sbx_side_by_side
from mjs_ism.commands._common import add_output_flags, config_from, run_tool, tool_parser, write_json_result

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=1_000_000,
                        help="env steps each library trains (default 1000000, the recipe's)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--episodes", type=int, default=20,
                        help="validation seeds the final models are scored on (default 20)")
    parser.add_argument("--libraries", nargs="+", choices=sbx_side_by_side.LIBRARIES,
                        default=list(sbx_side_by_side.LIBRARIES), help="which to train (default both)")
    add_output_flags(parser, "also write the results to PATH", "overwrite the --json file",
                     json_metavar="PATH")


def _run(args: argparse.Namespace) -> int:
    args.libraries = tuple(args.libraries)
    write_json_result(args, config_from(sbx_side_by_side.side_by_side, args), announce=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    doc = (sbx_side_by_side.__doc__ or "").splitlines()[0]
    parser = tool_parser("python -m benchmarks.speed.sbx_side_by_side", doc, add_arguments)
    return run_tool(parser, argv, _run)
