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
