"""DAgger from ``jump-lqg`` on the disturbance scenarios (benchmarks/disturbance_agents.py)."""

from __future__ import annotations

from importlib.util import find_spec

import numpy as np
import pytest

if find_spec("stable_baselines3") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3)", allow_module_level=True)

SCENARIO = "disturbance-dominant"


def _config():
    from benchmarks.scenarios import get_scenario

    return get_scenario(SCENARIO).policy_config()


def test_teacher_alongside_itself_labels_its_own_actions():
    """Run alongside a copy of itself (its own actions applied), jump-lqg's labels are its actions,
    step for step: the log is aligned with the rollout rows and with_applied feeds the filter the
    input the env applied."""
    from agents.dagger import ExpertAlongside
    from agents.evaluation import rollout
    from baselines.registry import make_baseline
    from benchmarks.disturbance_agents import scenario_env_kwargs

    config, kwargs = _config(), scenario_env_kwargs(SCENARIO)
    teacher = make_baseline("jump-lqg", config)
    keep = np.arange(config.obs_dim)
    alongside = ExpertAlongside(make_baseline("jump-lqg", config), teacher, keep)
    data = rollout(alongside, 2, 7, {**kwargs, "max_episode_steps": 60})
    own = rollout(teacher, 2, 7, {**kwargs, "max_episode_steps": 60})
    assert np.array_equal(data.obs, own.obs)
    assert np.array_equal(alongside.labels(data), own.actions)


def test_with_applied_changes_what_the_filter_sees():
    from baselines.registry import make_baseline

    config = _config()
    policy = make_baseline("jump-lqg", config)
    import gymnasium as gym

    from benchmarks.disturbance_agents import scenario_env_kwargs
    from mjs_env.protocol import ENV_ID

    env = gym.make(ENV_ID, **scenario_env_kwargs(SCENARIO))
    obs, _ = env.reset(seed=3)
    action, state = policy.predict(obs[None])
    other = policy.with_applied(state, np.array([[0.25]], dtype=np.float32))
    assert state is not None and other is not None and other is not state
    # the applied input sits after the filter state [x_bar; sigma; d] (baselines.lqg's state layout)
    nz = config.plant.n_aug + config.plant.n_exo + config.plant.C_d.shape[2]
    assert other[0, nz] == pytest.approx(0.25 * config.u_max)
    assert state[0, nz] == pytest.approx(float(np.clip(action[0, 0], -1, 1)) * config.u_max)
    assert make_baseline("jump-lq", config).with_applied(None, action) is None
    env.close()


@pytest.mark.slow  # DAgger rounds from jump-lqg
def test_dagger_from_jump_lqg_beats_zero_action(tmp_path):
    """A tiny budget: the linear k = 4 student of jump-lqg, least squares, far below u = 0 and within
    a few times ism-lq on two validation seeds (the full study: docs/disturbance-agents.md)."""
    from agents.dagger import run_dagger
    from agents.evaluation import evaluate_cost
    from agents.load import load_policy
    from baselines.registry import make_baseline
    from benchmarks.disturbance_agents import DisturbanceRecipe, dagger_config, scenario_env_kwargs
    from mjs_env.protocol import VALIDATION_SEED0

    recipe = DisturbanceRecipe(scenario=SCENARIO, frame_stacks=(4,), episodes=2, iterations=1,
                               validation_episodes=1, runs=tmp_path)
    result = run_dagger(dagger_config(recipe, 4))
    assert result["teacher"] == "jump-lqg-stationary"
    assert result["fit"] == "lstsq" and result["task"] == SCENARIO
    kwargs, config = scenario_env_kwargs(SCENARIO), _config()
    student = load_policy(tmp_path / SCENARIO / "k4")
    costs = np.array(evaluate_cost(student, 2, VALIDATION_SEED0 + 5, kwargs))
    zero = np.array(evaluate_cost(make_baseline("zero", config), 2, VALIDATION_SEED0 + 5, kwargs))
    ism_lq = np.array(evaluate_cost(make_baseline("ism-lq", config), 2, VALIDATION_SEED0 + 5, kwargs))
    assert np.all(costs < 1e-3 * zero)
    assert np.all(costs < 3.0 * ism_lq)


def test_fit_lstsq_needs_a_linear_actor(tmp_path):
    from agents.dagger import DaggerConfig, run_dagger

    with pytest.raises(ValueError, match="linear actor"):
        run_dagger(DaggerConfig(out=tmp_path / "x", fit="lstsq", episodes=1, iterations=0,
                                validation_episodes=1, test_episodes=0))
    with pytest.raises(ValueError, match="fit"):
        DaggerConfig(out=tmp_path / "y", fit="sgd")


def test_mode_gated_features_are_per_mode_copies():
    import torch as th
    from gymnasium import spaces

    from agents.features import ModeGatedFeatures

    f = ModeGatedFeatures(spaces.Box(-np.inf, np.inf, (9,), np.float32), mode_start=7, n_modes=2)
    assert f.features_dim == 20
    s = th.arange(18, dtype=th.float32).reshape(2, 9)
    s[0, 7:] = th.tensor([1.5, -1.5])  # mode 0 (normalized one-hot: n, -n)
    s[1, 7:] = th.tensor([-0.2, 0.2])  # mode 1
    out = f(s)
    ext = th.cat([s, th.ones(2, 1)], dim=1)
    assert th.equal(out[0, :10], ext[0]) and th.equal(out[0, 10:], th.zeros(10))
    assert th.equal(out[1, 10:], ext[1]) and th.equal(out[1, :10], th.zeros(10))
