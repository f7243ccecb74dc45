"""The one episode loop, :func:`mjs_env.rollout.run_episodes`, against a plain one-episode-at-a-time
loop written here (unbatched ``predict`` on a ``gym.make`` env), and the loops that stand on it."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import mjs_env
from baselines.registry import make_baseline
from benchmarks.scenarios import episode_cost, get_scenario
from mjs_env.rollout import Episodes, StepView, run_episodes

SEEDS = [2_000_000, 2_000_001, 2_000_002]
STEPS = 200


def _reference(policy: Any, seed: int, env_kwargs: dict[str, Any]) -> tuple[float, int, list[int]]:
    """Cost, length and the env's mode at each observation of one episode, the textbook way."""
    mjs_env.register_envs()
    env = gym.make(mjs_env.ENV_ID, **env_kwargs)
    obs, info = env.reset(seed=seed)
    cost, steps, state, start, done, modes = 0.0, 0, None, True, False, []
    while not done:
        modes.append(int(info["mode"]))
        action, state = policy.predict(obs, state=state, episode_start=np.array([start]), deterministic=True)
        start = False
        obs, reward, terminated, truncated, info = env.step(action)
        cost -= float(reward)
        steps += 1
        done = terminated or truncated
    env.close()
    return cost, steps, modes


@pytest.mark.parametrize(("name", "scenario"), [("jump-lq", "default"), ("ism-lq", "disturbance-dominant"),
                                                ("jump-lq-hidden", "mode-hidden")])
def test_lockstep_episodes_equal_one_at_a_time_bit_for_bit(name: str, scenario: str) -> None:
    sc = get_scenario(scenario)
    kwargs = {**sc.env_keywords(), "max_episode_steps": STEPS}
    policy = make_baseline(name, sc.policy_config())
    seen: list[StepView] = []
    done = run_episodes(policy, SEEDS, kwargs, record=True, observe=seen.append)
    ref = [_reference(make_baseline(name, sc.policy_config()), s, kwargs) for s in SEEDS]
    assert isinstance(done, Episodes) and done.seeds == tuple(SEEDS)
    assert done.costs.tolist() == [c for c, _, _ in ref]  # exactly: the same float operations
    assert done.lengths.tolist() == [n for _, n, _ in ref] == [STEPS] * 3
    assert done.obs.shape == (3 * STEPS, sc.policy_config().obs_dim) and done.actions.shape == (3 * STEPS, 1)
    assert done.episode.tolist() == sorted(done.episode.tolist())
    # the callback sees the mode of each row's current observation, as the reference loop did
    assert len(seen) == STEPS
    for b, (_, n, modes) in enumerate(ref):
        assert [int(v.infos[b]["mode"]) for v in seen[:n]] == modes and all(v.active[b] for v in seen[:n])
    # one-episode wrappers on the same loop give the same numbers
    assert [episode_cost(policy, sc, s, STEPS) for s in SEEDS] == done.costs.tolist()


def test_training_side_rollouts_are_the_same_episodes() -> None:
    from agents.evaluation import evaluate_cost, rollout

    sc = get_scenario("default")
    kwargs = {"max_episode_steps": STEPS}
    policy = make_baseline("jump-lq", sc.policy_config())
    done = run_episodes(policy, SEEDS, kwargs, record=True)
    assert evaluate_cost(policy, 3, SEEDS[0], kwargs) == done.costs.tolist()
    r = rollout(policy, 3, SEEDS[0], kwargs)
    np.testing.assert_array_equal(r.obs, done.obs)
    np.testing.assert_array_equal(r.actions, done.actions)
    with pytest.raises(ValueError, match="n_episodes: expected an int >= 1"):
        rollout(policy, 0, SEEDS[0], kwargs)


def test_bad_arguments_are_named() -> None:
    policy = make_baseline("zero", get_scenario("default").policy_config())
    with pytest.raises(ValueError, match="seeds: expected at least one seed"):
        run_episodes(policy, [])
    with pytest.raises(ValueError, match="give one of env_kwargs, make_env and envs"):
        run_episodes(policy, [1], {}, make_env=lambda: None)


def _reference_episode(policy: Any, seed: int, env_kwargs: dict[str, Any], keys: tuple[str, ...]
                       ) -> tuple[list[float], dict[str, list[Any]], str]:
    """Rewards, the ``info[key]`` history and the end of one episode, the textbook way (a non-finite
    action ends it unstepped)."""
    mjs_env.register_envs()
    env = gym.make(mjs_env.ENV_ID, **env_kwargs)
    obs, info = env.reset(seed=seed)
    rewards, hist, state, start = [], {k: [info[k]] for k in keys}, None, True
    while True:
        action, state = policy.predict(obs, state=state, episode_start=np.array([start]), deterministic=True)
        start, action = False, np.asarray(action).reshape(-1)
        if not np.all(np.isfinite(action)):
            end = "non-finite action"
            break
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(float(reward))
        for k in keys:
            hist[k].append(info[k])
        if terminated or truncated:
            end = "terminated" if terminated else "truncated"
            break
    env.close()
    return rewards, hist, end


class _Push:
    """Full input, NaN from the ``nan_at``-th call of an episode on (per row, counted in ``state``)."""

    def __init__(self, nan_at: dict[int, int]) -> None:
        self.nan_at = nan_at

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        obs = np.atleast_2d(obs)
        count = np.zeros(len(obs), dtype=int) if state is None else np.asarray(state)
        count = np.where(np.asarray(episode_start, dtype=bool), 0, count) + 1
        a = np.ones((len(obs), 1), dtype=np.float32)
        for row, at in self.nan_at.items():
            if row < len(obs) and count[row] >= at:
                a[row] = np.nan
        return a, count


def test_single_and_batched_envs_give_the_textbook_episodes() -> None:
    from mjs_env.rollout import END_NONFINITE, END_TERMINATED, END_TRUNCATED
    from mjs_env.vector import MJSISMVectorEnv

    keys = ("t", "mode", "e", "u")
    kwargs = {"max_episode_steps": 400}
    # row 0 diverges under full input, row 1 sends NaN at its 7th step, row 2 too late to matter
    nan_at = {1: 7, 2: 10_000}
    refs = []
    for row, seed in enumerate(SEEDS):
        refs.append(_reference_episode(_Push({0: nan_at[row]} if row in nan_at else {}), seed, kwargs, keys))
    assert [end for _, _, end in refs] == ["terminated", "non-finite action", "terminated"]
    single = run_episodes(_Push(nan_at), SEEDS, kwargs, record_info=keys, stop_on_nonfinite=True)
    env = MJSISMVectorEnv(num_envs=3, max_episode_steps=400, bitwise=True)
    batched = run_episodes(_Push(nan_at), SEEDS, envs=env, record_info=keys, stop_on_nonfinite=True)
    env.step(np.zeros((3, 1), np.float32))  # the runner left the caller's env open
    env.close()
    for done in (single, batched):
        assert done.ends == (END_TERMINATED, END_NONFINITE, END_TERMINATED) and END_TRUNCATED == "truncated"
        for row, (rewards, hist, _) in enumerate(refs):
            assert done.rewards[row].tolist() == rewards
            assert done.lengths[row] == len(rewards) and done.costs[row] == -sum(rewards)
            for k in keys:
                assert np.array_equal(done.history[row][k], np.array(hist[k])), (row, k)
    short = run_episodes(_Push({}), SEEDS[:1], {"max_episode_steps": 50}, record_info=("t", "no-such-key"))
    assert short.ends == ("truncated",) and list(short.history[0]) == ["t"] and short.history[0]["t"].shape == (51,)


def test_the_batched_env_shows_each_row_its_info() -> None:
    from mjs_env.vector import MJSISMVectorEnv

    policy = make_baseline("jump-lq", get_scenario("default").policy_config())
    single: list[list[int]] = []
    batched: list[list[int]] = []
    run_episodes(policy, SEEDS, {"max_episode_steps": 60},
                 observe=lambda v: single.append([int(i["mode"]) for i in v.infos]))
    env = MJSISMVectorEnv(num_envs=3, max_episode_steps=60, bitwise=True)
    run_episodes(policy, SEEDS, envs=env, observe=lambda v: batched.append([int(i["mode"]) for i in v.infos]))
    assert single == batched and len(single) == 60


def test_bad_envs_are_named() -> None:
    from mjs_env.registration import make
    from mjs_env.vector import MJSISMVectorEnv

    policy = make_baseline("zero", get_scenario("default").policy_config())
    with pytest.raises(ValueError, match=r"envs: expected a batched env of 2 copies .* got num_envs=3"):
        run_episodes(policy, [1, 2], envs=MJSISMVectorEnv(num_envs=3))
    with pytest.raises(ValueError, match=r"envs: expected one env per seed \(2\), got 1"):
        run_episodes(policy, [1, 2], envs=[make()])
    with pytest.raises(ValueError, match="got make_env and envs"):
        run_episodes(policy, [1], make_env=make, envs=[make()])
