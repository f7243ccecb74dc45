"""Where the tasks of a sweep run: worker processes on this machine, a Ray cluster, or in-process.

Every backend runs ``runner(task)`` for a task dict (``key``, ``kind``, ``spec``, ``payload``) and hands
back ``(key, ok, value)``: the runner's return value, or the error text. Workers never touch the
database: the driver writes every result (see :mod:`benchmarks.sweep_store`), so a Ray cluster has no
concurrent writer and needs no shared file system (training outputs come back as bytes).

* :class:`LocalBackend` (default): a ``ProcessPoolExecutor`` of ``workers`` spawned processes, one
  BLAS/torch thread each. A worker whose driver dies (killed with SIGKILL) notices that its parent
  changed and exits, so no orphan keeps training.
* :class:`RayBackend`: ``ray.remote`` tasks with ``num_cpus=1`` on an existing cluster
  (``address``) or on a local Ray started for the sweep (``num_cpus=workers``) and shut down after.
* :class:`SerialBackend`: runs each task in the driver process (debugging, tests).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

from mjs_env._checks import as_int, one_of

__all__ = ["BACKENDS", "Backend", "LocalBackend", "RayBackend", "SerialBackend", "make_backend"]

BACKENDS = ("local", "ray", "serial")
Runner = Callable[[dict[str, Any]], dict[str, Any]]
Outcome = tuple[str, bool, Any]


def _format_error(exc: BaseException) -> str:
    return "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)).strip()


def _watch_parent(parent_pid: int) -> None:
    # Linux re-parents an orphan: when the driver dies, getppid() changes and the worker leaves.
    while True:
        if os.getppid() != parent_pid:
            os._exit(3)
        time.sleep(0.5)


def _init_local_worker(parent_pid: int) -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _guarded(runner: Runner, task: dict[str, Any]) -> tuple[bool, Any]:
    """Run in the worker: exceptions become text, so that any error pickles."""
    try:
        return True, runner(task)
    except BaseException as exc:  # noqa: BLE001 - reported to the driver, which marks the task failed
        return False, _format_error(exc)


class Backend:
    """Interface: ``submit`` tasks up to ``capacity`` in flight, ``wait`` for finished ones."""

    name = "backend"
    capacity = 1

    def submit(self, task: dict[str, Any]) -> None:
        raise NotImplementedError

    def wait(self, timeout: float | None = None) -> list[Outcome]:
        """Outcomes of the tasks that finished (blocks until at least one, or ``timeout`` s)."""
        raise NotImplementedError

    def in_flight(self) -> list[str]:
        raise NotImplementedError

    def shutdown(self, cancel: bool = False) -> None:
        raise NotImplementedError

    def describe(self) -> str:
        return f"{self.name} ({self.capacity} workers)"


class SerialBackend(Backend):
    """Run every task in the driver process, one at a time."""

    name = "serial"

    def __init__(self, runner: Runner) -> None:
        self.runner = runner
        self.queue: list[dict[str, Any]] = []

    def submit(self, task: dict[str, Any]) -> None:
        self.queue.append(task)

    def wait(self, timeout: float | None = None) -> list[Outcome]:
        if not self.queue:
            return []
        task = self.queue.pop(0)
        ok, value = _guarded(self.runner, task)
        return [(task["key"], ok, value)]

    def in_flight(self) -> list[str]:
        return [t["key"] for t in self.queue]

    def shutdown(self, cancel: bool = False) -> None:
        self.queue.clear()


class LocalBackend(Backend):
    """Spawned worker processes on this machine."""

    name = "local"

    def __init__(self, runner: Runner, workers: int = 2) -> None:
        self.runner = runner
        self.capacity = as_int("workers", workers, low=1)
        self._futures: dict[cf.Future[tuple[bool, Any]], str] = {}
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        ctx = multiprocessing.get_context("spawn")  # no fork after torch/BLAS threads have started
        return cf.ProcessPoolExecutor(
            self.capacity, mp_context=ctx, initializer=_init_local_worker, initargs=(os.getpid(),)
        )

    def submit(self, task: dict[str, Any]) -> None:
        self._futures[self._pool.submit(_guarded, self.runner, task)] = task["key"]

    def wait(self, timeout: float | None = None) -> list[Outcome]:
        if not self._futures:
            return []
        done, _ = cf.wait(list(self._futures), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        out: list[Outcome] = []
        broken = False
        for fut in done:
            key = self._futures.pop(fut)
            try:
                ok, value = fut.result()
            except cf.process.BrokenProcessPool as exc:  # a worker died (killed, out of memory)
                ok, value, broken = False, f"worker process died: {exc!r}", True
            except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable result
                ok, value = False, _format_error(exc)
            out.append((key, ok, value))
        if broken:  # every task in the broken pool is lost; report them and start a fresh pool
            for fut, key in list(self._futures.items()):
                out.append((key, False, "worker pool broke while the task was queued or running"))
                del self._futures[fut]
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
        return out

    def in_flight(self) -> list[str]:
        return list(self._futures.values())

    def shutdown(self, cancel: bool = False) -> None:
        if cancel:
            processes = list(getattr(self._pool, "_processes", {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for p in processes:  # the pool has no public way to stop a running task
                if p.is_alive():
                    p.terminate()
            for p in processes:
                p.join(timeout=5)
        else:
            self._pool.shutdown(wait=True)
        self._futures.clear()


def _ray_call(runner: Runner, task: dict[str, Any]) -> tuple[bool, Any]:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    return _guarded(runner, task)


class RayBackend(Backend):
    """Ray tasks (``num_cpus=1`` each) on an existing cluster or on a local Ray started here.

    Parameters
    ----------
    runner : callable
        The task function (must be importable by the Ray workers: the project installed there).
    workers : int or None
        Tasks in flight (default: the cluster's CPU count). With no ``address`` it is also the
        ``num_cpus`` of the local Ray.
    address : str or None
        ``ray.init(address=...)`` of a running cluster (``"auto"``, ``"ray://host:10001"``); None starts
        a local Ray for the sweep.
    """

    name = "ray"

    def __init__(self, runner: Runner, workers: int | None = None, address: str | None = None) -> None:
        try:
            import ray
        except ImportError as exc:
            raise ValueError("backend: 'ray' needs Ray, not installed; pip install -e '.[ray]'") from exc
        if workers is not None:
            as_int("workers", workers, low=1)
        self.ray = ray
        self.runner = runner
        self._started = False
        if not ray.is_initialized():
            if address is None:
                ray.init(
                    num_cpus=workers or 2,
                    include_dashboard=False,
                    log_to_driver=False,
                    configure_logging=False,
                )
            else:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = workers or max(cpus, 1)
        self.address = address
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_ray_call)
        self._refs: dict[Any, str] = {}

    def submit(self, task: dict[str, Any]) -> None:
        self._refs[self._remote.remote(self.runner, task)] = task["key"]

    def wait(self, timeout: float | None = None) -> list[Outcome]:
        if not self._refs:
            return []
        ready, _ = self.ray.wait(list(self._refs), num_returns=1, timeout=timeout)
        out: list[Outcome] = []
        for ref in ready:
            key = self._refs.pop(ref)
            try:
                ok, value = self.ray.get(ref)
            except Exception as exc:  # noqa: BLE001 - a worker crash (RayTaskError, WorkerCrashedError)
                ok, value = False, _format_error(exc)
            out.append((key, ok, value))
        return out

    def in_flight(self) -> list[str]:
        return list(self._refs.values())

    def shutdown(self, cancel: bool = False) -> None:
        if cancel:
            for ref in list(self._refs):
                try:
                    self.ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001, S110 - already finished or gone
                    pass
        self._refs.clear()
        if self._started:
            self.ray.shutdown()

    def describe(self) -> str:
        where = self.address or "local Ray"
        return f"ray ({where}, {self.capacity} tasks in flight)"


def make_backend(
    name: str, runner: Runner, workers: int | None = None, address: str | None = None
) -> Backend:
    """The backend called ``name`` (``local``, ``ray``, ``serial``)."""
    one_of("backend", name, BACKENDS)
    if name == "local":
        return LocalBackend(runner, 2 if workers is None else workers)
    if name == "ray":
        return RayBackend(runner, workers, address)
    return SerialBackend(runner)
