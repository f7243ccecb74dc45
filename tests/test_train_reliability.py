"""Issue 21: a resumed run keeps its recorded settings, interrupted runs exit 130/143 with a checkpoint,
malformed YAML and storage are clear errors, and models without VecNormalize load. Tiny budgets
(a few hundred env steps, 8-unit nets): machinery, not learning."""

from __future__ import annotations

import json
import pickle
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import pytest

if find_spec("stable_baselines3") is None or find_spec("torch") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3, torch)", allow_module_level=True)

from agents.train import train  # noqa: E402
from mjs_ism.cli import main as cli_main  # noqa: E402

TINY = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"}
FAST = dict(n_envs=2, params=TINY, validation_freq=0, test_episodes=0, progress_bar=False,
            checkpoint_freq=10_000)
CLI_TINY = ["--n-envs", "2", "--params", "n_steps=64", "batch_size=64", "n_epochs=1",
            "policy_kwargs=dict(net_arch=[8])", "--eval-freq", "0", "--final-eval-episodes", "0",
            "--no-progress-bar"]


def _stats(path):
    with open(path, "rb") as f:
        return pickle.load(f)


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    out = tmp_path_factory.mktemp("src") / "source"
    train(timesteps=128, out=out, **FAST)
    return out


# ------------------------------------------------------------------------ 1. resume keeps its record
def test_resume_of_a_frozen_run_keeps_the_statistics_fixed(source, tmp_path):
    out = tmp_path / "frozen"
    train(timesteps=128, out=out, init_model=source / "model.zip", freeze_obs_stats=True, **FAST)
    record = json.loads((out / "run.json").read_text())
    assert record["config"]["freeze_obs_stats"] is True and record["config"]["checkpoint_freq"] == 10_000
    assert {"bc_value_warmup", "expert", "validation_freq", "checkpoint_freq"} <= set(record["config"])
    # Resumed with and without the flag: both keep the source's observation statistics.
    train(timesteps=256, out=out, resume=True, freeze_obs_stats=True, **FAST)
    assert cli_main(["train", "--resume", "--timesteps", "384", "--out", str(out), "--no-progress-bar"]) == 0
    saved, start = _stats(out / "model_vecnormalize.pkl"), _stats(source / "model_vecnormalize.pkl")
    np.testing.assert_array_equal(saved.obs_rms.mean, start.obs_rms.mean)
    np.testing.assert_array_equal(saved.obs_rms.var, start.obs_rms.var)
    record = json.loads((out / "run.json").read_text())
    assert record["result"]["timesteps"] == 384 and record["config"]["freeze_obs_stats"] is True
    invocations = record["invocations"]
    assert [i["resume"] for i in invocations] == [False, True, True]
    assert "--resume" in invocations[-1]["command"] and invocations[-1]["timesteps"] == 384


@pytest.mark.parametrize(("flag", "value", "recorded"), [
    ("--seed", "5", "0"), ("--n-envs", "4", "2"), ("--env-kwargs", "max_episode_steps=40", "{}"),
    ("--checkpoint-freq", "64", "10000")])
def test_resume_refuses_a_setting_other_than_the_recorded_one(source, tmp_path, capsys, flag, value, recorded):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(source, out)
    before = (out / "run.json").read_text()
    assert cli_main(["train", "--resume", "--timesteps", "256", "--out", str(out), flag, value,
                     "--no-progress-bar"]) == 2
    err = capsys.readouterr().err
    assert flag in err and f"{flag[2:].replace('-', '_')} {recorded}" in err
    assert (out / "run.json").read_text() == before  # nothing trained, the record untouched


# --------------------------------------------------- 2. off-policy models without VecNormalize load
@pytest.mark.parametrize("algo", ["SAC", "TD3", "DDPG", "TQC"])
def test_an_off_policy_model_without_normalization_is_not_refused(algo, tmp_path):
    import gymnasium as gym
    import stable_baselines3

    import mjs_env  # noqa: F401
    from agents.load import load_policy

    if algo == "TQC":
        module = pytest.importorskip("sb3_contrib")
    else:
        module = stable_baselines3
    model = getattr(module, algo)("MlpPolicy", gym.make("MJS-ISM-v0", max_episode_steps=20),
                                            learning_starts=10, buffer_size=100, batch_size=8,
                                            policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    model.learn(30)
    model.save(tmp_path / "m.zip")  # a bare zip: no run.json, no statistics
    with pytest.warns(UserWarning, match="nothing says how it was trained"):
        policy = load_policy(tmp_path / "m.zip")
    assert np.isfinite(policy.predict(np.zeros(policy.obs_dim, np.float32))[0]).all()


# ------------------------------------------------------------- 3. interrupted runs exit 130 / 143
@pytest.mark.parametrize(("signame", "code"), [("SIGINT", 130), ("SIGTERM", 143)])
def test_an_interrupted_run_exits_128_plus_the_signal_with_its_checkpoint(tmp_path, monkeypatch, signame, code):
    import os
    import signal

    from stable_baselines3.common.callbacks import BaseCallback

    import agents.train as train_module

    class KillAt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 128:
                os.kill(os.getpid(), getattr(signal, signame))
            return True

    class Killed(train_module.TrainConfig):  # the CLI's config, with the callback that sends the signal
        def __init__(self, **kwargs):
            super().__init__(**{"callbacks": [KillAt()], **kwargs})

    monkeypatch.setattr(train_module, "TrainConfig", Killed)
    # A process started in the background of a non-interactive shell (nohup, `cmd &`) inherits SIGINT
    # ignored, and Python then installs no KeyboardInterrupt handler: give it the one a terminal gives.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    out = tmp_path / "run"
    try:
        code_seen = cli_main(["train", "--timesteps", "100000", "--out", str(out), "--checkpoint-freq", "10000",
                              *CLI_TINY])
    finally:
        signal.signal(signal.SIGINT, previous)
    assert code_seen == code
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "interrupted" and record["result"]["signal"] == signame
    assert (out / "checkpoints" / f"rl_model_{record['result']['timesteps']}_steps.zip").is_file()


def test_ctrl_c_during_behaviour_cloning_exits_130_with_the_model_saved(tmp_path, monkeypatch):
    import agents.bc

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(agents.bc, "warm_start_ppo", interrupted)
    out = tmp_path / "bc"
    assert cli_main(["train", "--bc-warmstart", "--timesteps", "256", "--out", str(out), *CLI_TINY]) == 130
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "interrupted" and record["interrupted_in"] == "warm_start"
    assert (out / "model.zip").is_file() and record["result"]["signal"] == "SIGINT"


# ------------------------------------------------------- 4. malformed YAML, unusable tune storage
BAD_YAML = "MJS-ISM-v0:\n  n_steps: 64\n  batch_size: [64\n"


@pytest.mark.parametrize("command", ["train", "tune"])
def test_a_malformed_hyperparameter_file_is_exit_2_naming_file_and_line(tmp_path, capsys, command):
    bad = tmp_path / "ppo.yml"
    bad.write_text(BAD_YAML)
    extra = (["--out", str(tmp_path / "run")] if command == "train" else
             ["--storage", f"sqlite:///{tmp_path / 's.db'}", "--out", str(tmp_path / "best.yml")])
    assert cli_main([command, "--hyperparams", str(bad), "--timesteps", "64", *extra]) == 2
    err = capsys.readouterr().err
    assert f"{bad}, line 4, column 1: not valid YAML" in err and "Traceback" not in err


def test_a_sweep_with_a_malformed_hyperparameter_file_is_a_value_error(tmp_path):
    from benchmarks.sweep.agent_rows import check_params

    bad = tmp_path / "ppo.yml"
    bad.write_text(BAD_YAML)
    with pytest.raises(ValueError, match=r"agents\[0\]: hyperparameters: .*ppo.yml, line 4, column 1"):
        check_params("ppo", {}, "agents[0]", str(bad))


@pytest.mark.parametrize(("storage", "message"), [
    ("not a url", "is not a database URL"), ("postgresql+nosuchdriver://u@h/db", "backend is not available"),
    ("sqlite:///{tmp}/missing/s.db", "does not exist; create it first")])
def test_tune_refuses_an_unusable_storage_up_front(tmp_path, capsys, storage, message):
    storage = storage.format(tmp=tmp_path)
    assert cli_main(["tune", "--storage", storage, "--trials", "1", "--timesteps", "64",
                     "--out", str(tmp_path / "best.yml")]) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "missing").exists()


def test_train_on_a_scenario_with_a_reward_transform_records_both(tmp_path):
    """``--scenario-file`` trains on the file's own plant (3 states: another observation size) and
    ``--reward-transform`` is recorded; compare then warns when the agent is scored elsewhere."""
    from benchmarks.policies import PolicySpec, dynamics_key, off_training_plant
    from benchmarks.scenarios import load_scenario_file
    from mjs_env.scenario import Scenario

    data = Path(__file__).parent / "data" / "user-3state-unstable.yaml"
    out = tmp_path / "run"
    assert cli_main(["train", "--scenario-file", str(data), "--reward-transform", "log1p:1e4",
                     "--timesteps", "128", "--out", str(out), *CLI_TINY]) == 0
    config = json.loads((out / "run.json").read_text())["config"]
    assert json.loads((out / "run.json").read_text())["start"] == {"kind": "scratch"}
    sc = load_scenario_file(data)
    assert config["reward_transform"] == "log1p:10000"
    assert config["scenario"] == {"name": sc.name, "file": str(data), "plant_key": sc.plant_key(),
                                  "dynamics_key": dynamics_key(sc.policy_config().plant),
                                  "content_key": sc.content_key(), "value": sc.to_dict()}
    assert Scenario.from_dict(config["scenario"]["value"]) == sc
    from agents.load import load_policy

    assert load_policy(out).obs_dim == sc.policy_config().obs_dim != 9  # the paper plant's is 9
    spec = PolicySpec("mine", "agent", str(out))
    assert off_training_plant(spec, sc.policy_config().plant) == ""
    assert "trained on scenario" in off_training_plant(spec, __import__("mjs_env").paper_plant())
    with pytest.raises(SystemExit):
        cli_main(["train", "--scenario", "default", "--scenario-file", str(data), "--out", str(tmp_path / "x")])
