"""Disturbance observer (6): exactness, order of accuracy, designed rate, continuity at jumps."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

import mjs_env
from baselines.observer import DisturbanceObserver, foh_integrals, place_gains
from baselines.printed import PRINTED_L


def placed_gains(plant: mjs_env.MJSPlant, poles: tuple[float, float]) -> np.ndarray:
    """Observer gains by pole placement (an independent choice of L: no LMI solver in these tests)."""
    L = place_gains(plant, np.array(poles))
    W_L = plant.W + L @ plant.C_bar @ plant.V
    for i in range(plant.n_modes):
        np.testing.assert_allclose(np.sort(np.linalg.eigvals(W_L[i]).real), np.sort(poles), atol=1e-8)
    return L


def continuous_reference(plant, L, mode, z0, u_seq, dt, y_h):
    """Exact joint propagation of plant and continuous-time observer (6) with held inputs.

    The joint state [z, omega] (z = [x, xi, sigma]) is linear with held w = [u, d=0, y_h], so
    one matrix exponential per interval gives the continuous observer fed the true x_bar(t).
    """
    sim = mjs_env.JumpSimulator(plant, dt)
    M, G = sim.M[mode], sim.G[mode]
    na, q = plant.n_aug, plant.n_exo
    A, B, H, C, V, W = (plant.A_bar[mode], plant.B_bar[mode], plant.H_bar[mode], plant.C_bar[mode],
                        plant.V[mode], plant.W[mode])
    W_L = W + L[mode] @ C @ V
    nz, nw = M.shape[0], G.shape[1]
    big = np.zeros((nz + q + nw, nz + q + nw))
    big[:nz, :nz] = M
    big[:nz, nz + q :] = G
    big[nz : nz + q, :na] = L[mode] @ A - W_L @ L[mode]
    big[nz : nz + q, nz : nz + q] = W_L
    p = plant.n_inputs
    big[nz : nz + q, nz + q : nz + q + p] = L[mode] @ B
    big[nz : nz + q, nz + q + nw - 1 :] = L[mode] @ H
    F = expm(big * dt)
    s = np.concatenate([z0, L[mode] @ z0[:na] + 0.0, np.zeros(nw)])  # sigma_hat(0) = 0
    xs, sig_hat = [z0[:na].copy()], [np.zeros(q)]
    for u in u_seq:
        s[nz + q : nz + q + p] = u
        s[-1] = y_h
        s = F @ s
        xs.append(s[:na].copy())
        sig_hat.append(s[nz : nz + q] - L[mode] @ s[:na])
    return np.array(xs), np.array(sig_hat), s[na:nz]


def sampled_run(plant, L, mode, xs, u_seq, dt, y_h):
    ob = DisturbanceObserver(plant, L, dt)
    sig = np.zeros((1, plant.n_exo))
    m = np.array([mode])
    p = plant.n_inputs
    for k, u in enumerate(u_seq):
        u_k = np.broadcast_to(np.asarray(u, dtype=np.float64), (p,))[None]
        sig = ob.step(sig, xs[k][None], xs[k + 1][None], u_k, np.array([[y_h]]), m)
    return sig[0]


@pytest.mark.parametrize("mode", [0, 1])
def test_sampled_observer_is_second_order(mode):
    plant = mjs_env.paper_plant()
    L = placed_gains(plant, (-3.0, -4.0))
    T, errs = 1.0, []
    for dt in (0.02, 0.01, 0.005):
        n = round(T / dt)
        t = np.arange(n) * dt
        u_seq = 5.0 * np.sin(3.0 * np.floor(t / 0.02) * 0.02)  # held on the coarsest grid: same u(t)
        z0 = mjs_env.JumpSimulator(plant, dt).initial_state(plant.x0, plant.sigma0)
        xs, sig_ref, _ = continuous_reference(plant, L, mode, z0, u_seq, dt, 30.0)
        sig = sampled_run(plant, L, mode, xs, u_seq, dt, 30.0)
        errs.append(np.max(np.abs(sig - sig_ref[-1])))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    # Second order: halving dt divides the error by about 4.
    assert all(3.3 < r < 4.8 for r in ratios), (errs, ratios)
    assert errs[1] < 2e-3


def test_sampled_observer_exact_without_disturbance():
    """With h = 0 (sigma = 0) and d = 0 the reconstruction of x_bar(t) is exact: rounding-level error."""
    plant = mjs_env.paper_plant().replace(sigma0=np.zeros(2))
    L = placed_gains(plant, (-3.0, -4.0))
    dt, mode = 0.01, 1
    u_seq = 20.0 * np.cos(np.arange(100) * 0.07)
    z0 = mjs_env.JumpSimulator(plant, dt).initial_state(plant.x0, plant.sigma0)
    xs, sig_ref, _ = continuous_reference(plant, L, mode, z0, u_seq, dt, 30.0)
    sig = sampled_run(plant, L, mode, xs, u_seq, dt, 30.0)
    assert np.max(np.abs(sig - sig_ref[-1])) < 1e-9
    assert np.max(np.abs(sig)) < 1e-9  # and the estimate of sigma = 0 stays 0


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 4), p=st.integers(1, 2), q=st.integers(1, 3))
def test_sampled_observer_exact_without_disturbance_on_any_plant(seed, n, p, q):
    """Property: for any plant (random matrices, any sizes) with h = 0 and d = 0 the sampled observer
    equals the continuous-time observer (6) fed the true x_bar(t), up to rounding."""
    rng = np.random.default_rng(seed)
    N = 2

    def r(*shape):
        return rng.normal(size=shape)

    plant = mjs_env.MJSPlant(
        A=r(N, n, n) - 0.5 * np.eye(n), B=r(N, n, p), C=r(N, n, 1), C_d=r(N, n, 1), D=r(N, 1, n),
        D_d=r(N, 1, n), E_d=r(N, 1, 1), W=r(N, q, q), V=r(N, 1, q), Pi=np.zeros((N, N)),
        x0=r(n), sigma0=np.zeros(q), mode0=0, y_h=r(1))
    L = 0.5 * r(N, q, n + 1)
    dt, mode = 0.01, int(rng.integers(0, N))
    u_seq = r(50)
    z0 = mjs_env.JumpSimulator(plant, dt).initial_state(plant.x0, plant.sigma0)
    xs, sig_ref, _ = continuous_reference(plant, L, mode, z0, u_seq, dt, float(plant.y_h[0]))
    sig = sampled_run(plant, L, mode, xs, u_seq, dt, float(plant.y_h[0]))
    scale = max(1.0, float(np.max(np.abs(xs))))
    assert np.max(np.abs(sig - sig_ref[-1])) < 1e-9 * scale


def test_foh_integrals_against_quadrature():
    A = np.array([[-0.3, 6.0], [-6.0, -0.1]])
    dt = 0.05
    Ad, G0, G1 = foh_integrals(A, dt)
    s = np.linspace(0.0, dt, 2001)
    vals = np.array([expm(A * (dt - si)) for si in s])
    G0_q = np.trapezoid(vals, s, axis=0)
    G1_q = np.trapezoid(vals * (s / dt)[:, None, None], s, axis=0)
    np.testing.assert_allclose(Ad, expm(A * dt), atol=1e-13)
    np.testing.assert_allclose(G0, G0_q, atol=1e-8)
    np.testing.assert_allclose(G1, G1_q, atol=1e-8)


def _env_run(L, reinit, seed=3, steps=300):
    """u = 0, d = 0: run the env, the observer on its observations; return the traces."""
    env = gym.make("MJS-ISM-v0", disturbance="none")
    cfg = env.unwrapped.config
    plant = cfg.plant
    ob = DisturbanceObserver(plant, L, cfg.dt, reinit_at_jumps=reinit)
    obs, info = env.reset(seed=seed)
    sl = cfg.obs_slices()

    def xbar(o):
        return np.concatenate([o[sl["x"]], o[sl["xi"]]]).astype(np.float64) * cfg.obs_scale

    sig = np.zeros((1, plant.n_exo))
    x_prev, m_prev = xbar(obs), info["mode"]
    sigs, truth, modes = [sig[0].copy()], [info["sigma"].copy()], [m_prev]
    for _ in range(steps):
        obs, _, term, _, info = env.step(np.zeros(1, dtype=np.float32))
        assert not term
        x = xbar(obs)
        sig = ob.update(sig, x_prev[None], x[None], np.zeros((1, 1)), np.array([[30.0]]),
                        np.array([m_prev]), np.array([info["mode"]]))
        x_prev, m_prev = x, info["mode"]
        sigs.append(sig[0].copy())
        truth.append(info["sigma"].copy())
        modes.append(m_prev)
    return ob, np.array(sigs), np.array(truth), np.array(modes)


@pytest.mark.parametrize("gains", ["placed", "lmi"])
def test_designed_rate_between_jumps_and_continuity_at_jumps(gains):
    plant = mjs_env.paper_plant()
    if gains == "placed":
        L = placed_gains(plant, (-3.0, -4.0))
    else:  # the gains the `ism` baseline uses (Theorem 1, lambda_1 = 0.8)
        from baselines.lmi.observer_gains import synthesize_observer

        L = synthesize_observer(plant).gains
    ob, sigs, truth, modes = _env_run(L, reinit=True)
    err = truth - sigs
    jumps = np.flatnonzero(np.diff(modes) != 0) + 1
    assert len(jumps) >= 2, "pick a seed with jumps in the window"
    # Between jumps the error follows expm(W_L,i t) e(t_start) (the designed dynamics (7)).
    bounds = [0, *jumps.tolist(), len(modes)]
    checked = 0
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if b - a < 20:
            continue
        i = modes[a]
        pred = expm(ob.W_L[i] * (b - 1 - a) * 0.01) @ err[a]
        assert np.max(np.abs(err[b - 1] - pred)) < 2e-3 * max(1.0, np.max(np.abs(err[a]))), (a, b)
        checked += 1
    assert checked >= 2
    # Continuity: the step of sigma_hat at a jump is of the size of an ordinary step (O(dt)).
    steps = np.max(np.abs(np.diff(sigs, axis=0)), axis=1)
    ordinary = np.delete(steps, jumps - 1)
    assert np.max(steps[jumps - 1]) < 3.0 * np.max(ordinary[50:])


def test_literal_observer_jumps_by_L_difference():
    """Without re-initialization (omega continuous) sigma_hat jumps by (L_i - L_j) x_bar (ERRATA 14)."""
    plant = mjs_env.paper_plant()
    L = placed_gains(plant, (-3.0, -4.0))
    _, sigs, _, modes = _env_run(L, reinit=False)
    _, sigs_re, _, _ = _env_run(L, reinit=True)
    k = int(np.flatnonzero(np.diff(modes) != 0)[0]) + 1
    jump_lit = np.max(np.abs(sigs[k] - sigs[k - 1]))
    jump_re = np.max(np.abs(sigs_re[k] - sigs_re[k - 1]))
    assert jump_lit > 20.0 * jump_re


def test_printed_gains_leave_observer_nearly_open_loop():
    """The printed L_i move the observer poles by < 2 % of the exosystem's (ERRATA 14)."""
    plant = mjs_env.paper_plant()
    ob = DisturbanceObserver(plant, PRINTED_L, 0.01)
    for i in range(2):
        p_obs = np.sort_complex(ob.poles()[i])
        p_exo = np.sort_complex(np.linalg.eigvals(plant.W[i]))
        assert np.max(np.abs(p_obs - p_exo)) < 0.02 * np.max(np.abs(p_exo))
        assert np.all(p_obs.real < 0)


def test_bad_gains_shape():
    plant = mjs_env.paper_plant()
    with pytest.raises(ValueError, match=r"expected shape \(2, 2, 5\)"):
        DisturbanceObserver(plant, np.zeros((2, 2, 4)), 0.01)
    with pytest.raises(TypeError, match="MJSPlant"):
        DisturbanceObserver("plant", PRINTED_L, 0.01)  # type: ignore[arg-type]
