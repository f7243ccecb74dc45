"""Every named baseline through SB3's evaluate_policy; registry errors; linear-policy facts."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mjs_env
from baselines.linear import LinearPolicy, ZeroPolicy, reference_feedforward, steady_state_maps
from baselines.printed import PRINTED_K
from baselines.registry import BASELINES, make_baseline
from baselines.stability import closed_loop_sampled, jump_probabilities, ms_stability_sampled

STEPS = 300  # 3 s episodes keep the file fast


def _vec(seeds, **kw):
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda kw=kw: Monitor(gym.make("MJS-ISM-v0", max_episode_steps=STEPS, **kw))
                        for _ in seeds])
    venv.seed(int(seeds[0]))  # DummyVecEnv seeds env i with seed + i at the next reset
    return venv


def _config(**kw):
    return gym.make("MJS-ISM-v0", **kw).unwrapped.config


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_every_baseline_runs_through_evaluate_policy(name):
    from stable_baselines3.common.evaluation import evaluate_policy

    venv = _vec([100, 101])
    policy = make_baseline(name, venv.envs[0].unwrapped.config)
    rewards, lengths = evaluate_policy(policy, venv, n_eval_episodes=2, deterministic=True,
                                       return_episode_rewards=True, warn=True)
    assert len(rewards) == 2 and all(np.isfinite(rewards))
    if name == "ism-printed-literal":
        assert max(lengths) < STEPS  # diverges (terminated) before the time limit
    elif name == "zero":
        assert min(lengths) == STEPS
    if name.startswith("ism"):
        assert policy.last_h_hat.shape == (2, 1)


def _costs(name, seeds, steps=1000, **kw):
    """Lockstep rollouts of one baseline on several seeds (one batched predict per step)."""
    envs = [gym.make("MJS-ISM-v0", **kw) for _ in seeds]
    policy = make_baseline(name, envs[0].unwrapped.config)
    obs = np.stack([e.reset(seed=int(s))[0] for e, s in zip(envs, seeds, strict=True)])
    alive = np.ones(len(seeds), dtype=bool)
    cost = np.zeros(len(seeds))
    abs_e = np.full((steps, len(seeds)), np.nan)
    state = None
    for k in range(steps):
        a, state = policy.predict(obs, state, episode_start=np.full(len(seeds), k == 0))
        for i in np.flatnonzero(alive):
            obs[i], r, term, _, info = envs[i].step(a[i])
            cost[i] -= r
            abs_e[k, i] = abs(info["e"][0])
            alive[i] = not term
    return cost, alive, abs_e


def test_jump_lq_beats_zero_on_paired_seeds():
    seeds = range(6)
    c_lq, alive_lq, _ = _costs("jump-lq", seeds, steps=500)
    c_zero, _, _ = _costs("zero", seeds, steps=500)
    assert alive_lq.all()
    assert np.all(c_lq < c_zero)


def test_per_mode_lqr_is_mean_square_unstable_and_jump_lq_is_not():
    """DESIGN-NOTES 1: per-mode LQR ignores the jumps and the sampled switched loop is MS-unstable."""
    from baselines.riccati import jump_lq, per_mode_lqr

    cfg = _config()
    plant, dt = cfg.plant, cfg.dt
    P = jump_probabilities(plant.Pi, dt)
    per_mode = per_mode_lqr(plant, dt)
    joint = jump_lq(plant, dt)
    r_pm = ms_stability_sampled(closed_loop_sampled(plant, dt, per_mode.K), P)
    r_lq = ms_stability_sampled(closed_loop_sampled(plant, dt, joint.K), P)
    assert not r_pm.stable and r_pm.abscissa_or_radius > 1.0
    assert r_lq.stable
    # Each per-mode gain alone stabilizes its own mode (so the failure is the switching).
    for i in range(plant.n_modes):
        Phi = closed_loop_sampled(plant, dt, per_mode.K)[i]
        assert np.max(np.abs(np.linalg.eigvals(Phi))) < 1.0


def test_registry_errors():
    cfg = _config()
    with pytest.raises(ValueError, match="expected one of .*'ism'.*'zero'"):
        make_baseline("ism-v2", cfg)
    with pytest.raises(TypeError, match="EnvConfig"):
        make_baseline("zero", mjs_env.paper_plant())  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="observe_mode=True"):
        make_baseline("jump-lq", _config(observe_mode=False))
    with pytest.raises(ValueError, match="observation='state'"):
        make_baseline("printed-gains", _config(observation="output"))
    zero = make_baseline("zero", _config(observe_mode=False, observation="output"))
    a, s = zero.predict(np.zeros(4, dtype=np.float32))
    assert a.shape == (1,) and s is None and a[0] == 0.0
    with pytest.raises(ValueError, match=r"expected shape \(4,\) or \(n_envs, 4\)"):
        zero.predict(np.zeros(9))
    with pytest.raises(TypeError):
        make_baseline("zero", cfg, alpha=1.0)


def test_printed_gains_policy_is_minus_K_x_bar():
    cfg = _config()
    pol = make_baseline("printed-gains", cfg)
    obs = np.array([0.2, -0.2, 0.4, -0.2, 0.05, -0.1, 0.3, 0.0, 1.0])
    x_bar = obs[:5] * 100.0
    a, _ = pol.predict(obs)
    expected = np.clip(-PRINTED_K[1] @ x_bar, -100, 100) / 100.0
    np.testing.assert_allclose(a, expected, rtol=1e-6)


def test_steady_state_feedforward_is_an_equilibrium():
    """u = K x_bar + N y_h at x = x_ss (xi = 0) gives u_ss, and (x_ss, u_ss) is an equilibrium."""
    plant = mjs_env.paper_plant()
    X, U = steady_state_maps(plant)
    K = np.random.default_rng(0).normal(size=(2, 1, 5))
    N = reference_feedforward(plant, K)
    for i in range(2):
        x_ss, u_ss = X[i] @ plant.y_h, U[i] @ plant.y_h
        np.testing.assert_allclose(plant.A[i] @ x_ss + plant.B[i] @ u_ss, 0.0, atol=1e-9)
        np.testing.assert_allclose(plant.D[i] @ x_ss, plant.y_h, atol=1e-9)
        u = K[i] @ np.concatenate([x_ss, [0.0]]) + N[i] @ plant.y_h
        np.testing.assert_allclose(u, u_ss, atol=1e-9)
    # DESIGN-NOTES 1: the steady-state input changes sign between the modes.
    assert np.sign(U[0, 0, 0]) != np.sign(U[1, 0, 0])


def test_linear_policy_checks():
    cfg = _config()
    with pytest.raises(ValueError, match=r"K: expected shape \(2, 1, 5\)"):
        LinearPolicy(cfg, np.zeros((1, 5)))
    with pytest.raises(ValueError, match="feedforward"):
        LinearPolicy(cfg, np.zeros((2, 1, 5)), feedforward="integral")
    assert isinstance(make_baseline("zero", cfg), ZeroPolicy)


def test_lq_nominal_tracks_and_the_ism_layer_keeps_it():
    """Measured on seeds 0-19 x 10 s: jump-lq cost 0.173, ism-lq 0.174, mean |e| (t >= 2 s) 0.24 for
    both; ism (guaranteed-cost LMI nominal) 0.409 and 0.27 (ism-feasibility 88.4 and 14.6). Here 6
    seeds x 5 s, with margins."""
    seeds = range(6)
    c_lq, ok_lq, e_lq = _costs("jump-lq", seeds, steps=500)
    c_ism_lq, ok_ism_lq, e_ism_lq = _costs("ism-lq", seeds, steps=500)
    c_ism, ok_ism, _ = _costs("ism", seeds, steps=500)
    assert ok_lq.all() and ok_ism_lq.all() and ok_ism.all()
    assert np.nanmean(e_lq[199:]) < 1.0 and np.nanmean(e_ism_lq[199:]) < 1.0
    assert np.all(c_ism_lq < 1.2 * c_lq + 0.05)
    assert np.all(c_ism_lq < c_ism)


def test_printed_gains_refuse_another_plant():
    rng = np.random.default_rng(1)
    n, N = 2, 2
    small = mjs_env.MJSPlant(
        A=rng.normal(size=(N, n, n)), B=rng.normal(size=(N, n, 1)), C=rng.normal(size=(N, n, 1)),
        C_d=rng.normal(size=(N, n, 1)), D=rng.normal(size=(N, 1, n)), D_d=rng.normal(size=(N, 1, n)),
        E_d=np.zeros((N, 1, 1)), W=np.array([[[0.0, 1.0], [-1.0, 0.0]]] * N), V=np.ones((N, 1, 2)),
        Pi=np.array([[-1.0, 1.0], [1.0, -1.0]]), x0=np.zeros(n), sigma0=np.zeros(2), y_h=np.ones(1))
    cfg = _config(plant=small)
    for name in ("printed-gains", "ism-printed", "ism-printed-literal"):
        with pytest.raises(ValueError, match=r"only fit the paper's plant.*\(2, 1, 3\)"):
            make_baseline(name, cfg)
    # The model-based designs adapt: jump-lq is built for any plant.
    assert make_baseline("jump-lq", cfg).K.shape == (2, 1, 3)
