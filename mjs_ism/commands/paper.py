"""``mjs-ism paper``: its arguments; the run is :func:`benchmarks.paper.run`."""

from __future__ import annotations

import argparse
from typing import Any

from benchmarks import paper
from benchmarks.paper import MAX_DURATION_S
from mjs_ism.commands._common import config_from

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (must be new or empty)")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (mode path and d(t)); default 0")
    parser.add_argument("--duration", type=float, default=10.0,
                        help=f"episode length, s (default 10, at most {MAX_DURATION_S:g})")
    parser.add_argument("--disturbance", default="piecewise",
                        help="bounded disturbance d(t) of the env (the paper gives none, ERRATA 17): "
                             "none, sinusoid, piecewise (default, the benchmark's), noise")


def run(args: argparse.Namespace) -> dict[str, Any]:
    return config_from(paper.run, args)
