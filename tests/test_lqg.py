"""jump-lqg: the disturbance feedforward against brute-force dynamic programming, the filter against the
simulator's true disturbance states, the certificate against a power iteration, and its errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.linalg import expm

import mjs_env
from baselines.lqg import LQG_DEFAULTS, LQGPolicy, d_step, design_plant, jump_lqg, task_plant
from baselines.registry import lqg_design, make_baseline
from baselines.stability import jump_probabilities
from benchmarks.scenarios import episode_cost, get_scenario
from mjs_env import MJSPlant

VALIDATION = 2_000_000


def _disturbed_scalar_plant() -> MJSPlant:
    """Two modes, scalar state, a damped harmonic exosystem and a bounded d, both entering the state."""
    return MJSPlant(A=np.array([[[-1.0]], [[0.5]]]), B=np.array([[[1.0]], [[2.0]]]),
                    C=np.array([[[1.0]], [[0.5]]]), C_d=np.array([[[0.5]], [[1.0]]]),
                    D=np.array([[[1.0]], [[2.0]]]), D_d=np.zeros((2, 1, 1)), E_d=np.zeros((2, 1, 1)),
                    W=np.array([[[0.0, 2.0], [-2.0, -0.5]], [[0.0, 3.0], [-3.0, -0.2]]]),
                    V=np.array([[[1.0, 0.0]], [[1.0, 0.5]]]), Pi=np.array([[-2.0, 2.0], [1.0, -1.0]]),
                    x0=np.array([1.0]), sigma0=np.array([0.5, 0.0]), y_h=np.array([1.0]))


def _extended_held_model(pl: MJSPlant, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Written out for the test: the held ZOH of z = [x, xi, sigma, d, 1] (reference folded into the
    constant state), input u, per mode; and the target rows. No code shared with baselines.lqg."""
    N = pl.n_modes
    A = np.zeros((N, 6, 6))
    B = np.zeros((N, 6, 1))
    y = float(pl.y_h[0])
    for i in range(N):
        c = np.zeros((7, 7))  # [x, xi, s1, s2, d, 1, u]
        c[0, 0] = pl.A[i, 0, 0]
        c[0, 2:4] = pl.C[i, 0, 0] * pl.V[i, 0]
        c[0, 4] = pl.C_d[i, 0, 0]
        c[0, 6] = pl.B[i, 0, 0]
        c[1, 0] = pl.D[i, 0, 0]
        c[1, 5] = -y
        c[2:4, 2:4] = pl.W[i]
        E = expm(c * dt)
        A[i], B[i] = E[:6, :6], E[:6, 6:]
    return A, B, jump_probabilities(pl.Pi, dt)


def test_disturbance_feedforward_matches_backward_dynamic_programming() -> None:
    # Brute force: iterate the Bellman recursion of the finite-horizon problem on the extended state
    # z = [x_bar, sigma, d, 1] backwards until the first-step gain stops moving; its blocks are K, N_w and
    # N_ff y_h of the infinite-horizon law (the uncontrollable part of the value function grows with the
    # horizon, the gain converges).
    pl = _disturbed_scalar_plant()
    dt = 0.05
    design = jump_lqg(pl, dt, u_max=1.0, e_scale=1.0, r_u=0.1, jumps="held", xi_weight=0.1)
    Q, R = design.lq.Q, design.lq.R
    A, B, Pm = _extended_held_model(pl, dt)
    N = 2
    x_ss = np.array([pl.steady_state(i)[0][0] for i in range(N)])
    Qz = np.zeros((N, 6, 6))
    for i in range(N):
        S = np.zeros((2, 6))  # x_bar - X_i y_h as a map of z
        S[0, 0], S[0, 5] = 1.0, -x_ss[i]
        S[1, 1] = 1.0
        Qz[i] = S.T @ Q[i] @ S
    P = np.zeros((N, 6, 6))
    Kz = np.zeros((N, 1, 6))
    for it in range(20000):
        E = np.einsum("ij,jab->iab", Pm, P)
        newK = np.stack([-np.linalg.solve(R + B[i].T @ E[i] @ B[i], B[i].T @ E[i] @ A[i]) for i in range(N)])
        P = np.stack([Qz[i] + A[i].T @ E[i] @ A[i] + A[i].T @ E[i] @ B[i] @ newK[i] for i in range(N)])
        done = it > 10 and np.max(np.abs(newK - Kz)) < 1e-13
        Kz = newK
        if done:
            break
    assert done
    np.testing.assert_allclose(Kz[:, :, :2], design.lq.K, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(Kz[:, :, 2:5], design.N_w, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(Kz[:, :, 5], design.tracking.N_ff[:, :, 0] * pl.y_h[0], rtol=1e-7, atol=1e-10)


def test_certificate_is_the_decay_rate_of_the_second_moments() -> None:
    # Independent reference: iterate the second moments of [x_bar; e] (e = filter error) with the
    # closed-loop matrices written out here, and compare their asymptotic decay rate with the radius.
    pl = _disturbed_scalar_plant()
    dt = 0.05
    d = jump_lqg(pl, dt, u_max=1.0, e_scale=1.0, r_u=0.1, jumps="held", xi_weight=0.1)
    A, B, Pm = _extended_held_model(pl, dt)
    na, nz = 2, 5
    K = np.concatenate([d.lq.K, d.N_w], axis=2)
    X = [np.eye(na + nz) for _ in range(2)]
    rates = []
    for _ in range(3000):
        new = [np.zeros((na + nz, na + nz)) for _ in range(2)]
        for i in range(2):
            F = A[i][:5, :5]  # z = [x, xi, s1, s2, d] without the constant
            for j in range(2):
                C = np.zeros((na + nz, na + nz))
                C[:na, :na] = F[:na, :na] + B[i][:na] @ d.lq.K[i]
                C[:na, na:] = -B[i][:na] @ K[i]
                C[na:, na:] = (np.eye(nz) - d.L[j] @ d.Cm[j]) @ F
                new[j] += Pm[i, j] * C @ X[i] @ C.T
        size = sum(np.trace(m) for m in new)
        rates.append(size / sum(np.trace(m) for m in X))
        X = [m / size for m in new]
    assert d.ms_stable.stable
    assert rates[-1] == pytest.approx(d.ms_stable.abscissa_or_radius, rel=1e-6)


def _estimate_errors(design: dict[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Relative error of sigma_hat, absolute error of d_hat, and steps since d last changed, per step
    of a disturbance-dominant episode (the truth from info, read by the test only)."""
    sc = get_scenario("disturbance-dominant")
    env = sc.make_env(max_steps=300)
    cfg = sc.policy_config()
    pol = make_baseline("jump-lqg", cfg, design=design)
    obs, info = env.reset(seed=VALIDATION)
    na, q = cfg.plant.n_aug, cfg.plant.n_exo
    state, start = None, np.array([True])
    s_err, d_err, d_true = [], [], []
    for k in range(300):
        a, state = pol.predict(obs[None], state, start)
        start = np.array([False])
        if k >= 3:
            # After reading x_k: sigma_hat is sigma_k, d_hat the d held over the step that led to x_k.
            s_err.append(np.abs(state[0, na:na + q] - info["sigma"]).max() / np.abs(info["sigma"]).max())
            d_err.append(abs(state[0, na + q] - info["d"][0]))
            d_true.append(info["d"][0])
        obs, _, term, _, info = env.step(a[0])
        assert not term
    changed = np.r_[True, np.abs(np.diff(d_true)) > 0]
    assert 0 < changed.sum() < 10  # d (|d| <= 5) jumps about once a second
    since = np.array([k - np.flatnonzero(changed[:k + 1])[-1] for k in range(len(changed))])
    return np.array(s_err), np.array(d_err), since


def test_filter_tracks_the_true_disturbance_states() -> None:
    # With little process noise on x the filter reads sigma and d from the one-step residual: exact to
    # the float32 rounding of the observation once it has settled after a jump of d.
    s_err, d_err, since = _estimate_errors({"q_x": 1e-3, "q_d": 1.0})
    assert np.median(s_err) < 1e-3 and s_err.max() < 0.05
    assert np.median(d_err) < 1e-3 and np.all(d_err[since >= 20] < 5e-3)
    # The shipped design allows for model error (q_x = 0.1, chosen on validation seeds): below that
    # level a step's residual says little of d (dt C_d d ~ 0.025 per step), so d is averaged over many
    # steps; sigma, whose effect is ten times larger, stays within 2 %.
    s_err, d_err, _ = _estimate_errors({})
    assert np.median(s_err) < 0.01 and s_err.max() < 0.02
    assert np.median(d_err) < 0.1 * 5.0


def test_jump_lqg_reaches_hindsight_where_nothing_switches() -> None:
    # Two validation seeds of disturbance-dominant: the hindsight QP (a lower bound) within 1.25x, and
    # the plain jump-lq (no disturbance model) far above.
    from benchmarks.hindsight import HindsightPolicy

    sc = get_scenario("disturbance-dominant")
    cfg = sc.policy_config()
    lqg, lq = make_baseline("jump-lqg", cfg), make_baseline("jump-lq", cfg)
    for seed in (VALIDATION, VALIDATION + 1):
        hs = HindsightPolicy(cfg)
        hs.begin_episode(lambda: sc.make_env(), seed)
        c_h, c = episode_cost(hs, sc, seed), episode_cost(lqg, sc, seed)
        assert c_h <= c <= 1.25 * c_h
        assert episode_cost(lq, sc, seed) > 100 * c


def test_task_rates_and_output_observation() -> None:
    cfg = get_scenario("fast-switching").policy_config()
    np.testing.assert_allclose(task_plant(cfg).Pi, 5.0 * cfg.plant.Pi)
    # "auto" for the stationary law: the nominal rates where an episode sees jumps, the task's where it
    # sees none (the episode law takes the task's rates: tests/test_lqg_horizon.py).
    assert design_plant(cfg, horizon="infinite") is cfg.plant
    stationary = lqg_design(cfg, horizon="infinite")
    assert not np.allclose(lqg_design(cfg, rates="task", horizon="infinite").lq.K, stationary.lq.K)
    still = get_scenario("disturbance-dominant").policy_config()
    np.testing.assert_allclose(design_plant(still, horizon="infinite").Pi, 1e-6 * still.plant.Pi)
    # observation="output": the filter estimates x from y; certified, and it tracks on default.
    sc = dataclasses.replace(get_scenario("default"), env_kwargs={"observation": "output"})
    cfg_out = sc.policy_config()
    pol = make_baseline("jump-lqg", cfg_out)
    assert isinstance(pol, LQGPolicy) and pol.design.ms_stable.stable
    c_out = episode_cost(pol, sc, VALIDATION, max_steps=300)
    c_state = episode_cost(make_baseline("jump-lqg", get_scenario("default").policy_config()),
                           get_scenario("default"), VALIDATION, max_steps=300)
    assert 0.9 * c_state <= c_out < 3.0 * c_state  # measured 1.00x on this seed
    with pytest.raises(ValueError, match="needs the plant state"):
        make_baseline("jump-lq", cfg_out)


def test_hidden_mode_variant_runs_on_mode_hidden() -> None:
    sc = get_scenario("mode-hidden")
    pol = make_baseline("jump-lqg-hidden", sc.policy_config())
    seen = make_baseline("jump-lqg", get_scenario("default").policy_config())
    c_hidden = episode_cost(pol, sc, VALIDATION, max_steps=200)
    c_seen = episode_cost(seen, get_scenario("default"), VALIDATION, max_steps=200)
    assert c_hidden == pytest.approx(c_seen, rel=0.05)


def test_bad_input_is_named() -> None:
    plant = mjs_env.paper_plant()
    with pytest.raises(ValueError, match="unknown option.*q_z"):
        jump_lqg(plant, 0.01, q_z=1.0)
    with pytest.raises(ValueError, match="r_meas"):
        jump_lqg(plant, 0.01, r_meas=0.0)
    with pytest.raises(ValueError, match="observation"):
        jump_lqg(plant, 0.01, observation="x")
    cfg = get_scenario("default").policy_config()
    design = lqg_design(cfg)
    with pytest.raises(ValueError, match="made for observation='state'"):
        LQGPolicy(dataclasses.replace(cfg, observation="output"), design)
    with pytest.raises(ValueError, match="at_jump"):
        LQGPolicy(cfg, design, at_jump="skip")
    with pytest.raises(ValueError, match="rates"):
        lqg_design(cfg, rates="true")
    assert set(design.options) >= set(LQG_DEFAULTS)


def test_the_random_walk_of_d_matches_the_tasks_disturbance() -> None:
    # A new U(-a, a) value about once per second (the env's "piecewise" d, mean hold 1 s): the variance of
    # one jump is E(d' - d)^2 = 2 a^2 / 3, so per step of dt it is 2 a^2 dt / 3.
    rng = np.random.default_rng(0)
    a, dt = 5.0, 0.01
    jumps = rng.uniform(-a, a, 200_000) - rng.uniform(-a, a, 200_000)
    assert d_step(a, dt) ** 2 == pytest.approx(np.mean(jumps**2) * dt, rel=0.01)
    cfg = get_scenario("disturbance-dominant").policy_config()
    assert cfg.disturbance_amplitude == 5.0
    assert lqg_design(cfg).options["q_d"] == pytest.approx(d_step(5.0, cfg.dt))
    assert lqg_design(get_scenario("default").policy_config()).options["q_d"] == pytest.approx(d_step(1.0, 0.01))
