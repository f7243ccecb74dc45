"""``python -m benchmarks.speed.train_speed``: its arguments; the run is
:func:`benchmarks.speed.train_speed.report`."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from benchmarks.speed import train_speed
from mjs_ism.commands._common import add_output_flags, config_from, run_tool, tool_parser, write_json_result

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=20_000,
                        help="env steps per measurement (default 20000)")
    parser.add_argument("--seed", type=int, default=0)
    add_output_flags(parser, "also write the results to PATH", "overwrite the --json file",
                     json_metavar="PATH")


def _run(args: argparse.Namespace) -> int:
    result = config_from(train_speed.report, args)
    if args.json:
        write_json_result(args, result, announce=True)
    else:
        print(json.dumps({"results": result["results"], "recipes": result["recipes"]})[:3000])
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = tool_parser("python -m benchmarks.speed.train_speed",
                         (train_speed.__doc__ or "").splitlines()[0], add_arguments)
    return run_tool(parser, argv, _run)
