"""The gap split: a policy's distance to hindsight = its design gap x the task's information gap.

For every scenario, on the same seeds (DESIGN-NOTES 8 and 10):

* the **design gap** of a policy is ``cost / yardstick cost``, the yardstick being the strongest causal
  model-based policy we have for the task (:func:`benchmarks.yardsticks.yardstick_for` of the
  scenario's nominal config);
* the **information gap** is ``yardstick cost / hindsight cost``, ``hindsight`` being the clairvoyant
  QP of each episode (:mod:`benchmarks.hindsight`): what knowing the future is worth to the yardstick.
  If the yardstick is the causal optimum, no causal policy can close it; otherwise part of it is the
  yardstick's own design, and a better causal design would shrink that part;
* ``cost / hindsight cost = design gap x information gap`` (exactly: all three are means over the
  same seeds).

:func:`gap_policies` adds the yardstick and ``hindsight`` to a policy list where they are not named;
:func:`split_gaps` computes the ratios from a comparison's records.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from benchmarks.compare.aggregation import episode_costs, paired_cost_ratio
from benchmarks.compare.records import EpisodeRecord, GapRatios, GapSplit, PolicyResult
from benchmarks.compare.tasks import policy_config
from benchmarks.policies import HINDSIGHT, PolicySpec, parse_policy_spec
from benchmarks.scenarios import Scenario
from benchmarks.yardsticks import yardstick_for

__all__ = ["gap_policies", "split_gaps"]


def _find_or_add(specs: list[PolicySpec], kind: str, target: str, what: str) -> str:
    """The label of the spec of ``kind``/``target`` in ``specs``; appended, labelled ``target``, if absent."""
    for s in specs:
        if s.kind == kind and s.target == target:
            return s.label
    taken = next((s for s in specs if s.label == target), None)
    if taken is not None:
        raise ValueError(f"gap split: the {what} {target!r} must be added, but the label {target!r} already "
                         f"names {taken.kind} {taken.target!r}; rename that policy (LABEL=SPEC)")
    try:
        spec = parse_policy_spec(target)
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise ValueError(f"gap split: the {what} {target!r} cannot be run: {exc}") from exc
    specs.append(spec)
    return spec.label


def gap_policies(policies: Sequence[PolicySpec], scenarios: Sequence[Scenario]
                 ) -> tuple[list[PolicySpec], dict[str, str], str]:
    """The policies with every scenario's yardstick and ``hindsight`` added where they are not named.

    A policy counts as named by what it runs (a baseline of that name, any ``hindsight`` spec), whatever
    its label. Added ones go last, labelled by their name.

    Parameters
    ----------
    policies : sequence of PolicySpec
        The policies asked for.
    scenarios : sequence of Scenario
        The scenarios; each one's yardstick is ``yardstick_for(scenario's nominal config)``.

    Returns
    -------
    policies : list of PolicySpec
        ``policies`` plus the added ones.
    yardsticks : dict
        Scenario name -> label of its yardstick row.
    hindsight : str
        Label of the hindsight row.

    Raises
    ------
    ValueError
        A policy to add whose name is already the label of another policy, or a yardstick name that is
        not a known baseline.
    """
    specs = list(policies)
    yardsticks = {sc.name: _find_or_add(specs, "baseline", yardstick_for(policy_config(sc)), "yardstick")
                  for sc in scenarios}
    hindsight = _find_or_add(specs, "hindsight", HINDSIGHT, "clairvoyant bound")
    return specs, yardsticks, hindsight


def split_gaps(results: Sequence[PolicyResult], episodes: Sequence[EpisodeRecord],
               yardsticks: Mapping[str, str], hindsight: str) -> list[GapSplit]:
    """Set every record's :class:`GapRatios` and return one :class:`GapSplit` per scenario.

    Parameters
    ----------
    results : sequence of PolicyResult
        The records of a comparison (modified: ``gap`` is set on each).
    episodes : sequence of EpisodeRecord
        Its episodes (the per-seed costs, divergence penalty included).
    yardsticks : mapping
        Scenario name -> label of its yardstick row (:func:`gap_policies`), in scenario order.
    hindsight : str
        Label of the hindsight row.

    Returns
    -------
    list of GapSplit
        One per scenario of ``yardsticks``; where the yardstick or hindsight did not run there, its costs
        and ratios are None and ``note`` says why.
    """
    cost = episode_costs(episodes)
    by_key = {(r.policy, r.scenario): r for r in results}
    splits = []
    for name, ystick in yardsticks.items():
        y_cost, h_cost = cost.get((ystick, name)), cost.get((hindsight, name))
        notes = [f"{what} {label!r} {rec.status}: {rec.reason}" for what, label in
                 (("yardstick", ystick), ("hindsight", hindsight))
                 if (rec := by_key.get((label, name))) is not None and not rec.ran]
        split = GapSplit(name, ystick, hindsight, note="; ".join(notes))
        if y_cost:
            split.yardstick_cost = by_key[(ystick, name)].mean("cost")
        if h_cost:
            split.hindsight_cost = by_key[(hindsight, name)].mean("cost")
        split.information_gap, split.information_gap_ci95 = paired_cost_ratio(y_cost, h_cost)
        for rec in results:
            if rec.scenario != name:
                continue
            mine = cost.get((rec.policy, name))
            to_y, to_y_ci = paired_cost_ratio(mine, y_cost)
            to_h, to_h_ci = paired_cost_ratio(mine, h_cost)
            rec.gap = GapRatios(to_y, to_y_ci, to_h, to_h_ci)
            split.design_gap[rec.policy] = to_y
        splits.append(split)
    return splits

