"""The worker entry point of a sweep: run one ``train`` or ``eval`` task and return its outcome.

A task is a dict (``key``, ``kind``, ``spec``, ``payload``) built by :func:`benchmarks.sweep.grid.expand`
and the driver; the return value goes back to the driver, which alone writes the database. Workers
import this module by name (spawned processes, Ray), so :func:`execute_task` stays importable.
"""

from __future__ import annotations

import shutil
import socket
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.sweep.training import train_task
from mjs_env.scenario import Scenario

__all__ = ["execute_task", "scenario_of_spec"]


def scenario_of_spec(spec: dict[str, Any]) -> str | Scenario:
    """The scenario of an evaluation: its name, or the :class:`~mjs_env.scenario.Scenario` the task
    carries as a value (a scenario file's, read once by the driver)."""
    if spec.get("scenario_value") is None:
        return str(spec["scenario"])
    return Scenario.from_dict(spec["scenario_value"])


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
            scenario_of_spec(spec),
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
            from benchmarks.compare import forget_policy

            if policy is not None:
                forget_policy(policy)


def execute_task(task: dict[str, Any]) -> dict[str, Any]:
    """The worker entry point: run the ``train`` or ``eval`` task described by ``task``."""
    if task["kind"] == "train":
        return train_task(task["spec"])
    if task["kind"] == "eval":
        return _eval_task(task["spec"], task.get("payload") or {})
    raise ValueError(f"task kind: expected 'train' or 'eval', got {task['kind']!r}")
