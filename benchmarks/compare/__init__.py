"""``mjs-ism compare``: every policy against the ISM expert, on the same seeds, by control metrics.

Each policy runs the same episodes: one per evaluation seed and scenario, and the env guarantees that
a seed fixes the switching signal, the disturbances and the initial state whatever the actions. So
per-seed differences against the reference policy (the corrected ISM expert ``ism`` by default) are
paired, and their confidence intervals are far tighter than those of the per-policy means.

Evaluation seeds start at :data:`mjs_env.protocol.TEST_SEED0` (``1_000_000``) by default; agents
train on seeds below that, so they are never scored on an episode they trained on.

The package, one job per module:

* :mod:`~benchmarks.compare.traces`: episodes of one policy on a batch of seeds (single envs in
  lockstep, the batched env, or one at a time for the hindsight reference);
* :mod:`~benchmarks.compare.tasks`: picklable worker tasks and their per-process caches;
* :mod:`~benchmarks.compare.aggregation`: summaries over seeds and paired differences;
* :mod:`~benchmarks.compare.saturation`: time at the actuator limit after the transient, the flag;
* :mod:`~benchmarks.compare.gap`: the gap split (design gap x information gap, ``gap=True``);
* :mod:`~benchmarks.compare.records`: the typed results and their JSON layout;
* :mod:`~benchmarks.compare.runner`: :func:`compare` (the worker pool);
* :mod:`~benchmarks.compare.report`: tables, files and figures;
* :mod:`~benchmarks.compare.cli`: the subcommand's run (:class:`CompareRequest`, :func:`run`; its
  arguments are parsed in :mod:`mjs_ism.commands.compare`).

Run ``mjs-ism compare [POLICY ...]`` or ``python -m benchmarks.compare [POLICY ...]``; see
``docs/compare.md``.
"""

from __future__ import annotations

from benchmarks.compare.aggregation import PAIRED_METRICS, add_cost_ratios, aggregate
from benchmarks.compare.cli import DEFAULT_BASELINES, CompareRequest, exit_code, resolve_policies, run
from benchmarks.compare.records import Comparison, EpisodeRecord, GapRatios, GapSplit, PolicyResult, Stat
from benchmarks.compare.runner import compare, run_tasks
from benchmarks.compare.tasks import ENV_BACKENDS, Task, TaskResult, forget_policy, run_task
from benchmarks.compare.traces import (
    ObservationShapeError,
    PolicyError,
    rollout,
    rollout_each,
    rollout_vector,
)

__all__ = [
    "DEFAULT_BASELINES",
    "ENV_BACKENDS",
    "PAIRED_METRICS",
    "CompareRequest",
    "Comparison",
    "EpisodeRecord",
    "GapRatios",
    "GapSplit",
    "ObservationShapeError",
    "PolicyError",
    "PolicyResult",
    "Stat",
    "Task",
    "TaskResult",
    "add_cost_ratios",
    "aggregate",
    "compare",
    "exit_code",
    "forget_policy",
    "resolve_policies",
    "rollout",
    "rollout_each",
    "rollout_vector",
    "run",
    "run_task",
    "run_tasks",
]
