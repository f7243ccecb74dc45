"""``mjs-ism sweep CONFIG.yaml``: training runs over seeds, paired evaluations, one report.

The config (:mod:`benchmarks.sweep_config`) expands into tasks: one training run per (agent, training
seed), then one evaluation batch per (policy, training seed, scenario, batch of evaluation seeds).
Evaluations of an agent wait for its training run; baselines are evaluated while agents train. The
driver (this process) keeps the only connection that writes the SQLite database
(:mod:`benchmarks.sweep_store`) and commits each task as it finishes, so a killed sweep loses only
its running tasks, and rerunning the same command skips what is done and redoes what was interrupted.
Tasks run on worker processes (``--backend local``, default) or on Ray (``--backend ray``,
:mod:`benchmarks.sweep_backends`). At the end the report (:mod:`benchmarks.sweep_report`) is written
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

import argparse
import contextlib
import shutil
import signal
import socket
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.sweep_backends import BACKENDS, Backend, make_backend
from benchmarks.sweep_config import SweepConfig, TaskSpec, config_digest, expand, load_config
from benchmarks.sweep_store import SweepStore

__all__ = ["DB_NAME", "QUICK_CONFIG", "add_arguments", "execute_task", "run", "run_sweep"]

DB_NAME = "sweep.db"
CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
QUICK_CONFIG = CONFIG_DIR / "sweep-quick.yaml"
DEFAULT_CONFIG = CONFIG_DIR / "sweep-default.yaml"
# Files of a training run that the sweep keeps (checkpoints and TensorBoard logs stay in the worker).
KEPT_FILES = ("model.zip", "model_vecnormalize.pkl", "eval/evaluations.npz", "run.json")
MODEL_FILES = ("model.zip", "model_vecnormalize.pkl")
NO_CHECKPOINTS = 10**12  # checkpoint frequency that never triggers (train() saves the final one anyway)


# ------------------------------------------------------------------------------------ worker side
def _learning_curve(npz_path: Path) -> list[tuple[int, float, float, int]]:
    """``(timesteps, mean cost, std cost, episodes)`` from SB3's ``evaluations.npz`` (returns -> costs)."""
    import numpy as np

    if not npz_path.is_file():
        return []
    with np.load(npz_path) as data:
        steps, returns = data["timesteps"], data["results"]
    costs = -np.asarray(returns, dtype=np.float64).reshape(len(steps), -1)
    return [(int(t), float(c.mean()), float(c.std()), int(c.size)) for t, c in zip(steps, costs, strict=True)]


def _bc_only(spec: dict[str, Any], out: Path) -> dict[str, Any]:
    """Behaviour cloning alone (``start: bc, timesteps: 0``), saved like a PPO run's final model.

    Mirrors ``python -m agents.bc``: a PPO model of the configured network, its actor cloned from the
    expert, the VecNormalize statistics of the expert data. The step-0 point of its learning curve is
    the cost on the training run's validation seeds (those of the periodic evaluation).
    """
    import torch
    from stable_baselines3 import PPO

    from agents.bc import clone_into_ppo
    from agents.config import load_hyperparams
    from agents.load import load_policy
    from agents.rollout import evaluate_cost
    from agents.train import EVAL_SEED, _save, _write_run, git_commit, make_train_env, versions

    torch.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    hp = load_hyperparams("ppo", None, overrides=spec["params"] or None)
    env_kwargs = dict(spec["env_kwargs"])
    t0 = time.perf_counter()
    venv = make_train_env(1, spec["seed"], env_kwargs, hp.normalize or {"norm_obs": True})
    model = PPO(hp.policy, venv, seed=spec["seed"], device="cpu", **hp.algo_kwargs)
    info = clone_into_ppo(
        model,
        spec["expert"],
        spec["bc_episodes"],
        spec["bc_epochs"],
        spec["seed"],
        env_kwargs,
        set_log_std=False,
    )
    _save(model, out / "model.zip")
    venv.close()
    wall = time.perf_counter() - t0
    costs = evaluate_cost(load_policy(out / "model.zip"), spec["eval_episodes"], EVAL_SEED, env_kwargs)
    import numpy as np

    (out / "eval").mkdir(exist_ok=True)
    np.savez(
        out / "eval" / "evaluations.npz",
        timesteps=np.array([0]),
        results=-np.array([costs]),
        ep_lengths=np.zeros((1, len(costs)), dtype=np.int64),
    )
    result = {
        "algo": "bc",
        "timesteps": 0,
        "seed": spec["seed"],
        "wall_s": wall,
        "env_steps_per_s": None,
        "bc": {k: v for k, v in info.items() if k != "losses"},
    }
    _write_run(
        out,
        {
            "algo": "bc",
            "seed": spec["seed"],
            "env_kwargs": env_kwargs,
            "versions": versions(),
            "commit": git_commit(),
            "expert": spec["expert"],
            "result": result,
        },
    )
    return result


def _train(spec: dict[str, Any], out: Path) -> dict[str, Any]:
    """One training run into ``out`` (behaviour cloning alone when ``timesteps`` is 0)."""
    if spec["timesteps"] == 0:
        return _bc_only(spec, out)
    from agents.train import train

    summary = train(
        algo=spec["algo"],
        timesteps=spec["timesteps"],
        seed=spec["seed"],
        n_envs=spec["n_envs"],
        env_kwargs=dict(spec["env_kwargs"]),
        params=spec["params"] or None,
        out=out,
        bc_warmstart=spec["start"] == "bc",
        expert=spec["expert"],
        bc_episodes=spec["bc_episodes"],
        bc_epochs=spec["bc_epochs"],
        eval_freq=spec["eval_freq"],
        eval_episodes=spec["eval_episodes"],
        final_eval_episodes=0,
        checkpoint_freq=NO_CHECKPOINTS,
        progress_bar=False,
        verbose=0,
        command=f"mjs-ism sweep ({spec['label']}, seed {spec['seed']})",
    )
    if summary.get("interrupted"):
        raise RuntimeError("training was interrupted (SIGTERM/Ctrl-C in the worker)")
    return dict(summary)


def _train_task(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one training task in a private temporary folder; return its kept files as bytes."""
    tmp = Path(tempfile.mkdtemp(prefix="mjs-sweep-train-"))
    out = tmp / "run"
    log = tmp / "train.log"  # outside the run folder: agents.train wants that one empty or absent
    try:
        # The run's own prints and warnings go to its train.log, not into the sweep's progress lines.
        with open(log, "w") as fh, contextlib.redirect_stdout(fh), contextlib.redirect_stderr(fh):
            try:
                summary = _train(spec, out)
            except Exception as exc:
                fh.flush()
                tail = "".join(log.read_text().splitlines(keepends=True)[-20:])
                raise RuntimeError(f"training failed: {exc!r}; end of its log:\n{tail}") from exc
        files = {rel: (out / rel).read_bytes() for rel in KEPT_FILES if (out / rel).is_file()}
        files["train.log"] = log.read_bytes()
        if "model.zip" not in files:
            raise RuntimeError(
                f"training wrote no model.zip (files: {sorted(p.name for p in out.rglob('*'))})"
            )
        curve = _learning_curve(out / "eval" / "evaluations.npz")
        keep = ("algo", "timesteps", "seed", "wall_s", "env_steps_per_s", "bc")
        return {
            "summary": {k: summary.get(k) for k in keep if k in summary},
            "curve": curve,
            "files": files,
            "host": socket.gethostname(),
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _eval_task(spec: dict[str, Any], payload: dict[str, Any]) -> dict[str, Any]:
    """Evaluate one policy on one scenario and a batch of seeds with :func:`benchmarks.compare.run_task`."""
    from benchmarks.compare import Task, run_task
    from benchmarks.metrics import MetricOptions
    from benchmarks.policies import PolicySpec, parse_policy_spec

    tmp: Path | None = None
    policy: PolicySpec | None = None
    try:
        if spec["policy_kind"] == "agent":
            files = payload.get("files") or {}
            if "model.zip" not in files:
                raise RuntimeError(f"evaluation of {spec['target']}: the driver sent no model.zip")
            tmp = Path(tempfile.mkdtemp(prefix="mjs-sweep-eval-"))
            for rel, data in files.items():
                (tmp / rel).write_bytes(data)
            # The final model (model.zip) explicitly: never the best on evaluation seeds.
            policy = PolicySpec(spec["label"], "agent", str(tmp / "model.zip"))
        else:
            parsed = parse_policy_spec(spec["target"])
            policy = PolicySpec(spec["label"], parsed.kind, parsed.target)
        task = Task(
            policy,
            spec["scenario"],
            tuple(int(s) for s in spec["seeds"]),
            spec["max_steps"],
            MetricOptions(transient=float(spec["transient"])),
        )
        t0 = time.perf_counter()
        res = run_task(task)
        if res.status not in ("ok", "n/a"):  # the policy could not be built: a failure, retried on request
            raise RuntimeError(
                f"policy {spec['label']!r} on {spec['scenario']!r}: {res.status}: {res.reason}"
            )
        return {
            "status": res.status,
            "reason": res.reason,
            "seeds": list(res.seeds),
            "metrics": res.metrics,
            "reasons": res.reasons,
            "rollout_s": time.perf_counter() - t0,
            "host": socket.gethostname(),
        }
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            # compare caches built policies per process; a trained agent (a fresh temporary path per
            # task) is never asked for again, so its network is dropped rather than kept for the
            # worker's lifetime.
            from benchmarks import compare

            getattr(compare, "_BUILT", {}).pop((policy, spec["scenario"]), None)


def execute_task(task: dict[str, Any]) -> dict[str, Any]:
    """The worker entry point: run the ``train`` or ``eval`` task described by ``task``."""
    if task["kind"] == "train":
        return _train_task(task["spec"])
    if task["kind"] == "eval":
        return _eval_task(task["spec"], task.get("payload") or {})
    raise ValueError(f"task kind: expected 'train' or 'eval', got {task['kind']!r}")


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
    try:
        from agents.train import git_commit

        return git_commit()
    except Exception:  # noqa: BLE001 - the RL extra missing; the commit is only a record
        return None


def _prepare_output(out: Path, force: bool) -> Path:
    db = out / DB_NAME
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out: {out} exists and is not a folder")
    if force and db.exists():
        # Only a sweep folder (it holds sweep.db) is wiped, and only what the sweep writes in it.
        for name in (
            DB_NAME,
            DB_NAME + "-wal",
            DB_NAME + "-shm",
            "report.md",
            "report.json",
            "learning_curves.png",
            "generalization.png",
        ):
            (out / name).unlink(missing_ok=True)
        shutil.rmtree(out / "runs", ignore_errors=True)
    elif out.is_dir() and any(out.iterdir()) and not db.exists():
        raise FileExistsError(
            f"--out: {out} is not empty and holds no {DB_NAME}: not a sweep folder; "
            "choose another output folder"
        )
    out.mkdir(parents=True, exist_ok=True)
    return db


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
    force: bool = False,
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
        See :func:`benchmarks.sweep_backends.make_backend`.
    retry_failed : bool
        Also redo the tasks that failed in an earlier run (and those blocked by them).
    force : bool
        Start over: delete the sweep's database, runs and report first.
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
        ``out, db, counts, done_now, failed_now, recovered, wall_s, report`` (file paths or None).
    """
    out = Path(config.output if out is None else out)
    db = _prepare_output(out, force)
    tasks: list[TaskSpec] = expand(config)
    wanted = {t.key for t in tasks}
    t_start = time.time()
    store = SweepStore(db, lock=True)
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
        store.close()
    files: dict[str, str] = {}
    if report and status.startswith("complete"):
        from benchmarks.sweep_report import write_report

        files = write_report(db, config, out, config_path)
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
        "recovered": recovered,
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


# ------------------------------------------------------------------------------------ CLI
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
        return {"tasks": [t.key for t in tasks], "out": str(out)}
    if args.report_only:
        from benchmarks.sweep_report import write_report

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
    finally:
        signal.signal(signal.SIGTERM, previous)
    if result["status"].startswith("complete") and not args.quiet:
        from benchmarks.sweep_report import headline_text

        print(headline_text(out / DB_NAME, config))
    return result


def _display_path(path: Path) -> str:
    """``path`` relative to the working directory when it lies below it (for the report's command)."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _sigterm(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.sweep``: the same arguments as ``mjs-ism sweep``."""
    from mjs_ism.cli import main as cli_main

    return cli_main(["sweep", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
