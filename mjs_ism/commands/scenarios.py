"""``python -m benchmarks.scenarios SCENARIO``: its arguments; the run is
:func:`benchmarks.scenarios.print_disturbance_shares`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from benchmarks.scenarios import SCENARIOS, print_disturbance_shares
from mjs_ism.commands._common import config_from, tool_parser

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help=f"one of {', '.join(SCENARIOS)} or a scenario file (.yaml)")
    parser.add_argument("--policies", nargs="+", default=["jump-lq", "ism-lq"])
    parser.add_argument("--seeds", type=int, default=20, help="validation seeds from VALIDATION_SEED0")
    parser.add_argument("--max-steps", type=int, default=None)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.scenarios SCENARIO``: the paired disturbance share of some baselines."""
    parser = tool_parser("python -m benchmarks.scenarios",
                         "disturbance-induced share of baselines' cost, paired", add_arguments)
    config_from(print_disturbance_shares, parser.parse_args(argv))
    return 0
