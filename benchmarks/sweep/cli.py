"""``mjs-ism sweep CONFIG.yaml``: the command line of the sweep (its arguments and entry point).

``mjs_ism.cli`` adds ``--json`` and ``--force`` and calls :func:`run`; ``python -m benchmarks.sweep``
goes through ``mjs_ism.cli`` too (``benchmarks/sweep/__main__.py``). Exit status: 0 when every task
is done (or the run stopped at ``--max-tasks``), 1 when tasks failed, 2 for a bad config or
arguments and for a second driver on the same database, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import importlib.util
import signal
import sys
from pathlib import Path
from typing import Any

from benchmarks.sweep.backends import BACKENDS
from benchmarks.sweep.config import load_config
from benchmarks.sweep.grid import expand
from benchmarks.sweep.run import DB_NAME, run_sweep
from benchmarks.sweep.store import SweepLockedError
from mjs_env.jsonio import ResultExit

__all__ = ["DEFAULT_CONFIG", "QUICK_CONFIG", "add_arguments", "run"]

# Package data (pyproject), so that --quick works from an installed wheel too; the repository's
# configs/ is a link to this folder, for the paths the README and docs show.
CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
QUICK_CONFIG = CONFIG_DIR / "sweep-quick.yaml"
DEFAULT_CONFIG = CONFIG_DIR / "sweep-default.yaml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mjs-ism sweep`` (``--json`` and ``--force`` are added by the CLI)."""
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
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


def _resolve_config_path(args: argparse.Namespace) -> Path:
    if args.quick and args.config is not None:
        raise ValueError("give either CONFIG or --quick, not both")
    if args.quick:
        return QUICK_CONFIG
    if args.config is None:
        raise ValueError(f"expected a CONFIG.yaml (e.g. {DEFAULT_CONFIG}) or --quick")
    return Path(args.config)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Entry point of ``mjs-ism sweep``."""
    config_path = _resolve_config_path(args)
    config = load_config(config_path)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: expected an int >= 1, got {args.workers}")
    if args.max_tasks is not None and args.max_tasks < 1:
        raise ValueError(f"--max-tasks: expected an int >= 1, got {args.max_tasks}")
    if args.ray_address is not None and args.backend != "ray":
        raise ValueError("--ray-address: only with --backend ray")
    out = Path(args.out) if args.out else config.output
    if args.dry_run:
        tasks = expand(config)
        n_train = sum(t.kind == "train" for t in tasks)
        steps = sum(t.spec["timesteps"] for t in tasks if t.kind == "train")
        print(
            f"sweep {config.name!r}: {len(tasks)} tasks: {n_train} training runs ({steps} env steps in all), "
            f"{len(tasks) - n_train} evaluation batches of up to {config.batch_size} seeds; output {out}/"
        )
        for t in tasks:
            print(f"  {t.key}" + (f"  (after {', '.join(t.deps)})" if t.deps else ""))
        if any(a.params for a in config.agents) and importlib.util.find_spec("stable_baselines3") is None:
            print("note: stable_baselines3 is not installed: the agents' params were not checked")
        return {"tasks": [t.key for t in tasks], "out": str(out)}
    if args.report_only:
        from benchmarks.sweep.report import write_report

        db = out / DB_NAME
        if not db.is_file():
            raise FileNotFoundError(f"--report-only: no database {db}")
        files = write_report(db, config, out, _display_path(config_path))
        print(f"report: {', '.join(files.values())}")
        return {"out": str(out), "report": files}
    # SIGTERM (kill PID) stops the sweep like Ctrl-C: running tasks are requeued, finished ones kept.
    previous = signal.signal(signal.SIGTERM, _sigterm)
    try:
        result = run_sweep(
            config,
            out,
            args.backend,
            args.workers,
            args.ray_address,
            args.retry_failed,
            bool(getattr(args, "force", False)),
            args.max_tasks,
            quiet=args.quiet,
            config_path=_display_path(config_path),
        )
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    except SweepLockedError as exc:
        # Expected, not a bug: mjs_ism.cli prints a ValueError's message alone and exits 2.
        raise ValueError(str(exc)) from exc
    finally:
        signal.signal(signal.SIGTERM, previous)
    if result["status"].startswith("complete") and not args.quiet:
        from benchmarks.sweep.report import headline_text

        print(headline_text(out / DB_NAME, config))
    if result["failed"]:
        # A sweep with failed tasks is not a success: exit 1, after the CLI wrote the --json.
        n, total = len(result["failed"]), len(expand(config))
        print(
            f"mjs-ism sweep: {n} of {total} tasks failed (listed in {out / 'report.md'} when the rest is "
            "done; their errors are in the database); rerun with --retry-failed to redo them",
            file=sys.stderr,
        )
        raise ResultExit(1, result)  # mjs_ism.cli writes the result to --json, then exits 1
    return result


def _display_path(path: Path) -> str:
    """``path`` relative to the working directory when it lies below it (for the report's command)."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _sigterm(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")
