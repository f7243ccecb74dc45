"""``mjs-ism throughput`` (also ``python -m benchmarks.speed.throughput``, without ``--json``): its
arguments; the run is :func:`benchmarks.speed.throughput.run`."""

from __future__ import annotations

import argparse
from typing import Any

from benchmarks.speed import throughput
from mjs_ism.commands._common import config_from, run_tool, tool_parser

__all__ = ["add_arguments", "main", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=100_000,
                        help="env steps per timed repeat (default 100000, about 1 s)")
    parser.add_argument("--repeats", type=int, default=7,
                        help="alternating repeats of both envs; medians are reported (default 7)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the actions and resets")


def run(args: argparse.Namespace) -> dict[str, Any]:
    return config_from(throughput.run, args)


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.speed.throughput``: the same as ``mjs-ism throughput`` (no ``--json``)."""
    parser = tool_parser("python -m benchmarks.speed.throughput",
                         (throughput.__doc__ or "").split("\n\n")[0], add_arguments)

    def body(args: argparse.Namespace) -> int:
        run(args)
        return 0

    return run_tool(parser, argv, body, usage=True)
