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

__all__ = ["Comparison", "EpisodeRecord", "PolicyResult", "Stat"]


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


@dataclass
class PolicyResult:
    """One policy in one scenario.

    Attributes
    ----------
    policy, scenario, kind, spec : str
        Label, scenario name, spec kind and target.
    status : str
        ``"ok"``, ``"ok (some diverged)"``, ``"diverged"``, ``"n/a"`` (does not apply) or ``"error"``.
    reason : str
        Why it is n/a or an error ("" otherwise).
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

    @property
    def results(self) -> list[dict[str, Any]]:
        return [r.to_dict() for r in self.records]

    @property
    def episodes(self) -> list[dict[str, Any]]:
        return [e.to_dict() for e in self.episode_records]

    @property
    def failed(self) -> list[PolicyResult]:
        """Rows with status "error": a policy that could not be built or loaded, or whose predict raised."""
        return [r for r in self.records if r.status == "error"]

