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


@pytest.mark.parametrize(("name", "n_seeds"), [("default", 2), ("fast-switching", 2), ("perturbed-plant", 1),
                                             ("mode-hidden", 1), ("y_h-range", 1)])
def test_replayed_cost_equals_the_qp_objective(name: str, n_seeds: int) -> None:
    sc = get_scenario(name)
    pol = HindsightPolicy(sc.policy_config())
    assert pol.needs_episode_seed is True
    for seed in range(VALIDATION_SEED0, VALIDATION_SEED0 + n_seeds):
        pol.begin_episode(sc.make_env, seed)
        assert pol.problem is not None and pol.problem.horizon == 1000
        # No step reaches c_max, so the env's clipped cost is the unclipped one.
        assert np.max(pol.problem.step_costs(pol._a)) < pol.problem.c_max
        cost = episode_cost(pol, sc, seed)
        # Tolerance: the float32 action rounds u by ~6e-8 relative; measured deviations are <= 2.2e-7.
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


@pytest.mark.parametrize("name", ["fast-switching", "disturbance-switching", "random-x0"])
def test_the_recovered_future_is_the_episode(name: str) -> None:
    """Modes, jump instants, d and sigma as the env reports them when stepped (any actions: they do
    not depend on them), and the model's state path equal to the env's for the same inputs."""
    sc, seed = get_scenario(name), VALIDATION_SEED0 + 4
    problem = episode_problem(sc.make_env(), seed)
    env = sc.make_env()
    _, info = env.reset(seed=seed)
    assert info["mode"] == problem.modes[0]
    a = np.random.default_rng(0).uniform(-1, 1, (problem.horizon, 1))
    Z, e = problem.simulate(a)
    n = sc.policy_config().plant.n_aug
    for k in range(problem.horizon):
        info = env.step(a[k])[4]
        assert info["mode"] == problem.modes[k + 1] and info["jumps"] == problem.jumps[k]
        assert np.array_equal(info["d"], problem.d[k])
        in_step = (problem.jump_times > k * env.unwrapped.dt) & (problem.jump_times <= (k + 1) * env.unwrapped.dt)
        assert np.sum(in_step) == problem.jumps[k]
        assert info["x_bar"] == pytest.approx(Z[k, :n], rel=1e-9, abs=1e-9)
        assert info["sigma"] == pytest.approx(Z[k, n:], rel=1e-9, abs=1e-12)
        assert info["e"] == pytest.approx(e[k], rel=1e-9, abs=1e-9)
    assert len(problem.jump_times) == problem.jumps.sum()
    assert problem.jumps.sum() > (10 if name == "fast-switching" else 0)
    assert np.all(np.diff(problem.jump_times) > 0)
    if len(problem.jump_modes):
        assert problem.jump_modes[-1] == problem.modes[-1]


def test_two_steps_against_brute_force() -> None:
    """K = 2 with u_max = 20 (optimum measured at a = (-1, -0.431): one input at the bound, one inside):
    the best point of a 2001 x 2001 grid of [-1, 1]^2, the cost evaluated from the affine error."""
    K, seed = 2, VALIDATION_SEED0 + 11
    sc = Scenario("tiny2", "", {"u_max": 20.0})
    problem = episode_problem(sc.make_env(K), seed)
    a, info = solve_episode(problem)
    grid = np.linspace(-1.0, 1.0, 2001)
    A0, A1 = np.meshgrid(grid, grid, indexing="ij")
    # e is affine in a: e(a) = e(0) + a_0 g_0 + a_1 g_1, evaluated on the whole grid at once.
    _, e_zero = problem.simulate(np.zeros((K, 1)))
    g = [problem.simulate(np.eye(K)[j][:, None])[1] - e_zero for j in range(K)]
    J = np.zeros_like(A0)
    for k in range(K):
        e_k = e_zero[k, 0] + A0 * g[0][k, 0] + A1 * g[1][k, 0]
        J += problem.dt * ((e_k / problem.e_scale) ** 2 + problem.r_u * (A0 if k == 0 else A1) ** 2)
    best = np.unravel_index(np.argmin(J), J.shape)
    assert np.sum(np.abs(a) >= 1 - 1e-9) == 1  # the box binds for one input only
    assert info["objective"] <= J[best] * (1 + 1e-9)  # 1e-9: the interior-point solver's tolerance
    # The grid's spacing is 1e-3: its optimum is within the curvature times (5e-4)^2 of the true one.
    assert a[:, 0] == pytest.approx([grid[best[0]], grid[best[1]]], abs=1.5e-3)
    assert J[best] == pytest.approx(info["objective"], rel=1e-5)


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
