"""``mjs-ism simulate`` (also ``python -m benchmarks.simulate``): its arguments; the run is
:func:`benchmarks.simulate.run`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from benchmarks import simulate
from benchmarks.scenarios import SCENARIOS
from mjs_env.protocol import TEST_SEED0
from mjs_ism.commands._common import config_from, json_tool

__all__ = ["add_arguments", "main", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", default="ism",
                        help="baseline name, saved agent (path or shipped name) or module:callable "
                             "(default: ism, the corrected expert)")
    parser.add_argument("--seed", type=int, default=TEST_SEED0, help=f"episode seed (default {TEST_SEED0})")
    parser.add_argument("--scenario", default="default", help=f"one of {', '.join(SCENARIOS)}")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="episode length in steps (default: the env's 1000 = 10 s)")
    parser.add_argument("--transient", type=float, default=2.0, help="initial transient T_tr, s (default 2)")
    parser.add_argument("--band", type=float, default=0.05,
                        help="recovery band as a fraction of |y_h| (default 0.05)")
    parser.add_argument("--hold", type=float, default=0.2, help="recovery hold time, s (default 0.2)")
    parser.add_argument("--out", default=None,
                        help="plot file (default simulate-<policy>-<seed>.png; an existing file is only "
                             "replaced with --force)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    return config_from(simulate.run, args)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.simulate``."""
    return json_tool("python -m benchmarks.simulate", (simulate.__doc__ or "").split("\n")[0], add_arguments,
                     run, argv, json_help="also write the result to PATH",
                     force_help="overwrite existing outputs")
