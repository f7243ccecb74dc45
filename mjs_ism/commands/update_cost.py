"""``python -m benchmarks.speed.update_cost``: its arguments; the run is
:func:`benchmarks.speed.update_cost.measure_update`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from benchmarks.speed import update_cost
from mjs_ism.commands._common import config_from, json_tool

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=200,
                        help="calls timed per network row (default 200; the tanh row 10x as many)")
    parser.add_argument("--seed", type=int, default=0, help="training seed of the rollout (default 0)")


def _run(args: argparse.Namespace) -> Any:
    return config_from(update_cost.measure_update, args)


def main(argv: Sequence[str] | None = None) -> int:
    return json_tool("python -m benchmarks.speed.update_cost", (update_cost.__doc__ or "").splitlines()[0],
                     add_arguments, _run, argv, json_help="also write the results to PATH",
                     force_help="overwrite the --json file")
