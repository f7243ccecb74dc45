"""``mjs-ism bench`` (also ``python -m benchmarks.bench``): its arguments; the run is
:func:`benchmarks.bench.cli.run`."""

from __future__ import annotations

import argparse
from typing import Any

from benchmarks.bench.cli import DEFAULT_EXPERTS, BenchRequest, exit_code
from benchmarks.bench.cli import run as run_bench
from benchmarks.bench.hindsight_cache import DEFAULT_CACHE
from benchmarks.bench.suite import SUITES, latest_version
from mjs_ism.commands._common import config_from

__all__ = ["add_arguments", "exit_code", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("policies", nargs="*", metavar="POLICY",
                        help="policies to score, as mjs-ism compare takes them (baseline name, saved agent "
                             "path or shipped name, module:callable, LABEL=SPEC). Default: the experts "
                             f"({', '.join(DEFAULT_EXPERTS)}; the hidden-mode ones where the mode is "
                             "hidden) and every shipped agent")
    parser.add_argument("--suite-version", default=None, metavar="V",
                        help=f"suite version, one of {sorted(SUITES, key=int)} (default: the latest, "
                             f"{latest_version()})")
    parser.add_argument("--task", action="append", default=None, metavar="NAME",
                        help="run only these tasks of the suite, repeatable (default: all)")
    parser.add_argument("--seeds", type=int, default=None,
                        help="only the first N of the suite's test seeds (default: all 20)")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="episode length in steps (default: the env's 1000 = 10 s)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--n-boot", type=int, default=2000,
                        help="bootstrap resamples of the aggregate intervals (default 2000, seeded)")
    parser.add_argument("--hindsight-cache", default=str(DEFAULT_CACHE), metavar="PATH",
                        help=f"JSON file of hindsight costs per episode (default {DEFAULT_CACHE}); "
                             "'none': no file")
    parser.add_argument("--recompute-hindsight", action="store_true",
                        help="solve every hindsight QP again and overwrite the cached costs")
    parser.add_argument("--out", default=None,
                        help="output folder for bench.json and the performance profile (default "
                             "runs/bench-<UTC timestamp>); an existing one only with --force")
    parser.add_argument("--no-plots", action="store_true", help="skip the performance-profile figure")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> dict[str, Any]:
    return run_bench(config_from(BenchRequest, args))
