"""The batched vector env against SyncVectorEnv of the single env (the model is Gymnasium's
``test_cartpole_vector_equiv``): same seeds, same actions, same trajectories, across autoresets."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

import mjs_env  # noqa: F401  (registers MJS-ISM-v0)
from mjs_env.linalg import expm_stack, jump_split
from mjs_env.vector import INFO_KEYS, MJSISMVectorEnv

# Kwargs that exercise every reset draw, many jumps (some intervals hold several: rates x 20..60),
# divergence (a bound the open-loop plant crosses under random inputs) and a short horizon.
CASES: dict[str, dict[str, Any]] = {
    "default": {},
    "randomized": dict(x0_range=5.0, sigma0_range=0.1, random_mode0=True, y_h_range=(20.0, 40.0),
                       disturbance="noise"),
    "fast_switching": dict(rate_scale_range=(20.0, 60.0), disturbance="sinusoid"),
    "diverging": dict(divergence_bound=70.0, x0_range=2.0, rate_scale_range=(1.0, 5.0)),
}
N, HORIZON, STEPS = 4, 40, 130  # three autoresets per copy at least


def _sync(mode: AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs: Any) -> SyncVectorEnv:
    return SyncVectorEnv([lambda: gym.make("MJS-ISM-v0", max_episode_steps=HORIZON, **kwargs)
                          for _ in range(N)], autoreset_mode=mode)


def _actions(seed: int) -> np.ndarray:
    # Beyond [-1, 1] on purpose: clipping and u_raw are compared too.
    return np.random.default_rng(seed).uniform(-1.5, 1.5, (STEPS, N, 1)).astype(np.float32)


def _assert_info_equal(got: dict[str, Any], ref: dict[str, Any], exact: bool, where: str) -> None:
    assert set(got) == set(ref), where
    for key in ref:
        g, r = got[key], ref[key]
        if isinstance(r, dict):
            _assert_info_equal(g, r, exact, f"{where}/{key}")
        elif r.dtype == object:  # final_obs: one array or None per copy
            for gi, ri in zip(g, r, strict=True):
                assert (gi is None) == (ri is None), where
                if ri is not None:
                    _assert_close(gi, ri, exact, f"{where}/{key}")
        else:
            assert g.dtype == r.dtype and g.shape == r.shape, f"{where}/{key}"
            _assert_close(g, r, exact, f"{where}/{key}")


def _assert_close(g: np.ndarray, r: np.ndarray, exact: bool, where: str) -> None:
    if exact or g.dtype.kind in "biu":
        assert np.array_equal(g, r, equal_nan=True), where
    elif g.dtype == np.float32:
        # The float64 values differ by ~1e-13 relative, so a float32 rounding can flip one ulp.
        np.testing.assert_array_max_ulp(g, r, maxulp=1)
    else:
        # Rounding differences of batched products grow slowly along a trajectory: relative to each
        # copy's scale (its largest entry of that key, at least 1) they stay below 1e-9.
        scale = np.maximum(np.max(np.abs(r), axis=tuple(range(1, r.ndim)), keepdims=True)
                           if r.ndim > 1 else np.abs(r), 1.0)
        assert np.all(np.abs(g - r) <= 1e-9 * scale), (where, np.max(np.abs(g - r) / scale))


def _run_pair(kwargs: dict[str, Any], bitwise: bool, mode: AutoresetMode, seed: int = 11
              ) -> tuple[int, int, int]:
    vec = MJSISMVectorEnv(num_envs=N, max_episode_steps=HORIZON, bitwise=bitwise, autoreset_mode=mode,
                          **kwargs)
    ref = _sync(mode, **kwargs)
    obs, info = vec.reset(seed=seed)
    obs_r, info_r = ref.reset(seed=seed)
    _assert_close(obs, obs_r, bitwise, "reset obs")
    _assert_info_equal(info, info_r, bitwise, "reset info")
    jumps = multi = ended = 0
    for k, a in enumerate(_actions(seed)):
        got, want = vec.step(a), ref.step(a)
        _assert_close(got[0], want[0], bitwise, f"obs {k}")
        _assert_close(got[1], want[1], bitwise, f"reward {k}")
        assert np.array_equal(got[2], want[2]) and np.array_equal(got[3], want[3]), k
        _assert_info_equal(got[4], want[4], bitwise, f"info {k}")
        jumps += int(np.sum(want[4]["jumps"]))
        multi += int(np.sum(want[4]["jumps"] > 1))
        ended += int(np.sum(want[2] | want[3]))
    return jumps, multi, ended


@pytest.mark.parametrize("case", sorted(CASES))
def test_bitwise_mode_reproduces_sync_vector_env_exactly(case: str) -> None:
    jumps, multi, ended = _run_pair(CASES[case], bitwise=True, mode=AutoresetMode.NEXT_STEP)
    assert ended >= N * 2  # autoresets were crossed
    if case == "fast_switching":
        assert multi > 0  # intervals with several jumps were split
    if case == "diverging":
        assert ended > N * 3  # terminations on top of truncations


@pytest.fixture(params=["compiled", "numpy"])
def kernels(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    # The default mode with the compiled kernels (mjs_env._kernels) and with its NumPy code (what
    # runs where Numba is missing): both must match the single env.
    from mjs_env import _kernels

    if request.param == "numpy":
        monkeypatch.setattr(_kernels, "load", lambda: None)
    else:
        assert _kernels.load() is not None, "numba is a dependency: the kernels must load"
    return str(request.param)


@pytest.mark.parametrize("case", sorted(CASES))
def test_batched_mode_matches_sync_vector_env_to_rounding(case: str, kernels: str) -> None:
    vec = MJSISMVectorEnv(num_envs=N, **CASES[case])
    assert (vec._kern is not None) == (kernels == "compiled")
    jumps, multi, ended = _run_pair(CASES[case], bitwise=False, mode=AutoresetMode.NEXT_STEP)
    assert jumps > 0 and ended >= N * 2
    if case == "fast_switching":
        assert multi > 0  # intervals with several jumps were split (_finish_jumps)


@pytest.mark.parametrize("bitwise", [True, False])
def test_same_step_autoreset_matches_sync_vector_env(bitwise: bool) -> None:
    _, _, ended = _run_pair(CASES["diverging"], bitwise=bitwise, mode=AutoresetMode.SAME_STEP)
    assert ended > N * 3


def test_disabled_autoreset_and_reset_mask_match_sync_vector_env() -> None:
    kw = CASES["diverging"]
    vec = MJSISMVectorEnv(num_envs=N, max_episode_steps=HORIZON, bitwise=True,
                          autoreset_mode="Disabled", **kw)
    ref = _sync(AutoresetMode.DISABLED, **kw)
    vec.reset(seed=5)
    ref.reset(seed=5)
    resets = 0
    for k, a in enumerate(_actions(5)):
        got, want = vec.step(a), ref.step(a)
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]), k
        done = want[2] | want[3]
        if done.any():
            with pytest.raises(RuntimeError, match="reset_mask"):
                vec.step(a)
            o, i = vec.reset(options={"reset_mask": done.copy()})
            o_r, i_r = ref.reset(options={"reset_mask": done.copy()})
            assert np.array_equal(o, o_r)
            _assert_info_equal(i, i_r, True, f"masked reset {k}")
            resets += 1
    assert resets >= 3


def test_make_vec_reaches_the_batched_env_and_truncates_at_the_registered_horizon() -> None:
    env = gym.make_vec("MJS-ISM-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(env.unwrapped, MJSISMVectorEnv)
    assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert env.unwrapped.max_episode_steps == 1000
    assert env.observation_space.shape == (3, 9) and env.action_space.shape == (3, 1)
    short = gym.make_vec("MJS-ISM-v0", num_envs=2, vectorization_mode="vector_entry_point",
                         max_episode_steps=5, disturbance="none")
    obs0, _ = short.reset(seed=0)
    a = np.zeros((2, 1), dtype=np.float32)
    for k in range(1, 6):
        _, _, term, trunc, info = short.step(a)
        assert not term.any() and trunc.all() == (k == 5)
        np.testing.assert_allclose(info["t"], k * 0.01)
    obs, reward, term, trunc, info = short.step(a)  # next-step autoreset: the reset observation
    assert np.array_equal(obs, obs0) and np.all(reward == 0) and np.all(info["t"] == 0.0)


def test_seeding_is_deterministic_and_follows_the_sync_convention() -> None:
    a = _actions(0)[:30]

    def trace(seed: int | list[int | None], actions: np.ndarray = a) -> np.ndarray:
        env = MJSISMVectorEnv(num_envs=N, rate_scale_range=(5.0, 10.0), x0_range=3.0)
        obs = [env.reset(seed=seed)[0]]
        obs += [env.step(ak)[0] for ak in actions]
        return np.stack(obs)

    base = trace(3)
    assert np.array_equal(base, trace(3))
    assert np.array_equal(base, trace([3, 4, 5, 6]))
    # Copy k is seed 3 + k: seeding from 4 with the actions shifted by one copy shifts the copies.
    assert np.array_equal(base[:, 1:], trace(4, np.roll(a, -1, axis=1))[:, :-1])
    assert not np.array_equal(base, trace(4))


def test_bad_input_is_refused_with_clear_errors() -> None:
    env = MJSISMVectorEnv(num_envs=3)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((3, 1)))
    env.reset(seed=0)
    for bad in (np.zeros((2, 1)), np.zeros((3, 2)), np.zeros(4)):
        with pytest.raises(ValueError, match=r"expected shape \(3, 1\)"):
            env.step(bad)
    for value in (np.nan, np.inf):
        a = np.zeros((3, 1))
        a[1, 0] = value
        with pytest.raises(ValueError, match=r"finite.*\[1\]"):
            env.step(a)
    env.step(np.zeros(3))  # (N,) is accepted when p = 1
    with pytest.raises(ValueError, match="num_envs"):
        MJSISMVectorEnv(num_envs=0)
    with pytest.raises(TypeError, match="num_envs"):
        MJSISMVectorEnv(num_envs=2.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="autoreset_mode"):
        MJSISMVectorEnv(num_envs=2, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="max_episode_steps"):
        MJSISMVectorEnv(num_envs=2, max_episode_steps=0)
    with pytest.raises(ValueError, match="dt"):
        MJSISMVectorEnv(num_envs=2, dt=-1.0)  # validated by the single env
    with pytest.raises(ValueError, match="length"):
        env.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.zeros(3, dtype=bool)})


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 6), st.floats(0.01, 40.0), st.integers(0, 2**32 - 1))
def test_expm_stack_is_accurate_against_a_40_digit_reference(k: int, norm: float, seed: int) -> None:
    # The reference is mpmath's expm at 40 digits, not SciPy's: SciPy's own error reached 1.05x this
    # tolerance on k=3, norm=17, seed=1013 (8.4e-13 relative) while expm_stack's was 1.9e-16. Over 300
    # random cases expm_stack stayed below 0.006x the tolerance, SciPy below 0.35x.
    import mpmath

    A = np.random.default_rng(seed).normal(size=(k, 6, 6))
    A *= norm / np.abs(A).sum(axis=1).max(axis=1)[:, None, None]
    E = expm_stack(A)
    tol = 200 * np.finfo(float).eps * (1.0 + norm)  # backward stable; squarings amplify like ||A|| u
    with mpmath.workdps(40):
        for Ai, Ei in zip(A, E, strict=True):
            ref = np.array(mpmath.expm(mpmath.matrix(Ai.tolist())).tolist(), dtype=np.float64)
            assert np.abs(Ei - ref).max() <= tol * np.abs(ref).max()


def test_jump_split_propagation_agrees_with_scipy() -> None:
    env = MJSISMVectorEnv(num_envs=1)
    rng = np.random.default_rng(0)
    K = 40
    s = rng.normal(size=(K, env.sim.n_s)) * 30
    mode = rng.integers(0, 2, K)
    tau = rng.uniform(0.0, env.dt, K)
    tau[:3] = [0.0, env.dt, env.dt / 64]  # grid points and the no-op
    got = jump_split(env.sim.S, env.dt).propagate(s, mode, tau)
    for i in range(K):
        ref = expm(env.sim.S[mode[i]] * tau[i]) @ s[i]
        np.testing.assert_allclose(got[i], ref, rtol=1e-13, atol=1e-12 * np.abs(s[i]).max())
    assert np.array_equal(got[0], s[0])


def test_sb3_adapter_follows_dummy_vec_env_and_ppo_learns_on_it() -> None:
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.vec_env import MJSISMSB3VecEnv

    torch.set_num_threads(1)
    kw: dict[str, Any] = dict(divergence_bound=70.0, x0_range=2.0)
    ours = MJSISMSB3VecEnv(num_envs=N, max_episode_steps=HORIZON, bitwise=True, full_info=True, **kw)
    ref = DummyVecEnv([lambda: gym.make("MJS-ISM-v0", max_episode_steps=HORIZON, **kw)
                       for _ in range(N)])
    ours.seed(21)
    ref.seed(21)
    assert np.array_equal(np.asarray(ours.reset()), np.asarray(ref.reset()))
    ended = 0
    for a in _actions(21)[:90]:
        o, r, d, infos = ours.step(a)
        o_r, r_r, d_r, infos_r = ref.step(a)
        assert np.array_equal(np.asarray(o), np.asarray(o_r))
        assert np.array_equal(r, r_r) and np.array_equal(d, d_r)
        for i in range(N):
            assert set(infos[i]) == set(infos_r[i])
            for key, v in infos_r[i].items():
                assert np.array_equal(infos[i][key], v), key
            assert set(ours.reset_infos[i]) == set(ref.reset_infos[i])
        ended += int(d.sum())
    assert ended >= N
    assert ours.get_attr("dt") == [0.01] * N and ours.env_is_wrapped(gym.Wrapper) == [False] * N
    assert ours.env_method("_output_maps", indices=[1])[0].shape == (2, 13, 10)
    with pytest.raises(ValueError, match="step"):
        ours.env_method("step", np.zeros(1))
    with pytest.raises(AttributeError):
        ours.set_attr("dt", 0.1)

    model = PPO("MlpPolicy", MJSISMSB3VecEnv(num_envs=4, max_episode_steps=20), n_steps=16,
                batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    assert model.num_timesteps >= 128
    assert tuple(gym.make("MJS-ISM-v0").reset(seed=0)[1]) == INFO_KEYS


@pytest.mark.parametrize("seed", [12, 15])
def test_bitwise_divergence_at_the_bound_is_decided_as_the_single_env_does(seed: int) -> None:
    # A bound equal to ||x_bar|| after the first step (as math.hypot gives it), or one ulp below it:
    # the single env's test is hypot(x_bar) <= bound. The seeds are ones where the sum of squares
    # rounds to the other side of bound^2 (seed 15 at the bound, seed 12 one ulp below), so a batched
    # env that compared sums of squares alone would decide otherwise. (The default batched mode's
    # states differ from the single env's in the last bits, so at the bound it may differ anyway.)
    import math

    probe = gym.make("MJS-ISM-v0")
    probe.reset(seed=seed)
    action = np.array([0.3], dtype=np.float32)
    x_bar = probe.step(action)[4]["x_bar"]
    at = math.hypot(*x_bar.tolist())
    for bound, expected in ((at, False), (math.nextafter(at, 0.0), True)):
        single = gym.make("MJS-ISM-v0", divergence_bound=bound)
        single.reset(seed=seed)
        assert single.step(action)[2] is expected
        vec = MJSISMVectorEnv(num_envs=2, divergence_bound=bound, bitwise=True)
        vec.reset(seed=[seed, seed])
        assert vec.step(np.array([[0.3], [0.3]], dtype=np.float32))[2].tolist() == [expected, expected]


def test_jump_bracket_then_the_step_map_is_the_exact_split() -> None:
    # F_b(dt) [F_b(-tau) F_a(tau) s] must be F_b(dt - tau) F_a(tau) s, the split the single env takes.
    env = MJSISMVectorEnv(num_envs=1)
    split = jump_split(env.sim.S, env.dt)
    assert split.H is not None  # the paper plant: ||S dt||_1 = 0.7 <= 1
    rng = np.random.default_rng(1)
    K, dt, S = 60, env.dt, env.sim.S
    s = rng.normal(size=(K, env.sim.n_s)) * 30
    a = rng.integers(0, 2, K)
    b = 1 - a
    tau = rng.uniform(0.0, dt, K)
    tau[:3] = [0.0, dt, split.grid_h * 5]  # the ends and a grid point
    w = split.bracket(s, a, b, tau)
    for i in range(K):
        got = env.sim.F[b[i]] @ w[i]
        ref = expm(S[b[i]] * (dt - tau[i])) @ (expm(S[a[i]] * tau[i]) @ s[i])
        np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-12 * np.abs(s[i]).max())


@pytest.mark.parametrize("bitwise", [True, False])
def test_a_plant_too_fast_for_the_bracket_table_still_matches_sync_vector_env(bitwise: bool) -> None:
    kw: dict[str, Any] = dict(dt=0.05, rate_scale_range=(5.0, 20.0), disturbance="sinusoid")
    assert MJSISMVectorEnv(num_envs=1, **kw)._split.H is None  # ||S dt||_1 = 3.5 > 1: the general split
    jumps, multi, ended = _run_pair(kw, bitwise=bitwise, mode=AutoresetMode.NEXT_STEP)
    assert jumps > 50 and multi > 0 and ended >= N


def test_vector_keywords_and_options_are_strict() -> None:
    with pytest.raises(TypeError, match="bitwise: expected a bool"):
        MJSISMVectorEnv(num_envs=2, bitwise="False")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="observe_mode"):
        MJSISMVectorEnv(num_envs=2, observe_mode="no")
    env = MJSISMVectorEnv(num_envs=2)
    with pytest.raises(ValueError, match=r"options: unknown key\(s\) \['y_h'\]"):
        env.reset(seed=0, options={"y_h": 10.0})
    env.reset(seed=0)
    for bad in (np.array([["a"], ["b"]]), None, "0.5"):
        with pytest.raises(TypeError, match=r"actions: expected a numeric array of shape \(2, 1\)"):
            env.step(bad)


def test_two_mode_holding_draws_are_the_chains_own_draws() -> None:
    # A ModeChain's jump times against the pre-drawn standard exponentials scaled by the new mode's
    # mean, bit for bit, and the generator left where the chain leaves it (rates as in the default
    # plant, and a rate-scaled one; the same seed in both).
    from mjs_env.markov import ModeChain, two_mode_holding_draws

    for Pi, seed in ((np.array([[-0.8, 0.8], [1.3, -1.3]]), 3), (np.array([[-37.1, 37.1], [5.9, -5.9]]), 8)):
        chain = ModeChain(Pi, np.random.default_rng(seed), 1)
        rng = np.random.default_rng(seed)
        means = chain.mean_holding_times
        assert means == [1.0 / 0.8, 1.0 / 1.3] if seed == 3 else means == [1.0 / 37.1, 1.0 / 5.9]
        first = two_mode_holding_draws(rng, 1)[0]  # the draw of restart
        t, mode = means[1] * first, 1
        assert t == chain.next_time
        for block in (1, 8, 3, 8, 16):
            for e in two_mode_holding_draws(rng, block):
                t_jump, new_mode = chain.jump()
                mode = 1 - mode
                assert new_mode == mode
                t = t_jump + means[mode] * e
                assert t == chain.next_time  # exact
        assert rng.bit_generator.state == chain._rng.bit_generator.state


@pytest.mark.parametrize("dim, hold, amplitude", [(1, 1.0, 1.0), (1, 0.013, 0.3), (2, 0.2, 2.5),
                                                  (1, 1.0, 0.0)])
def test_piecewise_draws_are_those_of_uniform_and_exponential(dim: int, hold: float,
                                                              amplitude: float) -> None:
    # Reference: the segments drawn with rng.uniform(-a, a) and rng.exponential(hold), one at a time
    # (the formula the disturbance documents); the chunks must hold exactly those values.
    import math

    from mjs_env.disturbances import PiecewiseConstant

    dt, n = 0.01, 3000  # three chunks
    d = PiecewiseConstant(amplitude=amplitude, hold=hold)
    d.reset(np.random.default_rng(21), dim, dt)
    rng = np.random.default_rng(21)
    want = []
    while len(want) < n:
        value = rng.uniform(-amplitude, amplitude) if dim == 1 else rng.uniform(-amplitude, amplitude, dim)
        length = math.ceil(rng.exponential(hold) / dt) or 1
        want.extend([np.broadcast_to(value, (dim,))] * length)
    got = np.array([d.value(k) for k in range(n)])
    assert np.array_equal(got, np.array(want[:n]))
    assert np.all(np.abs(got) <= amplitude)
    with pytest.raises(OverflowError):  # 2 * amplitude overflows: NumPy's refusal, as before
        PiecewiseConstant(amplitude=1e308).reset(np.random.default_rng(0), 1, dt)


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_many_copies_keep_the_seed_to_episode_mapping_and_the_one_hot(kernels: str) -> None:
    # More copies than one block of the chunk writes (64) and non-contiguous masked resets: modes,
    # jump counts and disturbances equal the single envs' exactly (default batched mode), the rest
    # to rounding; the block product's one-hot follows the modes.
    n, horizon = 150, 60
    kw = dict(rate_scale_range=(1.0, 8.0), x0_range=1.0)
    vec = MJSISMVectorEnv(num_envs=n, max_episode_steps=horizon, autoreset_mode="Disabled", **kw)
    ref = SyncVectorEnv([lambda: gym.make("MJS-ISM-v0", max_episode_steps=horizon, **kw)
                         for _ in range(n)], autoreset_mode=AutoresetMode.DISABLED)
    vec.reset(seed=77)
    ref.reset(seed=77)
    actions = np.random.default_rng(2).uniform(-1.0, 1.0, (200, n, 1))
    masks = 0
    for k, a in enumerate(actions):
        got, want = vec.step(a), ref.step(a)
        for key in ("mode", "jumps", "d"):
            assert np.array_equal(got[4][key], want[4][key]), (k, key)
        _assert_info_equal(got[4], want[4], False, f"info {k}")
        oh = np.zeros((2, n))
        oh[vec._mode, np.arange(n)] = 1.0
        assert np.array_equal(vec._oh, oh), k
        done = want[2] | want[3]
        if k % 37 == 36:  # reset every third copy too, on top of the finished ones: runs of 1 or 2
            done = done | (np.arange(n) % 3 == 0)
        if done.any():
            masks += 1
            o, i = vec.reset(options={"reset_mask": done.copy()})
            o_r, i_r = ref.reset(options={"reset_mask": done.copy()})
            _assert_info_equal(i, i_r, False, f"masked reset {k}")
    assert masks >= 4


def test_benchmark_profile_times_the_step_parts_on_the_instance_only() -> None:
    from benchmarks.speed.vector_throughput import SECTIONS, profile_sections

    out = profile_sections(n=8, steps=40)
    assert set(out) == {"step", *SECTIONS}
    assert out["step"] > 0 and all(0.0 <= out[name] <= out["step"] for name in SECTIONS)
    assert out["_product"] > 0  # called every step
    assert all("timed" not in getattr(MJSISMVectorEnv, name).__qualname__ for name in SECTIONS)


def test_the_kernels_are_ready_before_the_first_step() -> None:
    # _kernels.load() compiles (or loads from Numba's cache) every kernel for both action dtypes, so
    # no step of a default-mode env compiles anything (which would cost ~0.1-1 s inside a user's
    # first timed or trained steps).
    from mjs_env import _kernels

    kernels = _kernels.load()
    assert kernels is not None
    names = ("stage", "bracket", "two_mode_jumps", "finish")
    before = {name: len(getattr(kernels, name).signatures) for name in names}
    assert all(before.values())
    env = MJSISMVectorEnv(num_envs=16, rate_scale_range=(20.0, 60.0))
    env.reset(seed=3)
    for dtype in (np.float32, np.float64):
        for _ in range(60):
            env.step(np.full((16, 1), 0.3, dtype=dtype))
    assert {name: len(getattr(kernels, name).signatures) for name in names} == before
