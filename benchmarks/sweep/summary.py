"""The numbers of a sweep's report: tables over training seeds, ratios, aggregate scores, curves.

:func:`summarize` reads the database into one :class:`SweepSummary`;
:mod:`benchmarks.sweep.render` writes it as text and figures.

Statistics (also in ``docs/sweep.md``):

* A *run* is one policy at one training seed (a baseline is a single run: it has no training seed).
  Its value of a metric in a scenario is the mean over the evaluation seeds (the same seeds for every
  policy: paired). ``cost``, ``cost_transient``, ``cost_steady`` and the divergence rate use every
  episode (the divergence penalty is part of the cost); the other metrics use the episodes that did not
  diverge. Agents are always scored with their *final* model, never the best on evaluation seeds.
* Per policy, the tables give the median and the interquartile range (numpy's linear quantiles) of
  the run values over training seeds.
* Ratios to a reference (``ism``, ``jump-lq``) are per run: the run's mean cost over the evaluation
  seeds divided by the reference's mean cost over the same seeds; median and IQR over training seeds.
* Aggregate scores over every evaluated scenario, as rliable defines them (:mod:`benchmarks.aggregate`):
  the interquartile mean (IQM) of the per-run ratios to the first reference pooled over the
  scenarios, and the median over scenarios of each scenario's mean ratio, with percentile intervals
  from the stratified bootstrap (training seeds resampled within each scenario).
* With ``evaluate.suite`` the aggregate is the suite's instead
  (:func:`benchmarks.sweep.suite_scores.suite_aggregate`): over its tasks against each task's
  yardstick, with one run per *episode* (paired with the yardstick's cost on the same evaluation
  seed), as ``mjs-ism bench`` scores; for a baseline it is bench's to the last bit.
  An agent trained on several seeds has its intervals from the two-stage bootstrap (training seeds,
  then episodes: :func:`benchmarks.aggregate.clustered_bootstrap_ci`), so that they hold the spread
  between its training seeds; its estimates are those of the pooled episodes.
* Time to quality, per training run: the first point of its learning curve (validation seeds) whose
  mean cost is at most ``TIME_TO_QUALITY_FACTOR`` times ``TIME_TO_QUALITY_REFERENCE``'s cost on the same
  validation episodes; env steps = that point's timesteps; wall time = the training task's wall time
  pro rata (steps / the run's total RL steps), since the curve has no clock (behaviour cloning alone:
  the whole task, if its step-0 point qualifies). Per agent, the median over training seeds with a run
  that never qualifies counted as +infinity ("never").
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.aggregate import median_iqr, stratified_bootstrap_ci
from benchmarks.bench.stats import probability_of_improvement
from benchmarks.sweep import suite_scores
from benchmarks.sweep.agent_rows import AgentRun
from benchmarks.sweep.config import VALIDATION, SweepConfig, baseline_label
from benchmarks.sweep.grid import expand, train_key
from benchmarks.sweep.store import SweepStore

__all__ = [
    "ALL_EPISODES",
    "HEADLINE",
    "HIDDEN_REFERENCE",
    "NEVER",
    "TIME_TO_QUALITY_FACTOR",
    "TIME_TO_QUALITY_REFERENCE",
    "SweepSummary",
    "run_values",
    "summarize",
    "time_to_quality",
]

# Metrics averaged over every episode (diverged ones included); the others skip diverged episodes.
ALL_EPISODES = ("return", "cost", "cost_transient", "cost_steady", "diverged")
# (metric, column title) of the headline table.
HEADLINE = (
    ("cost", "episode cost"),
    ("cost_transient", "cost, t <= T_tr"),
    ("cost_steady", "cost, t > T_tr"),
    ("mean_abs_e_after_transient", "mean abs(e), t >= T_tr"),
    ("peak_abs_u", "peak abs(u)"),
    ("diverged", "divergence rate"),
)
RunKey = tuple[str, int | None, str]  # (policy, train_seed, scenario)
# Time to quality: a run has reached quality once its validation cost is <= FACTOR x the reference's
# ("within 2x of jump-lq"); jump-lq is the strongest causal model-based policy.
TIME_TO_QUALITY_REFERENCE = "jump-lq"
TIME_TO_QUALITY_FACTOR = 2.0
NEVER = "never"
# The yardstick of the scenarios that hide the mode: jump-lq driven by a causal mode estimate.
HIDDEN_REFERENCE = "jump-lq-hidden"


# ------------------------------------------------------------------------------------ numbers
def run_values(
    results: list[dict[str, Any]],
) -> tuple[dict[RunKey, dict[str, float]], dict[RunKey, list[int]]]:
    """Per run and scenario: the mean of every metric over the evaluation seeds, and those seeds."""
    episodes: dict[RunKey, dict[int, dict[str, float]]] = defaultdict(lambda: defaultdict(dict))
    for r in results:
        episodes[(r["policy"], r["train_seed"], r["scenario"])][int(r["eval_seed"])][r["metric"]] = r["value"]
    out: dict[RunKey, dict[str, float]] = {}
    seeds: dict[RunKey, list[int]] = {}
    for key, by_seed in episodes.items():
        ordered = sorted(by_seed)
        seeds[key] = ordered
        names = sorted({m for s in ordered for m in by_seed[s]})
        diverged = np.array([bool(by_seed[s].get("diverged", 0.0)) for s in ordered])
        vals: dict[str, float] = {}
        for name in names:
            v = np.array([by_seed[s].get(name, math.nan) for s in ordered], dtype=np.float64)
            if name not in ALL_EPISODES:
                v = v[~diverged]
            v = v[np.isfinite(v)]
            vals[name] = float(np.mean(v)) if len(v) else math.nan
        out[key] = vals
    return out, seeds


def _median_or_never(values: list[float]) -> float | str:
    """numpy's median with a run that never qualified as +inf: ``"never"`` when the median is infinite
    (more than half the runs never qualified; for an even count, half of them already)."""
    m = float(np.median(np.asarray(values, dtype=np.float64)))
    return NEVER if math.isinf(m) else m


def time_to_quality(
    curves: dict[int, dict[int, float]],
    runs: dict[int, tuple[float, int]],
    reference_cost: float,
    factor: float = TIME_TO_QUALITY_FACTOR,
) -> dict[str, Any]:
    """Env steps and wall time until one agent's validation cost first comes within ``factor`` x the
    reference's.

    Parameters
    ----------
    curves
        Per training seed, the learning curve ``{timesteps: mean cost on the validation seeds}``.
    runs
        Per training seed, ``(wall_s, total RL steps)`` of the training task; only the seeds present in
        both ``curves`` and ``runs`` count.
    reference_cost
        The reference's mean cost on the same validation episodes.
    factor
        A point qualifies when its mean cost is <= ``factor * reference_cost`` (NaN never does).

    Returns
    -------
    dict
        ``n_runs``, ``n_reached``, ``steps`` and ``wall_s`` (medians over the runs, or ``"never"``),
        ``per_run`` (per seed: ``steps``, ``wall_s`` (``"never"`` if it did not qualify), ``cost``
        at that point, ``run_wall_s``, ``total_steps``). Wall time is pro rata, ``run_wall_s * steps /
        total_steps``; a run with no RL steps (behaviour cloning alone) gets its whole ``run_wall_s``.
    """
    threshold = factor * reference_cost
    per_run: dict[str, dict[str, Any]] = {}
    steps_all: list[float] = []
    wall_all: list[float] = []
    for seed in sorted(set(curves) & set(runs)):
        run_wall, total = runs[seed]
        hit = next((t for t, c in sorted(curves[seed].items()) if c <= threshold), None)  # NaN: False
        if hit is None:
            steps_all.append(math.inf)
            wall_all.append(math.inf)
            per_run[str(seed)] = {"steps": NEVER, "wall_s": NEVER, "cost": None,
                                  "run_wall_s": run_wall, "total_steps": total}
            continue
        wall = run_wall if total <= 0 else run_wall * hit / total
        steps_all.append(float(hit))
        wall_all.append(wall)
        per_run[str(seed)] = {"steps": hit, "wall_s": wall, "cost": curves[seed][hit],
                              "run_wall_s": run_wall, "total_steps": total}
    n = len(per_run)
    return {
        "n_runs": n,
        "n_reached": sum(math.isfinite(v) for v in steps_all),
        "steps": _median_or_never(steps_all) if n else None,
        "wall_s": _median_or_never(wall_all) if n else None,
        "per_run": per_run,
    }


@dataclass
class SweepSummary:
    """The report of a sweep as one record, built by :func:`summarize`; :meth:`to_dict` is ``report.json``.

    Attributes
    ----------
    name : str
        The sweep's name.
    policies, agents, baselines : list of str
        Every evaluated policy (agents first, then baselines), by label.
    scenarios : list of str
        The evaluation scenarios; ``train_scenario`` is the one the agents train on.
    train_scenario : str
        The agents' training scenario.
    references : list of str
        The baselines the costs are divided by (the first one scores the aggregate).
    eval_seeds, train_seeds : list of int
        The evaluation seeds (shared by every policy) and the agents' training seeds.
    transient : float
        ``T_tr``, s: the end of the transient of the split costs.
    table : dict
        Per ``"policy|scenario"``: runs, median and IQR of every :data:`HEADLINE` metric, per-run
        values, the ratios to each reference (median, IQR, per run), status and reason.
    aggregate : dict
        Per policy: the IQM and the median of the ratios to the first reference, with bootstrap
        intervals, P(better), and the scenarios they pool (with a suite, over its tasks and per
        episode, as ``mjs-ism bench`` scores: :func:`benchmarks.sweep.suite_scores.suite_aggregate`).
    learning_curves : dict
        Per agent: the evaluation steps every training seed reached, median and quartiles of the
        validation cost there, and the per-seed curves.
    learning_references : dict
        Per reference: its cost on the validation episodes of the learning curves.
    time_to_quality : dict
        The reference, factor, threshold and status, and per agent :func:`time_to_quality`.
    hidden_mode : dict
        Per scenario that hides the mode: each policy's cost against the mode-estimating reference
        and against ``jump-lq`` with the mode observed on the same episodes.
    training : dict
        Per agent: algorithm, start, budget, variant, runs done and failed, wall time, env steps/s.
    incomplete : list of str
        The runs left out of the tables (not evaluated on every evaluation seed).
    tasks : dict
        Task counts by status and the failed tasks with their last error line.
    timing : dict
        Wall and task time, invocations, workers, backends, commits.
    invocations : list of dict
        The driver invocations as the store records them.
    config : dict
        The sweep's configuration as read.
    config_path : str or None
        The configuration file, when known (then ``report.json`` carries it).
    suite : dict or None
        With ``evaluate.suite``: the suite's name, version, evaluated tasks, the tasks with a plant per
        seed and the baselines each task left out (:meth:`SuiteEvaluation.to_dict`); then
        :attr:`aggregate` is the suite's (:func:`benchmarks.sweep.suite_scores.suite_aggregate`).
    suite_tasks : dict
        With a suite, per task: its yardstick, the yardstick's and the hindsight bound's mean cost and
        their ratio (:func:`benchmarks.sweep.suite_scores.suite_tasks`); empty without one.
    suite_profiles : dict
        With a suite: the performance profiles of every policy on one tau grid
        (:func:`benchmarks.sweep.suite_scores.suite_profiles`); empty without one.
    """

    name: str
    policies: list[str]
    agents: list[str]
    baselines: list[str]
    scenarios: list[str]
    train_scenario: str
    references: list[str]
    eval_seeds: list[int]
    train_seeds: list[int]
    transient: float
    table: dict[str, dict[str, Any]]
    aggregate: dict[str, Any]
    learning_curves: dict[str, Any]
    learning_references: dict[str, float]
    time_to_quality: dict[str, Any]
    hidden_mode: dict[str, Any]
    training: dict[str, Any]
    incomplete: list[str]
    tasks: dict[str, Any]
    timing: dict[str, Any]
    invocations: list[dict[str, Any]]
    config: dict[str, Any]
    config_path: str | None = None
    suite: dict[str, Any] | None = None
    suite_tasks: dict[str, Any] = field(default_factory=dict)
    suite_profiles: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The record as ``report.json`` holds it: one key per attribute, in this order, with
        ``config_path`` and the suite's records only where they are known."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        for key in ("config_path", "suite", "suite_tasks", "suite_profiles"):
            if out[key] is None or out[key] == {}:
                del out[key]
        return out


def summarize(db: str | Path, config: SweepConfig, config_path: str | None = None) -> SweepSummary:
    """Everything the report shows, computed from the database (only the tasks of ``config``).

    ``config_path``: the YAML file the sweep was run from, named in the report's command line.
    """
    tasks = expand(config)
    keys = {t.key for t in tasks}
    with SweepStore(db, lock=False) as store:
        rows = store.task_rows(keys=keys)
        results = store.results(keys)
        curves = store.curves(keys)
        invocations = store.invocations()
    by_key = {r["key"]: r for r in rows}
    values, seeds_of = run_values(results)
    agents = [a.label for a in config.agents]
    baselines = [baseline_label(b) for b in config.baselines]
    policies = agents + baselines
    expected = sorted(config.test_seeds)

    # which runs a policy has (per scenario), complete on every evaluation seed
    na: dict[tuple[str, str], str] = {}
    for t in tasks:
        if t.kind != "eval":
            continue
        r = by_key.get(t.key)
        if r is not None and r["status"] == "done" and (r["result"] or {}).get("status") == "n/a":
            na[(t.spec["label"], t.spec["scenario"])] = (r["result"] or {}).get("reason", "")
    # the baselines a suite task leaves out (no task was made for them there)
    skipped = {(p, sc): why for p in baselines for sc in config.scenarios
               if config.suite is not None and (why := config.suite.skip_reason(p, sc)) is not None}
    runs: dict[tuple[str, str], list[int | None]] = {}
    incomplete: list[str] = []
    for sc in config.scenarios:
        for p in policies:
            tseeds: list[int | None] = list(config.train_seeds) if p in agents else [None]
            have = []
            for s in tseeds:
                if seeds_of.get((p, s, sc)) == expected:
                    have.append(s)
                elif (p, sc) not in na and (p, sc) not in skipped:
                    who = p if s is None else f"{p} (training seed {s})"
                    incomplete.append(f"{who} on {sc}")
            runs[(p, sc)] = have

    def stat(p: str, sc: str, metric: str) -> dict[str, Any]:
        return median_iqr([values[(p, s, sc)].get(metric, math.nan) for s in runs[(p, sc)]])

    def ratios(p: str, sc: str, ref: str) -> list[float]:
        ref = config.reference_for(ref, sc)
        if not runs.get((ref, sc)):
            return []
        den = values[(ref, None, sc)]["cost"]
        return [values[(p, s, sc)]["cost"] / den if den > 0 else math.nan for s in runs[(p, sc)]]

    table: dict[str, dict[str, Any]] = {}
    for sc in config.scenarios:
        for p in policies:
            entry: dict[str, Any] = {
                "policy": p,
                "scenario": sc,
                "kind": "agent" if p in agents else "baseline",
                "n_runs": len(runs[(p, sc)]),
                "train_seeds": runs[(p, sc)],
                "status": "n/a" if (p, sc) in na else "skipped" if (p, sc) in skipped else "ok",
                "reason": na.get((p, sc), skipped.get((p, sc), "")),
            }
            for metric, _ in HEADLINE:
                entry[metric] = stat(p, sc, metric)
            entry["per_run"] = {
                str(s): {m: values[(p, s, sc)].get(m, math.nan) for m, _ in HEADLINE} for s in runs[(p, sc)]
            }
            for ref in config.references:
                rr = ratios(p, sc, ref)
                entry[f"ratio_to_{ref}"] = median_iqr(rr)
                entry[f"ratio_to_{ref}_per_run"] = rr
            table[f"{p}|{sc}"] = entry

    aggregate: dict[str, Any] = {}
    suite_tasks: dict[str, Any] = {}
    suite_profiles: dict[str, Any] = {}
    if config.suite is not None:
        per_episode = suite_scores.episode_costs(results)
        scores = suite_scores.suite_scores(config, policies, runs, per_episode, expected)
        aggregate = suite_scores.suite_aggregate(config, scores, len(expected))
        suite_tasks = suite_scores.suite_tasks(config, runs, per_episode, expected)
        suite_profiles = suite_scores.suite_profiles(scores)
    elif config.references:
        ref = config.references[0]
        for p in policies:
            per_task = [ratios(p, sc, ref) for sc in config.scenarios]
            per_task = [t for t in per_task if t]
            scored = [sc for sc in config.scenarios if ratios(p, sc, ref)]
            costs = [[values[(p, s, sc)]["cost"] for s in runs[(p, sc)]] for sc in scored]
            ref_costs = [[values[(config.reference_for(ref, sc), None, sc)]["cost"]] for sc in scored]
            aggregate[p] = {
                "score": f"cost / {ref}",
                "scenarios": scored,
                # rliable's P(policy < reference), averaged over the scenarios (one reference run each)
                "prob_improvement": probability_of_improvement(costs, ref_costs) if costs else math.nan,
                "iqm": stratified_bootstrap_ci(
                    per_task, "iqm", config.n_boot, config.level, config.report_seed
                ),
                "median": stratified_bootstrap_ci(
                    per_task, "median", config.n_boot, config.level, config.report_seed
                ),
            }

    hidden = _hidden_mode(config, policies, runs, values, stat)

    # learning curves: per agent, the evaluations at the steps every training seed reached
    curve_runs: dict[str, dict[int, dict[int, float]]] = defaultdict(dict)
    for c in curves:
        curve_runs[c["policy"]].setdefault(int(c["train_seed"]), {})[int(c["timesteps"])] = (
            math.nan if c["cost_mean"] is None else float(c["cost_mean"])
        )
    learning: dict[str, Any] = {}
    for p in agents:
        by_seed = curve_runs.get(p, {})
        if not by_seed:
            continue
        common = sorted(set.intersection(*(set(v) for v in by_seed.values())))
        mat = np.array([[by_seed[s][t] for t in common] for s in sorted(by_seed)], dtype=np.float64)
        q = np.quantile(mat, [0.25, 0.5, 0.75], axis=0) if mat.size else np.zeros((3, 0))
        learning[p] = {
            "timesteps": common,
            "median": q[1].tolist(),
            "q25": q[0].tolist(),
            "q75": q[2].tolist(),
            "n_seeds": len(by_seed),
            "per_seed": {str(s): [by_seed[s][t] for t in common] for s in sorted(by_seed)},
        }

    # the references on the validation episodes of the learning curves (same seeds and length)
    learning_refs = {
        r: values[(r, None, VALIDATION)]["cost"]
        for r in dict.fromkeys(config.reference_for(ref, VALIDATION) for ref in config.references)
        if (r, None, VALIDATION) in values
    }

    training: dict[str, Any] = {}
    for a in config.agents:
        recs = [by_key.get(f"train/{a.label}/seed{s}") for s in config.train_seeds]
        done = [r for r in recs if r is not None and r["status"] == "done"]
        sps = [((r["result"] or {}).get("summary") or {}).get("env_steps_per_s") for r in done]
        training[a.label] = {
            "algo": a.algo,
            "start": a.start,
            "timesteps": a.timesteps,
            "variant": _variant(a, config.train_scenario),
            "runs_done": len(done),
            "runs_failed": sum(r is not None and r["status"] == "failed" for r in recs),
            "wall_s": median_iqr([r["wall_s"] for r in done]),
            "env_steps_per_s": median_iqr([v for v in sps if v is not None]),
        }

    # time to quality: per agent, from every point of its runs' curves and its training tasks
    ttq_ref = learning_refs.get(TIME_TO_QUALITY_REFERENCE, math.nan)
    ttq: dict[str, Any] = {
        "reference": TIME_TO_QUALITY_REFERENCE,
        "factor": TIME_TO_QUALITY_FACTOR,
        "reference_cost": ttq_ref if math.isfinite(ttq_ref) else None,
        "threshold": TIME_TO_QUALITY_FACTOR * ttq_ref if math.isfinite(ttq_ref) else None,
        "status": "ok" if math.isfinite(ttq_ref) else "n/a",
        "reason": "" if math.isfinite(ttq_ref) else (
            f"{TIME_TO_QUALITY_REFERENCE} has no cost on the validation episodes"
            if TIME_TO_QUALITY_REFERENCE in config.references
            else f"{TIME_TO_QUALITY_REFERENCE} is not a reference of this sweep"
        ),
        "wall_time": "pro rata: the training task's wall time x steps / the run's total RL steps "
        "(the learning curve has no clock); behaviour cloning alone: the whole task",
        "agents": {},
    }
    if math.isfinite(ttq_ref):
        for a in config.agents:
            task_runs: dict[int, tuple[float, int]] = {}
            for s in config.train_seeds:
                r = by_key.get(train_key(a.label, s))
                if r is None or r["status"] != "done" or r["wall_s"] is None:
                    continue
                done_steps = ((r["result"] or {}).get("summary") or {}).get("timesteps")
                # the steps the run took (PPO rounds the budget up to whole rollouts), else its budget
                total = int(done_steps) if isinstance(done_steps, int) else a.timesteps
                task_runs[s] = (float(r["wall_s"]), total)
            ttq["agents"][a.label] = time_to_quality(curve_runs.get(a.label, {}), task_runs, ttq_ref)

    return SweepSummary(
        name=config.name,
        policies=policies,
        agents=agents,
        baselines=baselines,
        scenarios=list(config.scenarios),
        train_scenario=config.train_scenario,
        references=list(config.references),
        eval_seeds=expected,
        train_seeds=list(config.train_seeds),
        transient=config.transient,
        table=table,
        aggregate=aggregate,
        learning_curves=learning,
        learning_references=learning_refs,
        time_to_quality=ttq,
        hidden_mode=hidden,
        training=training,
        incomplete=incomplete,
        tasks=_task_summary(rows),
        timing=_timing(rows, invocations),
        invocations=invocations,
        config=config.raw,
        config_path=config_path,
        suite=None if config.suite is None else config.suite.to_dict(),
        suite_tasks=suite_tasks,
        suite_profiles=suite_profiles,
    )


def _task_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    counts: dict[str, int] = defaultdict(int)
    for r in rows:
        counts[r["status"]] += 1
    failed = [
        {"key": r["key"], "error": (r["error"] or "").strip().splitlines()[-1:]}
        for r in rows
        if r["status"] == "failed"
    ]
    return {"total": len(rows), "counts": dict(counts), "failed": failed}


def _timing(rows: list[dict[str, Any]], invocations: list[dict[str, Any]]) -> dict[str, Any]:
    """Wall time summed over the driver invocations (a killed one ends at its last finished task)."""
    ends = sorted(r["finished_at"] for r in rows if r["finished_at"] is not None)
    wall = 0.0
    for i, inv in enumerate(invocations):
        end = inv["finished_at"]
        if end is None:
            nxt = invocations[i + 1]["started_at"] if i + 1 < len(invocations) else math.inf
            inside = [e for e in ends if inv["started_at"] <= e < nxt]
            end = max(inside) if inside else inv["started_at"]
        wall += end - inv["started_at"]
    busy = sum(r["wall_s"] or 0.0 for r in rows if r["status"] == "done")
    workers = sorted({int(inv["workers"] or 0) for inv in invocations})
    backends = sorted({str(inv["backend"]) for inv in invocations})
    commits = sorted({str(inv["git_commit"]) for inv in invocations if inv["git_commit"]})
    return {
        "wall_s": wall,
        "task_s": busy,
        "invocations": len(invocations),
        "workers": workers,
        "backends": backends,
        "commits": commits,
    }


def _variant(a: AgentRun, scenario: str) -> str:
    """What a training run is besides its algorithm and start: episodes, observation, expert, file."""
    parts = [f"{scenario}, randomized" if a.randomize else scenario]
    if not a.observe_mode:
        parts.append("mode hidden")
    if a.train["frame_stack"] != 1:
        parts.append(f"frame stack {a.train['frame_stack']}")
    if a.start in ("bc", "dagger"):
        parts.append(f"expert {a.train['expert']}")
    if a.train["residual"] is not None:
        parts.append(f"residual on {a.train['residual']}")
    if a.train["hyperparams"] is not None:
        parts.append(Path(a.train["hyperparams"]).name)
    return "; ".join(parts)


def _twin_with_mode(name: str, scenarios: tuple[str, ...]) -> str | None:
    """The evaluated scenario with the same episodes as hidden-mode scenario ``name``, mode observed."""
    from benchmarks.scenarios import SCENARIOS

    sc = SCENARIOS[name]
    want = {k: v for k, v in sc.env_kwargs.items() if k != "observe_mode"}
    for other in scenarios:
        o = SCENARIOS.get(other)
        if (o is not None and o.policy_config().observe_mode and dict(o.env_kwargs) == want
                and (o.plant, o.perturbation, o.perturbation_seed) == (sc.plant, sc.perturbation,
                                                                     sc.perturbation_seed)):
            return other
    return None


def _hidden_mode(config: SweepConfig, policies: list[str], runs: dict[tuple[str, str], list[int | None]],
                 values: dict[RunKey, dict[str, float]], stat: Any) -> dict[str, Any]:
    """Per named scenario that hides the mode: each policy's cost there, against ``HIDDEN_REFERENCE``
    (the model-based policy that estimates the mode) and against ``jump-lq`` with the mode observed
    on the same episodes (the scenario's twin with the mode observed, when the sweep evaluates it)."""
    from benchmarks.scenarios import SCENARIOS

    out: dict[str, Any] = {}
    for sc in config.scenarios:
        if sc not in SCENARIOS or SCENARIOS[sc].policy_config().observe_mode:
            continue
        twin = _twin_with_mode(sc, config.scenarios)
        refs = [(HIDDEN_REFERENCE, HIDDEN_REFERENCE, sc)]
        if twin is not None:
            with_mode = TIME_TO_QUALITY_REFERENCE
            refs.append((f"{with_mode} with the mode ({twin})", with_mode, twin))
        refs = [r for r in refs if runs.get((r[1], r[2]))]
        rows = {}
        for p in policies:
            if not runs.get((p, sc)):
                continue
            entry: dict[str, Any] = {"n_runs": len(runs[(p, sc)]), "cost": stat(p, sc, "cost")}
            for title, ref, ref_sc in refs:
                den = values[(ref, None, ref_sc)]["cost"]
                entry[title] = median_iqr([values[(p, s, sc)]["cost"] / den for s in runs[(p, sc)]])
            rows[p] = entry
        out[sc] = {"twin": twin, "references": [r[0] for r in refs], "rows": rows}
    return out
