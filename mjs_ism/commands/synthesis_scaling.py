"""``python -m benchmarks.speed.synthesis_scaling``: its arguments; the run is
:func:`benchmarks.speed.synthesis_scaling.report` (imported by :func:`main`, after the module that
``python -m`` ran has pinned the BLAS threads)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from mjs_ism.commands._common import add_output_flags, config_from, run_tool, tool_parser, write_json_result

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="small grid (modes 2, 4; states 4, 8)")
    parser.add_argument("--budget", type=float, default=60.0,
                        help="skip larger cells once one controller synthesis took longer (s)")
    add_output_flags(parser, "also write the results to this path", "overwrite the --json file")


def main(argv: Sequence[str] | None = None) -> int:
    from benchmarks.speed import synthesis_scaling

    parser = tool_parser("python -m benchmarks.speed.synthesis_scaling",
                         (synthesis_scaling.__doc__ or "").splitlines()[0], add_arguments)

    def body(args: argparse.Namespace) -> int:
        write_json_result(args, config_from(synthesis_scaling.report, args), announce=True)
        return 0

    return run_tool(parser, argv, body)  # an existing --json is refused before minutes of work
