"""The clairvoyant reference: its replay in the env, the lower bound it is, and an independent check."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from baselines.registry import make_baseline
from benchmarks.hindsight import HindsightError, HindsightPolicy, episode_problem, solve_episode
from benchmarks.scenarios import Scenario, episode_cost, get_scenario
from mjs_env.protocol import VALIDATION_SEED0


def _unclipped_cost(policy, scenario: Scenario, seed: int) -> tuple[float, float]:
    """(env cost, unclipped cost sum dt ((|e|/e_scale)^2 + r_u (|u|/u_max)^2)) of one episode."""
    env = scenario.make_env()
    base = env.unwrapped
    obs, _ = env.reset(seed=seed)
    cost = unclipped = 0.0
    done, state, start = False, None, True
    while not done:
        a, state = policy.predict(obs, state=state, episode_start=np.array([start]))
        start = False
        obs, r, term, trunc, info = env.step(a)
        cost -= float(r)
        unclipped += base.dt * (np.sum(info["e"] ** 2) / base.e_scale**2
                                + base.r_u * np.sum(info["u"] ** 2) / base.u_max**2)
        done = term or trunc
    return cost, unclipped


@pytest.mark.parametrize("name", ["default", "fast-switching"])
def test_replayed_cost_equals_the_qp_objective(name: str) -> None:
    sc = get_scenario(name)
    pol = HindsightPolicy(sc.policy_config())
    assert pol.needs_episode_seed is True
    for seed in (VALIDATION_SEED0, VALIDATION_SEED0 + 1):
        pol.begin_episode(sc.make_env, seed)
        assert pol.problem is not None and pol.problem.horizon == 1000
        # No step reaches c_max, so the env's clipped cost is the unclipped one.
        assert np.max(pol.problem.step_costs(pol._a)) < pol.problem.c_max
        cost = episode_cost(pol, sc, seed)
        # Tolerance: the float32 action rounds u by ~6e-8 relative; measured deviations are <= 5e-8.
        assert cost == pytest.approx(pol.objective, rel=1e-6)
        assert pol.solve_info["solver_objective"] == pytest.approx(pol.objective, rel=1e-6)


def test_hindsight_is_a_lower_bound_on_jump_lq() -> None:
    for name, seeds in (("default", range(VALIDATION_SEED0, VALIDATION_SEED0 + 3)),
                        ("disturbance-switching", [VALIDATION_SEED0])):
        sc = get_scenario(name)
        hind = HindsightPolicy(sc.policy_config())
        lq = make_baseline("jump-lq", sc.policy_config())
        for seed in seeds:
            hind.begin_episode(sc.make_env, seed)
            cost_lq, unclipped_lq = _unclipped_cost(lq, sc, seed)
            cost_h, _ = _unclipped_cost(hind, sc, seed)
            # The QP optimum is below the unclipped cost of any admissible input sequence, jump-lq's
            # included (up to the solver's tolerance, far below the margins measured: > 100x).
            assert hind.objective <= unclipped_lq * (1 + 1e-9)
            assert cost_h <= cost_lq


def test_tiny_case_against_an_independent_model_and_solver() -> None:
    """25 steps with u_max = 2, so the input saturates: the affine map e(a) probed on the env itself
    (one episode per unit action), solved by scipy's bounded least squares."""
    K, seed = 25, VALIDATION_SEED0 + 7
    sc = Scenario("tiny", "", {"u_max": 2.0})

    def errors(a: np.ndarray) -> np.ndarray:
        env = sc.make_env(K)
        env.reset(seed=seed)
        return np.array([env.step(np.array([a_k], dtype=np.float64))[4]["e"][0] for a_k in a])

    e0 = errors(np.zeros(K))
    G = np.column_stack([errors(np.eye(K)[j]) - e0 for j in range(K)])
    env = sc.make_env(K)
    base = env.unwrapped
    w_e, w_u = np.sqrt(base.dt) / base.e_scale, np.sqrt(base.dt * base.r_u)
    ref = lsq_linear(np.vstack([w_e * G, w_u * np.eye(K)]), -np.concatenate([w_e * e0, np.zeros(K)]),
                     bounds=(-1.0, 1.0), tol=1e-14, lsmr_tol="auto", max_iter=10_000)
    assert ref.success and np.sum(np.abs(ref.x) >= 1 - 1e-9) >= 3  # the box is active
    problem = episode_problem(env, seed)
    assert problem.horizon == K
    a, info = solve_episode(problem)
    assert a[:, 0] == pytest.approx(ref.x, abs=1e-6)
    assert info["objective"] == pytest.approx(2 * ref.cost, rel=1e-8)
    # The extracted affine model agrees with the probed one.
    _, e_model = problem.simulate(np.zeros((K, 1)))
    assert e_model[:, 0] == pytest.approx(e0, rel=1e-10, abs=1e-10)


def test_predict_guards() -> None:
    sc = get_scenario("default")
    pol = HindsightPolicy(sc.policy_config())
    env = sc.make_env(30)
    obs, _ = env.reset(seed=VALIDATION_SEED0)
    with pytest.raises(HindsightError):
        pol.predict(obs)
    pol.begin_episode(lambda: sc.make_env(30), VALIDATION_SEED0)
    with pytest.raises(ValueError, match="one episode at a time"):
        pol.predict(np.stack([obs, obs]))
    a, _ = pol.predict(obs[None, :], episode_start=np.array([True]))
    assert a.shape == (1, 1) and a.dtype == np.float32
    for _ in range(29):
        obs = env.step(a[0])[0]
        a, _ = pol.predict(obs[None, :])
    obs = env.step(a[0])[0]
    with pytest.raises(HindsightError, match="past the solved horizon"):
        pol.predict(obs)
    # Played against another seed's episode it notices (the mode paths differ) and refuses.
    pol.begin_episode(sc.make_env, VALIDATION_SEED0)
    with pytest.raises(HindsightError, match="not the same episode"):
        episode_cost(pol, sc, VALIDATION_SEED0 + 1)
    with pytest.raises(TypeError, match="config"):
        HindsightPolicy("default")  # type: ignore[arg-type]
