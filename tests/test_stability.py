"""Mean-square stability tests: closed forms, Monte Carlo of exact propagation, and bad input."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from baselines.printed import PRINTED_K, PRINTED_SIGN
from baselines.stability import (
    closed_loop_continuous,
    closed_loop_sampled,
    jump_probabilities,
    ms_stability_continuous,
    ms_stability_sampled,
    second_moment_generator,
    second_moment_operator,
)
from mjs_env import JumpSimulator, MJSPlant, ModeChain


def mc_second_moment_continuous(exact_paths: Any, A_cl: np.ndarray, Pi: np.ndarray, x0: np.ndarray,
                                mode0: int, T: float, n_paths: int, seed: int) -> tuple[float, float]:
    """Monte Carlo mean and standard error of |x(T)|^2 for x' = A_r x, exact per holding interval."""
    xT, _ = exact_paths(A_cl, Pi, x0, mode0, T, n_paths, np.random.default_rng(seed))
    vals = np.sum(xT * xT, axis=1)
    return float(vals.mean()), float(vals.std(ddof=1) / np.sqrt(n_paths))


def predicted_second_moment(G: np.ndarray, x0: np.ndarray, mode0: int, n_modes: int, T: float) -> float:
    """E|x(T)|^2 from the second-moment generator: vec X(T) = expm(G T) vec X(0)."""
    n = x0.size
    X0 = np.zeros((n_modes, n * n))
    X0[mode0] = np.outer(x0, x0).reshape(-1, order="F")
    XT = (expm(G * T) @ X0.reshape(-1)).reshape(n_modes, n, n)
    return float(sum(np.trace(XT[i].reshape(n, n, order="F")) for i in range(n_modes)))


def test_scalar_closed_form() -> None:
    # One mode: x' = a x has E x^2 = exp(2 a t) x0^2, so the abscissa is 2a.
    for a in (-0.7, 0.3):
        r = ms_stability_continuous(np.array([[[a]]]), np.zeros((1, 1)))
        assert r.abscissa_or_radius == pytest.approx(2 * a, abs=1e-12)
        assert r.stable is (a < 0) and r.kind == "continuous"
    # Two scalar modes: G = [[2 a1 - q1, q2], [q1, 2 a2 - q2]] (the Pi^T coupling), eigenvalues by hand.
    a1, a2, q1, q2 = -3.0, 0.5, 2.0, 0.9
    tr, det = 2 * a1 - q1 + 2 * a2 - q2, (2 * a1 - q1) * (2 * a2 - q2) - q1 * q2
    lam = (tr + np.sqrt(tr * tr - 4 * det)) / 2
    r = ms_stability_continuous(np.array([[[a1]], [[a2]]]), np.array([[-q1, q1], [q2, -q2]]))
    assert r.abscissa_or_radius == pytest.approx(lam, abs=1e-12)
    assert r.stable is bool(lam < 0)
    # Discrete scalar: x_{k+1} = f x_k has radius f^2.
    s = ms_stability_sampled(np.array([[[0.9]]]), np.ones((1, 1)))
    assert s.abscissa_or_radius == pytest.approx(0.81, abs=1e-12) and s.stable


def test_stable_in_every_mode_yet_ms_unstable(exact_paths) -> None:
    # The classic counterexample (Costa et al. 2013, Example 3.x style): each mode is Hurwitz but fast
    # switching between the two non-normal modes makes the second moment grow.
    A = np.array([[[-1.0, 10.0], [0.0, -1.0]], [[-1.0, 0.0], [10.0, -1.0]]])
    Pi = np.array([[-5.0, 5.0], [5.0, -5.0]])
    assert np.all(np.linalg.eigvals(A).real < 0)
    r = ms_stability_continuous(A, Pi)
    assert not r.stable
    m, se = mc_second_moment_continuous(exact_paths, A, Pi, np.array([1.0, 1.0]), 0, 2.0, 300, seed=1)
    assert m > 50.0  # grows from |x0|^2 = 2


def test_printed_gains_sign_errata13(plant: MJSPlant) -> None:
    # ERRATA 13: u1 = +K x_bar with the printed K diverges, u1 = -K x_bar is mean-square stable.
    plus = ms_stability_continuous(closed_loop_continuous(plant, PRINTED_K), plant.Pi)
    minus = ms_stability_continuous(closed_loop_continuous(plant, PRINTED_SIGN * PRINTED_K), plant.Pi)
    assert not plus.stable and plus.abscissa_or_radius > 10.0
    assert minus.stable and -0.2 < minus.abscissa_or_radius < 0.0
    P = jump_probabilities(plant.Pi, 0.01)
    assert not ms_stability_sampled(closed_loop_sampled(plant, 0.01, PRINTED_K), P).stable
    assert ms_stability_sampled(closed_loop_sampled(plant, 0.01, PRINTED_SIGN * PRINTED_K), P).stable


def test_generator_matches_monte_carlo(plant: MJSPlant, exact_paths) -> None:
    # The second-moment ODE predicts E|x(T)|^2; exact Monte Carlo must agree within 4 standard errors.
    A_cl = closed_loop_continuous(plant, PRINTED_SIGN * PRINTED_K)
    G = second_moment_generator(A_cl, plant.Pi)
    x0 = np.array([1.0, -1.0, 2.0, -1.0, 0.5])
    T = 1.5
    pred = predicted_second_moment(G, x0, 0, 2, T)
    m, se = mc_second_moment_continuous(exact_paths, A_cl, plant.Pi, x0, 0, T, 400, seed=3)
    assert abs(m - pred) < 4 * se + 1e-9 * pred, (m, se, pred)
    # Anti-test: the uncoupled prediction (Pi ignored) is far outside those error bars.
    G0 = second_moment_generator(A_cl, np.zeros((2, 2)))
    assert abs(m - predicted_second_moment(G0, x0, 0, 2, T)) > 10 * se


def _sampled_mc_env(plant: MJSPlant, K: np.ndarray, dt: float, steps: int, n_paths: int,
                    seed: int) -> np.ndarray:
    """|x_bar|^2 per step of u = K_r x_bar held over dt, by the env's exact simulator (mid-interval jumps).

    The exosystem, d and y_h are zero, so the loop is the linear MJLS the sampled test is about.
    """
    sim = JumpSimulator(plant.replace(sigma0=np.zeros(plant.n_exo)), dt)
    rng = np.random.default_rng(seed)
    out = np.empty((n_paths, steps + 1))
    x_bar0 = np.array([1.0, -1.0, 2.0, -1.0, 0.5])
    for k in range(n_paths):
        chain = ModeChain(plant.Pi, rng, 0)
        z = np.zeros(sim.n_z)
        z[sim.x_bar_slice] = x_bar0
        out[k, 0] = x_bar0 @ x_bar0
        w = np.zeros(sim.n_w)  # w = [u, d, y_h]: u is its first p entries
        p = plant.n_inputs
        for s in range(steps):
            w[:p] = K[chain.mode] @ z[sim.x_bar_slice]
            z, _ = sim.step(z, s * dt, chain, w)
            out[k, s + 1] = z[sim.x_bar_slice] @ z[sim.x_bar_slice]
    return out


def test_sampled_verdict_confirmed_by_exact_simulator(plant: MJSPlant) -> None:
    dt = 0.01
    P = jump_probabilities(plant.Pi, dt)
    K = PRINTED_SIGN * PRINTED_K
    Phi = closed_loop_sampled(plant, dt, K)
    T = second_moment_operator(Phi, P)
    steps = 150
    mc = _sampled_mc_env(plant, K, dt, steps, 300, seed=5)
    x0 = np.array([1.0, -1.0, 2.0, -1.0, 0.5])
    X = np.zeros((2, 25))
    X[0] = np.outer(x0, x0).reshape(-1)
    Xk = (np.linalg.matrix_power(T, steps) @ X.reshape(-1)).reshape(2, 5, 5)
    pred = float(np.trace(Xk[0]) + np.trace(Xk[1]))
    m, se = mc[:, -1].mean(), mc[:, -1].std(ddof=1) / np.sqrt(mc.shape[0])
    # The DTMC model jumps at sample instants, the simulator mid-interval: allow 1% model error on top.
    assert abs(m - pred) < 4 * se + 0.01 * pred, (m, se, pred)
    # Unstable reading of the printed gains: the second moment explodes within a second.
    bad = _sampled_mc_env(plant, PRINTED_K, dt, 100, 20, seed=6)
    assert np.all(bad[:, -1] > 1e6 * bad[:, 0])


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 3), st.integers(1, 3), st.integers(0, 2**31 - 1))
def test_sampled_test_tends_to_continuous_test(N: int, n: int, seed: int) -> None:
    # For x' = A_r x sampled at dt -> 0, the second moment per step shrinks like exp(abscissa dt):
    # log(radius)/dt -> abscissa with an O(dt) error.
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(N, n, n))
    R = rng.uniform(0.1, 2.0, size=(N, N))
    np.fill_diagonal(R, 0.0)
    Pi = R - np.diag(R.sum(axis=1))
    dt = 1e-4
    Phi = np.stack([expm(Ai * dt) for Ai in A])
    c = ms_stability_continuous(A, Pi).abscissa_or_radius
    s = ms_stability_sampled(Phi, expm(Pi * dt)).abscissa_or_radius
    scale = 1.0 + np.abs(A).sum(axis=(1, 2)).max() + np.abs(Pi).max()
    assert abs(np.log(s) / dt - c) < 1e-2 * scale**2


def test_bad_input_messages(plant: MJSPlant) -> None:
    with pytest.raises(ValueError, match=r"A_cl: expected a stack of square matrices \(N, n, n\), got shape"):
        ms_stability_continuous(np.zeros((2, 2, 3)), plant.Pi)
    with pytest.raises(ValueError, match="Pi: every row must sum to zero"):
        ms_stability_continuous(np.zeros((2, 3, 3)), np.array([[-1.0, 2.0], [0.5, -0.5]]))
    with pytest.raises(ValueError, match="Pi: off-diagonal rates must be >= 0"):
        ms_stability_continuous(np.zeros((2, 3, 3)), np.array([[1.0, -1.0], [0.5, -0.5]]))
    with pytest.raises(ValueError, match=r"Pi: expected shape \(3, 3\)"):
        ms_stability_continuous(np.zeros((3, 2, 2)), plant.Pi)
    with pytest.raises(ValueError, match="P: every row must sum to one"):
        ms_stability_sampled(np.zeros((2, 2, 2)), np.array([[0.5, 0.4], [0.0, 1.0]]))
    with pytest.raises(ValueError, match=r"K: expected shape \(2, 1, 5\), got \(2, 1, 4\)"):
        closed_loop_sampled(plant, 0.01, np.zeros((2, 1, 4)))
    with pytest.raises(ValueError, match="dt: expected a finite float > 0"):
        closed_loop_sampled(plant, -0.01, PRINTED_K)
    with pytest.raises(TypeError, match="plant: expected an mjs_env.MJSPlant"):
        closed_loop_sampled("paper", 0.01, PRINTED_K)  # type: ignore[arg-type]


def test_sparse_path_matches_dense(plant: MJSPlant) -> None:
    # ARPACK on the sparse operators finds the same dominant eigenvalue as the dense computation.
    for K in (PRINTED_K, PRINTED_SIGN * PRINTED_K):
        A_cl = closed_loop_continuous(plant, K)
        d = ms_stability_continuous(A_cl, plant.Pi, method="dense")
        s = ms_stability_continuous(A_cl, plant.Pi, method="sparse")
        assert s.abscissa_or_radius == pytest.approx(d.abscissa_or_radius, abs=1e-8) and s.stable is d.stable
        Phi, P = closed_loop_sampled(plant, 0.01, K), jump_probabilities(plant.Pi, 0.01)
        d = ms_stability_sampled(Phi, P, method="dense")
        s = ms_stability_sampled(Phi, P, method="sparse")
        assert s.abscissa_or_radius == pytest.approx(d.abscissa_or_radius, abs=1e-8) and s.stable is d.stable
    rng = np.random.default_rng(4)
    A = rng.normal(size=(3, 6, 6)) - 1.5 * np.eye(6)
    Pi = np.array([[-1.0, 0.5, 0.5], [2.0, -3.0, 1.0], [0.1, 0.1, -0.2]])
    d = ms_stability_continuous(A, Pi, method="dense")
    assert ms_stability_continuous(A, Pi, method="sparse").abscissa_or_radius == pytest.approx(
        d.abscissa_or_radius, abs=1e-8)
    with pytest.raises(ValueError, match="method: expected 'auto', 'dense' or 'sparse', got 'qr'"):
        ms_stability_continuous(A, Pi, method="qr")
