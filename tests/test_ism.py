"""Integral sliding mode controller: surface accuracy, switching law, input checks, closed loop."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

import mjs_env
from baselines.ism import ISMPolicy, surface_matrices
from baselines.observer import place_gains
from baselines.printed import PRINTED_K, PRINTED_L
from baselines.registry import make_baseline


def _config(**kw):
    return gym.make("MJS-ISM-v0", **kw).unwrapped.config


def _obs(cfg, z, mode):
    """Observation (float64) of the simulator state z = [x, xi, sigma] as the env builds it."""
    plant, sl = cfg.plant, cfg.obs_slices()
    o = np.zeros(cfg.obs_dim)
    x, xi = z[:4], z[4:5]
    o[sl["x"]] = x / cfg.obs_scale
    o[sl["xi"]] = xi / cfg.obs_scale
    o[sl["e"]] = (plant.D[mode] @ x - plant.y_h) / cfg.obs_scale
    o[sl["y_h"]] = plant.y_h / cfg.obs_scale
    o[sl["mode"]][mode] = 1.0
    return o


def _closed_loop_vs_continuous(dt, sigma0, T=1.0, mode=0):
    """Run the policy on exact samples of a no-jump plant (d = 0) and, alongside, the exact continuous
    observer (6) and surface integral J = x_bar - x_bar(0) - int (A x + B u1 + C h_hat + H y_h) fed the
    same held u and u1 (joint linear system, one matrix exponential per interval)."""
    plant = mjs_env.paper_plant().replace(Pi=np.zeros((2, 2)), mode0=mode, sigma0=sigma0)
    cfg = _config(plant=plant, dt=dt)
    L = place_gains(plant, np.array([-3.0, -4.0]))
    # The residual test for unseen jumps is off: this compares the discretization of (6) and (15) with
    # the continuous observer and surface, which have no such test (it would skip early intervals
    # while |h - h_hat| > epsilon).
    pol = ISMPolicy(cfg, L, -PRINTED_K, unseen_jump_factor=None)
    sim = mjs_env.JumpSimulator(plant, dt)
    na, q, p = plant.n_aug, plant.n_exo, plant.n_inputs
    nz = sim.n_z
    A, B, H, C, V, W = (plant.A_bar[mode], plant.B_bar[mode], plant.H_bar[mode], plant.C_bar[mode],
                        plant.V[mode], plant.W[mode])
    Li = L[mode]
    W_L = W + Li @ C @ V
    # Joint state [z (nz), omega (q), J (na)], held inputs [u (p), u1 (p), y_h (1)]; d = 0.
    n = nz + q + na
    big = np.zeros((n + 2 * p + 1, n + 2 * p + 1))
    iu, iu1, iy = n, n + p, n + 2 * p
    big[:nz, :nz] = sim.M[mode]
    big[:nz, iu : iu + p] = sim.G[mode][:, :p]
    big[:nz, iy:] = sim.G[mode][:, -1:]
    big[nz : nz + q, :na] = Li @ A - W_L @ Li
    big[nz : nz + q, nz : nz + q] = W_L
    big[nz : nz + q, iu : iu + p] = Li @ B
    big[nz : nz + q, iy:] = Li @ H
    # J' = B (u - u1) + C V sigma - C V (omega - L x_bar)
    big[nz + q : n, iu : iu + p] = B
    big[nz + q : n, iu1 : iu1 + p] = -B
    big[nz + q : n, na:nz] = C @ V
    big[nz + q : n, nz : nz + q] = -C @ V
    big[nz + q : n, :na] = C @ V @ Li
    Fexp = expm(big * dt)
    s = np.zeros(n + 2 * p + 1)
    s[:nz] = sim.initial_state(plant.x0, plant.sigma0)
    s[nz : nz + q] = Li @ s[:na]  # sigma_hat(0) = 0
    s[iy] = plant.y_h[0]
    state = None
    for _ in range(round(T / dt)):
        a, state = pol.predict(_obs(cfg, s[:nz], mode), state)
        s[iu : iu + p] = np.clip(a.astype(np.float64), -1, 1) * cfg.u_max
        s[iu1 : iu1 + p] = pol.last_u1[0]
        s = Fexp @ s
    pol.predict(_obs(cfg, s[:nz], mode), state)  # the update of the last interval
    sig_ref = s[nz : nz + q] - Li @ s[:na]
    s_ref = pol.F[mode] @ s[nz + q : n]
    h_err = abs(pol.last_h_hat[0, 0] - V @ sig_ref)
    return float(np.max(h_err)), float(abs(pol.last_s[0, 0] - s_ref[0])), float(abs(s_ref[0]))


def test_surface_and_observer_second_order_in_closed_loop():
    errs = [_closed_loop_vs_continuous(dt, np.array([0.04, 0.98])) for dt in (0.02, 0.01, 0.005)]
    for j in (0, 1):
        e = [r[j] for r in errs]
        assert 3.0 < e[0] / e[1] < 6.0 and 3.0 < e[1] / e[2] < 6.0, e
    assert errs[1][1] < 1e-3 * max(1.0, errs[1][2])


def test_surface_exact_without_disturbance():
    h_err, s_err, _ = _closed_loop_vs_continuous(0.01, np.zeros(2))
    assert h_err < 1e-9 and s_err < 1e-9


def test_surface_matrices_and_singular_FB():
    plant = mjs_env.paper_plant()
    F = surface_matrices(plant, "pinv")
    np.testing.assert_allclose(F @ plant.B_bar, np.ones((2, 1, 1)), atol=1e-12)
    Ft = surface_matrices(plant, "transpose")
    np.testing.assert_allclose(Ft, np.transpose(plant.B_bar, (0, 2, 1)))
    # F orthogonal to B in mode 1 (it only reads the integral state, where B-bar is zero): F B = 0.
    bad = F.copy()
    bad[1] = [[0.0, 0.0, 0.0, 0.0, 1.0]]
    with pytest.raises(ValueError, match="nonsingular"):
        surface_matrices(plant, bad)
    cfg = _config()
    with pytest.raises(ValueError, match="nonsingular"):
        ISMPolicy(cfg, PRINTED_L, -PRINTED_K, F=bad)
    with pytest.raises(ValueError, match=r"expected shape \(2, 1, 5\)"):
        surface_matrices(plant, np.zeros((2, 5)))
    with pytest.raises(ValueError, match="'pinv', 'transpose'"):
        surface_matrices(plant, "inverse")


@settings(max_examples=60, deadline=None)
@given(s=st.floats(-10, 10).filter(lambda v: abs(v) > 1e-6),
       e_h=st.floats(-1, 1), d=st.floats(-1, 1), mode=st.integers(0, 1),
       F_kind=st.sampled_from(["pinv", "transpose"]))
def test_sign_law_gives_the_reaching_condition(s, e_h, d, mode, F_kind):
    """(25) with ERRATA 6, p = 1: s s' <= -alpha |F B| |s| whenever |e_h| <= epsilon and |d| <= 1."""
    cfg = _config()
    alpha, eps = 0.7, 1.0
    pol = ISMPolicy(cfg, PRINTED_L, -PRINTED_K, F=F_kind, alpha=alpha, epsilon=eps, switching="sign")
    plant = cfg.plant
    Fi, Bi, Ci, Cdi = pol.F[mode], plant.B_bar[mode], plant.C_bar[mode], plant.C_d_bar[mode]
    u2 = pol.switching_control(np.array([[s]]), np.array([mode]))[0]
    s_dot = Fi @ (Bi @ u2 + Ci @ np.array([e_h]) + Cdi @ np.array([d]))
    bound = -alpha * np.linalg.norm(Bi.T @ Fi.T, 2) * abs(s)
    assert s * s_dot[0] <= bound + 1e-9 * abs(s)


def test_boundary_layer_is_linear_inside_and_saturates_outside():
    cfg = _config()
    pol = ISMPolicy(cfg, PRINTED_L, -PRINTED_K, boundary_width=0.1)
    sign = ISMPolicy(cfg, PRINTED_L, -PRINTED_K, switching="sign")
    m = np.array([0])
    G = pol.G[0, 0, 0]
    assert G > 0
    np.testing.assert_allclose(pol.switching_control(np.array([[0.05]]), m), [[-G * 0.5]])
    np.testing.assert_allclose(pol.switching_control(np.array([[3.0]]), m), [[-G]])
    np.testing.assert_allclose(sign.switching_control(np.array([[1e-6]]), m), [[-G]])
    np.testing.assert_allclose(sign.switching_control(np.array([[0.0]]), m), [[0.0]])


def test_config_and_shape_errors():
    with pytest.raises(ValueError, match="observe_mode=True"):
        ISMPolicy(_config(observe_mode=False), PRINTED_L, -PRINTED_K)
    with pytest.raises(ValueError, match="observation='state'"):
        ISMPolicy(_config(observation="output"), PRINTED_L, -PRINTED_K)
    with pytest.raises(TypeError, match="EnvConfig"):
        ISMPolicy(mjs_env.paper_plant(), PRINTED_L, -PRINTED_K)  # type: ignore[arg-type]
    cfg = _config()
    with pytest.raises(ValueError, match=r"K: expected shape \(2, 1, 5\)"):
        ISMPolicy(cfg, PRINTED_L, np.zeros((2, 5)))
    with pytest.raises(ValueError, match="switching"):
        ISMPolicy(cfg, PRINTED_L, -PRINTED_K, switching="tanh")
    pol = ISMPolicy(cfg, PRINTED_L, -PRINTED_K)
    with pytest.raises(ValueError, match=r"expected shape \(9,\) or \(n_envs, 9\), got \(8,\)"):
        pol.predict(np.zeros(8))
    with pytest.raises(ValueError, match=r"state: expected shape \(1, "):
        pol.predict(np.zeros(9), state=np.zeros((1, 3)))
    with pytest.raises(ValueError, match="finite"):
        pol.predict(np.full(9, np.nan))


def test_batch_equals_single_runs_with_resets():
    """A batch of 3 envs with staggered episode starts gives the same actions as 3 separate runs."""
    cfg = _config()
    pol = ISMPolicy(cfg, PRINTED_L, -PRINTED_K)
    envs = [gym.make("MJS-ISM-v0") for _ in range(3)]
    obs = np.stack([e.reset(seed=10 + i)[0] for i, e in enumerate(envs)])
    singles = [None, None, None]
    state = None
    for k in range(60):
        starts = np.array([k == 0, k == 0 or k == 30, k == 0])
        if k == 30:
            obs[1] = envs[1].reset(seed=99)[0]
        a, state = pol.predict(obs, state, episode_start=starts)
        for i in range(3):
            ai, singles[i] = pol.predict(obs[i], singles[i], episode_start=np.array([starts[i]]))
            np.testing.assert_allclose(ai, a[i], atol=1e-6)
        obs = np.stack([e.step(a[i])[0] for i, e in enumerate(envs)])


def _rollout(policy, seed, steps=1000, **env_kw):
    env = gym.make("MJS-ISM-v0", **env_kw)
    obs, info = env.reset(seed=seed)
    state, e = None, []
    for k in range(steps):
        a, state = policy.predict(obs, state, episode_start=np.array([k == 0]))
        obs, _, term, _, info = env.step(a)
        e.append(abs(info["e"][0]))
        if term:
            return np.array(e), True
    return np.array(e), False


def test_printed_literal_diverges_and_printed_stable_sign_does_not():
    cfg = _config()
    lit = make_baseline("ism-printed-literal", cfg)
    fixed = make_baseline("ism-printed", cfg)
    for seed in range(3):
        _, div = _rollout(lit, seed, steps=600)
        assert div, "u1 = +K x_bar as printed should diverge within a few seconds"
        e, div = _rollout(fixed, seed)
        assert not div and np.all(np.isfinite(e))


def _lockstep(name, seeds, steps=1000, **env_kw):
    """Run baseline ``name`` on several seeds in lockstep (one batched predict per step)."""
    envs = [gym.make("MJS-ISM-v0", **env_kw) for _ in seeds]
    pol = make_baseline(name, envs[0].unwrapped.config)
    obs = np.stack([e.reset(seed=int(s))[0] for e, s in zip(envs, seeds, strict=True)])
    alive = np.ones(len(seeds), dtype=bool)
    abs_e = np.full((steps, len(seeds)), np.nan)
    peak_x = np.zeros(len(seeds))
    state = None
    for k in range(steps):
        a, state = pol.predict(obs, state, episode_start=np.full(len(seeds), k == 0))
        for i in np.flatnonzero(alive):
            obs[i], _, term, _, info = envs[i].step(a[i])
            abs_e[k, i] = abs(info["e"][0])
            peak_x[i] = max(peak_x[i], float(np.linalg.norm(info["x_bar"])))
            alive[i] = not term
    return alive, abs_e, peak_x


def test_corrected_ism_bounded_and_tracks_statistically_on_20_seeds():
    """ERRATA 16: tracking as a statistic. Measured on seeds 0-19 (10 s, default task): every episode
    bounded, mean |e| over t >= 2 s 0.27 for y_h = 30 (14.6 with ism-feasibility; the zero input:
    about 176). The bounds below leave room for solver-level changes of the synthesized gains."""
    alive, abs_e, peak_x = _lockstep("ism", range(20))
    assert alive.all()
    assert np.max(peak_x) < 2e3
    mean_after = float(np.mean(abs_e[199:]))
    assert mean_after < 20.0
    # Statistically stationary, not growing: the last 4 s are no worse than seconds 2-6.
    assert np.mean(abs_e[600:]) < 1.5 * np.mean(abs_e[199:600])


def test_switching_gain_equals_unit_vector_form_for_scalar_input():
    """For p = 1, (18) with ERRATA 6 is u2 = -(F B)^-1 (alpha |F B| + eps ||F C|| + d ||F C_d||) sign(s)."""
    plant = mjs_env.paper_plant()
    cfg = _config()
    for F in ("pinv", "transpose"):
        pol = ISMPolicy(cfg, PRINTED_L, -PRINTED_K, F=F, alpha=0.7, epsilon=1.3, d_bound=0.9)
        for i in range(2):
            FB = (pol.F[i] @ plant.B_bar[i])[0, 0]
            expected = (0.7 * abs(FB) + 1.3 * np.linalg.norm(pol.F[i] @ plant.C_bar[i])
                        + 0.9 * np.linalg.norm(pol.F[i] @ plant.C_d_bar[i])) / FB
            np.testing.assert_allclose(pol.G[i, 0, 0], expected, rtol=1e-12)


def _run_with_hidden_excursion(unseen_jump_factor, k_event=350, steps=400, frac=(0.2, 0.7), base=1):
    """Exact plant (d = 0) held in mode ``base`` except inside step ``k_event``, where it visits the other
    mode on ``[t_k + frac[0] dt, t_k + frac[1] dt]`` and comes back: the policy sees ``base`` at both
    ends. Returns the error ``|sigma_hat - sigma|`` of the policy's estimate against the exact exosystem
    state at every observation, and the flags of the residual test. ``base = 1`` (mode 2 of the paper)
    is the harmful case: its observer gain is large (``h = 0.1 sigma_1`` is weakly observed)."""
    plant = mjs_env.paper_plant().replace(mode0=base, Pi=np.zeros((2, 2)))
    cfg = _config(plant=plant)
    design = make_baseline("ism", _config())  # the ism gains of the paper plant (Pi only enters K, L)
    pol = ISMPolicy(cfg, design.observer.L, design.K, unseen_jump_factor=unseen_jump_factor)
    sim = mjs_env.JumpSimulator(plant, cfg.dt)
    nz, p, na = sim.n_z, plant.n_inputs, plant.n_aug
    other = 1 - base

    def flow(mode, tau, z, u):
        big = np.zeros((nz + p + 1, nz + p + 1))
        big[:nz, :nz] = sim.M[mode]
        big[:nz, nz : nz + p] = sim.G[mode][:, :p]
        big[:nz, nz + p :] = sim.G[mode][:, -1:]
        out = expm(big * tau) @ np.concatenate([z, u, plant.y_h])
        return out[:nz]

    z = sim.initial_state(plant.x0, plant.sigma0)
    state, err, flags = None, [], []
    for k in range(steps):
        a, state = pol.predict(_obs(cfg, z, base), state)
        err.append(float(np.linalg.norm(state[0, pol._slots["sigma"]] - z[na:])))
        flags.append(bool(pol.last_unseen_jump[0]))
        u = np.clip(a.astype(np.float64), -1, 1) * cfg.u_max
        if k == k_event:
            t0, t1 = frac[0] * cfg.dt, frac[1] * cfg.dt
            z = flow(base, cfg.dt - t1, flow(other, t1 - t0, flow(base, t0, z, u), u), u)
        else:
            z = flow(base, cfg.dt, z, u)
    return np.array(err), np.array(flags)


def test_hidden_jump_inside_one_step_is_caught_by_the_residual_test():
    """ISSUE 12 item 2: i -> j -> i inside one 10 ms step (same mode at both samples). The residual of
    that interval is far beyond what |h - h_hat| <= epsilon and |d| <= d_bound allow: the test flags it
    (at the observation that ends the interval, and nowhere else once the observer converged) and the
    estimate stays on the exact sigma. Without the test the same run wrecks it."""
    k = 350
    err, flags = _run_with_hidden_excursion(1.0, k_event=k)
    err_off, flags_off = _run_with_hidden_excursion(None, k_event=k)
    assert flags[k + 1]
    assert not flags[250 : k + 1].any() and not flags[k + 2 :].any()
    assert err[300 : k + 1].max() < 0.05  # converged before the event (decay-2 observer)
    assert err[k + 1 :].max() < 0.05  # and unharmed by it
    assert not flags_off.any()
    np.testing.assert_allclose(err_off[: k + 1], err[: k + 1], rtol=0, atol=1e-9)  # same run up to k
    # Measured: 0.549 without the test against 0.0164 with it (sigma_hat error just after the event).
    assert err_off[k + 1] > 0.3 and err_off[k + 1] > 20 * err[k + 1]


def test_residual_test_never_locks_the_observer():
    """A residual that stays beyond the bound (here: the estimate starts far off, sigma_hat(0) = 0) is
    not a jump: only the first outlier of a run is skipped, so the observer still converges."""
    err, flags = _run_with_hidden_excursion(1.0, k_event=10**6, base=0)
    assert flags[:100].sum() >= 1
    assert not (flags[1:] & flags[:-1]).any()  # never two skipped intervals in a row
    assert err[300:].max() < 0.05


def test_observer_floors_on_validation_seeds():
    """ISSUE 12 item 2 floors, on 20 validation seeds (never the test seeds): h RMS over t >= 2 s at
    most 0.1 on the default task, and at fast-switching (Pi x 5) at most 0.5 and below the RMS of h
    itself (the estimate h_hat = 0) on every seed. Measured: default mean 0.022 (max 0.050);
    fast-switching mean 0.050, max 0.221 against h RMS 0.60-0.83."""
    from benchmarks.compare import rollout_vector
    from benchmarks.metrics import episode_metrics
    from benchmarks.scenarios import SCENARIOS
    from mjs_env.protocol import VALIDATION_SEED0

    seeds = list(range(VALIDATION_SEED0, VALIDATION_SEED0 + 20))
    for name, floor in (("default", 0.1), ("fast-switching", 0.5)):
        sc = SCENARIOS[name]
        traces = rollout_vector(make_baseline("ism", sc.policy_config()), sc, seeds)
        rms = np.array([episode_metrics(t)["h_rms_after_transient"] for t in traces])
        h_itself = np.array([np.sqrt(np.mean(np.sum(t.h[t.t >= 2.0] ** 2, axis=1))) for t in traces])
        if name == "default":
            assert rms.mean() <= floor
        else:
            assert np.all(rms <= floor) and np.all(rms < h_itself)
