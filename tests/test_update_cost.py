"""``benchmarks.speed.update_cost``: the policy variants it times are the same network with another
activation, its bare update is PPO's (it moves the weights, and the loss it descends falls), and the
command writes every row."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # builds the 64-env model of ppo-fast.yml: the tier of the benchmarks' tests


@pytest.fixture(autouse=True)
def _sb3() -> None:
    pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="module")
def policy():  # type: ignore[no-untyped-def]
    """The ppo-fast.yml policy (2 envs), built once: the tests time nothing and change only copies."""
    pytest.importorskip("stable_baselines3")
    from agents.hyperparameters import DEFAULT_HYPERPARAMS_DIR
    from agents.train import TrainConfig, build_model, resolve_plan

    plan = resolve_plan(TrainConfig(algo="ppo", hyperparams=DEFAULT_HYPERPARAMS_DIR / "ppo-fast.yml",
                                    params={"n_envs": 2, "batch_size": 256}, out="unused", validation_freq=0, test_episodes=0))
    model, _, _, _ = build_model(plan)
    return model.policy


def test_the_variants_are_the_same_network_with_another_activation(policy) -> None:  # type: ignore[no-untyped-def]
    import torch

    from benchmarks.speed.update_cost import with_activation

    for act in (torch.nn.ReLU, torch.nn.Identity):
        twin = with_activation(policy, act)
        assert not any(isinstance(m, torch.nn.Tanh) for m in twin.modules())
        assert sum(isinstance(m, act) for m in twin.modules()) == sum(
            isinstance(m, torch.nn.Tanh) for m in policy.modules()) == 4  # 2 layers of actor and critic
        assert [p.shape for p in twin.parameters()] == [p.shape for p in policy.parameters()]
        assert twin.optimizer.defaults["fused"] is True  # the file's fused Adam, as timed in SB3's loop
        assert twin.optimizer.param_groups[0]["lr"] == policy.optimizer.param_groups[0]["lr"] == 5e-4


def test_the_bare_update_descends_ppos_loss(policy) -> None:  # type: ignore[no-untyped-def]
    import torch

    from benchmarks.speed.update_cost import network_step, with_activation

    policy = with_activation(policy, torch.nn.Tanh)  # a fresh copy of the same network
    gen = torch.Generator().manual_seed(0)
    obs = torch.randn(256, policy.observation_space.shape[0], generator=gen)
    actions = torch.randn(256, 1, generator=gen)
    with torch.no_grad():
        _, old_log_prob, _ = policy.evaluate_actions(obs, actions)
    advantages, returns = torch.randn(256, generator=gen), torch.randn(256, generator=gen)

    def value_loss() -> float:
        with torch.no_grad():
            values, _, _ = policy.evaluate_actions(obs, actions)
        return float(((returns - values.flatten()) ** 2).mean())

    before, weights = value_loss(), [p.detach().clone() for p in policy.parameters()]
    step = network_step(policy, obs, actions, advantages, old_log_prob, returns)
    for _ in range(30):
        step()
    assert all(not torch.equal(w, p) for w, p in zip(weights, policy.parameters(), strict=True))
    assert value_loss() < 0.9 * before  # the critic fits the returns: the update is a real descent


def test_command_writes_every_row(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mjs_ism.commands.update_cost import main

    assert main(["--repeats", "1", "--json", str(tmp_path / "u.json")]) == 0
    data = json.loads((tmp_path / "u.json").read_text())
    ms = data["ms_per_minibatch"]
    assert list(ms) == ["sb3 train", "network (tanh)", "network (ReLU)", "network (Identity)",
                        "tanh of (1024, 32)"]
    assert all(np.isfinite(v) and v > 0 for v in ms.values()) and data["minibatches"] == 80
    assert "network (Identity)" in capsys.readouterr().out
    assert main(["--repeats", "0"]) == 2  # a bad count: the parser's error, not a traceback


def test_speed_benchmarks_leave_no_folder_in_the_temp_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """SB3's default logger makes an ``SB3-<date>`` folder in the temp dir for every model that learns
    without one of its own; the speed benchmarks set a silent logger, so timing leaves nothing behind."""
    import tempfile

    from benchmarks.speed.train_speed import measure
    from mjs_env.protocol import ENV_ID

    monkeypatch.delenv("SB3_LOGDIR", raising=False)  # the suite's own redirection (conftest) off
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    row = measure(ENV_ID, 64, n_envs=2)
    assert row["steps"] >= 64
    assert list(tmp_path.glob("SB3-*")) == []
