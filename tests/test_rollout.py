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
    from agents.rollout import evaluate_cost, rollout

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
