"""The report of a sweep: tables over training seeds, ratios, aggregate scores, learning curves.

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
* Time to quality, per training run: the first point of its learning curve (validation seeds) whose
  mean cost is at most ``TIME_TO_QUALITY_FACTOR`` times ``TIME_TO_QUALITY_REFERENCE``'s cost on the same
  validation episodes; env steps = that point's timesteps; wall time = the training task's wall time
  pro rata (steps / the run's total RL steps), since the curve has no clock (behaviour cloning alone:
  the whole task, if its step-0 point qualifies). Per agent, the median over training seeds with a run
  that never qualifies counted as +infinity ("never").
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.aggregate import median_iqr, stratified_bootstrap_ci
from benchmarks.sweep.config import VALIDATION, SweepConfig, baseline_label
from benchmarks.sweep.grid import expand, train_key
from benchmarks.sweep.store import SweepStore
from mjs_env.jsonio import write_json

__all__ = [
    "ALL_EPISODES",
    "HEADLINE",
    "HIDDEN_REFERENCE",
    "TIME_TO_QUALITY_FACTOR",
    "TIME_TO_QUALITY_REFERENCE",
    "collect",
    "headline_text",
    "run_values",
    "time_to_quality",
    "write_report",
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
# (issue 13: "within 2x of jump-lq"); jump-lq is the strongest causal model-based policy.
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


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{digits}g}"


def _fmt_stat(s: dict[str, Any] | None, digits: int = 4) -> str:
    if s is None or s.get("n", 0) == 0:
        return "n/a"
    if s["n"] == 1:
        return _fmt(s["median"], digits)
    return f"{_fmt(s['median'], digits)} [{_fmt(s['q25'], digits)}, {_fmt(s['q75'], digits)}]"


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


def collect(db: str | Path, config: SweepConfig) -> dict[str, Any]:
    """Everything the report shows, computed from the database (only the tasks of ``config``)."""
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
    expected = sorted(config.eval_seeds)

    # which runs a policy has (per scenario), complete on every evaluation seed
    na: dict[tuple[str, str], str] = {}
    for t in tasks:
        if t.kind != "eval":
            continue
        r = by_key.get(t.key)
        if r is not None and r["status"] == "done" and (r["result"] or {}).get("status") == "n/a":
            na[(t.spec["label"], t.spec["scenario"])] = (r["result"] or {}).get("reason", "")
    runs: dict[tuple[str, str], list[int | None]] = {}
    incomplete: list[str] = []
    for sc in config.scenarios:
        for p in policies:
            tseeds: list[int | None] = list(config.train_seeds) if p in agents else [None]
            have = []
            for s in tseeds:
                if seeds_of.get((p, s, sc)) == expected:
                    have.append(s)
                elif (p, sc) not in na:
                    who = p if s is None else f"{p} (training seed {s})"
                    incomplete.append(f"{who} on {sc}")
            runs[(p, sc)] = have

    def stat(p: str, sc: str, metric: str) -> dict[str, Any]:
        return median_iqr([values[(p, s, sc)].get(metric, math.nan) for s in runs[(p, sc)]])

    def ratios(p: str, sc: str, ref: str) -> list[float]:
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
                "status": "n/a" if (p, sc) in na else "ok",
                "reason": na.get((p, sc), ""),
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
    if config.references:
        ref = config.references[0]
        for p in policies:
            per_task = [ratios(p, sc, ref) for sc in config.scenarios]
            per_task = [t for t in per_task if t]
            aggregate[p] = {
                "score": f"cost / {ref}",
                "scenarios": [sc for sc in config.scenarios if ratios(p, sc, ref)],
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
        ref: values[(ref, None, VALIDATION)]["cost"]
        for ref in config.references
        if (ref, None, VALIDATION) in values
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
            "variant": _variant(a, config.train_scenario, config.expert),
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

    return {
        "name": config.name,
        "policies": policies,
        "agents": agents,
        "baselines": baselines,
        "scenarios": list(config.scenarios),
        "train_scenario": config.train_scenario,
        "references": list(config.references),
        "eval_seeds": expected,
        "train_seeds": list(config.train_seeds),
        "transient": config.transient,
        "table": table,
        "aggregate": aggregate,
        "learning_curves": learning,
        "learning_references": learning_refs,
        "time_to_quality": ttq,
        "hidden_mode": hidden,
        "training": training,
        "incomplete": incomplete,
        "tasks": _task_summary(rows),
        "timing": _timing(rows, invocations),
        "invocations": invocations,
        "config": config.raw,
    }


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


def _variant(a: Any, scenario: str, expert: str) -> str:
    """What a training run is besides its algorithm and start: episodes, observation, expert, file."""
    parts = [f"{scenario}, randomized" if a.randomize else scenario]
    if not a.observe_mode:
        parts.append("mode hidden")
    if a.frame_stack != 1:
        parts.append(f"frame stack {a.frame_stack}")
    if a.start in ("bc", "dagger"):
        parts.append(f"expert {a.expert or expert}")
    if a.residual is not None:
        parts.append(f"residual on {a.residual}")
    if a.hyperparams is not None:
        parts.append(Path(a.hyperparams).name)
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


# ------------------------------------------------------------------------------------ text
def _headline_rows(data: dict[str, Any], scenario: str) -> tuple[list[str], list[list[str]]]:
    head = ["policy", "runs"] + [title for _, title in HEADLINE] + [f"cost / {r}" for r in data["references"]]
    body = []
    for p in data["policies"]:
        e = data["table"][f"{p}|{scenario}"]
        if e["status"] == "n/a":
            body.append([p, "0"] + ["n/a"] * (len(head) - 2))
            continue
        row = [p, str(e["n_runs"])] + [_fmt_stat(e[m], 3 if m == "diverged" else 4) for m, _ in HEADLINE]
        # 4 digits: the floors of the frontier sit at 1.0x, where 3 would print 0.9997 as 1
        row += [_fmt_stat(e[f"ratio_to_{r}"], 4) for r in data["references"]]
        body.append(row)
    return head, body


def _fmt_ttq(v: Any, digits: int) -> str:
    if v is None:
        return "n/a"
    if v == NEVER:
        return NEVER
    return f"{v:.{digits}f}"


def _ttq_rows(data: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """The time-to-quality table: per agent, runs that reached quality, median steps and wall time."""
    head = ["agent", "runs reaching it", "env steps (median)", "wall s (median, pro rata)",
            "env steps per run"]
    body = []
    for lab, e in data["time_to_quality"]["agents"].items():
        per_run = ", ".join(_fmt_ttq(r["steps"], 0) for r in e["per_run"].values()) or "n/a"
        body.append([lab, f"{e['n_reached']} of {e['n_runs']}", _fmt_ttq(e["steps"], 0),
                     _fmt_ttq(e["wall_s"], 1), per_run])
    return head, body


def _ttq_title(data: dict[str, Any]) -> str:
    q = data["time_to_quality"]
    return f"validation cost <= {q['factor']:g} x {q['reference']}"


def _markdown_table(head: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines)


def _plain_table(head: list[str], body: list[list[str]]) -> str:
    widths = [max(len(x) for x in col) for col in zip(head, *body, strict=True)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join(
        [fmt.format(*head), fmt.format(*("-" * w for w in widths))] + [fmt.format(*r) for r in body]
    )


def headline_text(db: str | Path, config: SweepConfig) -> str:
    """The headline table (training scenario) as plain text, for the console."""
    data = collect(db, config)
    sc = config.train_scenario if config.train_scenario in config.scenarios else config.scenarios[0]
    head, body = _headline_rows(data, sc)
    text = (
        f"scenario {sc!r}: median [IQR] over training seeds of the mean over {len(data['eval_seeds'])} "
        f"evaluation seeds\n" + _plain_table(head, body)
    )
    q = data["time_to_quality"]
    if q["status"] == "ok" and q["agents"]:
        title = f"\ntime to quality ({_ttq_title(data)}; wall time pro rata):\n"
        text += title + _plain_table(*_ttq_rows(data))
    return text


def _markdown(data: dict[str, Any], files: dict[str, str]) -> str:
    sc0 = data["train_scenario"] if data["train_scenario"] in data["scenarios"] else data["scenarios"][0]
    t = data["timing"]
    n_eval = len(data["eval_seeds"])
    out = [f"# Sweep `{data['name']}`: RL agents against the model-based experts", ""]
    out.append(
        f"Command: `mjs-ism sweep {data.get('config_path', 'CONFIG.yaml')}`. Wall time "
        f"{t['wall_s']:.0f} s over {t['invocations']} invocation(s) (backend {', '.join(t['backends'])}, "
        f"workers {', '.join(map(str, t['workers']))}); task time {t['task_s']:.0f} s; commit(s) "
        f"{', '.join(c[:12] for c in t['commits']) or 'unknown'}; written "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}."
    )
    counts = data["tasks"]["counts"]
    out.append(
        f"Tasks: {data['tasks']['total']} ({', '.join(f'{k} {v}' for k, v in sorted(counts.items()))}). "
        f"Training seeds {data['train_seeds']}; {n_eval} evaluation seeds "
        f"{data['eval_seeds'][0]}..{data['eval_seeds'][-1]} shared by every policy; agents trained on "
        f"`{data['train_scenario']}`; T_tr = {data['transient']} s."
    )
    if data["incomplete"]:
        out.append(f"Incomplete (left out of the tables): {', '.join(data['incomplete'])}.")
    out += [
        "",
        f"## Headline: scenario `{sc0}`",
        "",
        "Median [interquartile range] over training seeds of each run's mean over the evaluation seeds; "
        "baselines are single runs. Final models, never the best on evaluation seeds. Cost = -return "
        "(divergence penalty included); the transient part is the cost of t <= T_tr.",
        "",
    ]
    out.append(_markdown_table(*_headline_rows(data, sc0)))
    for sc, h in data.get("hidden_mode", {}).items():
        if not h["rows"]:
            continue
        out += [
            "",
            f"## Hidden mode: scenario `{sc}`",
            "",
            "The mode is not observed. The yardsticks: `jump-lq-hidden` (jump-lq driven by a causal "
            "estimate of the mode, docs/hidden-mode.md) and jump-lq given the mode, on the same episodes "
            f"(scenario `{h['twin']}`, which differs only by observing the mode). Policies that need the "
            "mode are n/a here and left out. Median [IQR] over training seeds.",
            "",
        ]
        head = ["policy", "runs", "episode cost"] + [f"cost / {r}" for r in h["references"]]
        body = [[p, str(e["n_runs"]), _fmt_stat(e["cost"], 4)] + [_fmt_stat(e[r], 4) for r in h["references"]]
                for p, e in h["rows"].items()]
        out.append(_markdown_table(head, body))
    if data["aggregate"]:
        ref = data["references"][0]
        level = int(round(100 * next(iter(data["aggregate"].values()))["iqm"]["level"]))
        out += [
            "",
            f"## Aggregate over scenarios: cost / {ref}",
            "",
            f"Cost ratios to `{ref}`, as rliable aggregates them: IQM of the per-run ratios pooled over "
            "the scenarios, and median over the scenarios of each scenario's mean ratio; "
            f"{level}% stratified-bootstrap intervals (training seeds resampled within each scenario). "
            "Lower is better; 1 = as good as the reference.",
            "",
        ]
        head = ["policy", "scenarios", "runs", "IQM", f"IQM {level}% CI", "median", f"median {level}% CI"]
        body = []
        for p in data["policies"]:
            a = data["aggregate"][p]
            ci = a["iqm"]["ci"]
            mci = a["median"]["ci"]
            body.append(
                [
                    p,
                    str(len(a["scenarios"])),
                    str(sum(a["iqm"]["n_runs"])),
                    _fmt(a["iqm"]["estimate"], 3),
                    f"[{_fmt(ci[0], 3)}, {_fmt(ci[1], 3)}]",
                    _fmt(a["median"]["estimate"], 3),
                    f"[{_fmt(mci[0], 3)}, {_fmt(mci[1], 3)}]",
                ]
            )
        out.append(_markdown_table(head, body))
    if len(data["scenarios"]) > 1 and data["references"]:
        ref = data["references"][0]
        out += [
            "",
            f"## Generalization: cost / {ref} per scenario",
            "",
            f"Agents trained on `{data['train_scenario']}` (some on randomized episodes around it, see "
            "\"Training runs\"); median [IQR] over training seeds.",
            "",
        ]
        head = ["policy"] + data["scenarios"]
        body = []
        for p in data["policies"]:
            row = [p]
            for sc in data["scenarios"]:
                e = data["table"][f"{p}|{sc}"]
                row.append("n/a" if e["status"] == "n/a" else _fmt_stat(e[f"ratio_to_{ref}"], 3))
            body.append(row)
        out.append(_markdown_table(head, body))
        out += ["", "Episode cost per scenario (median over training seeds):", ""]
        body = []
        for p in data["policies"]:
            row = [p]
            for sc in data["scenarios"]:
                e = data["table"][f"{p}|{sc}"]
                row.append("n/a" if e["status"] == "n/a" else _fmt(e["cost"]["median"]))
            body.append(row)
        out.append(_markdown_table(head, body))
        if "generalization" in files:
            out += ["", f"![generalization]({Path(files['generalization']).name})"]
    if data["learning_curves"]:
        out += [
            "",
            "## Learning curves",
            "",
            "Mean cost of the periodic evaluations during training (fixed validation seeds from 2,000,000, "
            "not the test seeds), median and interquartile band over training seeds; the horizontal "
            "lines are the references on the same validation episodes.",
            "",
        ]
        if "learning_curves" in files:
            out.append(f"![learning curves]({Path(files['learning_curves']).name})")
    q = data["time_to_quality"]
    out += ["", "## Time to quality", ""]
    if q["status"] != "ok":
        out.append(f"n/a: {q['reason']}.")
    else:
        out += [
            f"Per training run, the first periodic evaluation (validation seeds, the learning curve) whose "
            f"mean cost is <= {q['factor']:g} x `{q['reference']}`'s on the same episodes "
            f"({q['reference_cost']:.4g}, so <= {q['threshold']:.4g}): its env steps, and the wall time "
            "*pro rata*, the training task's wall time x steps / the run's total RL steps (the curve has "
            "no clock; behaviour cloning alone: the whole task, if its one point qualifies). Median over "
            "training seeds, a run that never got there counted as never (the median is \"never\" when "
            "more than half did not). The step resolution is the evaluation interval; for a run started from "
            "a clone, pro rata spreads the cloning (a few seconds: the clone-alone rows) over its steps.",
            "",
            _markdown_table(*_ttq_rows(data)),
        ]
    out += ["", "## Training runs", ""]
    head = [
        "agent",
        "algo",
        "start",
        "training",
        "RL steps",
        "runs done",
        "failed",
        "wall s (median)",
        "env steps/s (median)",
    ]
    body = [
        [
            lab,
            tr["algo"],
            tr["start"],
            tr.get("variant", ""),
            str(tr["timesteps"]),
            str(tr["runs_done"]),
            str(tr["runs_failed"]),
            _fmt(tr["wall_s"]["median"], 3),
            _fmt(tr["env_steps_per_s"]["median"], 3),
        ]
        for lab, tr in data["training"].items()
    ]
    out.append(_markdown_table(head, body))
    if data["tasks"]["failed"]:
        out += ["", "## Failed tasks", ""] + [
            f"- `{f['key']}`: {' '.join(f['error'])}" for f in data["tasks"]["failed"]
        ]
    out += ["", "Statistics: see docs/sweep.md. Raw per-episode results: `sweep.db` (table `results`).", ""]
    return "\n".join(out)


# ------------------------------------------------------------------------------------ figures
def _plot_learning(data: dict[str, Any], path: Path) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = {p: c for p, c in data["learning_curves"].items() if len(c["timesteps"]) > 1}
    points = {p: c for p, c in data["learning_curves"].items() if len(c["timesteps"]) == 1}
    if not curves and not points:
        return False
    fig, ax = plt.subplots(figsize=(9, 4.2))
    for p, c in curves.items():
        t = np.asarray(c["timesteps"])
        (line,) = ax.plot(t, c["median"], label=f"{p} (median of {c['n_seeds']})")
        ax.fill_between(t, c["q25"], c["q75"], color=line.get_color(), alpha=0.2)
    for p, c in points.items():  # no RL steps (behaviour cloning alone): a marker at 0 and a level
        (mark,) = ax.plot([0], c["median"][:1], marker="s", ls="none",
                          label=f"{p} (no RL steps, median of {c['n_seeds']})")
        ax.axhline(c["median"][0], ls=":", color=mark.get_color(), lw=1)
    sc = data["train_scenario"]
    for (ref, cost), style in zip(data["learning_references"].items(), ("--", "-."), strict=False):
        if math.isfinite(cost):
            ax.axhline(cost, color="k", ls=style, lw=1, label=f"{ref} (same episodes)")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode cost")
    ax.set_yscale("log")
    ax.set_title(f"learning curves on '{sc}' (band: interquartile range over seeds)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: never hides a curve
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def _plot_generalization(data: dict[str, Any], path: Path) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not data["references"] or len(data["scenarios"]) < 2:
        return False
    ref = data["references"][0]
    scen = data["scenarios"]
    fig, ax = plt.subplots(figsize=(max(7, 1.1 * len(scen) + 3.5), 4.2))
    n = len(data["policies"])
    for i, p in enumerate(data["policies"]):
        x, y, lo, hi = [], [], [], []
        for j, sc in enumerate(scen):
            s = data["table"][f"{p}|{sc}"][f"ratio_to_{ref}"]
            if s["n"] and math.isfinite(s["median"]):
                x.append(j + (i - (n - 1) / 2) * 0.8 / max(n, 1))
                y.append(s["median"])
                lo.append(s["median"] - s["q25"])
                hi.append(s["q75"] - s["median"])
        if x:  # tab20 beyond 10 policies: the default cycle would repeat colours
            color = plt.get_cmap("tab10" if n <= 10 else "tab20")(i % 20)
            ax.errorbar(x, y, yerr=[lo, hi], fmt="o", ms=4, capsize=2, label=p, color=color)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(range(len(scen)), scen, rotation=25, ha="right")
    ax.set_yscale("log")
    ax.set_ylabel(f"cost / {ref} (median, IQR over seeds)")
    ax.set_title(f"generalization: trained on '{data['train_scenario']}'")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: never hides a point
    ax.grid(alpha=0.3, which="both", axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def write_report(
    db: str | Path, config: SweepConfig, out: str | Path, config_path: str | None = None
) -> dict[str, str]:
    """Write ``report.md``, ``report.json`` and the figures into ``out``; return their paths by name."""
    out = Path(out)
    data = collect(db, config)
    if config_path:
        data["config_path"] = config_path
    files: dict[str, str] = {}
    if _plot_learning(data, out / "learning_curves.png"):
        files["learning_curves"] = str(out / "learning_curves.png")
    if _plot_generalization(data, out / "generalization.png"):
        files["generalization"] = str(out / "generalization.png")
    md = out / "report.md"
    md.write_text(_markdown(data, files))
    files["markdown"] = str(md)
    js = write_json(out / "report.json", data, force=True)  # the sweep's own file, rewritten each time
    files["json"] = str(js)
    return files
