"""The results store of a sweep: one SQLite file (stdlib ``sqlite3``, WAL journal), one writer.

Only the driver process writes (workers return their results to it), and a lock file next to the
database keeps a second driver out, so there is never a concurrent writer. Every finished task is
committed in its own transaction together with its results: killing the driver at any moment loses
at most the tasks that were running, which a rerun finds in status ``running`` (no live driver holds
the lock, so they are dead) and does again.

Tables::

    meta(key PRIMARY KEY, value)                       config, digest, created_at
    tasks(key PRIMARY KEY, kind, spec, deps, status, attempts, created_at, started_at, finished_at,
          wall_s, worker, error, result)               status: pending | running | done | failed
    results(task_key, policy, train_seed, scenario, eval_seed, metric, value)   one row per metric
                                                                                 per episode
    curves(task_key, policy, train_seed, timesteps, cost_mean, cost_std, n)     learning curves
    invocations(id, started_at, finished_at, backend, workers, host, pid, commit, status, n_done)
"""

from __future__ import annotations

import json
import math
import os
import socket
import sqlite3
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from benchmarks.output_lock import OutputLock
from benchmarks.sweep.grid import TaskSpec
from mjs_env.jsonio import from_jsonable, to_jsonable

__all__ = ["STATUSES", "DriverLock", "SweepLockedError", "SweepStore"]

STATUSES = ("pending", "running", "done", "failed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS tasks (
    key TEXT PRIMARY KEY,
    kind TEXT NOT NULL CHECK (kind IN ('train', 'eval')),
    spec TEXT NOT NULL,
    deps TEXT NOT NULL DEFAULT '[]',
    status TEXT NOT NULL DEFAULT 'pending' CHECK (status IN ('pending', 'running', 'done', 'failed')),
    attempts INTEGER NOT NULL DEFAULT 0,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    wall_s REAL,
    worker TEXT,
    error TEXT,
    result TEXT
);
CREATE TABLE IF NOT EXISTS results (
    task_key TEXT NOT NULL REFERENCES tasks(key),
    policy TEXT NOT NULL,
    train_seed INTEGER,
    scenario TEXT NOT NULL,
    eval_seed INTEGER NOT NULL,
    metric TEXT NOT NULL,
    value REAL,
    PRIMARY KEY (task_key, eval_seed, metric)
);
CREATE INDEX IF NOT EXISTS results_by_policy ON results (policy, scenario, metric);
CREATE TABLE IF NOT EXISTS curves (
    task_key TEXT NOT NULL REFERENCES tasks(key),
    policy TEXT NOT NULL,
    train_seed INTEGER NOT NULL,
    timesteps INTEGER NOT NULL,
    cost_mean REAL,
    cost_std REAL,
    n INTEGER,
    PRIMARY KEY (task_key, timesteps)
);
CREATE TABLE IF NOT EXISTS invocations (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    started_at REAL NOT NULL,
    finished_at REAL,
    backend TEXT,
    workers INTEGER,
    host TEXT,
    pid INTEGER,
    git_commit TEXT,
    status TEXT,
    n_done INTEGER DEFAULT 0
);
"""


class SweepLockedError(RuntimeError):
    """Another live driver holds the sweep's database.

    Attributes
    ----------
    path : Path
        The database.
    holder : str
        What the lock file says of the holder (``pid N on HOST``), or ``"unknown"``.
    """

    def __init__(self, path: str | Path, holder: str) -> None:
        self.path = Path(path)
        self.holder = holder
        super().__init__(
            f"{self.path}: another sweep driver is running on this database ({holder}); "
            "wait for it or stop it first"
        )


class DriverLock(OutputLock):
    """The exclusive driver lock of a sweep database: ``<db>.lock``, held with ``fcntl.flock``
    (:class:`benchmarks.output_lock.OutputLock` on that file, with the sweep's own error).

    The kernel drops the lock when its holder dies, so a killed driver never leaves a stale lock.
    Taken before anything in the output folder is touched (``--restart`` deletes only under it).

    Raises
    ------
    SweepLockedError
        Another process (or another open of the file in this one) holds it.
    """

    def __init__(self, db: str | Path) -> None:
        self.db = Path(db)
        super().__init__(self.db.parent, "sweep database", path=self.db.with_name(self.db.name + ".lock"))

    def busy(self, holder: str) -> Exception:
        return SweepLockedError(self.db, holder)


def _real(value: Any) -> float | None:
    """A metric value as SQLite REAL; NaN is stored as NULL (SQLite has no NaN)."""
    if value is None:
        return None
    v = float(value)
    return None if math.isnan(v) else v


class SweepStore:
    """The database of one sweep.

    Parameters
    ----------
    path : str or Path
        The SQLite file (created with its folder if missing).
    lock : bool or DriverLock
        True: take the exclusive driver lock (``<path>.lock``, :class:`DriverLock`); a lock already
        taken is passed as is (the store releases it on :meth:`close`). A reader (the report, a
        test) passes False.

    Raises
    ------
    SweepLockedError
        ``lock=True`` and another process holds the lock.
    """

    def __init__(self, path: str | Path, lock: bool | DriverLock = True) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock: DriverLock | None = DriverLock(self.path) if lock is True else (lock or None)
        self.conn = sqlite3.connect(str(self.path), timeout=30.0, isolation_level=None)
        self.conn.row_factory = sqlite3.Row
        self.conn.execute("PRAGMA journal_mode=WAL")
        self.conn.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: durable across a process kill
        self.conn.execute("PRAGMA foreign_keys=ON")
        self.conn.executescript(_SCHEMA)

    # -------------------------------------------------------------------------------- basics
    def close(self) -> None:
        self.conn.close()
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE`` ... ``COMMIT`` (rolled back on an exception)."""
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield self.conn
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        self.conn.execute("COMMIT")

    def get_meta(self, key: str) -> Any:
        row = self.conn.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else from_jsonable(json.loads(row["value"]))

    def set_meta(self, key: str, value: Any) -> None:
        with self.transaction() as c:
            text = json.dumps(to_jsonable(value))
            c.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, text))

    # -------------------------------------------------------------------------------- tasks
    def add_tasks(self, tasks: Sequence[TaskSpec]) -> int:
        """Insert the tasks that are new; check that known keys still have the same spec.

        Returns
        -------
        int
            How many were new.

        Raises
        ------
        ValueError
            A key exists with a different spec (the config changed under an existing sweep).
        """
        now = time.time()
        new = 0
        with self.transaction() as c:
            for t in tasks:
                row = c.execute("SELECT spec FROM tasks WHERE key = ?", (t.key,)).fetchone()
                if row is None:
                    c.execute(
                        "INSERT INTO tasks (key, kind, spec, deps, created_at) VALUES (?, ?, ?, ?, ?)",
                        (t.key, t.kind, t.spec_json(), json.dumps(list(t.deps)), now),
                    )
                    new += 1
                elif row["spec"] != t.spec_json():
                    raise ValueError(
                        f"{self.path}: task {t.key!r} exists with a different spec (the config changed: "
                        f"stored {row['spec']}, now {t.spec_json()}); use a new output folder or pass "
                        "--restart (run_sweep(restart=True)) to start this sweep over"
                    )
        return new

    def recover_interrupted(self) -> list[str]:
        """Tasks left ``running`` by a driver that died: back to ``pending``. Returns their keys.

        Only valid while holding the lock (no live driver can have them running).
        """
        if self._lock is None:
            raise RuntimeError("recover_interrupted needs the driver lock (SweepStore(path, lock=True))")
        with self.transaction() as c:
            keys = [r["key"] for r in c.execute("SELECT key FROM tasks WHERE status = 'running'")]
            c.execute("UPDATE tasks SET status = 'pending', worker = NULL WHERE status = 'running'")
        return keys

    def retry_failed(self) -> list[str]:
        with self.transaction() as c:
            keys = [r["key"] for r in c.execute("SELECT key FROM tasks WHERE status = 'failed'")]
            c.execute("UPDATE tasks SET status = 'pending', error = NULL WHERE status = 'failed'")
        return keys

    def task_rows(self, status: str | None = None, keys: Iterable[str] | None = None) -> list[dict[str, Any]]:
        """Tasks as dicts (``spec``, ``deps`` and ``result`` decoded), in key order."""
        q, args = "SELECT * FROM tasks", []
        if status is not None:
            if status not in STATUSES:
                raise ValueError(f"status: expected one of {STATUSES}, got {status!r}")
            q += " WHERE status = ?"
            args.append(status)
        rows = [self._decode(r) for r in self.conn.execute(q + " ORDER BY key", args)]
        if keys is not None:
            wanted = set(keys)
            rows = [r for r in rows if r["key"] in wanted]
        return rows

    @staticmethod
    def _decode(row: sqlite3.Row) -> dict[str, Any]:
        d = dict(row)
        d["spec"] = json.loads(d["spec"])
        d["deps"] = json.loads(d["deps"])
        d["result"] = None if d["result"] is None else from_jsonable(json.loads(d["result"]))
        return d

    def run_dirs(self) -> list[str]:
        """The folders under ``runs/`` that belong to this sweep: one per training task it holds (done
        or not, of this config or an earlier one), the only ones ``--restart`` deletes."""
        names = {json.loads(r["spec"]).get("run_dir") for r in
                 self.conn.execute("SELECT spec FROM tasks WHERE kind = 'train'")}
        return sorted(n for n in names if isinstance(n, str) and n)

    def counts(self) -> dict[str, int]:
        out = dict.fromkeys(STATUSES, 0)
        for r in self.conn.execute("SELECT status, COUNT(*) AS n FROM tasks GROUP BY status"):
            out[r["status"]] = int(r["n"])
        return out

    def mark_running(self, key: str, worker: str) -> None:
        with self.transaction() as c:
            c.execute(
                "UPDATE tasks SET status = 'running', attempts = attempts + 1, started_at = ?, "
                "worker = ?, error = NULL WHERE key = ?",
                (time.time(), worker, key),
            )

    def mark_failed(self, key: str, error: str) -> None:
        with self.transaction() as c:
            c.execute(
                "UPDATE tasks SET status = 'failed', finished_at = ?, error = ? WHERE key = ?",
                (time.time(), error, key),
            )

    def complete(
        self,
        key: str,
        result: dict[str, Any],
        wall_s: float,
        rows: Sequence[tuple[Any, ...]] = (),
        curve: Sequence[tuple[Any, ...]] = (),
    ) -> None:
        """Mark ``key`` done and store its results, in one transaction (all or nothing).

        ``rows``: ``(policy, train_seed, scenario, eval_seed, metric, value)``;
        ``curve``: ``(policy, train_seed, timesteps, cost_mean, cost_std, n)``.
        """
        with self.transaction() as c:
            c.execute("DELETE FROM results WHERE task_key = ?", (key,))
            c.execute("DELETE FROM curves WHERE task_key = ?", (key,))
            c.executemany(
                "INSERT INTO results VALUES (?, ?, ?, ?, ?, ?, ?)",
                [(key, p, ts, sc, int(es), m, _real(v)) for p, ts, sc, es, m, v in rows],
            )
            c.executemany(
                "INSERT INTO curves VALUES (?, ?, ?, ?, ?, ?, ?)",
                [(key, p, int(ts), int(t), _real(m), _real(s), int(n)) for p, ts, t, m, s, n in curve],
            )
            c.execute(
                "UPDATE tasks SET status = 'done', finished_at = ?, wall_s = ?, result = ?, error = NULL "
                "WHERE key = ?",
                (time.time(), float(wall_s), json.dumps(to_jsonable(result), default=str), key),
            )

    # -------------------------------------------------------------------------------- reads
    def results(self, keys: Iterable[str] | None = None) -> list[dict[str, Any]]:
        """Result rows (NULL values come back as NaN)."""
        rows = []
        wanted = None if keys is None else set(keys)
        for r in self.conn.execute("SELECT * FROM results ORDER BY task_key, eval_seed, metric"):
            if wanted is not None and r["task_key"] not in wanted:
                continue
            d = dict(r)
            d["value"] = math.nan if d["value"] is None else float(d["value"])
            rows.append(d)
        return rows

    def curves(self, keys: Iterable[str] | None = None) -> list[dict[str, Any]]:
        wanted = None if keys is None else set(keys)
        return [
            dict(r)
            for r in self.conn.execute("SELECT * FROM curves ORDER BY policy, train_seed, timesteps")
            if wanted is None or r["task_key"] in wanted
        ]

    # -------------------------------------------------------------------------------- invocations
    def start_invocation(self, backend: str, workers: int, commit: str | None) -> int:
        with self.transaction() as c:
            cur = c.execute(
                "INSERT INTO invocations (started_at, backend, workers, host, pid, git_commit, status) "
                "VALUES (?, ?, ?, ?, ?, ?, 'running')",
                (time.time(), backend, workers, socket.gethostname(), os.getpid(), commit),
            )
            return int(cur.lastrowid or 0)

    def finish_invocation(self, inv_id: int, status: str, n_done: int) -> None:
        with self.transaction() as c:
            c.execute(
                "UPDATE invocations SET finished_at = ?, status = ?, n_done = ? WHERE id = ?",
                (time.time(), status, n_done, inv_id),
            )

    def invocations(self) -> list[dict[str, Any]]:
        return [dict(r) for r in self.conn.execute("SELECT * FROM invocations ORDER BY id")]
