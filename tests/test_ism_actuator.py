"""The actuator bound of the ISM synthesis (baselines/lmi_actuator.py, issue 18 item 3).

The bound runs only where the unbounded design's first input exceeds its budget, ``||K_m0 x_bar(0)|| >
u1_max``; there the nominal also gets the reference feedforward (docs/synthesis.md 3.2). On the Section 6
plant it does not run (39.9 < 98.3), so ``ism`` is the design of before. On the user plant of
tests/data/user-3state-unstable.yaml (3 states, 2 modes, mode 2 open-loop unstable, u_max 100) the
unbounded design asks for ``|u1(0)| = 2008``: the bound runs. ``fallback=False`` keeps the synthesis fast:
on this plant the design's unscaled weights are infeasible and SCS takes about a minute to say so (the
registry's default path still tries it). Designs are module fixtures, solved once.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import mjs_env  # noqa: F401  (registers MJS-ISM-v0)
from baselines.linear import reference_feedforward, steady_state_maps
from baselines.registry import ism_design, make_baseline
from benchmarks.scenarios import get_scenario, load_scenario_file

USER_PLANT = Path(__file__).parent / "data" / "user-3state-unstable.yaml"
FAST = {"fallback": False, "margin": 1e-3}


@pytest.fixture(scope="module")
def scenario():  # type: ignore[no-untyped-def]
    return load_scenario_file(USER_PLANT)


@pytest.fixture(scope="module")
def config(scenario):  # type: ignore[no-untyped-def]
    return scenario.policy_config()


@pytest.fixture(scope="module")
def unbounded(config):  # type: ignore[no-untyped-def]
    from baselines.ism_synthesis import synthesize

    return synthesize(config.plant, dt=config.dt, **FAST)


@pytest.fixture(scope="module")
def bounded(config):  # type: ignore[no-untyped-def]
    """The registry's (cached) ism design and the warnings its synthesis issued."""
    from baselines.lmi_actuator import ActuatorBoundWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        design = ism_design(config, **FAST)
    return design, [w for w in caught if issubclass(w.category, ActuatorBoundWarning)]


def test_default_plant_design_is_unchanged() -> None:
    """The activation check fails on the Section 6 plant: the ism gains are those of u_max=None, with no
    feedforward, and the check is recorded."""
    from baselines.ism_synthesis import synthesize
    from baselines.lmi_actuator import ActuatorBoundWarning

    cfg = get_scenario("default").policy_config()
    with warnings.catch_warnings():
        warnings.simplefilter("error", ActuatorBoundWarning)
        d = synthesize(cfg.plant, dt=cfg.dt, u_max=cfg.u_max)
    old = synthesize(cfg.plant, dt=cfg.dt, u_max=None)
    assert np.array_equal(d.K, old.K) and np.array_equal(d.L, old.L)
    assert d.feedforward is None and old.actuator is None
    rec = d.actuator
    assert rec["ran"] is False and rec["active"] is False and rec["feedforward"] is False
    assert rec["mode"] == "auto" and "not needed" in rec["reason"]
    x0 = np.concatenate([cfg.plant.x0, [0.0]])
    assert rec["first_input"] == pytest.approx(abs((d.K[cfg.plant.mode0] @ x0).item()))
    assert rec["first_input"] == pytest.approx(39.88, abs=0.01)
    assert rec["budget"]["u1_max"] == pytest.approx(98.29, abs=0.01)
    assert rec["first_input"] < rec["budget"]["u1_max"]
    assert d.to_dict()["feedforward"] is None


def test_user_plant_triggers_the_bound_and_the_feedforward(config, unbounded,  # type: ignore[no-untyped-def]
                                                           bounded) -> None:
    d, caught = bounded
    plant = config.plant
    rec = d.actuator
    x0 = np.concatenate([plant.x0, [0.0]])
    # The activation check, on the unbounded gains.
    assert rec["first_input"] == pytest.approx(abs((unbounded.K[plant.mode0] @ x0).item()))
    assert rec["first_input"] > 1000 > rec["budget"]["u1_max"]
    assert rec["ran"] and rec["active"] and rec["feedforward"] and rec["certified"]
    assert rec["weights"] == {"xi_weight_factor": 0.1, "u_weight_factor": 10.0}
    assert d.status == "ok" and not np.array_equal(d.K, unbounded.K)
    # The feedforward is N_i = U_i - K_i [X_i; 0] of the final gains: u = u_ss at x_ss.
    np.testing.assert_allclose(d.feedforward, reference_feedforward(plant, d.K))
    X, U = steady_state_maps(plant)
    for i in range(plant.n_modes):
        x_ss = np.concatenate([X[i] @ plant.y_h, [0.0]])
        np.testing.assert_allclose(d.K[i] @ x_ss + d.feedforward[i] @ plant.y_h, U[i] @ plant.y_h, atol=1e-9)
    # The registry's ism carries it (the cached design).
    pol = make_baseline("ism", config, synthesis={**FAST})
    np.testing.assert_allclose(pol.feedforward, d.feedforward)
    # Said loudly: the design's own weights admit no bounded solution here.
    assert any("cost weights admit no input-bounded solution" in str(w.message) for w in caught)


def test_certificate_rechecked_in_numpy(config, unbounded, bounded) -> None:  # type: ignore[no-untyped-def]
    from baselines.lmi_actuator import actuator_certificate, input_budget, steady_offset

    d, _ = bounded
    plant = config.plant
    rec = d.actuator
    budget = input_budget(plant, 100.0)
    offset, u_ss_max = steady_offset(plant)
    assert budget.u1_max == pytest.approx(100.0 - budget.u2_max - budget.uh_max)
    assert u_ss_max == pytest.approx(4.2) and rec["budget"]["u1_ff_max"] == pytest.approx(budget.u1_max - 4.2)
    u1_ff = rec["budget"]["u1_ff_max"]
    K, Q = d.K, d.controller.certificates["Q"]
    E = rec["gamma"] * Q                               # E_i = {x : x^T E_i^-1 x <= 1}
    assert offset @ np.linalg.solve(E[plant.mode0], offset) <= 1.0      # x_bar(0) - x_ss in the ellipsoid
    for i in range(plant.n_modes):
        assert np.all(np.linalg.eigvalsh(E[i]) > 0)
        bound = np.sqrt((K[i] @ E[i] @ K[i].T).item())   # max over E_i of |K_i x|
        assert bound <= u1_ff
        # the closed form is the maximum: sampled boundary points never exceed it, and reach it
        C = np.linalg.cholesky(E[i])
        v = np.random.default_rng(i).normal(size=(4000, C.shape[0]))
        pts = (v / np.linalg.norm(v, axis=1, keepdims=True)) @ C.T
        vals = np.abs(pts @ K[i].T)
        assert vals.max() <= bound * (1 + 1e-12) and vals.max() >= 0.9 * bound
    # so the first nominal input, feedforward included, is within the budget
    m0 = plant.mode0
    assert abs((K[m0] @ np.concatenate([plant.x0, [0.0]]) + d.feedforward[m0] @ plant.y_h).item()) \
        <= budget.u1_max
    assert actuator_certificate(plant, K, Q, u1_ff, rec["gamma"], x0=offset)["ok"]
    # Anti-test: the unbounded design fails the same check with its own certificate, at any level.
    cert = actuator_certificate(plant, unbounded.K, unbounded.controller.certificates["Q"], u1_ff, x0=offset)
    assert not cert["ok"] and cert["bound"].max() > 10 * u1_ff


def test_bounded_ism_does_not_saturate(scenario, config, unbounded, bounded) -> None:  # type: ignore[no-untyped-def]
    """One validation seed, 2 s (the transient, where the unbounded design sits at the limit)."""
    from baselines.ism import ISMPolicy

    d, _ = bounded

    def peak(policy) -> float:  # type: ignore[no-untyped-def]
        env = scenario.make_env(max_steps=200)
        obs, _ = env.reset(seed=2000000)
        state, start, top, done = None, np.array([True]), 0.0, False
        while not done:
            action, state = policy.predict(obs[None], state=state, episode_start=start)
            start = np.array([False])
            top = max(top, float(np.abs(action).max()))
            obs, _, term, trunc, _ = env.step(action[0])
            done = term or trunc
        return top

    # normalized action: 1 = u_max
    assert peak(ISMPolicy(config, d.L, d.K, feedforward=d.feedforward, name="ism")) < 1.0
    assert peak(ISMPolicy(config, unbounded.L, unbounded.K, name="ism")) == 1.0   # anti-test


def test_forced_and_refused(config, unbounded) -> None:  # type: ignore[no-untyped-def]
    from baselines.ism_synthesis import synthesize
    from baselines.lmi_actuator import ActuatorBoundWarning, bound_input

    plant = config.plant
    # u_max = 8 leaves 8 - 2.5 - 2.84 - 4.2 < 0 for K x: the forced bound cannot be met, said loudly.
    with pytest.warns(ActuatorBoundWarning, match="leaves nothing"):
        ctrl, rec = bound_input(plant, unbounded.controller, 8.0, {}, mode="always")
    assert rec["ran"] and rec["certified"] is False and ctrl is unbounded.controller
    assert rec["mode"] == "always"
    with pytest.raises(ValueError, match="actuator"):
        bound_input(plant, unbounded.controller, 100.0, {}, mode="sometimes")
    with pytest.raises(ValueError, match="actuator"):
        synthesize(plant, u_max=100.0, actuator="sometimes")
    with pytest.raises(ValueError, match="needs u_max"):
        synthesize(plant, u_max=None, actuator="always")


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_u_max_is_a_value_error(scenario, bad: float) -> None:  # type: ignore[no-untyped-def]
    from baselines.ism_synthesis import synthesize
    from baselines.lmi_actuator import check_u_max

    with pytest.raises(ValueError, match="u_max: expected a finite float > 0"):
        synthesize(scenario.policy_config().plant, u_max=bad)
    with pytest.raises(ValueError, match="u_max"):
        check_u_max(bad)


def test_u_max_of_the_wrong_type_is_a_type_error() -> None:
    from baselines.lmi_actuator import check_u_max

    with pytest.raises(TypeError, match="u_max"):
        check_u_max("100")
