"""The saturation flag, the gap split (design gap x information gap) and the cost split's coverage.

Every value is checked against an independent reference: a direct env loop written here (its own
count of the steps at the limit, from the actions; its own sum of the rewards) and the hindsight QP's
optimum read from :class:`benchmarks.hindsight.HindsightPolicy` itself. Episodes are short (100-150
steps, 2 seeds) so the file runs in seconds.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from benchmarks.compare import compare
from benchmarks.compare.gap import gap_policies
from benchmarks.compare.saturation import SATURATED_FRACTION, episode_saturation, saturation_note
from benchmarks.hindsight import HindsightPolicy
from benchmarks.metrics import MetricOptions, Trace
from benchmarks.policies import build_policy, parse_policy_spec
from benchmarks.scenarios import Scenario, get_scenario
from mjs_ism.cli import main as cli_main

SEEDS = [1_000_000, 1_000_001]
OPT = MetricOptions(transient=1.0)  # 1 s of transient: 150-step (1.5 s) episodes have 0.5 s after it


def specs(*names: str) -> list[Any]:
    return [parse_policy_spec(n) for n in names]


def tiny_u_max(u_max: float = 5.0) -> Scenario:
    """The paper's task with an actuator 20x weaker than the design expects of it (u_max 100)."""
    sc = get_scenario("default")
    return dataclasses.replace(sc, name=f"u_max-{u_max:g}", env_kwargs={**sc.env_kwargs, "u_max": u_max})


def direct_episode(policy: Any, scenario: Scenario, seed: int, steps: int, transient: float
                   ) -> tuple[float, float, float]:
    """One episode on the env by hand: (cost, time at the limit after ``transient``, its fraction).

    The limit is read from the action the policy returns (``|clip(a)| >= 1 - 1e-6``), not from the
    env's info, and the cost is the sum of the rewards, so nothing here goes through compare.
    """
    policy = copy.deepcopy(policy)
    env = scenario.make_env(steps)
    obs, _ = env.reset(seed=seed)
    dt = float(env.unwrapped.dt)
    state, start = None, np.array([True])
    cost, n_after, n_at, k = 0.0, 0, 0, 0
    while True:
        a, state = policy.predict(np.asarray(obs)[None], state=state, episode_start=start, deterministic=True)
        start = np.array([False])
        a = np.asarray(a, dtype=np.float32).reshape(-1)
        obs, r, terminated, truncated, _ = env.step(a)
        k += 1
        cost -= float(r)
        if k * dt > transient + 1e-9:
            n_after += 1
            n_at += bool(np.any(np.abs(np.clip(a, -1.0, 1.0)) >= 1.0 - 1e-6))
        if terminated or truncated:
            break
    env.close()
    return cost, n_at * dt, n_at / n_after if n_after else math.nan


def test_episode_saturation_counts_the_steps_after_the_transient_only() -> None:
    """A hand-made trace: limits before T_tr do not count, 1 - 1e-7 counts, 1 - 1e-5 does not."""
    dt, K, u_max = 0.5, 8, 2.0
    t = np.arange(K + 1) * dt  # steps end at 0.5 .. 4.0; T_tr = 1 s: steps 3..8 (3 s) are after it
    u = np.array([0.0, 2.0, -2.0, 2.0, -2.0 * (1 - 1e-7), 1.0, 2.0 * (1 - 1e-5), 0.0, 2.0])
    tr = Trace(t=t, e=np.zeros(K + 1), y=np.zeros(K + 1), y_h=np.ones(K + 1), u=u, mode=np.zeros(K + 1),
               jumps=np.zeros(K + 1), reward=np.zeros(K), dt=dt, u_max=u_max)
    got = episode_saturation(tr, MetricOptions(transient=1.0))
    assert got == {"saturated_time_s": 3 * dt, "saturated_fraction": 3 / 6}  # steps 3, 4 and 8
    short = episode_saturation(tr, MetricOptions(transient=10.0))
    assert short["saturated_time_s"] == 0.0 and math.isnan(short["saturated_fraction"])


def test_saturation_note_threshold_and_wording() -> None:
    assert saturation_note(0.1, SATURATED_FRACTION, 2, OPT) is None  # not above the threshold
    assert saturation_note(0.1, math.nan, 2, OPT) is None
    note = saturation_note(0.25, 0.5, 2, OPT)
    assert note == ("input at its limit 0.25 s after T_tr = 1 s (50% of that time; mean over 2 episodes; "
                    "flagged above 20%)")


def test_a_saturating_row_is_flagged_with_its_time_at_the_limit_from_a_direct_rollout() -> None:
    """jump-lq designed for u_max = 5 still rides the limit there; on the nominal task it does not."""
    weak, nominal = tiny_u_max(), get_scenario("default")
    comp = compare(specs("jump-lq"), [nominal, weak], SEEDS, "jump-lq", OPT, max_steps=150, progress=False,
                   workers=1)
    by = {r.scenario: r for r in comp.records}
    sat, ok = by[weak.name], by["default"]
    policy = build_policy(parse_policy_spec("jump-lq"), weak.policy_config())
    direct = [direct_episode(policy, weak, s, 150, OPT.transient) for s in SEEDS]
    assert sat.status == "ok (saturated)" and sat.saturated is True
    assert sat.saturated_time_s == pytest.approx(np.mean([d[1] for d in direct]), abs=1e-12)
    assert sat.saturated_fraction == pytest.approx(np.mean([d[2] for d in direct]), abs=1e-12)
    assert sat.saturated_fraction > SATURATED_FRACTION and sat.saturated_time_s > 0.1
    assert f"input at its limit {sat.saturated_time_s:.4g} s after T_tr = 1 s" in sat.reason
    assert sat.metrics["cost"].mean == pytest.approx(np.mean([d[0] for d in direct]), rel=1e-12)
    for ep in comp.episode_records:  # per episode too
        if ep.scenario == weak.name:
            assert ep.metrics["saturated_time_s"] == pytest.approx(direct[SEEDS.index(ep.seed)][1], abs=1e-12)
    policy = build_policy(parse_policy_spec("jump-lq"), nominal.policy_config())
    direct = [direct_episode(policy, nominal, s, 150, OPT.transient) for s in SEEDS]
    assert ok.status == "ok" and ok.reason == "" and ok.saturated is False
    assert ok.saturated_time_s == pytest.approx(np.mean([d[1] for d in direct]), abs=1e-12)
    assert ok.saturated_fraction is not None and ok.saturated_fraction <= SATURATED_FRACTION
    d = ok.to_dict()
    assert (d["saturated"], d["saturated_time_s"]) == (False, ok.saturated_time_s)


def test_gap_split_ratios_against_direct_costs_and_the_hindsight_optimum() -> None:
    steps, sc = 100, get_scenario("default")
    comp = compare(specs("gain=test_compare:make_gain"), [sc], SEEDS, "gain", max_steps=steps,
                   progress=False, workers=1, gap=True)
    assert [p.label for p in comp.policies] == ["gain", "jump-lq", "hindsight"]  # added, last
    cfg = sc.policy_config()
    cost = {name: np.mean([direct_episode(build_policy(parse_policy_spec(spec), cfg), sc, s, steps, 2.0)[0]
                           for s in SEEDS])
            for name, spec in (("gain", "test_compare:make_gain"), ("jump-lq", "jump-lq"))}
    objectives = []
    for s in SEEDS:
        h = HindsightPolicy(cfg)
        h.begin_episode(lambda: sc.make_env(steps), s)
        objectives.append(h.objective)
    cost["hindsight"] = float(np.mean(objectives))  # the QP optimum: the env cost to 1e-6 (docs)
    (split,) = comp.gap_split or []
    assert (split.scenario, split.yardstick, split.hindsight, split.note) == ("default", "jump-lq", "hindsight", "")
    assert split.yardstick_cost == pytest.approx(cost["jump-lq"], rel=1e-12)
    assert split.hindsight_cost == pytest.approx(cost["hindsight"], rel=1e-5)
    assert split.information_gap == pytest.approx(cost["jump-lq"] / cost["hindsight"], rel=1e-5)
    for rec in comp.records:
        assert rec.gap is not None
        assert rec.gap.to_yardstick == pytest.approx(cost[rec.policy] / cost["jump-lq"], rel=1e-12)
        assert rec.gap.to_hindsight == pytest.approx(cost[rec.policy] / cost["hindsight"], rel=1e-5)
        # policy / hindsight = design gap x information gap, exactly (means over the same seeds)
        assert rec.gap.to_hindsight == pytest.approx(rec.gap.to_yardstick * split.information_gap, rel=1e-12)
        assert split.design_gap[rec.policy] == rec.gap.to_yardstick
        lo, hi = rec.gap.to_hindsight_ci95 or (None, None)
        assert lo is not None and hi is not None and lo <= hi
    assert comp.gaps == [split.to_dict()]


def test_the_gap_split_calls_yardstick_for_and_reuses_named_policies(monkeypatch: pytest.MonkeyPatch) -> None:
    scenarios = [get_scenario("default"), get_scenario("mode-hidden")]
    pols, ys, hs = gap_policies(specs("Y=jump-lq", "H=hindsight"), scenarios)
    assert [p.label for p in pols] == ["Y", "H", "jump-lq-hidden"] and hs == "H"
    assert ys == {"default": "Y", "mode-hidden": "jump-lq-hidden"}
    import benchmarks.compare.gap as gap

    monkeypatch.setattr(gap, "yardstick_for", lambda config: "ism-lq")  # the constant may change
    pols, ys, _ = gap_policies(specs("zero=test_compare:make_zero"), scenarios[:1])
    assert [p.label for p in pols] == ["zero", "ism-lq", "hindsight"] and ys == {"default": "ism-lq"}


def test_the_gap_split_refuses_a_label_it_must_add(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    message = r"the yardstick 'jump-lq' must be added, but the label 'jump-lq' already names callable"
    with pytest.raises(ValueError, match=message + r" 'test_compare:make_zero'"):
        compare(specs("jump-lq=test_compare:make_zero"), [get_scenario("default")], SEEDS, "jump-lq",
                max_steps=20, progress=False, workers=1, gap=True)
    argv = ["compare", "jump-lq=test_compare:make_zero", "--gap", "--seeds", "1", "--max-steps", "20",
            "--no-progress", "--out", str(tmp_path / "c")]
    assert cli_main(argv) == 2  # refused before anything runs
    out = capsys.readouterr()
    assert "comparing" not in out.out and "gap split: the yardstick 'jump-lq' must be added" in out.err


def test_the_gap_split_where_the_yardstick_does_not_apply(monkeypatch: pytest.MonkeyPatch) -> None:
    """A yardstick that is n/a in a scenario: that scenario's split is None with the reason."""
    import benchmarks.compare.gap as gap

    monkeypatch.setattr(gap, "yardstick_for", lambda config: "jump-lq")  # needs the mode: n/a if hidden
    comp = compare(specs("zero=test_compare:make_zero"), [get_scenario("mode-hidden")], SEEDS[:1], "zero",
                   max_steps=20, progress=False, workers=1, gap=True)
    (split,) = comp.gap_split or []
    assert split.information_gap is None and split.yardstick_cost is None
    assert split.note.startswith("yardstick 'jump-lq' n/a: ")
    zero = next(r for r in comp.records if r.policy == "zero")
    assert zero.gap is not None and zero.gap.to_yardstick is None and zero.gap.to_hindsight is not None


def test_cli_gap_keys_and_their_absence_by_default(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["compare", "zero=test_compare:make_zero", "--reference", "zero", "--seeds", "2", "--max-steps",
            "100", "--workers", "1", "--no-progress", "--no-plots"]
    js = tmp_path / "plain.json"
    assert cli_main([*base, "--out", str(tmp_path / "a"), "--json", str(js)]) == 0
    plain = json.loads(js.read_text())
    assert "gap_split" not in plain and plain["meta"]["gap_split"] is False
    assert [r["policy"] for r in plain["results"]] == ["zero"]
    assert not any(k.startswith("ratio_to_") for k in plain["results"][0])
    capsys.readouterr()
    js = tmp_path / "gap.json"
    assert cli_main([*base, "--gap", "--out", str(tmp_path / "b"), "--json", str(js)]) == 0
    console = capsys.readouterr().out
    data = json.loads(js.read_text())
    (split,) = data["gap_split"]
    assert set(split) == {"scenario", "yardstick", "hindsight", "yardstick_cost", "hindsight_cost",
                          "information_gap", "information_gap_ci95", "design_gap", "note"}
    by = {r["policy"]: r for r in data["results"]}
    assert list(by) == ["zero", "jump-lq", "hindsight"]
    for r in by.values():
        assert r["ratio_to_hindsight"] == pytest.approx(r["cost_mean"] / split["hindsight_cost"], rel=1e-12)
        assert r["ratio_to_yardstick"] == pytest.approx(r["cost_mean"] / split["yardstick_cost"], rel=1e-12)
    assert split["information_gap"] == pytest.approx(split["yardstick_cost"] / split["hindsight_cost"], rel=1e-12)
    results = json.loads((tmp_path / "b" / "results.json").read_text())
    assert results["gap_split"] == data["gap_split"]
    assert "cost/yardstick" in console and "cost/hindsight" in console and "information gap" in console
    summary = (tmp_path / "b" / "summary.md").read_text()
    assert "cost/yardstick" in summary and "information gap (yardstick/hindsight)" in summary


def test_the_cost_split_covers_the_episodes_that_did_not_diverge() -> None:
    """cost_n counts every episode; the split's n only those that did not diverge (so it need not add up)."""
    comp = compare(specs("zero=test_compare:make_zero", "nan=test_compare:make_nan"), [get_scenario("default")],
                   SEEDS, "zero", max_steps=30, progress=False, workers=1)
    by = {r["policy"]: r for r in comp.results}
    assert by["nan"]["diverged"] == 2 and by["nan"]["cost_n"] == 2 and by["nan"]["cost_mean"] >= 1000
    for name in ("cost_transient", "cost_steady", "cost_after_jumps", "cost_rest"):
        assert by["nan"][f"{name}_n"] == 0 and by["zero"][f"{name}_n"] == 2
    z = by["zero"]
    assert z["cost_transient_mean"] + z["cost_after_jumps_mean"] + z["cost_rest_mean"] == pytest.approx(
        z["cost_mean"], rel=1e-12)
