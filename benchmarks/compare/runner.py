"""``compare()``: every policy on every scenario and seed, in worker processes, then aggregated.

Episodes run in lockstep batches of ``batch_size`` seeds (one ``predict`` call for the whole batch,
as SB3's ``evaluate_policy`` does with a VecEnv), and the batches are spread over ``workers``
processes. The batches are fixed by the seed list alone and each one starts from a fresh copy of the
policy, so the results are identical for any number of workers.

A SIGTERM (or Ctrl-C) while workers run cancels the pending batches and terminates the workers
before the process exits, so no worker is left behind.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from benchmarks.compare.aggregation import add_cost_ratios, aggregate
from benchmarks.compare.gap import gap_policies, split_gaps
from benchmarks.compare.records import Comparison
from benchmarks.compare.tasks import (
    ENV_BACKENDS,
    Task,
    TaskResult,
    init_worker,
    prototype,
    run_task,
    scenario_of,
)
from benchmarks.metrics import MetricOptions
from benchmarks.policies import PolicySpec
from benchmarks.scenarios import Scenario
from mjs_env.progress import ProgressLines, is_terminal

__all__ = ["Terminated", "compare", "progress_bar", "run_tasks"]


class Terminated(SystemExit):
    """Raised in the main thread on SIGTERM: a ``SystemExit`` with code ``128 + signum``.

    Attributes
    ----------
    signum : int
        The signal received.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(128 + signum)
        self.signum = signum


@contextmanager
def _sigterm_raises() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` in the main thread while the block runs.

    Only where SIGTERM has its default action (it would kill this process and orphan the workers);
    a handler the caller installed is left alone.
    """
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL):
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise Terminated(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run_pool(tasks: list[Task], workers: int, bar: Any, prebuild: bool = True) -> list[TaskResult]:
    if prebuild and sys.platform == "linux" and "torch" not in sys.modules:
        # Build the model-based policies once here: forked workers inherit them (agents load in
        # the workers, so torch stays out of this process).
        for task in tasks:
            if task.policy.kind != "agent":
                prototype(task.policy, scenario_of(task))
    # fork is cheap (no re-import); but never fork a process whose torch threads have started.
    method = "fork" if sys.platform == "linux" and "torch" not in sys.modules else "spawn"
    ctx = multiprocessing.get_context(method)
    before = set(multiprocessing.active_children())
    done: list[TaskResult] = []
    clean = False
    with _sigterm_raises():
        pool = cf.ProcessPoolExecutor(min(workers, len(tasks)), mp_context=ctx, initializer=init_worker)
        try:
            futures = [pool.submit(run_task, t) for t in tasks]
            for fut in cf.as_completed(futures):
                done.append(fut.result())
                bar.update(1)
            clean = True
        finally:
            _close(pool, clean, before)
    return done


def _close(pool: cf.ProcessPoolExecutor, clean: bool, before: set[Any]) -> None:
    """Shut the pool down; unless it finished cleanly, terminate its workers (no waiting for them).

    The workers are this process's children that were not there before the pool started
    (``multiprocessing.active_children``: no private attribute of the executor).
    """
    if clean:
        pool.shutdown(wait=True)
        return
    # SIGTERM, Ctrl-C or a failed task: no waiting for the running batches.
    pool.shutdown(wait=False, cancel_futures=True)
    ours = [p for p in multiprocessing.active_children() if p not in before]
    for p in ours:
        p.terminate()
    for p in ours:
        p.join(timeout=5)
        if p.is_alive():
            p.kill()


def compare(
    policies: Sequence[PolicySpec],
    scenarios: Sequence[Scenario],
    seeds: Sequence[int],
    reference: str,
    options: MetricOptions | None = None,
    max_steps: int | None = None,
    workers: int = 2,
    batch_size: int = 10,
    keep_traces: Iterable[int] = (),
    progress: bool = True,
    env: str = "single",
    also_vs: Sequence[str] = (),
    gap: bool = False,
) -> Comparison:
    """Run every policy on every scenario and seed, and aggregate against ``reference`` (a label).

    ``scenarios`` are used as given (a :class:`~benchmarks.scenarios.Scenario` built in Python or
    loaded from a file runs as it is; scenario names must be distinct). ``env`` selects how episodes
    run: ``"single"`` (one ``gym.make`` env per episode), ``"vector"`` or ``"vector-bitwise"`` (one
    :class:`mjs_env.vector.MJSISMVectorEnv` per batch; the bitwise mode gives results identical to
    ``"single"``, the default batched mode equal to rounding). ``also_vs``: labels of policies to
    report paired cost ratios against as well (:func:`add_cost_ratios`). ``gap``: also run each
    scenario's causal yardstick and ``hindsight`` where they are not among ``policies`` (added last),
    and split every row's distance to hindsight into its design gap and the scenario's information
    gap (:mod:`benchmarks.compare.gap`; ``Comparison.gap_split``).

    Raises
    ------
    ValueError
        Bad sizes, negative or repeated seeds, repeated scenario names, a reference that is not
        among the policies, or (with ``gap``) a yardstick or ``hindsight`` that cannot be added.
    """
    options = options or MetricOptions()
    if workers < 1:
        raise ValueError(f"workers: expected an int >= 1, got {workers}")
    if batch_size < 1:
        raise ValueError(f"batch_size: expected an int >= 1, got {batch_size}")
    if env not in ENV_BACKENDS:
        raise ValueError(f"env: expected one of {ENV_BACKENDS}, got {env!r}")
    if not seeds:
        raise ValueError("seeds: expected at least one seed")
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise ValueError(f"scenarios: expected distinct names, got {names}")
    yardsticks: dict[str, str] = {}
    hindsight = ""
    if gap:
        policies, yardsticks, hindsight = gap_policies(policies, scenarios)
    labels = [p.label for p in policies]
    if len(set(labels)) != len(labels):
        raise ValueError(f"policies: expected distinct labels, got {labels} (name them with LABEL=SPEC)")
    if reference not in labels:
        raise ValueError(f"reference {reference!r}: expected one of the policies {labels}")
    for other in also_vs:
        if other not in labels:
            raise ValueError(f"also_vs {other!r}: expected one of the compared policies {labels}")
    seeds = [int(s) for s in seeds]
    if min(seeds) < 0:
        raise ValueError(f"seeds: expected ints >= 0 (episode seeds), got {min(seeds)}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds: expected distinct seeds, got {len(seeds) - len(set(seeds))} repeated")
    keep = tuple(int(s) for s in keep_traces)
    chunks = [tuple(seeds[i : i + batch_size]) for i in range(0, len(seeds), batch_size)]
    tasks = [Task(p, s, c, max_steps, options, tuple(x for x in keep if x in c), env)
             for s in scenarios for p in policies for c in chunks]
    t0 = time.perf_counter()
    done = run_tasks(tasks, workers, progress)
    elapsed = time.perf_counter() - t0
    results, episodes, traces = aggregate(done, policies, scenarios, seeds, reference, options)
    for other in also_vs:
        add_cost_ratios(results, episodes, other)
    splits = split_gaps(results, episodes, yardsticks, hindsight) if gap else None
    return Comparison(list(policies), reference, list(scenarios), seeds, options, results, episodes,
                      traces, elapsed, [], list(also_vs), splits)


def run_tasks(tasks: Sequence[Task], workers: int = 2, progress: bool = True,
              desc: str = "episode batches", prebuild: bool = True) -> list[TaskResult]:
    """Run ``tasks`` in ``workers`` processes (in this process for one worker or one task).

    The results come in completion order (each :class:`TaskResult` names its policy, scenario and
    seeds); they do not depend on ``workers``. ``progress``: a tqdm bar on stderr, one tick per task.
    ``prebuild``: build the model-based policies in this process before forking the workers (they
    inherit them); pass False where most scenarios are used by one task only (a plant per seed), so
    the designs are made in parallel in the workers instead.
    """
    if workers < 1:
        raise ValueError(f"workers: expected an int >= 1, got {workers}")
    tasks = list(tasks)
    done: list[TaskResult] = []
    bar = progress_bar(len(tasks), progress, desc)
    try:
        if workers == 1 or len(tasks) <= 1:
            for task in tasks:
                done.append(run_task(task))
                bar.update(1)
        else:
            done = _run_pool(tasks, workers, bar, prebuild)
    finally:
        bar.close()
    return done


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(total: int, enabled: bool, desc: str = "episode batches") -> Any:
    """A tqdm bar on a terminal; plain lines (every 10 % or 30 s) into a file or a pipe."""
    if not enabled or total < 1:
        return _NoBar()
    if not is_terminal(sys.stderr):
        return ProgressLines(total, desc, "batches", every_fraction=0.1, every_s=30.0)
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="batch", file=sys.stderr, leave=False)
