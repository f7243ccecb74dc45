"""``python -m benchmarks.speed.sbx_side_by_side``: its arguments; the run is
:func:`benchmarks.speed.sbx_side_by_side.side_by_side`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from benchmarks.speed import sbx_side_by_side as study
from mjs_ism.commands._common import config_from, json_tool

__all__ = ["COUNTS", "add_arguments", "main"]

COUNTS = (("--steps", 1_000_000, "env steps each library trains (default 1000000, the recipe's)"),
          ("--seed", 0, "training seed (default 0)"),
          ("--episodes", 20, "validation seeds the final models are scored on (default 20)"))
"""the integer flags: name, default, help"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    for flag, default, text in COUNTS:
        parser.add_argument(flag, type=int, default=default, help=text)
    parser.add_argument("--libraries", nargs="+", choices=study.LIBRARIES, default=list(study.LIBRARIES),
                        help="which to train (default both)")


def main(argv: Sequence[str] | None = None) -> int:
    def run(args: argparse.Namespace) -> Any:
        return config_from(study.side_by_side, args, libraries=tuple(args.libraries))

    return json_tool("python -m benchmarks.speed.sbx_side_by_side", (study.__doc__ or "").splitlines()[0],
                     add_arguments, run, argv, json_help="also write the results to PATH",
                     force_help="overwrite the --json file")
