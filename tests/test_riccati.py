"""Coupled Riccati design: residuals, independent references (scipy DARE), MS stability by Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from baselines.riccati import affine_terms, default_weights, jump_lq, per_mode_lqr
from baselines.stability import jump_probabilities, zoh_augmented
from mjs_env import JumpSimulator, MJSPlant, ModeChain

DT = 0.01


def coupled_residual_loops(A, B, Q, R, Pm, P) -> float:  # type: ignore[no-untyped-def]
    """Relative residual of the coupled Riccati equations, written out mode by mode (no shared code)."""
    worst = 0.0
    for i in range(A.shape[0]):
        E = sum(Pm[i, j] * P[j] for j in range(A.shape[0]))
        G = R + B[i].T @ E @ B[i]
        rhs = Q[i] + A[i].T @ E @ A[i] - A[i].T @ E @ B[i] @ np.linalg.inv(G) @ B[i].T @ E @ A[i]
        worst = max(worst, float(np.linalg.norm(rhs - P[i]) / np.linalg.norm(P[i])))
    return float(worst)


def test_jump_lq_solves_coupled_equations(plant: MJSPlant) -> None:
    d = jump_lq(plant, DT)
    A, B = zoh_augmented(plant, DT)
    assert d.residual < 1e-10
    assert coupled_residual_loops(A, B, d.Q, d.R, jump_probabilities(plant.Pi, DT), d.P) < 1e-9
    assert np.all(np.linalg.eigvalsh(d.P) > 0)
    assert d.ms_stable.stable and d.ms_stable.kind == "sampled"
    # Optimality: any perturbation of the gains raises the expected cost from every mode (cost matrices
    # from the coupled Lyapunov equation of the perturbed loop).
    from baselines.riccati import _coupled_lyapunov

    Pm = jump_probabilities(plant.Pi, DT)
    rng = np.random.default_rng(0)
    for _ in range(3):
        K = d.K + 0.05 * rng.normal(size=d.K.shape)
        S = d.Q + np.transpose(K, (0, 2, 1)) @ d.R[None] @ K
        PK = _coupled_lyapunov(A + B @ K, S, Pm)
        for i in range(2):
            assert np.linalg.eigvalsh(PK[i] - d.P[i]).min() > -1e-8 * np.linalg.norm(d.P[i])


def test_one_mode_matches_scipy_dare(plant: MJSPlant) -> None:
    # With one mode (or no jumps) the coupled equations are the ordinary DARE: scipy is the reference.
    one = plant.replace(**{k: getattr(plant, k)[:1] for k in ("A", "B", "C", "C_d", "D", "D_d", "E_d", "W",
                                                              "V")}, Pi=np.zeros((1, 1)))
    d = jump_lq(one, DT)
    A, B = zoh_augmented(one, DT)
    P_ref = solve_discrete_are(A[0], B[0], d.Q[0], d.R)
    np.testing.assert_allclose(d.P[0], P_ref, rtol=1e-7, atol=1e-9 * np.abs(P_ref).max())
    no_jumps = plant.replace(Pi=np.zeros((2, 2)))
    np.testing.assert_allclose(jump_lq(no_jumps, DT).K, per_mode_lqr(no_jumps, DT).K, rtol=1e-6, atol=1e-8)


def _env_second_moment(plant: MJSPlant, K: np.ndarray, steps: int, n_paths: int, seed: int) -> np.ndarray:
    """|x_bar|^2 at the end of u = K_r x_bar held over DT, by the env's exact simulator (mid-interval jumps)."""
    sim = JumpSimulator(plant.replace(sigma0=np.zeros(plant.n_exo)), DT)
    rng = np.random.default_rng(seed)
    out = np.empty(n_paths)
    x_bar0 = np.array([1.0, -1.0, 2.0, -1.0, 0.5])
    for k in range(n_paths):
        chain = ModeChain(plant.Pi, rng, 0)
        z = np.zeros(sim.n_z)
        z[:5] = x_bar0
        w = np.zeros(sim.n_w)  # [u, d, y_h]: y_h = 0, so deviations from the origin
        for s in range(steps):
            w[0] = (K[chain.mode] @ z[:5])[0]
            z, _ = sim.step(z, s * DT, chain, w)
        out[k] = z[:5] @ z[:5]
    return out


def test_per_mode_lqr_unstable_jump_lq_stable(plant: MJSPlant) -> None:
    # DESIGN-NOTES 1: per-mode LQR picks opposite integral-gain signs; the switched loop diverges.
    lqr = per_mode_lqr(plant, DT)
    jlq = jump_lq(plant, DT)
    assert np.sign(lqr.K[0, 0, 4]) != np.sign(lqr.K[1, 0, 4])
    assert np.sign(jlq.K[0, 0, 4]) == np.sign(jlq.K[1, 0, 4])
    assert not lqr.ms_stable.stable and lqr.ms_stable.abscissa_or_radius > 1.01
    assert jlq.ms_stable.stable
    steps = 400
    bad = _env_second_moment(plant, lqr.K, steps, 40, seed=2)
    good = _env_second_moment(plant, jlq.K, steps, 40, seed=2)
    x0sq = 7.25
    # Predicted growth rho^steps ~ 1.03^400 ~ 1e5 for per-mode LQR; the jump-aware loop shrinks.
    assert bad.mean() > 1e3 * x0sq
    assert good.mean() < x0sq


def test_affine_law_holds_each_equilibrium(plant: MJSPlant) -> None:
    d = jump_lq(plant, DT)
    A, B = zoh_augmented(plant, DT)
    for i in range(2):
        u = d.control(i, d.x_ss[i])
        np.testing.assert_allclose(u, d.u_ss[i], atol=1e-9)
        # ZOH keeps the equilibrium: x_bar stays at x_bar_ss. zoh_augmented leaves out the reference
        # input H_bar y_h, whose exact ZOH contribution at y = y_h is -dt y_h on the integral.
        step = A[i] @ d.x_ss[i] + B[i] @ u
        step[4] -= DT * plant.y_h[0]
        np.testing.assert_allclose(step, d.x_ss[i], atol=1e-8)
        np.testing.assert_allclose(plant.D[i] @ d.x_ss[i, :4], plant.y_h, atol=1e-9)
    # The steady-state input changes sign between the modes (DESIGN-NOTES 1).
    assert d.u_ss[0, 0] < 0 < d.u_ss[1, 0]
    x_ss, u_ss, u_ff = affine_terms(plant, d.K)
    np.testing.assert_array_equal(u_ff, d.u_ff)


def test_bad_input_messages(plant: MJSPlant) -> None:
    with pytest.raises(ValueError, match=r"Q: expected shape \(2, 5, 5\), got \(4, 4\)"):
        jump_lq(plant, DT, Q=np.eye(4))
    with pytest.raises(ValueError, match="R: expected a symmetric positive definite"):
        jump_lq(plant, DT, R=np.zeros((1, 1)))
    with pytest.raises(ValueError, match=r"R: expected shape \(1, 1\), got \(2, 2\)"):
        per_mode_lqr(plant, DT, R=np.eye(2))
    with pytest.raises(ValueError, match="dt: expected a finite float > 0"):
        jump_lq(plant, 0.0)
    with pytest.raises(TypeError, match="plant: expected an mjs_env.MJSPlant"):
        default_weights(None, DT)  # type: ignore[arg-type]
    with pytest.raises(RuntimeError, match="residual .* > tol"):
        jump_lq(plant, DT, max_iter=3)
