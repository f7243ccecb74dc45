"""agents.reward_transform: the training reward -log(1 + K step_cost); the env's own cost untouched."""

from __future__ import annotations

import numpy as np
import pytest

from agents.envs import make_train_env

# agents.reward_transform subclasses SB3's VecEnvWrapper: each test imports it, so collecting this file
# loads no torch.


def test_parse_and_the_closed_form():
    from agents.reward_transform import RewardTransform

    t = RewardTransform.parse("log1p:1e4")
    assert (t.kind, t.scale, str(t)) == ("log1p", 1e4, "log1p:10000")
    assert RewardTransform.parse(None).identity and RewardTransform.parse("none").identity
    r = np.array([0.0, -1e-4, -1.0, -100.0])
    np.testing.assert_allclose(t(r), [0.0, -np.log(2.0), -np.log(1.0 + 1e4), -np.log(1.0 + 1e6)], rtol=1e-6)
    assert np.all(np.diff(t(r)) < 0)  # monotone: a larger step cost is a lower training reward
    np.testing.assert_array_equal(RewardTransform()(r), r.astype(np.float32))


@pytest.mark.parametrize("text", ["log1p", "log1p:", "log1p:x", "log1p:-1", "log1p:0", "log:1e4", "sqrt:2"])
def test_bad_transforms_are_named(text):
    from agents.reward_transform import RewardTransform

    with pytest.raises(ValueError, match="reward_transform"):
        RewardTransform.parse(text)
    with pytest.raises(TypeError, match="reward_transform"):
        RewardTransform.parse(3.0)  # type: ignore[arg-type]


@pytest.mark.parametrize("vec_env", ["dummy", "batched"])
def test_the_learner_sees_the_transform_and_the_monitor_the_env_reward(vec_env):
    """Same seeds and actions with and without the transform: the rewards differ exactly by it, the
    observations not at all, and the episode returns that VecMonitor/Monitor report are the env's."""
    from agents.reward_transform import TransformedReward

    kw = {"max_episode_steps": 5}
    plain = make_train_env(2, 0, kw, None, vec_env=vec_env)
    shaped = make_train_env(2, 0, kw, None, vec_env=vec_env, reward_transform="log1p:1e4")
    assert isinstance(shaped, TransformedReward) and not isinstance(plain, TransformedReward)
    o1, o2 = plain.reset(), shaped.reset()
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(-1, 1, size=(2, *plain.action_space.shape)).astype(np.float32)
        o1, r1, d1, i1 = plain.step(a)
        o2, r2, d2, i2 = shaped.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_allclose(r2, -np.log1p(1e4 * np.maximum(-r1, 0.0)), rtol=1e-5)
    assert d1.all() and d2.all()
    np.testing.assert_allclose([i["episode"]["r"] for i in i2], [i["episode"]["r"] for i in i1], rtol=1e-6)
