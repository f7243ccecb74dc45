"""Worker tasks: one policy, one scenario, one batch of seeds, run in any process.

A :class:`Task` is picklable; :func:`run_task` builds the policy (once per process, cached), runs the
batch and returns per-episode metrics as a :class:`TaskResult`. Per-process caches:

* the nominal config of each scenario, keyed on the scenario's content (a scenario file named like a
  built-in gets its own); the baselines cache their designs per plant content
  (:func:`mjs_env.plant.plant_key`), so every scenario with the same model shares one LMI/Riccati
  solution, and a scenario with its own plant gets its own design;
* the built policies, keyed on ``(spec, scenario name)`` and checked against the scenario's content.
"""

from __future__ import annotations

import copy
import os
import signal
from dataclasses import dataclass, field
from typing import Any

from benchmarks.compare.saturation import episode_saturation
from benchmarks.compare.traces import (
    ObservationShapeError,
    PolicyError,
    rollout,
    rollout_each,
    rollout_vector,
)
from benchmarks.metrics import MetricOptions, Trace, episode_metrics
from benchmarks.policies import PolicyLoadError, PolicyNotApplicable, PolicySpec, build_policy
from benchmarks.scenarios import Scenario, get_scenario
from mjs_env import EnvConfig

__all__ = ["ENV_BACKENDS", "Task", "TaskResult", "forget_policy", "policy_config", "prototype", "run_task",
           "scenario_of"]

ENV_BACKENDS = ("single", "vector", "vector-bitwise")


@dataclass(frozen=True)
class Task:
    """One batch of seeds for one policy in one scenario (picklable, for worker processes).

    ``scenario`` is a :class:`~benchmarks.scenarios.Scenario` or the name of a built-in one.
    ``env``: ``"single"`` (gym.make envs), ``"vector"`` or ``"vector-bitwise"`` (MJSISMVectorEnv); a
    policy that needs each episode's seed (the hindsight reference) always runs on single envs.
    """

    policy: PolicySpec
    scenario: str | Scenario
    seeds: tuple[int, ...]
    max_steps: int | None
    options: MetricOptions
    keep_traces: tuple[int, ...] = ()
    env: str = "single"


@dataclass
class TaskResult:
    """What one task produced: ``status`` "ok", "n/a" (does not apply) or "error" (failed)."""

    policy: str
    scenario: str
    seeds: tuple[int, ...]
    status: str
    reason: str = ""
    metrics: list[dict[str, float]] = field(default_factory=list)
    reasons: list[str] = field(default_factory=list)
    traces: dict[int, Trace] = field(default_factory=dict)


@dataclass(frozen=True)
class _NotBuilt:
    """Why a policy could not be built: ``status`` "n/a" (it does not apply) or "error"."""

    status: str
    reason: str


_CONFIGS: dict[str, EnvConfig] = {}
# (spec, scenario name) -> (scenario content key, built policy or _NotBuilt). Keyed on the name so
# that a caller may drop one entry (benchmarks.sweep does, for a trained agent it will not ask for
# again); the content key makes a different scenario of the same name rebuild.
_BUILT: dict[tuple[PolicySpec, str], tuple[str, Any]] = {}


def policy_config(scenario: Scenario) -> EnvConfig:
    """The scenario's nominal config, cached per scenario content."""
    key = scenario.content_key()
    if key not in _CONFIGS:
        _CONFIGS[key] = scenario.policy_config()
    return _CONFIGS[key]


def forget_policy(spec: PolicySpec) -> None:
    """Drop the built copies of ``spec`` (every scenario) from this process's cache."""
    for key in [k for k in _BUILT if k[0] == spec]:
        del _BUILT[key]


def prototype(spec: PolicySpec, scenario: Scenario) -> Any:
    """The policy ``spec`` built for ``scenario``, once per process and plant (a ``_NotBuilt`` holds the
    status and reason where it does not apply or fails to build); batches run on copies of it."""
    key, content = (spec, scenario.name), scenario.content_key()
    hit = _BUILT.get(key)
    if hit is not None and hit[0] == content:
        return hit[1]
    built: Any
    try:
        built = build_policy(spec, policy_config(scenario))
    except PolicyNotApplicable as exc:
        built = _NotBuilt("n/a", str(exc))
    except PolicyLoadError as exc:
        built = _NotBuilt("error", str(exc))
    except (ValueError, NotImplementedError) as exc:  # a baseline's or factory's "does not apply"
        built = _NotBuilt("n/a", str(exc))
    except Exception as exc:  # noqa: BLE001 - reported in the table, the other policies go on
        built = _NotBuilt("error", f"{type(exc).__name__}: {exc}")
    _BUILT[key] = (content, built)
    return built


def _fresh(policy: Any) -> Any:
    # Each batch starts from a copy of the freshly built policy, so no state can leak between batches
    # and the results do not depend on how batches are spread over workers.
    try:
        return copy.deepcopy(policy)
    except Exception:  # noqa: BLE001 - an uncopyable policy is used as is (it must reset on episode_start)
        return policy


def scenario_of(task: Task) -> Scenario:
    """The task's scenario as a value (a name is looked up in :data:`benchmarks.scenarios.SCENARIOS`)."""
    return get_scenario(task.scenario) if isinstance(task.scenario, str) else task.scenario


def run_task(task: Task) -> TaskResult:
    """Run one task; a policy that does not apply to the scenario gives status ``"n/a"``.

    Each episode's metrics are those of :func:`benchmarks.metrics.episode_metrics` plus the time at the
    actuator limit after the transient (:func:`benchmarks.compare.saturation.episode_saturation`).
    """
    scenario = scenario_of(task)
    label, name = task.policy.label, scenario.name
    proto = prototype(task.policy, scenario)
    if isinstance(proto, _NotBuilt):
        return TaskResult(label, name, task.seeds, proto.status, proto.reason)
    try:
        if getattr(proto, "needs_episode_seed", False):
            traces = rollout_each(_fresh(proto), scenario, task.seeds, task.max_steps, label)
        elif task.env == "single":
            traces = rollout(_fresh(proto), scenario, task.seeds, task.max_steps, label)
        else:
            traces = rollout_vector(_fresh(proto), scenario, task.seeds, task.max_steps, label,
                                    bitwise=task.env == "vector-bitwise")
    except ObservationShapeError as exc:
        return TaskResult(label, name, task.seeds, "n/a", str(exc))
    except PolicyError as exc:
        # A policy that cannot even read the hidden-mode observation does not apply there.
        hidden = not policy_config(scenario).observe_mode
        status = "n/a" if hidden and isinstance(exc.cause, ValueError) else "error"
        return TaskResult(label, name, task.seeds, status, str(exc))
    res = TaskResult(label, name, task.seeds, "ok")
    for seed, tr in zip(task.seeds, traces, strict=True):
        res.metrics.append({**episode_metrics(tr, task.options), **episode_saturation(tr, task.options)})
        res.reasons.append(tr.reason)
        if seed in task.keep_traces:
            res.traces[seed] = tr
    return res


def init_worker() -> None:
    """Worker process setup: one BLAS/torch thread (the workers already use the cores), and the
    default SIGTERM action (a forked worker inherits the parent's handler, which is for the parent)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
