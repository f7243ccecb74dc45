"""Coupled Riccati design: residuals, independent references (scipy DARE), MS stability by Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

import mjs_env
from baselines.riccati import (
    TRACKING_R_WEIGHT,
    TRACKING_XI_WEIGHT,
    affine_terms,
    default_weights,
    jump_lq,
    jump_lq_tracking,
    per_mode_lqr,
    step_model,
    tracking_terms,
    zoh_reference,
)
from baselines.stability import closed_loop_sampled, jump_probabilities, ms_stability_sampled, zoh_augmented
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
    from baselines.riccati import coupled_lyapunov

    Pm = jump_probabilities(plant.Pi, DT)
    rng = np.random.default_rng(0)
    for _ in range(3):
        K = d.K + 0.05 * rng.normal(size=d.K.shape)
        S = d.Q + np.transpose(K, (0, 2, 1)) @ d.R[None] @ K
        PK = coupled_lyapunov(A + B @ K, S, Pm)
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


# ----------------------------------------------------------------- exact reference terms (jump-lq)
def _scalar_plant(rate: float = 20.0) -> MJSPlant:
    """Two-mode plant with a scalar state whose modes want different states for y = y_h (x_ss = 1, 1/2)."""
    return MJSPlant(A=np.array([[[-1.0]], [[0.5]]]), B=np.array([[[1.0]], [[2.0]]]), C=np.zeros((2, 1, 1)),
                    C_d=np.zeros((2, 1, 1)), D=np.array([[[1.0]], [[2.0]]]), D_d=np.zeros((2, 1, 1)),
                    E_d=np.zeros((2, 1, 1)), W=np.zeros((2, 2, 2)), V=np.zeros((2, 1, 2)),
                    Pi=np.array([[-rate, rate], [rate, -rate]]), x0=np.zeros(1), sigma0=np.zeros(2),
                    y_h=np.array([1.0]))


def _stationary_cost(T, Q, R, X_ss, K, k, y_h) -> float:  # type: ignore[no-untyped-def]
    """Long-run average of (x - x_ss,r)^T Q_r (x - x_ss,r) + u^T R u under u = K_r x + k_r (forward moments).

    ``T`` lists transitions ``(i, j, w, Phi, Gam, Href)``: from mode i, with probability w, the next mode is
    j and x' = Phi x + Gam u + Href y_h. Independent of the value function: the stationary mode-weighted
    first and second moments of the closed loop, written out and solved as one linear system each.
    """
    N, n = X_ss.shape
    Pm = np.zeros((N, N))
    for i, j, w, *_ in T:
        Pm[i, j] += w
    evals, evecs = np.linalg.eig(Pm.T)
    pi = np.real(evecs[:, np.argmin(np.abs(evals - 1.0))])
    pi = pi / pi.sum()
    # m_j = sum w (Phi_cl m_i + pi_i b), X_j = sum w (Phi_cl X_i Phi_cl^T + Phi_cl m_i b^T + b m_i^T Phi_cl^T
    # + pi_i b b^T), with Phi_cl = Phi + Gam K_i and b = Gam k_i + Href y_h.
    M = np.eye(N * n)
    rhs = np.zeros(N * n)
    for i, j, w, Phi, Gam, Href in T:
        C, b = Phi + Gam @ K[i], Gam @ k[i] + Href @ y_h
        M[j * n:(j + 1) * n, i * n:(i + 1) * n] -= w * C
        rhs[j * n:(j + 1) * n] += w * pi[i] * b
    m = np.linalg.solve(M, rhs).reshape(N, n)
    nn = n * n
    S = np.eye(N * nn)
    rhs2 = np.zeros(N * nn)
    for i, j, w, Phi, Gam, Href in T:
        C, b = Phi + Gam @ K[i], Gam @ k[i] + Href @ y_h
        S[j * nn:(j + 1) * nn, i * nn:(i + 1) * nn] -= w * np.kron(C, C)
        F = C @ np.outer(m[i], b)
        rhs2[j * nn:(j + 1) * nn] += w * (F + F.T + pi[i] * np.outer(b, b)).reshape(nn)
    X = np.linalg.solve(S, rhs2).reshape(N, n, n)
    J = 0.0
    for i in range(N):
        xs = X_ss[i]
        Ru = K[i].T @ R @ K[i]
        J += float(np.trace((Q[i] + Ru) @ X[i]) + 2.0 * (K[i].T @ R @ k[i] - Q[i] @ xs) @ m[i]
                   + pi[i] * (xs @ Q[i] @ xs + k[i] @ R @ k[i]))
    return J


def _held_transitions(plant: MJSPlant, dt: float) -> list:  # type: ignore[type-arg]
    A, B, H, Pm, _ = _model(plant, dt)
    N = plant.n_modes
    return [(i, j, Pm[i, j], A[i], B[i], H[i]) for i in range(N) for j in range(N)]


def _step_transitions(plant: MJSPlant, dt: float) -> list:  # type: ignore[type-arg]
    M = step_model(plant, dt, "within-step")
    N, _, n_q = M.w.shape
    return [(i, j, M.w[i, j, q], M.Phi[i, j, q], M.Gam[i, j, q], M.Href[i, j, q])
            for i in range(N) for j in range(N) for q in range(n_q)]


def _model(plant: MJSPlant, dt: float):  # type: ignore[no-untyped-def]
    A, B = zoh_augmented(plant, dt)
    X = np.zeros((plant.n_modes, plant.n_aug))
    for i in range(plant.n_modes):
        X[i, :plant.n_states] = plant.steady_state(i)[0]
    return A, B, zoh_reference(plant, dt), jump_probabilities(plant.Pi, dt), X


def test_zoh_reference_is_minus_dt_on_the_integral(plant: MJSPlant) -> None:
    H = zoh_reference(plant, DT)
    expected = np.zeros((2, 5, 1))
    expected[:, 4, 0] = -DT
    np.testing.assert_allclose(H, expected, atol=1e-15)


def test_tracking_terms_solve_the_coupled_affine_equations(plant: MJSPlant) -> None:
    d, t = jump_lq_tracking(plant, DT, 100.0, jumps="held")
    A, B, H, Pm, X = _model(plant, DT)
    y = plant.y_h
    assert t.residual < 1e-12 and d.residual < 1e-10
    # Written out mode by mode: s_i = -Q_i X_i y + Phi_i^T (E_i H_i y + sum_j p_ij s_j), and k_i.
    s = t.S @ y
    worst = 0.0
    for i in range(2):
        E = sum(Pm[i, j] * d.P[j] for j in range(2))
        g = sum(Pm[i, j] * s[j] for j in range(2))
        Phi = A[i] + B[i] @ d.K[i]
        rhs = -d.Q[i] @ X[i] + Phi.T @ (E @ H[i] @ y + g)
        worst = max(worst, float(np.linalg.norm(rhs - s[i]) / np.linalg.norm(s[i])))
        k = -np.linalg.inv(d.R + B[i].T @ E @ B[i]) @ B[i].T @ (E @ H[i] @ y + g)
        np.testing.assert_allclose(t.N_ff[i] @ y, k, rtol=1e-10)
    assert worst < 1e-10
    # The gains are jump_lq's with the jump-lq weights.
    Qw, Rw = default_weights(plant, DT, 100.0, r_weight=TRACKING_R_WEIGHT, xi_weight=TRACKING_XI_WEIGHT)
    np.testing.assert_allclose(d.Q, Qw)
    np.testing.assert_array_equal(d.K, jump_lq(plant, DT, Q=Qw, R=Rw).K)


def test_affine_term_matches_value_iteration_on_a_scalar_two_mode_plant() -> None:
    # Brute-force dynamic programming: iterate the Bellman operator of the affine-quadratic problem
    # V_i(x) = l_i(x) + min_u [u R u + sum_j p_ij V_j(A_i x + B_i u + c_i)] from V = 0, with the minimization
    # over u done numerically (no gain formula), until P and s stop moving. A larger integral weight
    # than jump-lq's makes the iteration converge in a few hundred sweeps.
    pl = _scalar_plant()
    dt = 0.05
    Qw, Rw = default_weights(pl, dt, 1.0, r_weight=0.1, xi_weight=1e-2)
    d, t = jump_lq_tracking(pl, dt, 1.0, Q=Qw, R=Rw, jumps="held")
    A, B, H, Pm, X = _model(pl, dt)
    y = pl.y_h
    N, na = 2, 2
    P = np.zeros((N, na, na))
    s = np.zeros((N, na))
    probes = [np.array(v, dtype=float) for v in ([0, 0], [1, 0], [0, 1], [1, 1], [1, -1], [2, 0.5])]

    def bellman(i: int, x: np.ndarray, P: np.ndarray, s: np.ndarray) -> float:
        # The Q-function is a parabola in u: evaluate it at three inputs and take its vertex.
        vals = []
        for u in (-1.0, 0.0, 1.0):
            xn = A[i] @ x + B[i][:, 0] * u + H[i] @ y
            vals.append(u * d.R[0, 0] * u + sum(Pm[i, j] * (xn @ P[j] @ xn + 2 * s[j] @ xn) for j in range(N)))
        a2 = (vals[0] + vals[2] - 2 * vals[1]) / 2
        a1 = (vals[2] - vals[0]) / 2
        u_star = -a1 / (2 * a2)
        dx = x - X[i]
        return float(dx @ d.Q[i] @ dx + vals[1] + a1 * u_star + a2 * u_star**2)

    rows = np.array([[x[0] ** 2, 2 * x[0] * x[1], x[1] ** 2, 2 * x[0], 2 * x[1], 1.0] for x in probes])
    converged = False
    for _ in range(20000):
        newP, news = np.empty_like(P), np.empty_like(s)
        for i in range(N):
            # Recover the quadratic V_i (P, s, constant) from its values at the probe points.
            coef = np.linalg.lstsq(rows, np.array([bellman(i, x, P, s) for x in probes]), rcond=None)[0]
            newP[i] = [[coef[0], coef[1]], [coef[1], coef[2]]]
            news[i] = coef[3:5]
        # Relative value iteration: the constants grow by the average cost each step; s and P converge.
        converged = bool(np.max(np.abs(newP - P)) < 1e-14 * np.max(np.abs(newP))
                         and np.max(np.abs(news - s)) < 1e-14)
        P, s = newP, news
        if converged:
            break
    assert converged
    np.testing.assert_allclose(P, d.P, rtol=1e-8)
    np.testing.assert_allclose(s, t.S @ y, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("jumps", ["held", "within-step"])
def test_exact_reference_terms_minimize_the_average_cost(jumps: str) -> None:
    # Independent reference: the stationary average cost from the forward moments, in the model the design
    # was solved for. The exact k_i is its minimizer for the optimal K (the average-cost optimal policy is
    # optimal among u = K x + k), and the per-mode steady-state feedforward is worse, here by a stated
    # margin (the modes want x = 1 and 1/2 and switch every 50 ms on average: hedging pays).
    from baselines.linear import reference_feedforward

    transitions = _held_transitions if jumps == "held" else _step_transitions
    pl = _scalar_plant()
    dt = 0.05
    d, t = jump_lq_tracking(pl, dt, 1.0, jumps=jumps)
    T = transitions(pl, dt)
    X = _model(pl, dt)[4]
    y = pl.y_h
    k = t.N_ff @ y
    J = _stationary_cost(T, d.Q, d.R, X, d.K, k, y)
    for i in range(2):
        for delta in (-1e-3, 1e-3):
            kk = k.copy()
            kk[i] += delta
            assert _stationary_cost(T, d.Q, d.R, X, d.K, kk, y) > J
    # And K is optimal too: perturbing a gain raises the cost (with k re-optimized or not).
    KK = d.K.copy()
    KK[1, 0, 0] += 1e-3
    assert _stationary_cost(T, d.Q, d.R, X, KK, k, y) > J
    J_ff = _stationary_cost(T, d.Q, d.R, X, d.K, reference_feedforward(pl, d.K) @ y, y)
    assert J_ff > 1.05 * J
    # On the paper plant the hedge is small but still optimal in the model.
    plant = mjs_env.paper_plant()
    d, t = jump_lq_tracking(plant, DT, 100.0, jumps=jumps)
    T = transitions(plant, DT)
    X = _model(plant, DT)[4]
    y = plant.y_h
    J = _stationary_cost(T, d.Q, d.R, X, d.K, t.N_ff @ y, y)
    J_ff = _stationary_cost(T, d.Q, d.R, X, d.K, reference_feedforward(plant, d.K) @ y, y)
    assert J < J_ff


def test_step_model_held_is_the_zoh_and_within_step_matches_the_simulator(plant: MJSPlant) -> None:
    A, B, H, Pm, _ = _model(plant, DT)
    held = step_model(plant, DT, "held")
    np.testing.assert_allclose(held.Phi[:, :, 0], np.stack([A, A], axis=1), atol=1e-13)
    np.testing.assert_allclose(held.Gam[0, 1, 0], B[0], atol=1e-13)
    np.testing.assert_allclose(held.Href[1, 0, 0], H[1], atol=1e-15)
    np.testing.assert_allclose(held.w[:, :, 0], Pm, atol=1e-15)
    M = step_model(plant, DT, "within-step", nodes=4)
    np.testing.assert_allclose(M.w.sum(axis=2), Pm, atol=1e-15)
    # Each node of i -> j is the env's exact simulator with the jump forced at that node's time.
    xg = np.polynomial.legendre.leggauss(4)[0]
    tau = 0.5 * DT * (xg + 1.0)
    sim = JumpSimulator(plant, DT)

    class Forced:  # the duck type JumpSimulator reads: mode, next_time, jump()
        def __init__(self, i: int, j: int, t_jump: float) -> None:
            self.mode, self.next_time, self._j = i, t_jump, j

        def jump(self) -> None:
            self.mode, self.next_time = self._j, np.inf

    rng = np.random.default_rng(4)
    x_bar, u = rng.normal(size=5), np.array([3.0])
    for i, j in ((0, 1), (1, 0)):
        for q in range(4):
            z = np.zeros(sim.n_z)
            z[:5] = x_bar  # sigma = 0
            w_in = np.concatenate([u, np.zeros(plant.n_d), plant.y_h])
            z1, jumps = sim.step(z, 0.0, Forced(i, j, float(tau[q])), w_in)  # type: ignore[arg-type]
            assert jumps == 1
            pred = M.Phi[i, j, q] @ x_bar + M.Gam[i, j, q] @ u + M.Href[i, j, q] @ plant.y_h
            np.testing.assert_allclose(z1[:5], pred, rtol=1e-10, atol=1e-10)
    # The jump-time density exp(pi_ii tau + pi_jj (dt - tau)) (times the Gauss weights), normalized.
    wg = np.polynomial.legendre.leggauss(4)[1]
    dens = wg * np.exp(plant.Pi[0, 0] * tau + plant.Pi[1, 1] * (DT - tau))
    np.testing.assert_allclose(M.w[0, 1], Pm[0, 1] * dens / dens.sum(), rtol=1e-12)


def test_within_step_riccati_and_affine_equations_written_out(plant: MJSPlant) -> None:
    d, t = jump_lq_tracking(plant, DT, 100.0)
    assert d.jumps == "within-step" and d.ms_model is not None and d.ms_model.stable
    T = _step_transitions(plant, DT)
    X = _model(plant, DT)[4]
    y = plant.y_h
    s = t.S @ y
    for i in range(2):
        G = d.R.copy()
        L = np.zeros((1, 5))
        F = d.Q[i].copy()
        v = np.zeros(1)
        rhs_s = -d.Q[i] @ X[i]
        for a, j, w, Phi, Gam, Href in T:
            if a != i:
                continue
            G = G + w * Gam.T @ d.P[j] @ Gam
            L = L + w * Gam.T @ d.P[j] @ Phi
            F = F + w * Phi.T @ d.P[j] @ Phi
            v = v + w * Gam.T @ (d.P[j] @ Href @ y + s[j])
            rhs_s = rhs_s + w * (Phi + Gam @ d.K[i]).T @ (d.P[j] @ Href @ y + s[j])
        P_rhs = F - L.T @ np.linalg.inv(G) @ L
        assert np.linalg.norm(P_rhs - d.P[i]) < 1e-9 * np.linalg.norm(d.P[i])
        np.testing.assert_allclose(d.K[i], -np.linalg.inv(G) @ L, rtol=1e-8)
        np.testing.assert_allclose(s[i], rhs_s, rtol=1e-9, atol=1e-12 * np.abs(s).max())
        np.testing.assert_allclose(t.N_ff[i] @ y, -np.linalg.inv(G) @ v, rtol=1e-10)
    # With (almost) no switching the two models agree.
    calm = plant.replace(Pi=plant.Pi * 1e-6)
    np.testing.assert_allclose(jump_lq_tracking(calm, DT, 100.0)[0].K,
                               jump_lq_tracking(calm, DT, 100.0, jumps="held")[0].K, rtol=1e-5)
    with pytest.raises(ValueError, match="jumps: expected one of"):
        jump_lq_tracking(plant, DT, 100.0, jumps="mid")


def test_jump_lq_tracking_is_mean_square_stable(plant: MJSPlant) -> None:
    d, _ = jump_lq_tracking(plant, DT, 100.0)
    ms = ms_stability_sampled(closed_loop_sampled(plant, DT, d.K), jump_probabilities(plant.Pi, DT))
    assert ms.stable and ms.abscissa_or_radius < 0.9995
    assert d.ms_stable == ms
    # Monte Carlo on the env's exact simulator (mid-interval jumps): the second moment shrinks.
    good = _env_second_moment(plant, d.K, 400, 40, seed=3)
    assert good.mean() < 7.25
    # An MS-unstable design is refused (the affine equations need not have a solution).
    with pytest.raises(ValueError, match="design: expected a mean-square stable design"):
        tracking_terms(plant, per_mode_lqr(plant, DT))


def test_registry_keeps_the_previous_design_and_ism_lq_nominal() -> None:
    import gymnasium as gym

    from baselines.linear import reference_feedforward
    from baselines.registry import make_baseline

    cfg = gym.make("MJS-ISM-v0").unwrapped.config  # type: ignore[attr-defined]
    old = jump_lq(cfg.plant, cfg.dt)
    ff = make_baseline("jump-lq-ff", cfg)
    np.testing.assert_array_equal(ff.K, old.K)
    np.testing.assert_array_equal(ff.feedforward, reference_feedforward(cfg.plant, old.K))
    same = make_baseline("jump-lq", cfg, reference="feedforward")
    np.testing.assert_array_equal(same.K, old.K)
    assert same.name == "jump-lq-ff"
    new = make_baseline("jump-lq", cfg)
    d, t = jump_lq_tracking(cfg.plant, cfg.dt, cfg.u_max)
    np.testing.assert_array_equal(new.K, d.K)
    np.testing.assert_array_equal(new.feedforward, t.N_ff)
    assert new.name == "jump-lq"
    with pytest.raises(ValueError, match="reference: expected one of \\('value', 'feedforward'\\)"):
        make_baseline("jump-lq", cfg, reference="steady")
    # ism-lq's nominal is jump-lq's (gains and exact reference terms); the previous one, over
    # jump-lq-ff's design, is ism-lq-ff.
    ism_lq = make_baseline("ism-lq", cfg)
    np.testing.assert_array_equal(np.asarray(ism_lq.K), d.K)
    np.testing.assert_array_equal(np.asarray(ism_lq.feedforward), t.N_ff)
    ism_lq_ff = make_baseline("ism-lq-ff", cfg)
    np.testing.assert_array_equal(np.asarray(ism_lq_ff.K), old.K)
    np.testing.assert_array_equal(np.asarray(ism_lq_ff.feedforward), reference_feedforward(cfg.plant, old.K))


def test_new_design_costs_less_than_the_old_on_validation_seeds() -> None:
    # Paired over 40 validation seeds x 10 s, default scenario. Measured (docs/jump-lq.md): jump-lq
    # 0.1811 vs jump-lq-ff 0.1878 on these seeds (-3.6 %). Stated margin: the paired mean difference
    # is below -1 % of the old cost and its 99 % upper confidence bound below 0.
    from baselines.registry import make_baseline
    from benchmarks.compare import rollout_vector
    from benchmarks.scenarios import get_scenario
    from mjs_env.protocol import VALIDATION_SEED0

    seeds = list(range(VALIDATION_SEED0, VALIDATION_SEED0 + 40))
    sc = get_scenario("default")
    cfg = sc.policy_config()
    cost = {}
    for name in ("jump-lq", "jump-lq-ff"):
        tr = rollout_vector(make_baseline(name, cfg), sc, seeds)
        assert not any(t.diverged for t in tr)
        cost[name] = np.array([-t.reward.sum() for t in tr])
    diff = cost["jump-lq"] - cost["jump-lq-ff"]
    upper = diff.mean() + 2.708 * diff.std(ddof=1) / np.sqrt(len(diff))  # t_{0.99, 39}
    assert diff.mean() < -0.01 * cost["jump-lq-ff"].mean()
    assert upper < 0.0


def test_ms_radius_of_many_modes_agrees_with_the_dense_second_moment_operator() -> None:
    """Above stability.DENSE_LIMIT second moments the radius comes from ARPACK on the map applied
    matrix-free; here against the dense operator sum_q w_ijq C_ijq (x) C_ijq built independently."""
    from baselines.stability import DENSE_LIMIT
    from baselines.step_model import ms_radius

    rng = np.random.default_rng(7)
    N, n_q, nx = 20, 2, 5
    assert N * nx * nx > DENSE_LIMIT
    C = 0.35 * rng.normal(size=(N, N, n_q, nx, nx))
    w = rng.uniform(size=(N, N, n_q))
    w /= w.sum(axis=(1, 2), keepdims=True)
    T = np.zeros((N * nx * nx, N * nx * nx))
    m = nx * nx
    for i in range(N):
        for j in range(N):
            T[j * m:(j + 1) * m, i * m:(i + 1) * m] = sum(w[i, j, q] * np.kron(C[i, j, q], C[i, j, q])
                                                          for q in range(n_q))
    dense = float(np.max(np.abs(np.linalg.eigvals(T))))
    got = ms_radius(C, w)
    assert got.abscissa_or_radius == pytest.approx(dense, rel=1e-9)
    assert got.stable == (dense < 1.0)
