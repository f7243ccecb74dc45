"""``mjs-ism sweep``: training runs over seeds, paired evaluations, one report (``docs/sweep.md``).

Modules, in the order data flows through them:

* :mod:`~benchmarks.sweep.config`: the YAML schema and its validation (:func:`load_config`), with
  the field readers of :mod:`~benchmarks.sweep.fields`;
* :mod:`~benchmarks.sweep.grid`: the config expanded into tasks with stable keys (:func:`expand`);
* :mod:`~benchmarks.sweep.run`: the driver (:func:`run_sweep`): schedules tasks on a backend and
  stores each outcome;
* :mod:`~benchmarks.sweep.backends`: local worker processes, Ray, or in-process;
* :mod:`~benchmarks.sweep.worker` and :mod:`~benchmarks.sweep.training`: what a worker runs
  (evaluation through ``benchmarks.compare``, training through ``agents``);
* :mod:`~benchmarks.sweep.store`: the SQLite database (one writer, resumable);
* :mod:`~benchmarks.sweep.summary`: the report's numbers as one record (tables, aggregate scores
  with :mod:`benchmarks.aggregate`, curves); :mod:`~benchmarks.sweep.render` its text and figures;
  :mod:`~benchmarks.sweep.report_files` writes them;
* :mod:`~benchmarks.sweep.cli`: :class:`SweepRequest` and ``run`` for ``mjs_ism.commands.sweep``.
"""

from __future__ import annotations

from benchmarks.sweep.cli import DEFAULT_CONFIG, QUICK_CONFIG, SweepRequest, run
from benchmarks.sweep.config import SweepConfig, load_config, parse_config
from benchmarks.sweep.grid import TaskSpec, expand
from benchmarks.sweep.run import DB_NAME, run_sweep
from benchmarks.sweep.worker import execute_task

__all__ = [
    "DB_NAME",
    "DEFAULT_CONFIG",
    "QUICK_CONFIG",
    "SweepConfig",
    "SweepRequest",
    "TaskSpec",
    "execute_task",
    "expand",
    "load_config",
    "parse_config",
    "run",
    "run_sweep",
]
