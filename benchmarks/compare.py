"""``mjs-ism compare``: every policy against the ISM expert, on the same seeds, by control metrics.

Each policy runs the same episodes: one per evaluation seed and scenario, and the env guarantees that
a seed fixes the switching signal, the disturbances and the initial state whatever the actions. So
per-seed differences against the reference policy (the corrected ISM expert ``ism`` by default) are
paired, and their confidence intervals are far tighter than those of the per-policy means.

Evaluation seeds start at ``1_000_000`` by default; agents train on seeds below that (the convention
of this project), so they are never scored on an episode they trained on.

Episodes run in lockstep batches of ``--batch-size`` seeds (one ``predict`` call for the whole batch,
as SB3's ``evaluate_policy`` does with a VecEnv), and the batches are spread over ``--workers``
processes. The batches are fixed by the seed list alone and each one starts from a fresh copy of the
policy, so the results are identical for any number of workers.

Run ``mjs-ism compare [POLICY ...]`` or ``python -m benchmarks.compare [POLICY ...]``; see
``docs/compare.md``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import copy
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from benchmarks.metrics import (
    METRICS,
    MetricOptions,
    Trace,
    bootstrap_ratio_ci,
    episode_metrics,
    paired_difference,
    summarize,
)
from benchmarks.policies import (
    PRETRAINED_DEFAULT,
    PolicySpec,
    build_policy,
    known_baselines,
    parse_policy_spec,
    pretrained_available,
    shipped_agents,
)
from benchmarks.scenarios import SCENARIOS, Scenario, get_scenario, resolve_scenarios
from mjs_env import ENV_ID

__all__ = [
    "DEFAULT_BASELINES",
    "ENV_BACKENDS",
    "EVAL_SEED0",
    "Comparison",
    "PolicyError",
    "add_arguments",
    "add_cost_ratios",
    "aggregate",
    "compare",
    "rollout",
    "rollout_vector",
    "run",
]

EVAL_SEED0 = 1_000_000
DEFAULT_BASELINES = ("ism", "ism-printed", "ism-lq", "jump-lq", "lqr-per-mode")
# Metrics whose per-seed differences against the reference are reported.
PAIRED_METRICS = ("cost", "cost_transient", "cost_steady", "iae", "ise", "itae",
                  "mean_abs_e_after_transient", "max_abs_e_after_transient", "recovery_time",
                  "peak_abs_u", "control_energy", "tv_u", "time_at_limit", "frac_y_within_y_h")


# ------------------------------------------------------------------------------------ rollouts
class PolicyError(RuntimeError):
    """A policy's ``predict`` raised: the comparison reports that policy as "error" and goes on."""


# Per-process pool of envs: making one costs tens of ms (matrix exponentials), and ``reset(seed=s)``
# redraws everything an episode depends on, so reusing an env changes no result.
_ENV_POOL: dict[tuple[str, int | None], list[Any]] = {}


def _envs(scenario: Scenario, max_steps: int | None, n: int) -> list[Any]:
    pool = _ENV_POOL.setdefault((scenario.name, max_steps), [])
    while len(pool) < n:
        pool.append(scenario.make_env(max_steps))
    return pool[:n]


def _check_obs_shape(policy: Any, obs: np.ndarray, label: str) -> None:
    pol_space = getattr(policy, "observation_space", None)
    if pol_space is not None and getattr(pol_space, "shape", None) not in (None, obs.shape[1:]):
        raise ValueError(f"policy {label!r} expects observations of shape {pol_space.shape}, the env "
                         f"gives {obs.shape[1:]}")


def _act(policy: Any, obs: np.ndarray, state: Any, start: np.ndarray, p: int, label: str
         ) -> tuple[np.ndarray, Any, np.ndarray | None]:
    """One batched ``predict``: actions ``(B, p)`` float32, the new state, ``last_h_hat`` ``(B, .)``."""
    B = obs.shape[0]
    try:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
    except Exception as exc:  # noqa: BLE001 - re-raised with the policy named; compare reports it
        raise PolicyError(f"policy {label!r}: predict raised {type(exc).__name__}: {exc}") from exc
    a = np.asarray(action, dtype=np.float64)
    if a.size != B * p:
        raise ValueError(f"policy {label!r}: expected actions of shape ({B}, {p}) for a batch of {B} "
                         f"observations, got shape {np.shape(action)}")
    hh = getattr(policy, "last_h_hat", None)
    if hh is not None:
        hh = np.asarray(hh, dtype=np.float64)
        hh = hh.reshape(B, -1) if hh.size and hh.size % B == 0 else None  # ignore a malformed one
    return a.reshape(B, p).astype(np.float32), state, hh


def rollout(policy: Any, scenario: Scenario, seeds: Sequence[int], max_steps: int | None = None,
            label: str = "policy") -> list[Trace]:
    """Run one episode per seed, all in lockstep, with one ``predict`` call per step for the batch.

    A non-finite action ends that episode as diverged (charged the env's divergence penalty, as a
    diverging state is); the other episodes go on. Finished episodes keep receiving their last
    observation, and their actions are ignored.
    """
    B = len(seeds)
    envs = _envs(scenario, max_steps, B)
    first = [env.reset(seed=int(s)) for env, s in zip(envs, seeds, strict=True)]
    obs = np.stack([o for o, _ in first])
    infos: list[list[dict[str, Any]]] = [[i] for _, i in first]
    rewards: list[list[float]] = [[] for _ in range(B)]
    h_hat: list[list[Any]] = [[] for _ in range(B)]
    diverged = [False] * B
    reason = ["time limit"] * B
    penalty = [0.0] * B
    active = np.ones(B, dtype=bool)
    start = np.ones(B, dtype=bool)
    p = int(np.prod(envs[0].action_space.shape or (1,)))
    unwrapped: Any = envs[0].unwrapped
    _check_obs_shape(policy, obs, label)
    state = None
    while active.any():
        a, state, hh = _act(policy, obs, state, start, p, label)
        start = np.zeros(B, dtype=bool)
        for i in np.flatnonzero(active):
            if hh is not None:
                h_hat[i].append(hh[i])
            if not np.all(np.isfinite(a[i])):
                diverged[i], reason[i], active[i] = True, "non-finite action", False
                penalty[i] = float(unwrapped.divergence_penalty)
                continue
            o, r, terminated, truncated, info = envs[i].step(a[i])
            obs[i] = o
            rewards[i].append(float(r))
            infos[i].append(info)
            if terminated:
                diverged[i], reason[i] = True, "diverged"
            if terminated or truncated:
                active[i] = False
    dt, u_max = float(unwrapped.dt), float(unwrapped.u_max)
    return [Trace.from_infos(infos[i], rewards[i], dt, u_max, h_hat=h_hat[i] or None,
                             diverged=diverged[i], penalty=penalty[i], reason=reason[i])
            for i in range(B)]


_TRACE_KEYS = ("t", "e", "y", "y_h", "u", "mode", "jumps", "h")


def rollout_vector(policy: Any, scenario: Scenario, seeds: Sequence[int], max_steps: int | None = None,
                   label: str = "policy", bitwise: bool = False) -> list[Trace]:
    """:func:`rollout` on the batched :class:`mjs_env.vector.MJSISMVectorEnv`: one env step per step.

    The same episodes as :func:`rollout` (copy ``k`` is the single env seeded ``seeds[k]``): identical
    traces with ``bitwise=True``, equal to rounding otherwise (docs/vector.md). Finished copies are
    autoreset by the vector env and their data ignored, as :func:`rollout` ignores finished episodes.
    """
    from mjs_env.vector import MJSISMVectorEnv

    B = len(seeds)
    kwargs = dict(scenario.env_kwargs)
    plant = scenario.env_plant()
    if plant is not None:
        kwargs["plant"] = plant
    horizon = int(max_steps) if max_steps is not None else gym.spec(ENV_ID).max_episode_steps
    env = MJSISMVectorEnv(num_envs=B, max_episode_steps=horizon, bitwise=bitwise, **kwargs)
    obs, info = env.reset(seed=[int(s) for s in seeds])
    hist = {k: [np.array(info[k])] for k in _TRACE_KEYS if k in info}
    rewards: list[np.ndarray] = []
    h_hats: list[np.ndarray | None] = []
    n_steps = np.zeros(B, dtype=np.int64)  # env steps of each episode
    n_hat = np.zeros(B, dtype=np.int64)  # predict calls while active (as rollout records last_h_hat)
    diverged = np.zeros(B, dtype=bool)
    reason = ["time limit"] * B
    penalty = np.zeros(B)
    active = np.ones(B, dtype=bool)
    start = np.ones(B, dtype=bool)
    p = int(np.prod(env.single_action_space.shape or (1,)))
    _check_obs_shape(policy, obs, label)
    state = None
    while active.any():
        a, state, hh = _act(policy, obs, state, start, p, label)
        start = np.zeros(B, dtype=bool)
        h_hats.append(hh)
        n_hat[active] += 1
        bad = active & ~np.all(np.isfinite(a), axis=1)
        for i in np.flatnonzero(bad):
            reason[i] = "non-finite action"
        diverged |= bad
        penalty[bad] = env.divergence_penalty
        active &= ~bad
        a[~active] = 0.0  # finished or failed copies: any finite action, the results are ignored
        obs, r, terminated, truncated, info = env.step(a)
        rewards.append(np.array(r, dtype=np.float64))
        for k in hist:
            hist[k].append(np.array(info[k]))
        n_steps[active] += 1
        for i in np.flatnonzero(active & terminated):
            reason[i] = "diverged"
        diverged |= active & terminated
        active &= ~(terminated | truncated)
    env.close()
    H = {k: np.stack(v) for k, v in hist.items()}
    R = np.stack(rewards)

    def col(key: str, j: int, n: int) -> np.ndarray:
        return H[key][: n + 1, j].reshape(n + 1, -1).astype(np.float64)

    traces = []
    for j in range(B):
        n, m = int(n_steps[j]), int(n_hat[j])
        rows = [hh[j] for hh in h_hats[:m] if hh is not None]
        h_hat = np.array(rows, dtype=np.float64) if len(rows) == m and m else None
        traces.append(Trace(t=H["t"][: n + 1, j].astype(np.float64), e=col("e", j, n), y=col("y", j, n),
                            y_h=col("y_h", j, n), u=col("u", j, n),
                            mode=H["mode"][: n + 1, j].astype(np.int64),
                            jumps=H["jumps"][: n + 1, j].astype(np.int64), reward=R[:n, j],
                            dt=float(env.dt), u_max=float(env.u_max),
                            h=col("h", j, n) if "h" in H else None, h_hat=h_hat,
                            diverged=bool(diverged[j]), penalty=float(penalty[j]), reason=reason[j]))
    return traces


# ------------------------------------------------------------------------------ worker tasks
@dataclass(frozen=True)
class Task:
    """One batch of seeds for one policy in one scenario (picklable, for worker processes)."""

    policy: PolicySpec
    scenario: str
    seeds: tuple[int, ...]
    max_steps: int | None
    options: MetricOptions
    keep_traces: tuple[int, ...] = ()
    env: str = "single"  # "single" (gym.make per episode), "vector" or "vector-bitwise" (MJSISMVectorEnv)


ENV_BACKENDS = ("single", "vector", "vector-bitwise")


@dataclass
class TaskResult:
    policy: str
    scenario: str
    seeds: tuple[int, ...]
    status: str  # "ok", "n/a" (does not apply to the scenario) or "error" (could not be built)
    reason: str = ""
    metrics: list[dict[str, float]] = field(default_factory=list)
    reasons: list[str] = field(default_factory=list)
    traces: dict[int, Trace] = field(default_factory=dict)


# Per-process cache of built policies: (spec, scenario) -> policy, or the message saying why it does
# not apply. Building can mean solving LMIs or loading a network, so it happens once per process.
_BUILT: dict[tuple[PolicySpec, str], Any] = {}


class _NotBuilt:
    """Why a policy could not be built: ``status`` "n/a" (it does not apply) or "error"."""

    def __init__(self, status: str, reason: str) -> None:
        self.status, self.reason = status, reason


# One nominal config per scenario and process: the baselines cache their designs per plant object, so
# every policy built for a scenario then shares one LMI/Riccati solution.
_CONFIGS: dict[str, Any] = {}


def _prototype(spec: PolicySpec, scenario: Scenario) -> Any:
    key = (spec, scenario.name)
    if key not in _BUILT:
        if scenario.name not in _CONFIGS:
            _CONFIGS[scenario.name] = scenario.policy_config()
        try:
            _BUILT[key] = build_policy(spec, _CONFIGS[scenario.name])
        except (ValueError, NotImplementedError) as exc:  # the documented "does not apply" signal
            _BUILT[key] = _NotBuilt("n/a", str(exc))
        except Exception as exc:  # noqa: BLE001 - reported in the table, the other policies go on
            _BUILT[key] = _NotBuilt("error", f"{type(exc).__name__}: {exc}")
    return _BUILT[key]


def _fresh(policy: Any) -> Any:
    # Each batch starts from a copy of the freshly built policy, so no state can leak between batches
    # and the results do not depend on how batches are spread over workers.
    try:
        return copy.deepcopy(policy)
    except Exception:  # noqa: BLE001 - an uncopyable policy is used as is (it must reset on episode_start)
        return policy


def run_task(task: Task) -> TaskResult:
    """Run one task; a policy that does not apply to the scenario gives status ``"n/a"``."""
    scenario = get_scenario(task.scenario)
    proto = _prototype(task.policy, scenario)
    if isinstance(proto, _NotBuilt):
        return TaskResult(task.policy.label, task.scenario, task.seeds, proto.status, proto.reason)
    try:
        if task.env == "single":
            traces = rollout(_fresh(proto), scenario, task.seeds, task.max_steps, task.policy.label)
        else:
            traces = rollout_vector(_fresh(proto), scenario, task.seeds, task.max_steps, task.policy.label,
                                    bitwise=task.env == "vector-bitwise")
    except PolicyError as exc:
        # A policy that cannot even read the hidden-mode observation does not apply there.
        cause = exc.__cause__
        status = "n/a" if task.scenario == "mode-hidden" and isinstance(cause, ValueError) else "error"
        return TaskResult(task.policy.label, task.scenario, task.seeds, status, str(exc))
    except ValueError as exc:
        if "expects observations of shape" in str(exc):
            return TaskResult(task.policy.label, task.scenario, task.seeds, "n/a", str(exc))
        raise
    res = TaskResult(task.policy.label, task.scenario, task.seeds, "ok")
    for seed, tr in zip(task.seeds, traces, strict=True):
        res.metrics.append(episode_metrics(tr, task.options))
        res.reasons.append(tr.reason)
        if seed in task.keep_traces:
            res.traces[seed] = tr
    return res


def _init_worker() -> None:
    # One BLAS/torch thread per worker: the workers already use the cores.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"


# ------------------------------------------------------------------------------ comparison
@dataclass
class Comparison:
    """Everything a comparison produced."""

    policies: list[PolicySpec]
    reference: str
    scenarios: list[Scenario]
    seeds: list[int]
    options: MetricOptions
    results: list[dict[str, Any]]
    episodes: list[dict[str, Any]]
    traces: dict[tuple[str, str], dict[int, Trace]]
    elapsed_s: float
    notes: list[str]
    secondary: list[str] = field(default_factory=list)  # policies of the extra cost_ratio_vs columns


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
) -> Comparison:
    """Run every policy on every scenario and seed, and aggregate against ``reference`` (a label).

    ``env`` selects how episodes run: ``"single"`` (one ``gym.make`` env per episode), ``"vector"`` or
    ``"vector-bitwise"`` (one :class:`mjs_env.vector.MJSISMVectorEnv` per batch; the bitwise mode gives
    results identical to ``"single"``, the default batched mode equal to rounding). ``also_vs``: labels
    of policies to report paired cost ratios against as well (:func:`add_cost_ratios`).

    Raises
    ------
    ValueError
        Bad sizes, or a reference that is not among the policies.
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
    labels = [p.label for p in policies]
    if len(set(labels)) != len(labels):
        raise ValueError(f"policies: expected distinct labels, got {labels} (name them with LABEL=SPEC)")
    if reference not in labels:
        raise ValueError(f"reference {reference!r}: expected one of the policies {labels}")
    for other in also_vs:
        if other not in labels:
            raise ValueError(f"--also-vs {other!r}: expected one of the compared policies {labels}")
    seeds = [int(s) for s in seeds]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds: expected distinct seeds, got {len(seeds) - len(set(seeds))} repeated")
    keep = tuple(int(s) for s in keep_traces)
    chunks = [tuple(seeds[i : i + batch_size]) for i in range(0, len(seeds), batch_size)]
    tasks = [Task(p, s.name, c, max_steps, options, tuple(x for x in keep if x in c), env)
             for s in scenarios for p in policies for c in chunks]
    t0 = time.perf_counter()
    done: list[TaskResult] = []
    bar = _progress(len(tasks), progress)
    if workers == 1 or len(tasks) == 1:
        for task in tasks:
            done.append(run_task(task))
            bar.update(1)
    else:
        if sys.platform == "linux" and "torch" not in sys.modules:
            # Build the model-based policies once here: forked workers inherit them (agents load in
            # the workers, so torch stays out of this process).
            for task in tasks:
                if task.policy.kind != "agent":
                    _prototype(task.policy, get_scenario(task.scenario))
        # fork is cheap (no re-import); but never fork a process whose torch threads have started.
        method = "fork" if sys.platform == "linux" and "torch" not in sys.modules else "spawn"
        ctx = multiprocessing.get_context(method)
        with cf.ProcessPoolExecutor(min(workers, len(tasks)), mp_context=ctx,
                                    initializer=_init_worker) as pool:
            futures = [pool.submit(run_task, t) for t in tasks]
            for fut in cf.as_completed(futures):
                done.append(fut.result())
                bar.update(1)
    bar.close()
    elapsed = time.perf_counter() - t0
    results, episodes, traces = aggregate(done, policies, scenarios, seeds, reference)
    for other in also_vs:
        add_cost_ratios(results, episodes, other)
    return Comparison(list(policies), reference, list(scenarios), seeds, options, results, episodes,
                      traces, elapsed, [], list(also_vs))


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool) -> Any:
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc="episode batches", unit="batch", file=sys.stderr, leave=False)


def _finite_or_nan(values: Sequence[float]) -> np.ndarray:
    return np.array([v if v is not None else math.nan for v in values], dtype=np.float64)


def aggregate(
    done: Sequence[TaskResult],
    policies: Sequence[PolicySpec],
    scenarios: Sequence[Scenario],
    seeds: Sequence[int],
    reference: str,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[tuple[str, str], dict[int, Trace]]]:
    """Per (policy, scenario) summaries with paired differences against ``reference``; episode rows."""
    by_key: dict[tuple[str, str], list[TaskResult]] = {}
    for r in done:
        by_key.setdefault((r.policy, r.scenario), []).append(r)
    per_seed: dict[tuple[str, str], dict[int, dict[str, float]]] = {}
    status: dict[tuple[str, str], tuple[str, str]] = {}
    episodes: list[dict[str, Any]] = []
    traces: dict[tuple[str, str], dict[int, Trace]] = {}
    for sc in scenarios:
        for p in policies:
            key = (p.label, sc.name)
            parts = by_key.get(key, [])
            na = [r for r in parts if r.status != "ok"]
            if na:
                status[key] = (na[0].status, na[0].reason)
                continue
            status[key] = ("ok", "")
            rows: dict[int, dict[str, float]] = {}
            for r in parts:
                for seed, m, why in zip(r.seeds, r.metrics, r.reasons, strict=True):
                    rows[seed] = m
                    episodes.append({"policy": p.label, "scenario": sc.name, "seed": seed, "end": why,
                                     **m})
                traces.setdefault(key, {}).update(r.traces)
            per_seed[key] = rows
    order = {s: i for i, s in enumerate(seeds)}
    pol_order = {p.label: i for i, p in enumerate(policies)}
    sc_order = {s.name: i for i, s in enumerate(scenarios)}
    episodes.sort(key=lambda e: (sc_order[e["scenario"]], pol_order[e["policy"]], order[e["seed"]]))

    def column(key: tuple[str, str], name: str) -> np.ndarray:
        rows = per_seed[key]
        keep_div = name in ("return", "cost")
        return _finite_or_nan([
            rows[s][name] if (keep_div or not rows[s]["diverged"]) else math.nan for s in seeds])

    results: list[dict[str, Any]] = []
    for sc in scenarios:
        ref_key = (reference, sc.name)
        ref_ok = status.get(ref_key, ("n/a", ""))[0] == "ok"
        for p in policies:
            key = (p.label, sc.name)
            st, why = status[key]
            entry: dict[str, Any] = {"policy": p.label, "scenario": sc.name, "kind": p.kind,
                                     "spec": p.target, "status": st, "reason": why}
            if st != "ok":
                entry.update({"episodes": 0, "diverged": None, "return_mean": None, "iae_mean": None,
                              "iae_ci95": None, "mean_abs_e_after_transient": None, "peak_abs_u": None,
                              "cost_ratio_vs_expert": None})
                results.append(entry)
                continue
            seed_rows = [per_seed[key][s] for s in seeds]
            n_div = int(sum(bool(m["diverged"]) for m in seed_rows))
            entry["episodes"] = len(seed_rows)
            entry["diverged"] = n_div
            entry["divergence_rate"] = n_div / len(seed_rows)
            entry["diverged_seeds"] = [s for s in seeds if per_seed[key][s]["diverged"]]
            if n_div:
                entry["status"] = "diverged" if n_div == len(seed_rows) else "ok (some diverged)"
            summary = summarize(seed_rows)
            for name in METRICS:
                entry[f"{name}_mean"] = summary[name]["mean"]
                entry[f"{name}_std"] = summary[name]["std"]
                entry[f"{name}_ci95"] = summary[name]["ci95"]
                entry[f"{name}_n"] = summary[name]["n"]
            entry["mean_abs_e_after_transient"] = entry["mean_abs_e_after_transient_mean"]
            ok_peaks = [m["peak_abs_u"] for m in seed_rows if not m["diverged"]]
            entry["peak_abs_u"] = max(ok_peaks) if ok_peaks else math.nan
            if ref_ok:
                cost, ref_cost = column(key, "cost"), column(ref_key, "cost")
                ref_mean = float(np.mean(ref_cost))
                entry["cost_ratio_vs_expert"] = (float(np.mean(cost)) / ref_mean if ref_mean > 0
                                                 else math.nan)
                entry["cost_ratio_vs_expert_ci95"] = bootstrap_ratio_ci(cost, ref_cost)
                paired = {}
                for name in PAIRED_METRICS:
                    paired[name] = paired_difference(column(key, name), column(ref_key, name))
                    entry[f"{name}_diff_vs_expert_mean"] = paired[name]["mean"]
                    entry[f"{name}_diff_vs_expert_ci95"] = paired[name]["ci95"]
                entry["paired_vs_expert"] = paired
            else:
                entry["cost_ratio_vs_expert"] = None
                entry["cost_ratio_vs_expert_ci95"] = None
                entry["reference_note"] = (f"reference {reference!r} not applicable in scenario {sc.name!r}:"
                                           f" {status.get(ref_key, ('', ''))[1]}")
            results.append(entry)
    return results, episodes, traces


def add_cost_ratios(results: list[dict[str, Any]], episodes: list[dict[str, Any]], other: str) -> None:
    """Add ``cost_ratio_vs[other]`` (and its bootstrap interval) to every entry, paired on seeds.

    A second yardstick next to the expert: the paper's ISM is weak on its own plant (docs/controller.md),
    so a user also wants to know how far a policy is from the jump-aware LQ optimum on the same seeds.
    Entries of scenarios where ``other`` did not run get None.
    """
    cost: dict[tuple[str, str], dict[int, float]] = {}
    for ep in episodes:
        cost.setdefault((ep["policy"], ep["scenario"]), {})[ep["seed"]] = float(ep["cost"])
    for entry in results:
        ratios = entry.setdefault("cost_ratio_vs", {})
        cis = entry.setdefault("cost_ratio_vs_ci95", {})
        mine, ref = cost.get((entry["policy"], entry["scenario"])), cost.get((other, entry["scenario"]))
        if not mine or not ref or set(mine) != set(ref):
            ratios[other], cis[other] = None, None
            continue
        seeds = sorted(mine)
        a = _finite_or_nan([mine[s] for s in seeds])
        b = _finite_or_nan([ref[s] for s in seeds])
        ref_mean = float(np.mean(b))
        ratios[other] = float(np.mean(a)) / ref_mean if ref_mean > 0 else math.nan
        cis[other] = bootstrap_ratio_ci(a, b)


# ------------------------------------------------------------------------------------ CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "policies", nargs="*", metavar="POLICY",
        help="policies to compare: a baseline name (ism, jump-lq, ...), a saved agent (path or shipped "
             "name such as ppo-pretrained), or module:callable; LABEL=SPEC names one. Default: "
             f"{', '.join(DEFAULT_BASELINES)} and {PRETRAINED_DEFAULT} where present")
    parser.add_argument("--reference", default="ism",
                        help="policy the others are compared with (cost ratios, paired differences); "
                             "added if not listed (default: ism, the corrected expert)")
    parser.add_argument("--also-vs", action="append", default=None, metavar="POLICY",
                        help="a listed policy to report cost ratios against as well, repeatable "
                             "(JSON key cost_ratio_vs; default: jump-lq where it is listed)")
    parser.add_argument("--scenario", action="append", default=None, metavar="NAME",
                        help=f"scenario, repeatable, or 'all': {', '.join(SCENARIOS)} (default: default)")
    parser.add_argument("--seeds", type=int, default=20, help="number of evaluation seeds (default 20)")
    parser.add_argument("--seed0", type=int, default=EVAL_SEED0,
                        help=f"first evaluation seed (default {EVAL_SEED0}; agents train below it)")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="episode length in steps (default: the env's 1000 = 10 s)")
    parser.add_argument("--transient", type=float, default=2.0,
                        help="initial transient T_tr in s, excluded from the steady-state metrics "
                             "(default 2)")
    parser.add_argument("--band", type=float, default=0.05,
                        help="recovery band as a fraction of |y_h| (default 0.05)")
    parser.add_argument("--hold", type=float, default=0.2,
                        help="time |e| must stay in the band to count as recovered, s (default 0.2)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--env", choices=ENV_BACKENDS, default="single",
                        help="episodes on single gym.make envs (default), or one batched MJSISMVectorEnv "
                             "per batch: 'vector' (equal to rounding; faster with a large --batch-size) "
                             "or 'vector-bitwise' (identical results)")
    parser.add_argument("--batch-size", type=int, default=10,
                        help="seeds run in lockstep per predict call (default 10)")
    parser.add_argument("--out", default=None,
                        help="output folder (default runs/compare-<UTC timestamp>); an existing one is "
                             "only reused with --force")
    parser.add_argument("--plot-seed", type=int, default=None,
                        help="seed whose trajectories are plotted (default: the first)")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _resolve_policies(names: Sequence[str], reference: str) -> tuple[list[PolicySpec], str, list[str]]:
    notes: list[str] = []
    if names:
        specs = [parse_policy_spec(n) for n in names]
    else:
        baselines = known_baselines()  # the default run needs them; a clear error if they are missing
        specs = [parse_policy_spec(n) for n in DEFAULT_BASELINES if n in baselines]
        missing = [n for n in DEFAULT_BASELINES if n not in baselines]
        if missing:
            notes.append(f"note: baselines {missing} are not in baselines.registry; skipped")
        ok, why = pretrained_available(PRETRAINED_DEFAULT)
        if ok:
            specs.append(parse_policy_spec(PRETRAINED_DEFAULT))
        else:
            notes.append(f"note: {PRETRAINED_DEFAULT} skipped: {why}")
        # The other shipped agents (bc-pretrained, ...) too: the default run shows all we ship.
        for name in shipped_agents():
            if name != PRETRAINED_DEFAULT and pretrained_available(name)[0]:
                specs.append(parse_policy_spec(name))
    labels = [s.label for s in specs]
    ref_label = reference
    if reference not in labels:
        try:
            ref = parse_policy_spec(reference)
        except (ValueError, TypeError, FileNotFoundError) as exc:
            raise ValueError(f"--reference {reference!r}: {exc}") from exc
        if ref.label in labels:
            ref_label = ref.label
        else:
            specs.insert(0, ref)
            ref_label = ref.label
    return specs, ref_label, notes


def _out_dir(out: str | None, force: bool) -> Path:
    if out is None:
        stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
        out = str(Path("runs") / f"compare-{stamp}")
    path = Path(out)
    if path.exists() and not force:
        raise FileExistsError(f"--out: {path} exists; pass --force to write into it")
    if path.exists() and not path.is_dir():
        raise FileExistsError(f"--out: {path} exists and is not a folder")
    return path


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the comparison the arguments describe; print the table; write the output folder."""
    from benchmarks import report

    t_start = time.perf_counter()
    if args.seeds < 1:
        raise ValueError(f"--seeds: expected an int >= 1, got {args.seeds}")
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"--max-steps: expected an int >= 1, got {args.max_steps}")
    options = MetricOptions(transient=args.transient, band=args.band, hold=args.hold)
    scenarios = resolve_scenarios(args.scenario)
    specs, ref_label, notes = _resolve_policies(args.policies, args.reference)
    labels = [p.label for p in specs]
    others = args.also_vs if args.also_vs is not None else [n for n in ("jump-lq",) if n in labels]
    for other in others:  # checked before the output folder is made (compare checks it again)
        if other not in labels:
            raise ValueError(f"--also-vs {other!r}: expected one of the compared policies {labels}")
    out = _out_dir(args.out, getattr(args, "force", False))
    seeds = list(range(args.seed0, args.seed0 + args.seeds))
    plot_seed = seeds[0] if args.plot_seed is None else args.plot_seed
    if plot_seed not in seeds:
        raise ValueError(f"--plot-seed: expected one of the evaluation seeds {seeds[0]}..{seeds[-1]}, "
                         f"got {plot_seed}")
    for note in notes:
        print(note)
    print(f"comparing {len(specs)} policies x {len(scenarios)} scenarios x {len(seeds)} seeds "
          f"({seeds[0]}..{seeds[-1]}), reference {ref_label!r}, {args.workers} workers")
    comp = compare(specs, scenarios, seeds, ref_label, options, args.max_steps, args.workers,
                   args.batch_size, keep_traces=() if args.no_plots else (plot_seed,),
                   progress=not args.no_progress, env=args.env, also_vs=others)
    comp.notes.extend(notes)
    meta = report.metadata(comp, argv=getattr(args, "argv", None))
    print(report.console_table(comp))
    files = report.write_outputs(comp, out, meta, plots=not args.no_plots, plot_seed=plot_seed)
    total = time.perf_counter() - t_start
    meta["elapsed_total_s"] = total
    n_ep = len(comp.episodes)
    print(f"elapsed: {comp.elapsed_s:.1f} s for {n_ep} episodes ({total:.1f} s in all, files included); "
          f"results in {out}/")
    report.write_results_json(out / "results.json", comp, meta)
    return {"results": comp.results, "meta": meta, "files": [str(f) for f in files]}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.compare``: the same command without the ``mjs-ism`` front end."""
    from mjs_ism.cli import write_json

    parser = argparse.ArgumentParser(prog="python -m benchmarks.compare", description=__doc__.split("\n")[0])
    add_arguments(parser)
    parser.add_argument("--json", metavar="PATH", default=None, help="also write the result to PATH")
    parser.add_argument("--force", action="store_true", help="overwrite existing outputs")
    args = parser.parse_args(argv)
    try:
        result = run(args)
        if args.json:
            print(f"wrote {write_json(args.json, result, force=args.force)}")
    except (ValueError, TypeError, FileExistsError, FileNotFoundError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
