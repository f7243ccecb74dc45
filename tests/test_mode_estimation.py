"""Hidden-mode track: the causal mode estimator and the policies it drives (baselines.mode_estimation).

The true mode is read from ``info`` here, in the tests only, to score the estimate; the policies never
see it.
"""

from __future__ import annotations

import copy
import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import mjs_env
from baselines.mode_estimation import HIDDEN_BASELINES, HiddenModePolicy, ModeEstimator, hidden_mode_policy
from baselines.policy import ModelPolicy
from baselines.registry import BASELINES, make_baseline
from mjs_env import MJSPlant
from mjs_env.protocol import VALIDATION_SEED0

STEPS = 400  # 4 s episodes: about 5 jumps each on the paper plant
SEEDS = [VALIDATION_SEED0 + k for k in range(3)]


def _config(**kw):
    return gym.make("MJS-ISM-v0", disable_env_checker=True, **kw).unwrapped.config


def _run(policy, seeds, steps=STEPS, **env_kw):
    """Lockstep episodes; returns (costs, estimated modes (steps, B), true modes (steps, B))."""
    envs = [gym.make("MJS-ISM-v0", disable_env_checker=True, **env_kw) for _ in seeds]
    first = [e.reset(seed=int(s)) for e, s in zip(envs, seeds, strict=True)]
    obs = np.stack([o for o, _ in first])
    true = [[i["mode"] for _, i in first]]
    est, cost, state = [], np.zeros(len(seeds)), None
    for k in range(steps):
        a, state = policy.predict(obs, state, episode_start=np.full(len(seeds), k == 0))
        est.append(np.array(getattr(policy, "last_mode_hat", np.zeros(len(seeds)))))
        row = []
        for b, env in enumerate(envs):
            obs[b], r, term, _, info = env.step(a[b])
            assert not term
            cost[b] -= r
            row.append(info["mode"])
        true.append(row)
    return cost, np.array(est), np.array(true[:-1])


def _two_mode_plant(D2=2.0, A2=-3.0):
    """A scalar two-mode plant without disturbances: x' = a_i x + u, y = d_i x."""
    z = np.zeros((2, 1, 1))
    return MJSPlant(A=np.array([[[-1.0]], [[A2]]]), B=np.ones((2, 1, 1)), C=z, C_d=z,
                    D=np.array([[[1.0]], [[D2]]]), D_d=np.ones((2, 1, 1)), E_d=z,
                    W=np.zeros((2, 1, 1)), V=np.zeros((2, 1, 1)), Pi=np.array([[-2.0, 2.0], [1.0, -1.0]]),
                    x0=np.array([1.0]), sigma0=np.zeros(1), mode0=0, y_h=np.array([0.0]))


def _hand_config(plant):
    return mjs_env.EnvConfig(plant, 0.01, 10.0, 1.0, "state", False)


# ------------------------------------------------------------------ accuracy against the true mode
@pytest.mark.parametrize("name", ["jump-lq-hidden", "ism-hidden"])
def test_estimate_matches_the_true_mode_on_seeded_episodes(name):
    policy = make_baseline(name, _config(observe_mode=False))
    _, est, true = _run(policy, SEEDS, observe_mode=False)
    assert np.sum(np.diff(true, axis=0) != 0) >= 5  # the episodes do switch
    # Measured: 0 errors in 20 x 1000 steps (docs/hidden-mode.md). Allowed: 1 step in 1000.
    assert np.mean(est != true) <= 1e-3


def test_dynamics_alone_lags_each_jump_by_at_most_one_step():
    """Without the output equation the one-step residual still identifies the mode, at worst one step
    late where a jump inside a step is not caught (a jump late in the step barely changes x_k): every
    error sits on the first step of a new mode."""
    policy = make_baseline("jump-lq-hidden", _config(observe_mode=False), estimator={"use_output": False})
    _, est, true = _run(policy, SEEDS, observe_mode=False)
    wrong = est != true
    jumped = np.zeros_like(wrong)
    jumped[1:] = true[1:] != true[:-1]
    assert wrong.sum() >= 1  # the check can fail: the lag is real
    assert np.all(jumped[wrong])  # every error is on the first step of a new mode


# -------------------------------------------------------------------------- exact identification
def test_output_equation_identifies_the_mode_exactly_by_hand():
    plant = _two_mode_plant()
    est = ModeEstimator(_hand_config(plant), mode0_weight=0.5, use_dynamics=False)
    state = np.zeros((1, est.state_size))
    x = np.array([[3.0]])
    # y = D_2 x = 6: mode 2 (index 1) fits exactly; mode 1 misses by 3, far beyond float32 rounding, so
    # its chi2 is capped at 50 and its likelihood is exp(-25).
    alpha = est.update(state, x, y_h=np.zeros((1, 1)), e=np.array([[6.0]]))
    pi = np.array([1.0, 2.0]) / 3.0  # stationary law of [[-2, 2], [1, -1]]
    prior = 0.5 * pi + 0.5 * np.array([1.0, 0.0])
    expected = prior * np.array([np.exp(-25.0), 1.0])
    np.testing.assert_allclose(alpha[0], expected / expected.sum(), rtol=1e-12)
    # Next step, y = D_1 x: mode 1 wins despite P_21 = 1 - exp(-3 dt) ~ 0.01.
    alpha = est.update(state, x, y_h=np.zeros((1, 1)), e=np.array([[3.0]]))
    assert np.argmax(alpha[0]) == 0 and alpha[0, 1] < 1e-6


def _zoh_scalar(a, h, x, u):
    """Closed-form ZOH of x' = a x + u over h seconds."""
    return np.exp(a * h) * x + (np.exp(a * h) - 1.0) / a * u


def test_dynamics_residual_identifies_the_mode_by_hand():
    # D_1 = D_2: the output says nothing; a_1 = -1, a_2 = -3 tell the modes apart over one step.
    plant = _two_mode_plant(D2=1.0, A2=-3.0)
    dt, u0 = 0.01, np.array([[0.5], [0.5], [0.5]])
    x0 = np.ones((3, 1))
    # Row 0 in mode 1 all step, row 1 in mode 2 all step, row 2 jumps 1 -> 2 at 0.625 dt (a quadrature node).
    x1 = np.array([_zoh_scalar(-1.0, dt, x0[0], u0[0]), _zoh_scalar(-3.0, dt, x0[1], u0[1]),
                   _zoh_scalar(-3.0, 0.375 * dt, _zoh_scalar(-1.0, 0.625 * dt, x0[2], u0[2]), u0[2])])
    pi = np.array([1.0, 2.0]) / 3.0
    P = np.tile(pi, (2, 1)) + np.exp(-3.0 * dt) * (np.eye(2) - np.tile(pi, (2, 1)))  # expm(Pi dt)

    def run(est, start_modes):
        state = np.zeros((3, est.state_size))
        est.update(state, x0, np.zeros((3, 1)), e=x0.copy())
        # Start each row from a known mode (as after an identified step).
        state[:, 1:3] = np.log(np.maximum(np.eye(2)[start_modes], 1e-300))
        est.applied_input(state, u0)
        return est.update(state, x1, np.zeros((3, 1)), e=x1.copy())

    # Every step explained by its start mode (jump at the end of the step): the step identifies the mode
    # that held over it, and the mode now is that one pushed through the chain, a row of P.
    alpha = run(ModeEstimator(_hand_config(plant), model_rtol=0.0, jump_nodes=(1.0,)), [0, 1, 0])
    np.testing.assert_allclose(alpha[:2], P, atol=1e-9)
    assert np.argmax(alpha[2]) == 0  # the jump inside the step is missed: one step late
    # With the jump instants of the quadrature (default), the held steps are certain and the jump is
    # caught in the step that contains it.
    alpha = run(ModeEstimator(_hand_config(plant), model_rtol=0.0), [0, 1, 0])
    np.testing.assert_allclose(alpha[:2], np.eye(2), atol=1e-9)
    assert alpha[2, 1] > 0.99


def test_markov_prior_carries_the_estimate_when_nothing_is_informative():
    """Neither source informative (D_1 = D_2, a_1 = a_2, x = 0): the posterior is the prior pushed
    through P = expm(Pi dt), exactly."""
    plant = _two_mode_plant(D2=1.0, A2=-1.0)
    est = ModeEstimator(_hand_config(plant), mode0_weight=1.0)
    state = np.zeros((1, est.state_size))
    zero = np.zeros((1, 1))
    alpha = est.update(state, zero, zero, zero)
    np.testing.assert_allclose(alpha[0], [1.0, 0.0])
    lam, dt = 3.0, 0.01  # P = pi + exp(-(a + b) dt) (I - pi), rows of pi the stationary law
    pi = np.array([1.0, 2.0]) / 3.0
    P = np.tile(pi, (2, 1)) + np.exp(-lam * dt) * (np.eye(2) - np.tile(pi, (2, 1)))
    expected = np.array([1.0, 0.0])
    for _ in range(3):
        alpha = est.update(state, zero, zero, zero)
        expected = expected @ P
        np.testing.assert_allclose(alpha[0], expected, rtol=1e-12)


# ----------------------------------------------------------------------------------- cost floor
def test_cost_floor_against_jump_lq_with_the_mode_observed():
    cost_obs, _, _ = _run(make_baseline("jump-lq", _config()), SEEDS)
    cost_hid, _, _ = _run(make_baseline("jump-lq-hidden", _config(observe_mode=False)), SEEDS,
                          observe_mode=False)
    # Issue floor 1.5x; measured 1.0000x (the estimate is exact), so 1.05x leaves a stated margin.
    assert cost_hid.sum() <= 1.05 * cost_obs.sum()


def test_cost_floor_can_fail_with_a_wrong_mode():
    """Anti-test: jump-lq fed a constant mode 0 (the nominal initial mode) breaks the 1.5x floor."""
    inner = make_baseline("jump-lq", _config())

    class FixedMode:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            onehot = np.tile([1.0, 0.0], (obs.shape[0], 1))
            return inner.predict(np.concatenate([obs, onehot], axis=1), state, episode_start)

    cost_obs, _, _ = _run(inner, SEEDS)
    cost_fixed, _, _ = _run(FixedMode(), SEEDS, observe_mode=False)
    assert cost_fixed.sum() > 1.5 * cost_obs.sum()


# ------------------------------------------------------------------------------ policy protocol
def test_observed_mode_is_ignored_and_state_is_per_episode():
    cfg = _config()  # observe_mode=True: the policy drops the mode entries and estimates anyway
    policy = make_baseline("ism-lq-hidden", cfg)
    env = gym.make("MJS-ISM-v0", disable_env_checker=True)
    obs, _ = env.reset(seed=SEEDS[0])
    wrong = obs.copy()
    wrong[-2:] = wrong[-2:][::-1]
    a1, s1 = policy.predict(obs)
    a2, s2 = policy.predict(wrong)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(s1, s2)
    assert s1.shape == (1, policy.state_size)
    # A batch equals its rows one by one; the caller's state is left untouched; episode_start resets.
    obs2, *_ = env.step(a1)
    batch = np.stack([obs, obs2])
    ab, sb = policy.predict(batch, np.concatenate([np.zeros_like(s1), s1]), episode_start=[True, False])
    keep = s1.copy()
    a_row, _ = policy.predict(obs2[None, :], s1)
    np.testing.assert_array_equal(s1, keep)
    np.testing.assert_array_equal(ab[1], a_row[0])
    np.testing.assert_array_equal(ab[0], a1)
    clone = copy.deepcopy(policy)  # compare runs each batch on a deep copy
    np.testing.assert_array_equal(clone.predict(batch, sb)[0], policy.predict(batch, sb)[0])


def test_registered_names():
    for name, inner in HIDDEN_BASELINES.items():
        assert name in BASELINES and inner in BASELINES
        policy = make_baseline(name, _config(observe_mode=False))
        assert isinstance(policy, HiddenModePolicy) and isinstance(policy, ModelPolicy) and policy.name == name
        assert policy.inner_config.observe_mode and policy.inner_policy.name == inner


# ------------------------------------------------------------------------------- refused configs
def test_bad_configs_and_arguments_are_refused():
    out_cfg = _config(observation="output", observe_mode=False)
    with pytest.raises(ValueError, match="observation='state'"):
        make_baseline("jump-lq-hidden", out_cfg)
    with pytest.raises(ValueError, match="observation: expected 'state'"):
        HiddenModePolicy(out_cfg, "jump-lq", make_baseline)
    with pytest.raises(ValueError, match="observation: expected 'state'"):
        ModeEstimator(_config(observation="output"))
    with pytest.raises(TypeError, match="config: expected an mjs_env.EnvConfig"):
        ModeEstimator({"observation": "state"})  # type: ignore[arg-type]
    cfg = _config(observe_mode=False)
    with pytest.raises(ValueError, match="observe_mode=True"):
        make_baseline("jump-lq", cfg)  # the mode-observing baselines still refuse a hidden mode
    with pytest.raises(ValueError, match="use_output, use_dynamics"):
        ModeEstimator(cfg, use_output=False, use_dynamics=False)
    with pytest.raises(TypeError, match="use_output"):
        ModeEstimator(cfg, use_output="no")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="chi2_max"):
        ModeEstimator(cfg, chi2_max=-1.0)
    with pytest.raises(ValueError, match="mode0_weight"):
        ModeEstimator(cfg, mode0_weight=1.5)
    with pytest.raises(ValueError, match="jump_nodes"):
        ModeEstimator(cfg, jump_nodes=())
    with pytest.raises(ValueError, match=r"jump_nodes\[1\]"):
        ModeEstimator(cfg, jump_nodes=(0.5, 0.0))
    with pytest.raises(TypeError, match="jump_nodes"):
        ModeEstimator(cfg, jump_nodes=0.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="inner"):
        HiddenModePolicy(cfg, "zero", make_baseline)
    with pytest.raises(ValueError, match="name"):
        hidden_mode_policy("lqr-per-mode-hidden", cfg, make_baseline)
    with pytest.raises(TypeError, match="estimator"):
        make_baseline("jump-lq-hidden", cfg, estimator=[("use_output", False)])
    policy = make_baseline("jump-lq-hidden", cfg)
    with pytest.raises(ValueError, match="observation: expected shape"):
        policy.predict(np.zeros(9))
    with pytest.raises(ValueError, match="state: expected shape"):
        policy.predict(np.zeros((2, 7)), state=np.zeros((1, policy.state_size)))


def test_inner_config_is_the_same_env_with_the_mode_observed():
    cfg = _config(observe_mode=False)
    policy = make_baseline("jump-lq-hidden", cfg)
    assert policy.inner_config == dataclasses.replace(cfg, observe_mode=True)


def test_runs_through_sb3_evaluate_policy_on_the_hidden_mode_env():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: Monitor(gym.make("MJS-ISM-v0", max_episode_steps=200, observe_mode=False))
                        for _ in range(2)])
    venv.seed(SEEDS[0])
    policy = make_baseline("jump-lq-hidden", venv.envs[0].unwrapped.config)
    rewards, lengths = evaluate_policy(policy, venv, n_eval_episodes=4, return_episode_rewards=True)
    assert list(lengths) == [200] * 4 and all(np.isfinite(rewards))


def test_exact_estimate_gives_the_mode_observed_actions_bitwise():
    """The estimate is exact on the paper plant, and the inner policy receives the observation with a
    one-hot equal to the env's: the hidden-mode run is the mode-observed run, action for action."""
    envs = {flag: gym.make("MJS-ISM-v0", disable_env_checker=True, observe_mode=flag) for flag in (True, False)}
    pols = {flag: make_baseline("jump-lq" if flag else "jump-lq-hidden", envs[flag].unwrapped.config)
            for flag in (True, False)}
    obs = {flag: envs[flag].reset(seed=SEEDS[1])[0] for flag in (True, False)}
    state: dict[bool, object] = {True: None, False: None}
    for _ in range(STEPS):
        act = {}
        for flag in (True, False):
            act[flag], state[flag] = pols[flag].predict(obs[flag], state[flag])
        np.testing.assert_array_equal(act[True], act[False])
        for flag in (True, False):
            obs[flag], *_ = envs[flag].step(act[flag])


def test_measure_scores_against_the_mode_observed_run(tmp_path):
    from benchmarks.hidden_mode import measure
    from mjs_ism.commands.hidden_mode import main

    r = measure("jump-lq-hidden", SEEDS[:2], max_steps=200)
    cost_obs, _, _ = _run(make_baseline("jump-lq", _config()), SEEDS[:2], steps=200)
    np.testing.assert_allclose(r["cost_observed"], cost_obs, rtol=1e-12)
    assert r["steps"] == 400 and r["mode_errors"] == 0 and r["ratio"] <= 1.05
    out = tmp_path / "m.json"
    assert main(["jump-lq-hidden", "--seeds", "1", "--max-steps", "50", "--json", str(out)]) == 0
    from mjs_env.jsonio import read_json

    assert read_json(out)[0]["steps"] == 50
    with pytest.raises(SystemExit):
        main(["--seed0", "0"])  # a training seed
    with pytest.raises(SystemExit):
        main(["--env", "observe_mode=True"])
    with pytest.raises(SystemExit):
        main(["--env", "y_h=thirty"])
    r2 = measure("jump-lq-hidden", SEEDS, max_steps=STEPS, env_kwargs={"y_h": 10.0},
                 estimator={"use_output": False, "jump_nodes": (1.0,)})
    assert r2["estimator"]["jump_nodes"] == (1.0,) and r2["mode_errors"] >= 1  # the start-mode-only lag
    with pytest.raises(FileExistsError):
        main(["jump-lq-hidden", "--seeds", "1", "--max-steps", "5", "--json", str(out)])
