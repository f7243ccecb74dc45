"""Exactness of the jump simulator against independent integrators and hand splitting."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from mjs_env import JumpSimulator, MJSPlant, ModeChain, paper_plant
from mjs_env.simulator import continuous_matrices

RTOL = 1e-8  # the bar; the simulator is exact up to rounding, solve_ivp is the limit here


def _ivp(M: np.ndarray, G: np.ndarray, z0: np.ndarray, w: np.ndarray, tau: float) -> np.ndarray:
    sol = solve_ivp(lambda t, z: M @ z + G @ w, (0.0, tau), z0, method="DOP853",
                    rtol=1e-13, atol=1e-13)
    assert sol.success
    return sol.y[:, -1]


class _NeverJumps(ModeChain):
    """A chain stuck in one mode (absorbing), to test the propagation alone."""

    def __init__(self, mode: int) -> None:
        self.mode = mode
        self.next_time = np.inf
        self.next_mode = mode


def test_no_jump_matches_solve_ivp_over_many_steps(plant: MJSPlant) -> None:
    sim = JumpSimulator(plant, 0.01)
    rng = np.random.default_rng(1)
    for mode in range(plant.n_modes):
        z = sim.initial_state(plant.x0, plant.sigma0)
        z_ref = z.copy()
        chain = _NeverJumps(mode)
        for k in range(50):
            w = np.array([rng.uniform(-3, 3), rng.uniform(-1, 1), 30.0])
            z, jumps = sim.step(z, k * sim.dt, chain, w)
            z_ref = _ivp(sim.M[mode], sim.G[mode], z_ref, w, sim.dt)
            assert jumps == 0
        np.testing.assert_allclose(z, z_ref, rtol=RTOL, atol=RTOL * np.abs(z_ref).max())


def test_jump_inside_a_step_matches_splitting_by_hand(plant: MJSPlant) -> None:
    dt = 0.05
    sim = JumpSimulator(plant, dt)
    # Find a seed whose first jump falls inside the first interval.
    for seed in range(10_000):
        chain = ModeChain(plant.Pi, np.random.default_rng(seed), 0)
        if chain.next_time < dt:
            break
    t_jump, new_mode = chain.next_time, chain.next_mode
    assert 0 < t_jump < dt and new_mode == 1
    z0 = sim.initial_state(plant.x0, plant.sigma0)
    w = np.array([2.0, 0.5, 30.0])
    probe = copy.deepcopy(chain)
    z1, jumps = sim.step(z0, 0.0, chain, w)
    # By hand: mode 0 up to the jump, then mode 1 to the end of the interval (unless it jumps again).
    assert probe.next_time == t_jump
    z_mid = _ivp(sim.M[0], sim.G[0], z0, w, t_jump)
    probe.jump()
    if probe.next_time > dt:
        z_ref = _ivp(sim.M[1], sim.G[1], z_mid, w, dt - t_jump)
        assert jumps == 1 and chain.mode == 1
        np.testing.assert_allclose(z1, z_ref, rtol=RTOL, atol=RTOL * np.abs(z_ref).max())
    # The state is continuous through the jump: x, xi and sigma do not jump, only the dynamics do.
    z_left = sim.propagate(z0, 0, t_jump, w)
    np.testing.assert_allclose(z_left, z_mid, rtol=RTOL, atol=RTOL * np.abs(z_mid).max())


def test_several_jumps_in_one_step_are_all_taken() -> None:
    fast = paper_plant().replace(Pi=np.array([[-500.0, 500.0], [400.0, -400.0]]))
    sim = JumpSimulator(fast, 0.05)
    chain = ModeChain(fast.Pi, np.random.default_rng(3), 0)
    times = []
    probe = copy.deepcopy(chain)
    while probe.next_time <= 0.05:
        times.append(probe.jump())
    assert len(times) >= 5
    z0 = sim.initial_state(fast.x0, fast.sigma0)
    w = np.array([1.0, -0.5, 30.0])
    z, jumps = sim.step(z0, 0.0, chain, w)
    assert jumps == len(times) and chain.mode == times[-1][1]
    # Reference: chain the exact segments by solve_ivp.
    z_ref, t, mode = z0, 0.0, 0
    for t_j, m in times:
        z_ref = _ivp(sim.M[mode], sim.G[mode], z_ref, w, t_j - t)
        t, mode = t_j, m
    z_ref = _ivp(sim.M[mode], sim.G[mode], z_ref, w, 0.05 - t)
    np.testing.assert_allclose(z, z_ref, rtol=RTOL, atol=RTOL * np.abs(z_ref).max())


def test_anti_test_a_wrong_mode_is_detected(plant: MJSPlant) -> None:
    # The comparison above can fail: propagating in the wrong mode is far off the reference.
    sim = JumpSimulator(plant, 0.01)
    z0 = sim.initial_state(plant.x0, plant.sigma0)
    w = np.array([1.0, 0.0, 30.0])
    wrong = sim.propagate(z0, 1, 0.01, w)
    right = _ivp(sim.M[0], sim.G[0], z0, w, 0.01)
    assert not np.allclose(wrong, right, rtol=RTOL)


@st.composite
def random_plants(draw: st.DrawFn) -> MJSPlant:
    N = draw(st.integers(1, 3))
    n = draw(st.integers(1, 4))
    p = draw(st.integers(1, 2))
    q = draw(st.integers(1, 2))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    rates = rng.uniform(0.0, 3.0, (N, N))
    np.fill_diagonal(rates, 0.0)
    Pi = rates - np.diag(rates.sum(axis=1))
    return MJSPlant(
        A=rng.normal(size=(N, n, n)), B=rng.normal(size=(N, n, p)), C=rng.normal(size=(N, n, 1)),
        C_d=rng.normal(size=(N, n, 1)), D=rng.normal(size=(N, 1, n)), D_d=rng.normal(size=(N, 1, n)),
        E_d=rng.normal(size=(N, 1, 1)), W=rng.normal(size=(N, q, q)), V=rng.normal(size=(N, 1, q)),
        Pi=Pi, x0=rng.normal(size=n), sigma0=rng.normal(size=q), mode0=0, y_h=np.array([1.0]),
    )


@settings(max_examples=25, deadline=None)
@given(plant=random_plants(), dt=st.floats(0.001, 0.2))
def test_one_step_is_exact_on_any_plant(plant: MJSPlant, dt: float) -> None:
    sim = JumpSimulator(plant, dt)
    M, G = continuous_matrices(plant)
    rng = np.random.default_rng(0)
    for mode in range(plant.n_modes):
        z0 = rng.normal(size=sim.n_z)
        w = rng.normal(size=sim.n_w)
        z, _ = sim.step(z0, 0.0, _NeverJumps(mode), w)
        ref = _ivp(M[mode], G[mode], z0, w, dt)
        np.testing.assert_allclose(z, ref, rtol=1e-7, atol=1e-7 * max(1.0, np.abs(ref).max()))


@settings(max_examples=25, deadline=None)
@given(plant=random_plants(), dt=st.floats(0.001, 0.2), split=st.floats(0.05, 0.95))
def test_semigroup_property(plant: MJSPlant, dt: float, split: float) -> None:
    # F(a) F(b) = F(a + b): splitting an interval anywhere changes nothing (why jump splits are exact).
    sim = JumpSimulator(plant, dt)
    rng = np.random.default_rng(1)
    s = rng.normal(size=sim.n_s)
    for mode in range(plant.n_modes):
        whole = sim.F[mode] @ s
        parts = sim.propagate_augmented(sim.propagate_augmented(s, mode, split * dt), mode,
                                        dt - split * dt)
        np.testing.assert_allclose(parts, whole, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(whole).max()))


def test_bad_dt_and_plant() -> None:
    with pytest.raises(ValueError, match=r"dt: expected a finite float > 0 seconds, got -0.1"):
        JumpSimulator(paper_plant(), -0.1)
    with pytest.raises(TypeError, match=r"plant: expected an MJSPlant, got dict"):
        JumpSimulator({}, 0.01)  # type: ignore[arg-type]


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), size=st.integers(1, 14), scale=st.floats(1e-6, 20.0))
def test_expm_small_matches_scipy(seed: int, size: int, scale: float) -> None:
    from scipy.linalg import expm

    from mjs_env.simulator import expm_small

    A = np.random.default_rng(seed).normal(size=(size, size)) * scale / size
    ref = expm(A)
    np.testing.assert_allclose(expm_small(A), ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())
