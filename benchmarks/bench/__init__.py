"""``mjs-ism bench``: MJS-Bench, a fixed, versioned suite of tasks with headroom for learning.

One job per module:

* :mod:`~benchmarks.bench.suite`: the versioned task lists (:data:`SUITES`);
* :mod:`~benchmarks.bench.stats`: normalized scores, probability of improvement, performance
  profiles, the per-policy aggregate (IQM and median from :mod:`benchmarks.aggregate`);
* :mod:`~benchmarks.bench.hindsight_cache`: the file cache of hindsight costs;
* :mod:`~benchmarks.bench.scoring`: :func:`run_suite`;
* :mod:`~benchmarks.bench.suite_report`: console tables and the performance-profile figure;
* :mod:`~benchmarks.bench.cli`: the subcommand's run (:class:`BenchRequest`, :func:`run`; its arguments
  are parsed in :mod:`mjs_ism.commands.bench`).

See ``docs/bench.md``.
"""

from __future__ import annotations

from benchmarks.bench.cli import BenchRequest, exit_code, run
from benchmarks.bench.scoring import BenchResult, PolicyRow, TaskScore, run_suite
from benchmarks.bench.suite import SUITE_NAME, SUITES, BenchTask, Suite, get_suite

__all__ = ["SUITES", "SUITE_NAME", "BenchRequest", "BenchResult", "BenchTask", "PolicyRow", "Suite",
           "TaskScore", "exit_code", "get_suite", "run", "run_suite"]
