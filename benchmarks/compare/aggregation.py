"""From task results to per-(policy, scenario) records: summaries over seeds, paired differences.

Every entry of :data:`benchmarks.metrics.METRICS` is summarized (mean, std, t-interval, n) the same
way, so a metric added there reaches the JSON (``<name>_mean`` ...), the CSV and the summary with no
change here. Differences against the reference are per seed (paired): the env makes a seed fix the
switching signal, the disturbances and the initial state whatever the actions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from benchmarks.compare.records import EpisodeRecord, PolicyResult, Stat
from benchmarks.compare.saturation import row_saturation, saturation_note
from benchmarks.compare.tasks import TaskResult
from benchmarks.metrics import METRICS, MetricOptions, Trace, bootstrap_ratio_ci, paired_difference, summarize
from benchmarks.policies import PolicySpec, off_training_plant
from benchmarks.scenarios import Scenario

__all__ = ["PAIRED_METRICS", "add_cost_ratios", "aggregate", "episode_costs", "paired_cost_ratio"]

# Metrics whose per-seed differences against the reference are reported; the cost split into the
# windows after mode jumps and the rest joins where benchmarks.metrics defines it.
PAIRED_METRICS: tuple[str, ...] = tuple(
    name for name in ("cost", "cost_transient", "cost_steady", "cost_after_jumps", "cost_rest", "iae", "ise",
                      "itae", "mean_abs_e_after_transient", "max_abs_e_after_transient", "recovery_time",
                      "peak_abs_u", "control_energy", "tv_u", "time_at_limit", "frac_y_within_y_h")
    if name in METRICS)


def _finite_or_nan(values: Sequence[float | None]) -> np.ndarray:
    return np.array([v if v is not None else math.nan for v in values], dtype=np.float64)


def aggregate(
    done: Sequence[TaskResult],
    policies: Sequence[PolicySpec],
    scenarios: Sequence[Scenario],
    seeds: Sequence[int],
    reference: str,
    options: MetricOptions | None = None,
) -> tuple[list[PolicyResult], list[EpisodeRecord], dict[tuple[str, str], dict[int, Trace]]]:
    """Per (policy, scenario) records with paired differences against ``reference``; episode records.

    A row whose input sits at its limit more than
    :data:`~benchmarks.compare.saturation.SATURATED_FRACTION` of the time after the transient
    (``options.transient``) gets status ``"ok (saturated)"`` (a row with some diverged episodes keeps
    ``"ok (some diverged)"``) and the time at the limit as its reason.
    """
    options = options or MetricOptions()
    by_key: dict[tuple[str, str], list[TaskResult]] = {}
    for r in done:
        by_key.setdefault((r.policy, r.scenario), []).append(r)
    per_seed: dict[tuple[str, str], dict[int, dict[str, float]]] = {}
    status: dict[tuple[str, str], tuple[str, str]] = {}
    episodes: list[EpisodeRecord] = []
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
                    episodes.append(EpisodeRecord(p.label, sc.name, seed, why, m))
                traces.setdefault(key, {}).update(r.traces)
            per_seed[key] = rows
    order = {s: i for i, s in enumerate(seeds)}
    pol_order = {p.label: i for i, p in enumerate(policies)}
    sc_order = {s.name: i for i, s in enumerate(scenarios)}
    episodes.sort(key=lambda e: (sc_order[e.scenario], pol_order[e.policy], order[e.seed]))

    def column(key: tuple[str, str], name: str) -> np.ndarray:
        rows = per_seed[key]
        keep_div = name in ("return", "cost")  # their divergence penalty is part of the definition
        return _finite_or_nan([
            rows[s][name] if (keep_div or not rows[s]["diverged"]) else math.nan for s in seeds])

    results: list[PolicyResult] = []
    for sc in scenarios:
        ref_key = (reference, sc.name)
        ref_ok = status.get(ref_key, ("n/a", ""))[0] == "ok"
        for p in policies:
            key = (p.label, sc.name)
            st, why = status[key]
            rec = PolicyResult(p.label, sc.name, p.kind, p.target, st, why)
            results.append(rec)
            if st == "ok":
                rec.warning = off_training_plant(p, sc.policy_config().plant)
            if st != "ok":
                continue
            seed_rows = [per_seed[key][s] for s in seeds]
            rec.episodes = len(seed_rows)
            rec.diverged_seeds = [s for s in seeds if per_seed[key][s]["diverged"]]
            n_div = len(rec.diverged_seeds)
            if n_div:
                rec.status = "diverged" if n_div == len(seed_rows) else "ok (some diverged)"
            rec.metrics = {name: Stat.of(s) for name, s in summarize(seed_rows).items()}
            rec.saturated_time_s, rec.saturated_fraction = row_saturation(seed_rows)
            note = saturation_note(rec.saturated_time_s, rec.saturated_fraction, rec.episodes - n_div,
                                   options)
            rec.saturated = note is not None
            if note is not None:
                rec.reason = note
                if rec.status == "ok":
                    rec.status = "ok (saturated)"
            ok_peaks = [m["peak_abs_u"] for m in seed_rows if not m["diverged"]]
            rec.peak_abs_u = max(ok_peaks) if ok_peaks else math.nan
            if ref_ok:
                cost, ref_cost = column(key, "cost"), column(ref_key, "cost")
                ref_mean = float(np.mean(ref_cost))
                rec.ratio = float(np.mean(cost)) / ref_mean if ref_mean > 0 else math.nan
                rec.ratio_ci95 = bootstrap_ratio_ci(cost, ref_cost)
                rec.paired = {name: Stat.of(paired_difference(column(key, name), column(ref_key, name)))
                              for name in PAIRED_METRICS}
            else:
                rec.reference_note = (f"reference {reference!r} not applicable in scenario {sc.name!r}: "
                                      f"{status.get(ref_key, ('', ''))[1]}")
    return results, episodes, traces


def episode_costs(episodes: Sequence[EpisodeRecord]) -> dict[tuple[str, str], dict[int, float]]:
    """``(policy, scenario) -> {seed: cost}`` of every episode (the divergence penalty included)."""
    cost: dict[tuple[str, str], dict[int, float]] = {}
    for ep in episodes:
        cost.setdefault((ep.policy, ep.scenario), {})[ep.seed] = ep.value("cost")
    return cost


def paired_cost_ratio(mine: dict[int, float] | None, ref: dict[int, float] | None
                      ) -> tuple[float | None, list[float] | None]:
    """Mean cost / mean reference cost over the same seeds, with its paired bootstrap 95% interval.

    ``mine`` and ``ref`` map seed -> cost; (None, None) when either is missing or their seeds differ;
    the ratio is nan when the reference's mean cost is not > 0.
    """
    if not mine or not ref or set(mine) != set(ref):
        return None, None
    seeds = sorted(mine)
    a = _finite_or_nan([mine[s] for s in seeds])
    b = _finite_or_nan([ref[s] for s in seeds])
    ref_mean = float(np.mean(b))
    return (float(np.mean(a)) / ref_mean if ref_mean > 0 else math.nan), bootstrap_ratio_ci(a, b)


def add_cost_ratios(results: list[PolicyResult], episodes: list[EpisodeRecord], other: str) -> None:
    """Add the cost ratio against ``other`` (and its bootstrap interval) to every record, paired on seeds.

    A second yardstick next to the expert: the paper's ISM is weak on its own plant (docs/controller.md),
    so a user also wants to know how far a policy is from the jump-aware LQ optimum on the same seeds.
    Records of scenarios where ``other`` did not run get None.
    """
    cost = episode_costs(episodes)
    for rec in results:
        if rec.ratio_vs is None:
            rec.ratio_vs, rec.ratio_vs_ci95 = {}, {}
        assert rec.ratio_vs_ci95 is not None
        rec.ratio_vs[other], rec.ratio_vs_ci95[other] = paired_cost_ratio(
            cost.get((rec.policy, rec.scenario)), cost.get((other, rec.scenario)))
