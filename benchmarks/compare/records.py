"""Typed records of a comparison, and the one place they become the public JSON layout.

:class:`PolicyResult` is one (policy, scenario) row; :class:`EpisodeRecord` one episode;
:class:`Comparison` everything a run produced. Code reads their attributes; :meth:`PolicyResult.to_dict`
and :meth:`EpisodeRecord.to_dict` write the flat keys of ``results.json`` and ``--json`` (``iae_mean``,
``cost_diff_vs_expert_ci95``, ...), which are a public contract: docs/compare.md lists them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from benchmarks.metrics import MetricOptions, Trace
from benchmarks.policies import PolicySpec
from benchmarks.scenarios import Scenario

__all__ = ["Comparison", "EpisodeRecord", "GapRatios", "GapSplit", "PolicyResult", "Stat"]


@dataclass(frozen=True)
class Stat:
    """Mean, sample std, 95% t-interval of the mean and the number of finite values."""

    mean: float
    std: float
    ci95: list[float]
    n: int

    @classmethod
    def of(cls, d: Mapping[str, Any]) -> Stat:
        """From the dict of :func:`benchmarks.metrics.mean_ci` or ``paired_difference``."""
        return cls(float(d["mean"]), float(d["std"]), [float(v) for v in d["ci95"]], int(d["n"]))

    def to_dict(self) -> dict[str, Any]:
        return {"mean": self.mean, "std": self.std, "ci95": list(self.ci95), "n": self.n}


@dataclass(frozen=True)
class GapRatios:
    """One row's cost against its scenario's causal yardstick and against hindsight (the gap split).

    Attributes
    ----------
    to_yardstick, to_yardstick_ci95 : float or None, list or None
        Mean cost / mean cost of the scenario's yardstick on the same seeds (the policy's *design gap*),
        with its paired bootstrap 95% interval; None where either did not run.
    to_hindsight, to_hindsight_ci95 : float or None, list or None
        Mean cost / mean cost of ``hindsight`` on the same seeds: ``to_yardstick`` times the scenario's
        information gap (exactly, the means being over the same seeds).
    """

    to_yardstick: float | None = None
    to_yardstick_ci95: list[float] | None = None
    to_hindsight: float | None = None
    to_hindsight_ci95: list[float] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"ratio_to_yardstick": self.to_yardstick, "ratio_to_yardstick_ci95": self.to_yardstick_ci95,
                "ratio_to_hindsight": self.to_hindsight, "ratio_to_hindsight_ci95": self.to_hindsight_ci95}


@dataclass
class GapSplit:
    """The gap split of one scenario: policy / hindsight = design gap x information gap.

    Attributes
    ----------
    scenario : str
        Scenario name.
    yardstick, hindsight : str
        Labels of the rows used as the causal yardstick (``benchmarks.yardsticks.yardstick_for`` of the
        scenario's nominal config) and as the clairvoyant bound.
    yardstick_cost, hindsight_cost : float or None
        Their mean cost over the seeds (None where that row did not run).
    information_gap, information_gap_ci95 : float or None, list or None
        ``yardstick_cost / hindsight_cost`` with its paired bootstrap interval: what knowing the future
        is worth to the yardstick (an upper bound on what it is worth to the best causal policy, which
        no causal policy can close; a better causal design would shrink the rest).
    design_gap : dict
        Policy label -> its cost / ``yardstick_cost`` (``GapRatios.to_yardstick``), None where n/a.
    note : str
        Why the split is missing or partial ("" otherwise).
    """

    scenario: str
    yardstick: str
    hindsight: str
    yardstick_cost: float | None = None
    hindsight_cost: float | None = None
    information_gap: float | None = None
    information_gap_ci95: list[float] | None = None
    design_gap: dict[str, float | None] = field(default_factory=dict)
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The public layout of one ``gap_split`` entry."""
        return {"scenario": self.scenario, "yardstick": self.yardstick, "hindsight": self.hindsight,
                "yardstick_cost": self.yardstick_cost, "hindsight_cost": self.hindsight_cost,
                "information_gap": self.information_gap, "information_gap_ci95": self.information_gap_ci95,
                "design_gap": dict(self.design_gap), "note": self.note}


@dataclass
class PolicyResult:
    """One policy in one scenario.

    Attributes
    ----------
    policy, scenario, kind, spec : str
        Label, scenario name, spec kind and target.
    status : str
        ``"ok"``, ``"ok (saturated)"`` (input at its limit more than
        :data:`~benchmarks.compare.saturation.SATURATED_FRACTION` of the time after the transient),
        ``"ok (some diverged)"``, ``"diverged"``, ``"n/a"`` (does not apply) or ``"error"``.
    reason : str
        Why it is n/a, an error or saturated ("" otherwise).
    episodes : int
        Episodes run (0 when it did not run).
    diverged_seeds : list of int
        Seeds whose episode diverged.
    metrics : dict
        Metric name (every entry of :data:`benchmarks.metrics.METRICS`) -> :class:`Stat` over seeds.
    peak_abs_u : float or None
        Largest ``|u|`` over the episodes that did not diverge.
    ratio, ratio_ci95 : float or None, list or None
        Mean cost / mean cost of the reference on the same seeds, with its paired bootstrap interval.
    paired : dict or None
        Metric name -> :class:`Stat` of the per-seed differences against the reference; None when
        the reference did not run in this scenario (``reference_note`` says why).
    ratio_vs, ratio_vs_ci95 : dict or None
        Cost ratios against the ``also_vs`` policies (None: none were asked for).
    saturated : bool or None
        Whether the input sat at its limit more than the threshold fraction of the time after the
        transient (mean over the non-diverged episodes; also for a row with some diverged episodes,
        whose status stays ``"ok (some diverged)"``). None where it did not run.
    saturated_time_s, saturated_fraction : float or None
        Time at the limit after the transient, s, and its fraction of that time, means over the
        non-diverged episodes (:mod:`benchmarks.compare.saturation`).
    gap : GapRatios or None
        The row's ratios to the yardstick and to hindsight (None: no gap split was asked for).
    warning : str
        "" or why the row may not mean what it seems: a trained agent scored on another plant than the
        one its ``run.json`` or card says it was trained on (:func:`benchmarks.policies.off_training_plant`).
    """

    policy: str
    scenario: str
    kind: str
    spec: str
    status: str
    reason: str = ""
    episodes: int = 0
    diverged_seeds: list[int] = field(default_factory=list)
    metrics: dict[str, Stat] = field(default_factory=dict)
    peak_abs_u: float | None = None
    ratio: float | None = None
    ratio_ci95: list[float] | None = None
    paired: dict[str, Stat] | None = None
    reference_note: str | None = None
    ratio_vs: dict[str, float | None] | None = None
    ratio_vs_ci95: dict[str, list[float] | None] | None = None
    saturated: bool | None = None
    saturated_time_s: float | None = None
    saturated_fraction: float | None = None
    gap: GapRatios | None = None
    warning: str = ""

    @property
    def ran(self) -> bool:
        """Whether it ran episodes (false for n/a and error rows)."""
        return self.episodes > 0

    @property
    def diverged(self) -> int | None:
        return len(self.diverged_seeds) if self.ran else None

    def mean(self, name: str) -> float | None:
        """Mean of metric ``name`` over seeds (None where it did not run or the metric is unknown)."""
        s = self.metrics.get(name)
        return None if s is None else s.mean

    def ci95(self, name: str) -> list[float] | None:
        s = self.metrics.get(name)
        return None if s is None else s.ci95

    def diff_mean(self, name: str) -> float | None:
        """Mean per-seed difference of ``name`` against the reference (None without one)."""
        s = (self.paired or {}).get(name)
        return None if s is None else s.mean

    def diff_ci95(self, name: str) -> list[float] | None:
        s = (self.paired or {}).get(name)
        return None if s is None else s.ci95

    def to_dict(self) -> dict[str, Any]:
        """The public layout of one ``results`` entry (the keys and their order of ``results.json``)."""
        d: dict[str, Any] = {"policy": self.policy, "scenario": self.scenario, "kind": self.kind,
                             "spec": self.spec, "status": self.status, "reason": self.reason}
        if not self.ran:
            d.update({"episodes": 0, "diverged": None, "return_mean": None, "iae_mean": None,
                      "iae_ci95": None, "mean_abs_e_after_transient": None, "peak_abs_u": None,
                      "cost_ratio_vs_expert": None})
        else:
            d["episodes"] = self.episodes
            d["diverged"] = self.diverged
            d["divergence_rate"] = len(self.diverged_seeds) / self.episodes
            d["diverged_seeds"] = list(self.diverged_seeds)
            for name, s in self.metrics.items():
                d[f"{name}_mean"], d[f"{name}_std"] = s.mean, s.std
                d[f"{name}_ci95"], d[f"{name}_n"] = list(s.ci95), s.n
            d["mean_abs_e_after_transient"] = self.mean("mean_abs_e_after_transient")
            d["peak_abs_u"] = self.peak_abs_u
            d["cost_ratio_vs_expert"] = self.ratio
            d["cost_ratio_vs_expert_ci95"] = self.ratio_ci95
            if self.paired is not None:
                for name, s in self.paired.items():
                    d[f"{name}_diff_vs_expert_mean"] = s.mean
                    d[f"{name}_diff_vs_expert_ci95"] = list(s.ci95)
                d["paired_vs_expert"] = {name: s.to_dict() for name, s in self.paired.items()}
            else:
                d["reference_note"] = self.reference_note
        if self.ratio_vs is not None:
            d["cost_ratio_vs"] = dict(self.ratio_vs)
            d["cost_ratio_vs_ci95"] = dict(self.ratio_vs_ci95 or {})
        d["saturated"] = self.saturated
        d["saturated_time_s"] = self.saturated_time_s
        d["saturated_fraction"] = self.saturated_fraction
        if self.gap is not None:
            d.update(self.gap.to_dict())
        d["warning"] = self.warning
        return d


@dataclass
class EpisodeRecord:
    """One episode: who, where, which seed, how it ended, and its metrics (:func:`episode_metrics`)."""

    policy: str
    scenario: str
    seed: int
    end: str
    metrics: dict[str, float]

    @property
    def diverged(self) -> bool:
        return bool(self.metrics.get("diverged"))

    def value(self, name: str) -> float:
        return float(self.metrics.get(name, math.nan))

    def to_dict(self) -> dict[str, Any]:
        """The public layout of one ``episodes`` row."""
        return {"policy": self.policy, "scenario": self.scenario, "seed": self.seed, "end": self.end,
                **self.metrics}


@dataclass
class Comparison:
    """Everything a comparison produced.

    ``records`` and ``episode_records`` are the typed results; ``results`` and ``episodes`` are their
    public dict layout (what ``results.json`` holds).
    """

    policies: list[PolicySpec]
    reference: str
    scenarios: list[Scenario]
    seeds: list[int]
    options: MetricOptions
    records: list[PolicyResult]
    episode_records: list[EpisodeRecord]
    traces: dict[tuple[str, str], dict[int, Trace]]
    elapsed_s: float
    notes: list[str]
    secondary: list[str] = field(default_factory=list)  # policies of the extra cost_ratio_vs columns
    gap_split: list[GapSplit] | None = None  # one per scenario; None: no gap split was asked for

    @property
    def results(self) -> list[dict[str, Any]]:
        return [r.to_dict() for r in self.records]

    @property
    def gaps(self) -> list[dict[str, Any]] | None:
        """The public layout of :attr:`gap_split` (the ``gap_split`` key of the JSON), or None."""
        return None if self.gap_split is None else [g.to_dict() for g in self.gap_split]

    @property
    def episodes(self) -> list[dict[str, Any]]:
        return [e.to_dict() for e in self.episode_records]

    @property
    def failed(self) -> list[PolicyResult]:
        """Rows with status "error": a policy that could not be built or loaded, or whose predict raised."""
        return [r for r in self.records if r.status == "error"]

