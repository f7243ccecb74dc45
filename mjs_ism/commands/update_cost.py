"""``python -m benchmarks.speed.update_cost``: its arguments; the run is
:func:`benchmarks.speed.update_cost.measure_update`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from benchmarks.speed import update_cost
from mjs_ism.commands._common import add_output_flags, config_from, run_tool, tool_parser, write_json_result

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=200,
                        help="calls timed per network row (default 200; the tanh row 10x as many)")
    parser.add_argument("--seed", type=int, default=0, help="training seed of the rollout (default 0)")
    add_output_flags(parser, "also write the results to PATH", "overwrite the --json file",
                     json_metavar="PATH")


def _run(args: argparse.Namespace) -> int:
    write_json_result(args, config_from(update_cost.measure_update, args), announce=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    doc = (update_cost.__doc__ or "").splitlines()[0]
    return run_tool(tool_parser("python -m benchmarks.speed.update_cost", doc, add_arguments), argv, _run)
