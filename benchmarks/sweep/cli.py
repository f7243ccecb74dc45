"""``mjs-ism sweep CONFIG.yaml``: the sweep's entry point (:class:`SweepRequest`, :func:`run`).

Its arguments are parsed in :mod:`mjs_ism.commands.sweep`, which calls :func:`run`; ``python -m
benchmarks.sweep`` goes through ``mjs_ism.cli`` too (``benchmarks/sweep/__main__.py``). Exit status:
0 when every task is done (or the run stopped at ``--max-tasks``), 1 when tasks failed, 2 for a bad
config or arguments and for a second driver on the same database, 130 when interrupted.
"""

from __future__ import annotations

import importlib.util
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.sweep.config import load_config
from benchmarks.sweep.grid import expand
from benchmarks.sweep.run import DB_NAME, run_sweep
from benchmarks.sweep.store import SweepLockedError
from mjs_env.jsonio import ResultExit

__all__ = ["DEFAULT_CONFIG", "QUICK_CONFIG", "SweepRequest", "run"]

# Package data (pyproject), so that --quick works from an installed wheel too; the repository's
# configs/ is a link to this folder, for the paths the README and docs show.
CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
QUICK_CONFIG = CONFIG_DIR / "sweep-quick.yaml"
DEFAULT_CONFIG = CONFIG_DIR / "sweep-default.yaml"


@dataclass
class SweepRequest:
    """One ``mjs-ism sweep`` call: the fields are its flags (``mjs-ism sweep --help``), same defaults."""

    config: str | None = None
    """The sweep YAML (or None with ``quick``)."""
    quick: bool = False
    out: str | None = None
    backend: str = "local"
    workers: int | None = None
    ray_address: str | None = None
    retry_failed: bool = False
    max_tasks: int | None = None
    report_only: bool = False
    dry_run: bool = False
    quiet: bool = False
    restart: bool = False
    force: bool = False
    """Overwrite an existing ``--json`` file (the CLI's; it never restarts the sweep: ``restart`` does)."""


def _resolve_config_path(args: SweepRequest) -> Path:
    if args.quick and args.config is not None:
        raise ValueError("give either CONFIG or --quick, not both")
    if args.quick:
        return QUICK_CONFIG
    if args.config is None:
        raise ValueError(f"expected a CONFIG.yaml (e.g. {DEFAULT_CONFIG}) or --quick")
    return Path(args.config)


def run(args: SweepRequest) -> dict[str, Any]:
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
        unchecked = importlib.util.find_spec("stable_baselines3") is None
        if unchecked and any(a.train["params"] for a in config.agents):
            print("note: stable_baselines3 is not installed: the agents' params were not checked")
        return {"tasks": [t.key for t in tasks], "out": str(out)}
    if args.report_only:
        from benchmarks.sweep.report_files import write_report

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
            args.restart,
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
        from benchmarks.sweep.report_files import headline_text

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
