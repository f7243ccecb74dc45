"""The MJS-ISM-v0 environment: checkers, seeding and pairing, spaces, info, errors, rendering."""

from __future__ import annotations

import doctest
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import mjs_env
import mjs_env.env
import mjs_env.settings
from mjs_env import MJSISMEnv

INFO_KEYS = {"t", "mode", "h", "d", "y", "y_d", "e", "y_h", "u", "u_raw", "x_bar", "sigma", "jumps", "cost"}


def _rollout(env: gym.Env, seed: int, actions: np.ndarray) -> tuple[np.ndarray, list[dict], np.ndarray]:
    obs, info = env.reset(seed=seed)
    observations, infos, rewards = [obs], [info], []
    for a in actions:
        obs, r, terminated, truncated, info = env.step(a)
        observations.append(obs)
        infos.append(info)
        rewards.append(r)
        if terminated or truncated:
            break
    return np.array(observations), infos, np.array(rewards)


def test_gymnasium_checker_passes_without_warnings() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(gym.make("MJS-ISM-v0", render_mode="rgb_array").unwrapped)


def test_sb3_checker_passes_without_warnings() -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(gym.make("MJS-ISM-v0").unwrapped, warn=True)


def test_make_with_module_prefix_and_kwargs() -> None:
    env = gym.make("mjs_env:MJS-ISM-v0", dt=0.02, u_max=50.0, observe_mode=False)
    assert env.spec is not None and env.spec.max_episode_steps == 1000
    assert env.observation_space.shape == (7,)
    assert env.unwrapped.config.u_max == 50.0  # type: ignore[attr-defined]


def test_same_seed_bitwise_identical_and_different_seeds_differ() -> None:
    env = gym.make("MJS-ISM-v0")
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, (300, 1)).astype(np.float32)
    o1, i1, r1 = _rollout(env, 11, actions)
    o2, i2, r2 = _rollout(gym.make("MJS-ISM-v0"), 11, actions)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert [i["mode"] for i in i1] == [i["mode"] for i in i2]
    assert all(np.array_equal(a["x_bar"], b["x_bar"]) for a, b in zip(i1, i2, strict=True))
    o3, i3, _ = _rollout(env, 12, actions)
    assert not np.array_equal(o1, o3)


def test_switching_and_disturbances_do_not_depend_on_actions() -> None:
    env = gym.make("MJS-ISM-v0", disturbance="noise")
    rng = np.random.default_rng(1)
    a1 = rng.uniform(-0.05, 0.05, (1000, 1)).astype(np.float32)
    a2 = np.zeros((1000, 1), dtype=np.float32)
    _, i1, _ = _rollout(env, 5, a1)
    _, i2, _ = _rollout(env, 5, a2)
    n = min(len(i1), len(i2))
    assert n > 500
    assert [i["mode"] for i in i1[:n]] == [i["mode"] for i in i2[:n]]
    assert sum(i["jumps"] for i in i1[:n]) > 0  # the test would be empty without switches
    np.testing.assert_array_equal([i["d"] for i in i1[:n]], [i["d"] for i in i2[:n]])
    np.testing.assert_array_equal([i["h"] for i in i1[:n]], [i["h"] for i in i2[:n]])
    assert not np.array_equal([i["y"] for i in i1[:n]], [i["y"] for i in i2[:n]])


def test_reset_without_seed_continues_the_stream() -> None:
    env = gym.make("MJS-ISM-v0", x0_range=5.0)
    env.reset(seed=3)
    first = env.reset()[1]["x_bar"]
    env.reset(seed=3)
    again = env.reset()[1]["x_bar"]
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, env.reset()[1]["x_bar"])


def test_start_state_and_info() -> None:
    env = gym.make("MJS-ISM-v0")
    obs, info = env.reset(seed=0)
    assert INFO_KEYS <= set(info)
    np.testing.assert_array_equal(info["x_bar"], [20, -20, 40, -20, 0])
    assert info["mode"] == 0 and info["t"] == 0.0 and info["y_h"][0] == 30.0
    np.testing.assert_allclose(info["y"], [20.0])  # D_1 x(0) = 20 - 20 + 40 - 20
    np.testing.assert_allclose(info["h"], [3.0 * 0.04])
    np.testing.assert_allclose(obs, np.float32([0.2, -0.2, 0.4, -0.2, 0.0, -0.1, 0.3, 1.0, 0.0]))
    obs, reward, terminated, truncated, info = env.step(np.array([0.5], dtype=np.float32))
    assert INFO_KEYS <= set(info)
    assert info["u"][0] == 50.0 and info["t"] == pytest.approx(0.01)
    # The documented reward formula.
    e, u = info["e"][0], info["u"][0]
    cost = min((e / 10.0) ** 2 + 0.01 * (u / 100.0) ** 2, 100.0)
    assert reward == pytest.approx(-cost * 0.01, rel=1e-12)
    assert info["cost"] == pytest.approx(cost, rel=1e-12)
    # Observation entries are the documented physical values / 100.
    cfg = env.unwrapped.config  # type: ignore[attr-defined]
    decoded = cfg.decode(obs)
    np.testing.assert_allclose(decoded["x"], info["x_bar"][:4], rtol=1e-6)
    np.testing.assert_allclose(decoded["e"], info["e"], rtol=1e-6, atol=1e-6)
    assert decoded["mode"][0] == info["mode"]


def test_actions_are_clipped_and_unclipped_value_reported() -> None:
    env = gym.make("MJS-ISM-v0")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([3.0], dtype=np.float32))
    assert info["u"][0] == 100.0 and info["u_raw"][0] == 300.0
    _, _, _, _, info = env.step(np.array([-1.5]))
    assert info["u"][0] == -100.0 and info["u_raw"][0] == -150.0


def test_info_arrays_are_not_overwritten_by_later_steps() -> None:
    env = gym.make("MJS-ISM-v0")
    _, info0 = env.reset(seed=0)
    _, _, _, _, info1 = env.step(np.array([0.3], dtype=np.float32))
    kept = {k: np.copy(v) for k, v in info1.items()}
    for _ in range(5):
        env.step(np.array([-0.7], dtype=np.float32))
    for k, v in kept.items():
        np.testing.assert_array_equal(info1[k], v)
    np.testing.assert_array_equal(info0["x_bar"], [20, -20, 40, -20, 0])


def test_time_limit_is_truncation_and_divergence_is_termination() -> None:
    env = gym.make("MJS-ISM-v0", disturbance="none", max_episode_steps=20)
    env.reset(seed=0)
    for _ in range(20):
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        assert not terminated
    assert truncated and info["t"] == pytest.approx(0.2)
    # Full positive input in mode 1 drives the plant off: terminated, with the penalty.
    env = gym.make("MJS-ISM-v0", divergence_bound=200.0)
    env.reset(seed=0)
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert np.linalg.norm(info["x_bar"]) > 200.0
    assert reward <= -1000.0
    assert env.observation_space.contains(obs)


def test_reward_range() -> None:
    env = gym.make("MJS-ISM-v0", divergence_penalty=0.0)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(300):
        _, r, terminated, _, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        assert -100.0 * 0.01 <= r <= 0.0
        if terminated:
            break


@pytest.mark.parametrize(
    ("action", "exc", "match"),
    [
        (np.zeros(2, dtype=np.float32), ValueError, r"action: expected shape \(1,\), got \(2,\)"),
        (np.zeros((2, 2)), ValueError, r"action: expected shape \(1,\), got \(2, 2\)"),
        (np.array([np.nan], dtype=np.float32), ValueError, r"action: expected finite values, got \[nan\]"),
        (np.array([np.inf]), ValueError, r"action: expected finite values, got \[inf\]"),
    ],
)
def test_bad_actions(action: np.ndarray, exc: type, match: str) -> None:
    env = MJSISMEnv()
    env.reset(seed=0)
    with pytest.raises(exc, match=match):
        env.step(action)


def test_step_before_reset() -> None:
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        MJSISMEnv().step(np.zeros(1, dtype=np.float32))


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"dt": 0.0}, ValueError, r"dt: expected a finite float > 0, got 0.0"),
        ({"u_max": -1.0}, ValueError, r"u_max: expected a finite float > 0, got -1.0"),
        ({"observation": "pixels"}, ValueError, r"observation: expected one of \('state', 'output'\), got 'pixels'"),
        ({"disturbance": "storm"}, ValueError, r"disturbance: expected one of \['noise', 'none', 'piecewise', 'sinusoid'\], got 'storm'"),
        ({"disturbance_amplitude": -1.0}, ValueError, r"amplitude: expected a finite float >= 0, got -1.0"),
        ({"y_h_range": (5.0, 1.0)}, ValueError, r"y_h_range: expected low <= high, got \(5.0, 1.0\)"),
        ({"rate_scale_range": (0.0, 2.0)}, ValueError, r"rate_scale_range: expected 0 < low <= high"),
        ({"render_mode": "human"}, ValueError, r"render_mode: expected None or one of \['rgb_array'\], got 'human'"),
        ({"plant": "paper"}, TypeError, r"plant: expected an MJSPlant or None, got str"),
        ({"r_u": "a lot"}, TypeError, r"r_u: expected a finite float >= 0, got 'a lot'"),
    ],
)
def test_bad_constructor_arguments(kwargs: dict, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        MJSISMEnv(**kwargs)


def test_domain_randomization_is_seeded_and_in_range() -> None:
    env = gym.make("MJS-ISM-v0", x0_range=4.0, sigma0_range=0.1, random_mode0=True,
                   y_h_range=(10.0, 50.0), rate_scale_range=(0.5, 2.0))
    modes, yhs = set(), []
    for seed in range(40):
        _, info = env.reset(seed=seed)
        assert np.all(np.abs(info["x_bar"][:4] - [20, -20, 40, -20]) <= 4.0)
        assert np.all(np.abs(info["sigma"] - [0.04, 0.98]) <= 0.1)
        assert 10.0 <= info["y_h"][0] <= 50.0
        rate = env.unwrapped.Pi[0, 1]  # type: ignore[attr-defined]
        assert 1.0 <= rate <= 4.0
        modes.add(info["mode"])
        yhs.append(info["y_h"][0])
    assert modes == {0, 1} and np.std(yhs) > 5.0
    _, a = env.reset(seed=9)
    _, b = env.reset(seed=9)
    np.testing.assert_array_equal(a["x_bar"], b["x_bar"])


def test_output_observation() -> None:
    env = gym.make("MJS-ISM-v0", observation="output")
    obs, info = env.reset(seed=0)
    assert obs.shape == (6,)
    np.testing.assert_allclose(obs[:4], np.float32([0.2, 0.0, -0.1, 0.3]))


@pytest.mark.parametrize("kind", ["none", "sinusoid", "piecewise", "noise"])
def test_disturbances_are_bounded(kind: str) -> None:
    env = gym.make("MJS-ISM-v0", disturbance=kind, disturbance_amplitude=0.7)
    env.reset(seed=2)
    ds = [env.step(np.zeros(1, dtype=np.float32))[4]["d"][0] for _ in range(1500 if kind != "none" else 10)]
    assert np.max(np.abs(ds)) <= 0.7
    if kind != "none":
        assert np.std(ds) > 0.05


def test_render_rgb_array() -> None:
    env = gym.make("MJS-ISM-v0", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.zeros(1, dtype=np.float32))
    img = env.render()
    assert isinstance(img, np.ndarray) and img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 10  # something is drawn


def test_docstring_example_runs() -> None:
    failures, _ = doctest.testmod(mjs_env.env, verbose=False, raise_on_error=False)
    assert failures == 0


def test_python_m_mjs_env_help() -> None:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "mjs_env", "--help"], capture_output=True, text=True,
                         timeout=60, check=True)
    assert "throughput" in out.stdout and "compare" in out.stdout


# ---------------------------------------------------------------- issue 11: refused, never guessed
@pytest.mark.parametrize("name", ["observe_mode", "random_mode0"])
@pytest.mark.parametrize("value", ["False", "no", 0, 1, None])
def test_bool_keywords_refuse_strings_and_ints(name: str, value: object) -> None:
    # bool("False") is True: accepting it would observe the mode the user switched off.
    with pytest.raises(TypeError, match=name):
        MJSISMEnv(**{name: value})


@pytest.mark.parametrize("value", [True, "30", [30, 40], np.array([30.0])])
def test_y_h_refuses_bools_strings_and_sequences(value: object) -> None:
    with pytest.raises(TypeError, match=r"y_h: expected a finite float"):
        MJSISMEnv(y_h=value)  # type: ignore[arg-type]
    assert float(MJSISMEnv(y_h=np.float32(12.5)).plant.y_h[0]) == 12.5


def test_reset_options_refuse_unknown_keys() -> None:
    env = MJSISMEnv()
    with pytest.raises(ValueError, match=r"options: unknown key\(s\) \['bogus', 'y_h'\]"):
        env.reset(seed=0, options={"y_h": 10, "bogus": 1})
    with pytest.raises(TypeError, match="options: expected a dict or None"):
        env.reset(seed=0, options=[("y_h", 10)])  # type: ignore[arg-type]
    a, _ = env.reset(seed=0, options={})
    b, _ = env.reset(seed=0, options=None)
    assert np.array_equal(a, b)


def test_stepping_after_termination_raises_until_reset() -> None:
    env = gym.make("MJS-ISM-v0", divergence_bound=200.0)
    env.reset(seed=0)
    for _ in range(1000):
        _, reward, terminated, _, info = env.step(np.ones(1, dtype=np.float32))
        if terminated:
            break
    assert terminated and reward <= -1000.0
    t_end = info["t"]
    for _ in range(2):  # no second penalty, no advancing clock: an error each time
        with pytest.raises(RuntimeError, match=r"terminated.*call reset\(\)"):
            env.step(np.ones(1, dtype=np.float32))
    assert env.unwrapped._k * env.unwrapped.dt == pytest.approx(t_end)  # type: ignore[attr-defined]
    env.reset(seed=1)
    assert env.step(np.zeros(1, dtype=np.float32))[4]["t"] == pytest.approx(0.01)


def test_reset_observation_lies_in_the_space_for_any_x0_range() -> None:
    env = MJSISMEnv(x0_range=1e6)
    far = 0
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        assert env.observation_space.contains(obs), seed
        far += np.max(np.abs(info["x_bar"][:4])) > 1e4  # starts beyond divergence_bound
    assert far >= 15
    # The widened bound covers the largest start; the default bounds are unchanged.
    assert float(env.observation_space.high[0]) >= 2.0 * 2.0 * 1e6 / 100.0
    d_norm = max(np.linalg.norm(D, 2) for D in mjs_env.paper_plant().D)
    default = MJSISMEnv().observation_space.high[0]
    assert default == np.float32(2.0 * (d_norm * 1e4 + 30.0) / 100.0)


@pytest.mark.parametrize(("kwargs", "rate"), [({"dt": 1e6}, "2"), ({"dt": 1e4}, "2"),
                                              ({"dt": 0.4, "rate_scale_range": (1.0, 2000.0)}, "4000")])
def test_a_step_with_too_many_expected_jumps_is_refused(kwargs: dict, rate: str) -> None:
    import time

    from mjs_env.vector import MJSISMVectorEnv

    t0 = time.perf_counter()
    for make in (MJSISMEnv, lambda **kw: MJSISMVectorEnv(num_envs=2, **kw)):
        with pytest.raises(ValueError, match=rf"dt: .* exit rate {rate} 1/s .*at most 1000"):
            make(**kwargs)
    assert time.perf_counter() - t0 < 5.0
    MJSISMEnv(dt=0.4, rate_scale_range=(1.0, 1000.0))  # 800 expected jumps: accepted


def test_divergence_bound_has_a_documented_maximum() -> None:
    with pytest.raises(ValueError, match=r"divergence_bound: expected a finite float > 0 and <= 1e\+30"):
        MJSISMEnv(divergence_bound=1e300)
    env = MJSISMEnv(divergence_bound=1e30)
    assert np.all(np.isfinite(env.observation_space.high))
    with pytest.raises(ValueError, match="float32 range"):
        MJSISMEnv(divergence_bound=1e30, obs_scale=1e-10)


@pytest.mark.parametrize("action", ["abc", None, ["a"], np.array(["0.5"]), [[0.1], [0.2, 0.3]],
                                    np.array([True])])
def test_non_numeric_actions_name_the_action(action: object) -> None:
    env = MJSISMEnv()
    env.reset(seed=0)
    with pytest.raises(TypeError, match=r"action: expected a numeric array of shape \(1,\)"):
        env.step(action)  # type: ignore[arg-type]


# ------------------------------------------------- issue 10: the public API both envs are built on
def _old_reset_draws(rng: np.random.Generator, s: mjs_env.settings.EnvSettings) -> dict:
    """The reset draws as MJSISMEnv.reset spelled them before draw_episode_starts (the reference)."""
    plant = s.plant
    child = np.random.SeedSequence(int(rng.integers(0, 2**63))).spawn(3)
    init, chain, dist = (np.random.default_rng(c) for c in child)
    out = {"x0": plant.x0 + init.uniform(-s.x0_range, s.x0_range, plant.n_states),
           "sigma0": plant.sigma0 + init.uniform(-s.sigma0_range, s.sigma0_range, plant.n_exo),
           "y_h": (np.full(plant.n_outputs, init.uniform(*s.y_h_range)) if s.y_h_range is not None
                   else np.array(plant.y_h, dtype=np.float64)),
           "scale": init.uniform(*s.rate_scale_range) if s.rate_scale_range is not None else None}
    if s.random_mode0:
        p = np.clip(plant.stationary_distribution(), 0.0, None)
        out["mode0"] = int(init.choice(plant.n_modes, p=p / p.sum()))
    else:
        out["mode0"] = plant.mode0
    out["chain"] = chain.random(5)
    out["dist"] = dist.random(5)
    return out


@pytest.mark.parametrize("kwargs", [{}, {"x0_range": 3.0, "sigma0_range": 0.2, "random_mode0": True,
                                         "y_h_range": (10.0, 50.0), "rate_scale_range": (0.5, 2.0)},
                                    {"y_h_range": (20.0, 21.0)}])
@pytest.mark.parametrize("K", [1, 3, 40])
def test_draw_episode_starts_reproduces_the_reference_draws_for_any_batch(kwargs: dict, K: int) -> None:
    from mjs_env.episode import draw_episode_starts
    from mjs_env.settings import validate_settings

    s = validate_settings(**kwargs)
    seeds = [0, 1, 2**31 - 1, 123456789][: max(1, min(K, 4))] + list(range(100, 100 + K))[: max(0, K - 4)]
    ref = [_old_reset_draws(np.random.default_rng(seed), s) for seed in seeds]
    for generators in (None, ([np.random.default_rng(9) for _ in seeds],
                              [np.random.default_rng(9) for _ in seeds])):
        starts = draw_episode_starts([np.random.default_rng(seed) for seed in seeds], s,
                                     generators=generators)
        assert len(starts) == len(seeds)
        for k, r in enumerate(ref):
            assert np.array_equal(starts.x0[k], r["x0"]) and np.array_equal(starts.sigma0[k], r["sigma0"])
            assert np.array_equal(starts.y_h[k], r["y_h"]) and int(starts.mode0[k]) == r["mode0"]
            if r["scale"] is None:
                assert starts.rate_scale is None
                assert starts.generator_matrix(k, s.plant) is s.plant.Pi
            else:
                assert starts.rate_scale is not None and starts.rate_scale[k] == r["scale"]
            assert np.array_equal(starts.chain_rngs[k].random(5), r["chain"])
            assert np.array_equal(starts.dist_rngs[k].random(5), r["dist"])


def test_batched_seed_hash_is_numpys_seed_sequence() -> None:
    from mjs_env.episode import seed_pcg64, spawned_seed_words

    entropy = [0, 1, 2**32 - 1, 2**32, 2**63 - 1, 2**64 - 1, *np.random.default_rng(3).integers(0, 2**63, 30)]
    words = spawned_seed_words([int(e) for e in entropy], (0, 1, 2))
    g = np.random.default_rng(0)
    for k, e in enumerate(entropy):
        for c, child in enumerate(np.random.SeedSequence(int(e)).spawn(3)):
            assert np.array_equal(words[k, c], child.generate_state(4, np.uint64)), (e, c)
            seed_pcg64(g, words[k, c].tolist())
            assert g.bit_generator.state == np.random.PCG64(child).state
    # The anti-test: a different spawn key gives other words.
    assert not np.array_equal(spawned_seed_words([5], (3,))[0, 0],
                              np.random.SeedSequence(5).spawn(3)[2].generate_state(4, np.uint64))


def test_step_tables_are_read_only_and_shared_by_both_envs() -> None:
    from mjs_env.vector import MJSISMVectorEnv

    env = MJSISMEnv()
    t = env.tables
    for arr in (t.out, t.out_F, t.obs_low, t.obs_high):
        with pytest.raises(ValueError, match="read-only"):
            arr[(0,) * arr.ndim] = 1.0
    assert t.out_F.shape == (2, t.n_s + t.out.shape[1], t.n_s) and t.mode_start == 7
    np.testing.assert_allclose(t.out_F[:, t.n_s:], t.out @ t.sim.F, rtol=0, atol=0)
    vec = MJSISMVectorEnv(num_envs=2)
    assert vec.tables.out_F.tobytes() == t.out_F.tobytes()
    assert vec.settings is vec.single_env.settings and vec.tables is vec.single_env.tables


def test_vector_env_reads_no_private_attribute_of_another_object() -> None:
    import ast
    import inspect

    import mjs_env.vector

    tree = ast.parse(inspect.getsource(mjs_env.vector))
    bad = [f"line {node.lineno}: {ast.unparse(node)}" for node in ast.walk(tree)
           if isinstance(node, ast.Attribute) and node.attr.startswith("_")
           and not node.attr.startswith("__")
           and not (isinstance(node.value, ast.Name) and node.value.id == "self")]
    assert bad == []


def test_mode_chain_restart_and_disturbance_chunks_are_the_constructor_and_value() -> None:
    from mjs_env.disturbances import CHUNK, make_disturbance
    from mjs_env.markov import ModeChain

    Pi = mjs_env.paper_plant().Pi
    fresh = ModeChain(Pi, np.random.default_rng(4), 1)
    again = ModeChain(Pi, np.random.default_rng(0), 0)
    again.jump()
    again.restart(np.random.default_rng(4), 1)
    for _ in range(20):
        assert (fresh.next_time, fresh.next_mode) == (again.next_time, again.next_mode)
        assert fresh.jump() == again.jump()
    for kind in ("none", "sinusoid", "piecewise", "noise"):
        a, b = make_disturbance(kind), make_disturbance(kind)
        a.reset(np.random.default_rng(2), 1, 0.01)
        b.reset(np.random.default_rng(2), 1, 0.01)
        for k in (0, 5, CHUNK - 1, CHUNK, 3 * CHUNK + 7):
            k0, values = b.chunk_at(k)
            assert values.shape == (CHUNK, 1) and not values.flags.writeable
            assert np.array_equal(values[k - k0], a.value(k)), (kind, k)


@pytest.mark.parametrize("wrapped", [True, False], ids=["gym.make", "unwrapped"])
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_env_continues_the_same_episode_exactly(wrapped: bool, how: str) -> None:
    import copy
    import pickle

    # Randomized starts and the piecewise disturbance: every random stream must travel with the copy.
    made = gym.make("MJS-ISM-v0", x0_range=5.0, random_mode0=True, rate_scale_range=(0.5, 4.0))
    env = made if wrapped else made.unwrapped
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for a in rng.uniform(-1, 1, (5, 1)).astype(np.float32):
        env.step(a)
    clone = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    t = clone.unwrapped.tables
    assert isinstance(t.rows, type(env.unwrapped.tables.rows))  # read-only again
    assert not any(arr.flags.writeable for arr in (t.out, t.out_F, t.obs_low, t.obs_high))
    modes = set()
    for a in rng.uniform(-1, 1, (300, 1)).astype(np.float32):
        o1, r1, te1, tr1, i1 = env.step(a)
        o2, r2, te2, tr2, i2 = clone.step(a)
        np.testing.assert_array_equal(o2, o1)
        assert (r2, te2, tr2, i2["mode"], i2["jumps"]) == (r1, te1, tr1, i1["mode"], i1["jumps"])
        modes.add(i1["mode"])
    assert modes == {0, 1}  # the copies went through jumps, not only a quiet stretch


def test_render_fps_is_one_step_per_frame_at_the_default_dt() -> None:
    env = gym.make("MJS-ISM-v0")
    assert env.metadata["render_fps"] == MJSISMEnv.metadata["render_fps"] == 100
    assert env.metadata["render_fps"] == round(1.0 / env.unwrapped.dt)
