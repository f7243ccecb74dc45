"""``mjs-ism sweep`` (also ``python -m benchmarks.sweep``): its arguments; the run is
:func:`benchmarks.sweep.cli.run`."""

from __future__ import annotations

import argparse
from typing import Any

from benchmarks.sweep import cli as sweep_cli
from benchmarks.sweep.backends import BACKENDS
from benchmarks.sweep.cli import DEFAULT_CONFIG, QUICK_CONFIG, SweepRequest
from mjs_ism.commands._common import config_from

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mjs-ism sweep`` (``--json`` and ``--force``, which overwrites the
    ``--json`` file only, are added by :mod:`mjs_ism.cli`)."""
    parser.add_argument(
        "config",
        nargs="?",
        default=None,
        help=f"sweep YAML (see docs/sweep.md; the committed one is {DEFAULT_CONFIG.name})",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"run the tiny smoke-test config {QUICK_CONFIG.name} (minutes) instead",
    )
    parser.add_argument("--out", default=None, help="output folder (default: the config's output)")
    parser.add_argument(
        "--backend",
        default="local",
        choices=BACKENDS,
        help="local worker processes (default), ray, or serial (in this process)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes / Ray tasks in flight (default: 2 locally, the cluster's CPUs on Ray)",
    )
    parser.add_argument(
        "--ray-address", default=None, help="address of a running Ray cluster (default: start a local Ray)"
    )
    parser.add_argument("--retry-failed", action="store_true", help="redo the tasks that failed before")
    parser.add_argument(
        "--max-tasks",
        type=int,
        default=None,
        help="stop after this many tasks (the rest stays pending for the next run)",
    )
    parser.add_argument(
        "--report-only", action="store_true", help="only (re)write the report from the database"
    )
    parser.add_argument(
        "--dry-run", action="store_true", help="validate the config, list the grid, run nothing"
    )
    parser.add_argument(
        "--restart",
        action="store_true",
        help="start the sweep over: delete its database, report and the run folders it made "
        "(--force only overwrites the --json file)",
    )


def run(args: argparse.Namespace) -> dict[str, Any]:
    return sweep_cli.run(config_from(SweepRequest, args))
