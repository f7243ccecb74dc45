"""The actuator bound of the ISM synthesis (baselines/lmi_actuator.py, issue 18 item 3).

The user plant of tests/data/user-3state-unstable.yaml (3 states, 2 modes, mode 2 open-loop unstable,
u_max 100) is the one on which the unbounded design asked for |u1(0)| = 2008 and saturated for 9.8 s
of 10. ``fallback=False`` keeps the synthesis fast: on this plant the design's unscaled weights are
infeasible and SCS takes about a minute to say so (the registry's default path still tries it).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import mjs_env  # noqa: F401  (registers MJS-ISM-v0)
from baselines.lmi import synthesize
from baselines.lmi_actuator import (
    ActuatorBoundWarning,
    actuator_certificate,
    check_u_max,
    input_budget,
)
from baselines.registry import make_baseline
from benchmarks.scenarios import load_scenario_file

USER_PLANT = Path(__file__).parent / "data" / "user-3state-unstable.yaml"
FAST = {"fallback": False, "margin": 1e-3}


@pytest.fixture(scope="module")
def scenario():  # type: ignore[no-untyped-def]
    return load_scenario_file(USER_PLANT)


@pytest.fixture(scope="module")
def bounded(scenario):  # type: ignore[no-untyped-def]
    cfg = scenario.policy_config()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ActuatorBoundWarning)
        return synthesize(cfg.plant, dt=cfg.dt, u_max=cfg.u_max, **FAST)


def test_certificate_rechecked_in_numpy(scenario, bounded) -> None:  # type: ignore[no-untyped-def]
    plant = scenario.policy_config().plant
    rec = bounded.actuator
    assert rec["certified"] and rec["active"]
    budget = input_budget(plant, 100.0)
    assert budget.u1_max == pytest.approx(100.0 - budget.u2_max - budget.uh_max)
    K, Q = bounded.K, bounded.controller.certificates["Q"]
    E = rec["gamma"] * Q                               # E_i = {x : x^T E_i^-1 x <= 1}
    x0 = np.concatenate([plant.x0, [0.0]])
    assert x0 @ np.linalg.solve(E[plant.mode0], x0) <= 1.0          # x_bar(0) in the ellipsoid
    for i in range(plant.n_modes):
        assert np.all(np.linalg.eigvalsh(E[i]) > 0)
        bound = np.sqrt((K[i] @ E[i] @ K[i].T).item())   # max over E_i of |K_i x|
        assert bound <= budget.u1_max
        # the closed form is the maximum: sampled boundary points never exceed it, and reach it
        C = np.linalg.cholesky(E[i])
        v = np.random.default_rng(i).normal(size=(4000, C.shape[0]))
        pts = (v / np.linalg.norm(v, axis=1, keepdims=True)) @ C.T
        vals = np.abs(pts @ K[i].T)
        assert vals.max() <= bound * (1 + 1e-12) and vals.max() >= 0.9 * bound
    assert abs((K[plant.mode0] @ x0).item()) <= budget.u1_max  # so the first input is within the limit
    assert actuator_certificate(plant, K, Q, budget.u1_max, rec["gamma"])["ok"]
    assert bounded.status == "ok"


def test_unbounded_design_violates_the_bound(scenario) -> None:  # type: ignore[no-untyped-def]
    # Anti-test: the check fails on the design of before (u_max=None), as it must.
    cfg = scenario.policy_config()
    d = synthesize(cfg.plant, dt=cfg.dt, **FAST)
    assert d.actuator is None
    cert = actuator_certificate(cfg.plant, d.K, d.controller.certificates["Q"], 94.0)
    assert not cert["ok"] and cert["u1_at_0"] > 1000


def test_warns_when_the_bound_cannot_be_met(scenario) -> None:  # type: ignore[no-untyped-def]
    # u_max = 4 leaves u1_max < 0 after the switching term (2.5) and the compensation (2.8).
    cfg = scenario.policy_config()
    with pytest.warns(ActuatorBoundWarning, match="not certified"):
        d = synthesize(cfg.plant, dt=cfg.dt, u_max=4.0, **FAST)
    assert d.actuator is not None and d.actuator["certified"] is False
    assert "leaves nothing" in d.actuator["reason"]
    # u_max = 8: a budget of 2.7 that no guaranteed-cost weight of the path admits; only the feasibility
    # design (no cost) is certified: said loudly and recorded.
    with pytest.warns(ActuatorBoundWarning, match="certified with weights feasibility"):
        d = synthesize(cfg.plant, dt=cfg.dt, u_max=8.0, **FAST)
    assert d.actuator["certified"] is True and d.actuator["weights"] == "feasibility"
    assert d.actuator["u1_at_0"] <= d.actuator["budget"]["u1_max"]


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_u_max_is_a_value_error(scenario, bad: float) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="u_max: expected a finite float > 0"):
        synthesize(scenario.policy_config().plant, u_max=bad)
    with pytest.raises(ValueError, match="u_max"):
        check_u_max(bad)


def test_u_max_of_the_wrong_type_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="u_max"):
        check_u_max("100")


def test_user_plant_bounded_design_warns_and_stops_saturating(scenario) -> None:  # type: ignore[no-untyped-def]
    """3 validation seeds, 4 s. The floor of issue 18 is ism <= 20x jump-lq or a warning: the design's own
    weights admit no bounded solution here, so synthesize warns; the bounded ism never saturates, the
    unbounded one does."""
    from baselines.ism import ISMPolicy

    cfg = scenario.policy_config()
    with pytest.warns(ActuatorBoundWarning, match="cost weights admit no input-bounded solution"):
        d = synthesize(cfg.plant, dt=cfg.dt, u_max=cfg.u_max, **FAST)
    old = synthesize(cfg.plant, dt=cfg.dt, **FAST)

    def run(policy, seed: int) -> tuple[float, float]:  # type: ignore[no-untyped-def]
        env = scenario.make_env(max_steps=400)
        obs, _ = env.reset(seed=seed)
        state, start, total, peak, done = None, np.array([True]), 0.0, 0.0, False
        while not done:
            action, state = policy.predict(obs[None], state=state, episode_start=start)
            start = np.array([False])
            peak = max(peak, float(np.abs(action).max()))
            obs, r, term, trunc, _ = env.step(action[0])
            total -= float(r)
            done = term or trunc
        return total, peak

    lq = make_baseline("jump-lq", cfg)
    for seed in (2000000, 2000001, 2000002):
        c_lq, peak_lq = run(lq, seed)
        c_new, peak_new = run(ISMPolicy(cfg, d.L, d.K, name="ism"), seed)
        c_old, peak_old = run(ISMPolicy(cfg, old.L, old.K, name="ism"), seed)
        assert peak_lq < 1.0 and peak_new < 1.0 and peak_old == 1.0   # normalized action: 1 = u_max
        # Over 4 s the costs do not order the two designs on every seed (the unbounded one is 8487x
        # jump-lq over 10 s on validation seeds, the bounded 252x on test seeds: docs/synthesis.md 3.2);
        # neither is within 20x, which is why the warning is the floor here.
        assert c_new / c_lq > 20 and np.isfinite(c_new), (c_lq, c_new, c_old)
