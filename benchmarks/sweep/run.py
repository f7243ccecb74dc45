"""The driver of a sweep: schedule the tasks, store each outcome, write the report.

The config (:mod:`benchmarks.sweep.config`) expands into tasks (:mod:`benchmarks.sweep.grid`): one
training run per (agent, training seed), then one evaluation batch per (policy, training seed,
scenario, batch of evaluation seeds).
Evaluations of an agent wait for its training run; baselines are evaluated while agents train. The
driver (this process) keeps the only connection that writes the SQLite database
(:mod:`benchmarks.sweep.store`) and commits each task as it finishes, so a killed sweep loses only
its running tasks, and rerunning the same command skips what is done and redoes what was interrupted.
Tasks run on worker processes (``--backend local``, default) or on Ray (``--backend ray``,
:mod:`benchmarks.sweep.backends`). At the end the report (:mod:`benchmarks.sweep.report_files`) is written
next to the database.

Output folder (``output`` in the config, or ``--out``)::

    sweep.db (+ -wal, -shm, .lock)   tasks, per-episode results, learning curves, invocations
    runs/<label>-seed<s>/            trained models: model.zip (+ model_vecnormalize.pkl, the final
                                     model, never the best on evaluation seeds), eval/evaluations.npz,
                                     run.json
    report.md, report.json, learning_curves.png, generalization.png

See ``docs/sweep.md``.
"""

from __future__ import annotations

import shutil
import sqlite3
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.sweep.backends import Backend, make_backend
from benchmarks.sweep.config import SweepConfig
from benchmarks.sweep.grid import TaskSpec, config_digest, expand
from benchmarks.sweep.store import DriverLock, SweepStore
from benchmarks.sweep.training import MODEL_FILES
from benchmarks.sweep.worker import execute_task
from mjs_env.outputs import OutputWriteError
from mjs_env.provenance import source_commit

__all__ = ["DB_NAME", "SWEEP_FILES", "run_sweep"]

DB_NAME = "sweep.db"


# ------------------------------------------------------------------------------------ driver side
def _write_run_files(out: Path, run_dir: str, files: dict[str, bytes]) -> Path:
    """Write a training run's files under ``out/runs/run_dir`` atomically (temp folder, then rename)."""
    final = out / "runs" / run_dir
    tmp = out / "runs" / f".{run_dir}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    for rel, data in files.items():
        p = tmp / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    if final.exists():  # left by an interrupted driver before its task was marked done: ours to replace
        shutil.rmtree(final)
    tmp.rename(final)
    return final


def _payload(out: Path, task: dict[str, Any]) -> dict[str, Any]:
    if task["kind"] == "eval" and task["spec"]["policy_kind"] == "agent":
        folder = out / "runs" / task["spec"]["target"]
        return {
            "files": {rel: (folder / rel).read_bytes() for rel in MODEL_FILES if (folder / rel).is_file()}
        }
    return {}


def _store_outcome(
    store: SweepStore, out: Path, task: dict[str, Any], value: dict[str, Any], wall: float
) -> None:
    spec = task["spec"]
    if task["kind"] == "train":
        folder = _write_run_files(out, spec["run_dir"], value.get("files") or {})
        curve = [(spec["label"], spec["seed"], t, m, s, n) for t, m, s, n in value.get("curve", [])]
        result = {
            "summary": value.get("summary"),
            "run_dir": str(folder.relative_to(out)),
            "host": value.get("host"),
            "files": sorted(value.get("files") or {}),
        }
        store.complete(task["key"], result, wall, curve=curve)
        return
    rows = []
    if value["status"] == "ok":
        for seed, metrics in zip(value["seeds"], value["metrics"], strict=True):
            for name, v in metrics.items():
                scenario = spec.get("results_scenario", spec["scenario"])
                rows.append((spec["label"], spec["train_seed"], scenario, seed, name, v))
    result = {
        k: value[k] for k in ("status", "reason", "seeds", "reasons", "rollout_s", "host") if k in value
    }
    store.complete(task["key"], result, wall, rows=rows)


def _git_commit() -> str | None:
    commit = source_commit()
    return None if commit is None else commit.label


# What a sweep writes at the top of its folder (besides runs/ and the lock file, which stays).
SWEEP_FILES = (
    DB_NAME,
    DB_NAME + "-wal",
    DB_NAME + "-shm",
    "report.md",
    "report.json",
    "learning_curves.png",
    "generalization.png",
)


def _recorded_run_dirs(db: Path) -> list[str] | None:
    """The run folders the store at ``db`` records (None if it cannot be read)."""
    try:
        with SweepStore(db, lock=False) as store:
            return store.run_dirs()
    except sqlite3.DatabaseError:
        return None


def _prepare_output(out: Path, restart: bool) -> tuple[Path, DriverLock, list[str]]:
    """Check the output folder, take the driver lock, and with ``restart`` delete what the sweep made.

    Returns
    -------
    db : Path
        The database.
    lock : DriverLock
        The driver lock, held (taken before anything is deleted: ``restart`` never pulls the database
        from under a running driver).
    kept : list of str
        With ``restart``: the entries of ``runs/`` that the store does not record (not created by this
        sweep), left in place. Empty otherwise.
    """
    db = out / DB_NAME
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"out: {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not db.exists():
        raise FileExistsError(
            f"out: {out} is not empty and holds no {DB_NAME}: not a sweep folder; "
            "choose another output folder"
        )
    lock = DriverLock(db)  # creates the folder
    kept: list[str] = []
    if restart and db.exists():
        try:
            # Only a sweep folder (it holds sweep.db) is wiped, and only what the sweep wrote in it: its
            # own files, and the run folders (and their unfinished .partial copies) its store records.
            recorded = _recorded_run_dirs(db)
            for name in SWEEP_FILES:
                (out / name).unlink(missing_ok=True)
            runs = out / "runs"
            for name in recorded or []:
                for path in (runs / name, runs / f".{name}.partial"):
                    if path.is_dir() and not path.is_symlink():
                        shutil.rmtree(path)
                    elif path.exists() or path.is_symlink():
                        path.unlink()
            if runs.is_dir():
                kept = sorted(p.name for p in runs.iterdir())
                if not kept:
                    runs.rmdir()
        except BaseException:
            lock.release()
            raise
    return db, lock, kept


def _print(msg: str, quiet: bool) -> None:
    if not quiet:
        print(msg, flush=True)


def run_sweep(
    config: SweepConfig,
    out: Path | None = None,
    backend: str = "local",
    workers: int | None = 2,
    address: str | None = None,
    retry_failed: bool = False,
    restart: bool = False,
    max_tasks: int | None = None,
    report: bool = True,
    quiet: bool = False,
    runner: Callable[[dict[str, Any]], dict[str, Any]] = execute_task,
    config_path: str | None = None,
) -> dict[str, Any]:
    """Run (or resume) the sweep of ``config``; write the report; return a summary.

    Parameters
    ----------
    config : SweepConfig
        The validated config.
    out : Path, optional
        Output folder (default ``config.output``).
    backend, workers, address : str, int, str
        See :func:`benchmarks.sweep.backends.make_backend`.
    retry_failed : bool
        Also redo the tasks that failed in an earlier run (and those blocked by them).
    restart : bool
        Start over (``mjs-ism sweep --restart``): delete the sweep's database, report and the run
        folders its database records first (entries of ``runs/`` it did not create are kept and
        listed in ``kept``).
    max_tasks : int, optional
        Stop after this many tasks finished in this invocation (the rest stays pending).
    report : bool
        Write the report when every task is done.
    runner : callable
        Task function run by the workers (importable; tests substitute their own).
    config_path : str, optional
        The config file, for the report's command line.

    Returns
    -------
    dict
        ``out, db, status, counts, done_now, failed_now, failed (keys of this config's failed tasks,
        this run or earlier), recovered, kept, wall_s, report`` (file paths).

    Raises
    ------
    SweepLockedError
        Another driver runs on the same database (nothing was touched).
    """
    out = Path(config.output if out is None else out)
    tasks: list[TaskSpec] = expand(config)
    wanted = {t.key for t in tasks}
    db, lock, kept = _prepare_output(out, restart)
    if kept:
        # a warning, on stderr, so said even with --quiet: the user may expect an empty runs/ folder
        entries = f"{len(kept)} entr{'y' if len(kept) == 1 else 'ies'}"
        print(f"restart: kept {entries} of {out / 'runs'}/ that this sweep did not create: "
              f"{', '.join(kept)}", file=sys.stderr, flush=True)
    t_start = time.time()
    try:
        store = SweepStore(db, lock=lock)
    except BaseException:
        lock.release()
        raise
    bk: Backend | None = None
    inv = 0
    status = "failed"
    done_now: list[str] = []
    failed_now: list[str] = []
    recovered: list[str] = []
    try:
        new = store.add_tasks(tasks)
        if store.get_meta("created_at") is None:
            store.set_meta("created_at", t_start)
        store.set_meta("config", config.raw)
        store.set_meta("config_digest", config_digest(config))
        store.set_meta("config_name", config.name)
        recovered = store.recover_interrupted()
        if retry_failed:
            store.retry_failed()
        rows = {r["key"]: r for r in store.task_rows() if r["key"] in wanted}
        n_done0 = sum(r["status"] == "done" for r in rows.values())
        _print(
            f"sweep {config.name!r}: {len(tasks)} tasks ({new} new, {n_done0} already done"
            + (f", {len(recovered)} interrupted and redone" if recovered else "")
            + f") in {out}/",
            quiet,
        )
        if n_done0 < len(tasks):
            bk = make_backend(backend, runner, workers, address)
            inv = store.start_invocation(backend, bk.capacity, _git_commit())
            _print(f"backend: {bk.describe()}", quiet)
            status = _schedule(store, bk, out, rows, len(tasks), max_tasks, done_now, failed_now, quiet)
        else:
            status = "complete"
    except KeyboardInterrupt:
        status = "interrupted"
        if bk is not None:
            running = bk.in_flight()
            bk.shutdown(cancel=True)
            bk = None
            with store.transaction() as c:  # nothing of theirs was stored: they start over next time
                c.executemany(
                    "UPDATE tasks SET status = 'pending' WHERE key = ? AND status = 'running'",
                    [(k,) for k in running],
                )
        _print("interrupted: finished tasks are saved; rerun the same command to resume", quiet)
    finally:
        if bk is not None:
            bk.shutdown(cancel=status != "complete")
        if inv:
            store.finish_invocation(inv, status, len(done_now))
        counts = {k: v for k, v in store.counts().items()}
        failed = [r["key"] for r in store.task_rows(status="failed") if r["key"] in wanted]
        store.close()
    files: dict[str, str] = {}
    if report and status.startswith("complete"):
        from benchmarks.sweep.report_files import write_report

        try:
            files = write_report(db, config, out, config_path)
        except OutputWriteError as exc:  # every result is in the database: --report-only writes it later
            exc.result = {"out": str(out), "db": str(db), "status": status, "counts": counts,
                          "done_now": done_now, "failed_now": failed_now, "failed": failed, "report": {}}
            exc.hint = f"the results are in {db}; rerun with --report-only once there is room"
            raise
        _print(f"report: {', '.join(files.values())}", quiet)
    wall = time.time() - t_start
    _print(
        f"{status}: {len(done_now)} tasks done, {len(failed_now)} failed in this run ({wall:.1f} s); "
        f"database {db}",
        quiet,
    )
    if status == "interrupted":
        raise KeyboardInterrupt
    return {
        "out": str(out),
        "db": str(db),
        "status": status,
        "counts": counts,
        "done_now": done_now,
        "failed_now": failed_now,
        "failed": failed,
        "recovered": recovered,
        "kept": kept,
        "wall_s": wall,
        "report": files,
    }


def _schedule(
    store: SweepStore,
    bk: Backend,
    out: Path,
    rows: dict[str, dict[str, Any]],
    total: int,
    max_tasks: int | None,
    done_now: list[str],
    failed_now: list[str],
    quiet: bool,
) -> str:
    """Submit ready tasks (dependencies done) as capacity frees up; store each outcome as it arrives."""
    status = {k: r["status"] for k, r in rows.items()}
    started: dict[str, float] = {}
    submitted: dict[str, dict[str, Any]] = {}
    # Training first (long, and evaluations wait for it), then evaluations in key order.
    order = sorted(rows, key=lambda k: (rows[k]["kind"] != "train", k))
    finished = 0
    n_done = sum(s == "done" for s in status.values())

    def block_dependents() -> None:
        changed = True
        while changed:
            changed = False
            for k in order:
                if status[k] != "pending":
                    continue
                bad = [d for d in rows[k]["deps"] if status.get(d) == "failed"]
                if bad:
                    store.mark_failed(k, f"dependency {bad[0]} failed")
                    status[k] = "failed"
                    failed_now.append(k)
                    changed = True

    block_dependents()
    while True:
        limit_hit = max_tasks is not None and finished + len(submitted) >= max_tasks
        if not limit_hit:
            for k in order:
                if len(submitted) >= bk.capacity or (
                    max_tasks is not None and finished + len(submitted) >= max_tasks
                ):
                    break
                if status[k] != "pending" or any(status.get(d) != "done" for d in rows[k]["deps"]):
                    continue
                task = {"key": k, "kind": rows[k]["kind"], "spec": rows[k]["spec"]}
                store.mark_running(k, bk.name)
                status[k] = "running"
                submitted[k] = task
                started[k] = time.time()
                bk.submit({**task, "payload": _payload(out, task)})
        if not submitted:
            break
        for key, ok, value in bk.wait(timeout=None):
            task = submitted.pop(key)
            wall = time.time() - started.pop(key)
            finished += 1
            if ok:
                try:
                    _store_outcome(store, out, task, value, wall)
                    status[key] = "done"
                    done_now.append(key)
                except Exception as exc:  # noqa: BLE001 - a malformed result fails the task, not the sweep
                    store.mark_failed(key, f"storing the result failed: {exc!r}")
                    status[key] = "failed"
                    failed_now.append(key)
            else:
                store.mark_failed(key, str(value))
                status[key] = "failed"
                failed_now.append(key)
            n_done += status[key] == "done"
            tail = "" if ok else f" FAILED: {str(value).strip().splitlines()[-1][:200]}"
            _print(f"[{n_done}/{total}] {key} {wall:.1f} s{tail}", quiet)
            block_dependents()
    pending = sum(s == "pending" for s in status.values())
    failed = sum(s == "failed" for s in status.values())
    if pending:
        return "partial"
    return "complete" if not failed else "complete with failures"


