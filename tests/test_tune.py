"""``mjs-ism tune`` (agents/tune.py): the study, its storage, its seeds, pruning, the YAML it writes.

Every study here trains for seconds: 2 envs, 256 steps per trial (one PPO rollout of the sampled
``n_steps``), validation scores on 1-2 episodes.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from agents.hyperparameters import load_hyperparams
from agents.train import train
from mjs_env.protocol import ENV_ID, TEST_SEED0, TRAIN_SEEDS, VALIDATION_SEED0, VALIDATION_SEEDS
from mjs_ism.cli import main as cli_main

# agents.tune imports optuna and SB3 (torch): the tests import it, so collecting this file loads neither.


@pytest.fixture(autouse=True, scope="module")
def _quiet_optuna():
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)


def _fast(tmp_path, **kwargs):
    """A TuneConfig of a tiny study whose files all live under ``tmp_path``."""
    from agents.tune import TuneConfig

    base = dict(algo="ppo", trials=2, timesteps=256, n_envs=2, validation_freq=128, validation_episodes=1,
                storage=f"sqlite:///{tmp_path / 'study.db'}", out=tmp_path / "best.yml",
                runs_dir=tmp_path / "trials", n_startup_trials=1, n_warmup_steps=0)
    base.update(kwargs)
    return TuneConfig(**base)


def _study(tmp_path, name="tune-ppo"):
    import optuna

    return optuna.load_study(study_name=name, storage=f"sqlite:///{tmp_path / 'study.db'}")


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_study_writes_a_yaml_that_train_reads_and_trains_from(tmp_path):
    from agents.tune import tune

    result = tune(_fast(tmp_path))
    out = tmp_path / "best.yml"
    assert result["out"] == str(out) and out.is_file()
    assert result["trials_complete"] + result["trials_pruned"] == 2 and result["trials_complete"] >= 1
    study = _study(tmp_path)
    best = study.best_trial
    assert result["best_trial"] == best.number and result["best_value"] == pytest.approx(best.value)
    assert math.isfinite(result["best_value"]) and result["best_value"] > 0

    text = out.read_text()
    header = [line for line in text.splitlines() if line.startswith("#")]
    joined = "\n".join(header)
    # The header names the study's size, the per-trial budget, the best value and the command.
    assert f"{result['trials_complete']} trials complete, {result['trials_pruned']} pruned" in joined
    assert "256 env steps per trial" in joined
    assert f"mean cost {best.value:.6g}" in joined
    assert "command:" in joined and "written 20" in joined

    # rl-zoo3's format: one top-level key, the env id, its values those of the best trial.
    data = yaml.safe_load(text)
    assert list(data) == [ENV_ID]
    entry = data[ENV_ID]
    for key, value in best.user_attrs["params"].items():
        assert entry[key] == value, key
    assert entry["n_envs"] == 2 and float(entry["n_timesteps"]) == 256
    hp = load_hyperparams("ppo", out)
    assert hp.algo_kwargs["n_steps"] == best.params["n_steps"]
    assert hp.algo_kwargs["policy_kwargs"]["log_std_init"] == pytest.approx(best.params["log_std_init"])
    assert hp.normalize is not None and hp.normalize["gamma"] == best.params["gamma"]

    run = train(algo="ppo", hyperparams=out, timesteps=256, out=tmp_path / "from-tuned", validation_freq=0,
                test_episodes=0, progress_bar=False)
    assert run["timesteps"] >= 256 and (tmp_path / "from-tuned" / "model.zip").is_file()


@pytest.mark.slow  # three studies of 2-3 trials, one killed and resumed
def test_an_interrupted_study_resumes_with_its_trials_kept(tmp_path, monkeypatch):
    import optuna

    from agents import tune as tune_mod
    from agents.tune import tune

    first = tune(_fast(tmp_path, pruner="none"))
    kept = [(t.number, t.params, t.value) for t in _study(tmp_path).trials]
    assert len(kept) == 2 and first["trials_run"] == 2

    # A kill during the next trial: Ctrl-C/SIGTERM reaches the training loop as KeyboardInterrupt.
    real = tune_mod.validation_cost

    def killed(*args, **kwargs):
        raise KeyboardInterrupt("signal 15")

    monkeypatch.setattr(tune_mod, "validation_cost", killed)
    stopped = tune(_fast(tmp_path, pruner="none", trials=3, out=tmp_path / "second.yml"))
    assert stopped["interrupted"] and stopped["out"] is None and not (tmp_path / "second.yml").exists()
    states = [t.state for t in _study(tmp_path).trials]
    assert states == [optuna.trial.TrialState.COMPLETE] * 2 + [optuna.trial.TrialState.FAIL]

    # The same command again: the two finished trials are loaded, one more runs, the study has 3.
    monkeypatch.setattr(tune_mod, "validation_cost", real)
    resumed = tune(_fast(tmp_path, pruner="none", trials=3, out=tmp_path / "second.yml"))
    trials = _study(tmp_path).trials
    done = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert resumed["trials_run"] == 1 and resumed["trials_complete"] == 3 and len(done) == 3
    assert [(t.number, t.params, t.value) for t in done[:2]] == kept

    # Asking for no more trials than the study holds runs none and rewrites the YAML from the storage.
    again = tune(_fast(tmp_path, pruner="none", trials=3, out=tmp_path / "second.yml", force=True))
    assert again["trials_run"] == 0 and again["best_trial"] == resumed["best_trial"]


@pytest.mark.slow  # a study whose trials train and score on two validation episodes
def test_trials_are_scored_on_validation_seeds_and_trained_on_training_seeds(tmp_path, monkeypatch):
    from agents import tune as tune_mod
    from agents.tune import TuneConfig, tune

    seen: list[int] = []
    real = tune_mod.evaluate_cost

    def spy(policy, n_episodes, seed, env_kwargs=None):
        seen.extend(range(seed, seed + n_episodes))
        return real(policy, n_episodes, seed, env_kwargs)

    monkeypatch.setattr(tune_mod, "evaluate_cost", spy)
    tune(_fast(tmp_path, validation_episodes=2, pruner="none"))
    # Every intermediate report and every final score: the validation block, never a test seed.
    assert seen and set(seen) == {VALIDATION_SEED0, VALIDATION_SEED0 + 1}
    assert all(s in VALIDATION_SEEDS for s in seen)
    seeds = [t.user_attrs["seed"] for t in _study(tmp_path).trials]
    assert seeds == [0, 1000] and all(s in TRAIN_SEEDS for s in seeds)

    with pytest.raises(ValueError, match="validation_seed"):
        TuneConfig(validation_seed=TEST_SEED0)  # a block in the test range is refused
    with pytest.raises(ValueError, match="validation_seed"):
        TuneConfig(validation_seed=VALIDATION_SEEDS.stop - 1, validation_episodes=2)  # one spilling out of it too


def test_a_trial_worse_than_the_median_is_pruned(tmp_path, monkeypatch):
    # A deterministic objective: the k-th validation score is k, so trial 1 is worse than trial 0 at
    # the same step, and the median pruner (one startup trial, no warm-up) stops it at its first report.
    import optuna

    from agents import tune as tune_mod
    from agents.tune import tune

    calls = iter(range(1000))
    monkeypatch.setattr(tune_mod, "validation_cost", lambda *args, **kwargs: float(next(calls)))
    result = tune(_fast(tmp_path, timesteps=1024, validation_freq=128))
    trials = _study(tmp_path).trials
    assert [t.state for t in trials] == [optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED]
    assert result["trials_complete"] == 1 and result["trials_pruned"] == 1 and result["best_trial"] == 0
    first, pruned = trials
    assert list(pruned.intermediate_values) == [128]  # stopped at its first report
    assert list(first.intermediate_values)[:2] == [128, 256]  # milestones, not num_timesteps
    assert pruned.intermediate_values[128] > first.intermediate_values[128]
    # The pruned run stopped early: fewer steps than its budget (the run record says so).
    record = json.loads((tmp_path / "trials" / "trial-1" / "run.json").read_text())
    assert record["result"]["timesteps"] < 1024
    assert "1 trials complete, 1 pruned" in (tmp_path / "best.yml").read_text()


def test_validation_reporter_stops_training_when_the_trial_should_be_pruned(tmp_path):
    from agents.tune import ValidationReporter

    class Trial:
        def __init__(self):
            self.reports = []

        def report(self, value, step):
            self.reports.append((step, value))

        def should_prune(self):
            return len(self.reports) >= 2

    trial = Trial()
    reporter = ValidationReporter(trial, validation_freq=128, n_episodes=1, seed=VALIDATION_SEED0, env_kwargs={})
    result = train(algo="ppo", timesteps=2048, n_envs=2, params={"n_steps": 64, "batch_size": 64},
                   out=tmp_path / "run", validation_freq=0, test_episodes=0, progress_bar=False,
                   callbacks=[reporter])
    assert reporter.pruned and [s for s, _ in trial.reports] == [128, 256]
    assert 256 <= result["timesteps"] < 2048
    assert all(np.isfinite(v) and v > 0 for _, v in trial.reports)
    with pytest.raises(ValueError, match="seed"):
        ValidationReporter(trial, validation_freq=128, n_episodes=1, seed=TEST_SEED0, env_kwargs={})


def test_the_search_space_is_sensible_and_ties_the_normalization_gamma():
    import optuna

    from agents.tune import sample_params

    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    base = load_hyperparams("ppo").raw
    for _ in range(20):
        params = sample_params(study.ask(), "ppo", base)
        assert params["batch_size"] <= params["n_steps"] * 8  # one minibatch fits in a rollout
        assert eval(params["normalize"])["gamma"] == params["gamma"]  # noqa: S307
        lr = params["learning_rate"]
        lr = float(lr[4:]) if isinstance(lr, str) else lr
        assert 5e-5 <= lr <= 3e-3
    for algo in ("sac", "td3"):
        other = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))  # a space of its own
        params = sample_params(other.ask(), algo, load_hyperparams(algo).raw)
        assert params["gradient_steps"] == params["train_freq"]


def test_bad_inputs_give_clear_errors(tmp_path, capsys):
    from agents.tune import TuneConfig, tune, write_hyperparams

    with pytest.raises(ValueError, match="trials"):
        TuneConfig(trials=0)
    with pytest.raises(ValueError, match="algo"):
        TuneConfig(algo="a2c")
    with pytest.raises(ValueError, match="pruner"):
        TuneConfig(pruner="hyperband")
    with pytest.raises(ValueError, match="timesteps"):
        TuneConfig(timesteps=0)
    with pytest.raises(TypeError, match="trials"):
        TuneConfig(trials=2.0)
    with pytest.raises(ValueError, match="timeout"):
        TuneConfig(timeout=0)
    # An existing --out is refused before any work: no study is created.
    (tmp_path / "best.yml").write_text("keep me\n")
    with pytest.raises(FileExistsError, match="force"):
        tune(_fast(tmp_path))
    assert (tmp_path / "best.yml").read_text() == "keep me\n" and not (tmp_path / "study.db").exists()
    with pytest.raises(FileExistsError, match="force"):
        write_hyperparams(tmp_path / "best.yml", {}, {}, [])

    assert cli_main(["tune", "--trials", "0"]) == 2
    assert "trials" in capsys.readouterr().err
    assert cli_main(["tune", "--algo", "a2c"]) == 2
    assert "algo" in capsys.readouterr().err
    assert cli_main(["tune", "--out", str(tmp_path / "best.yml")]) == 2
    assert "exists" in capsys.readouterr().err


@pytest.mark.slow  # a study through the CLI
def test_the_command_line_runs_a_study_and_writes_json(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc = cli_main(["tune", "--trials", "2", "--timesteps", "256", "--n-envs", "1", "--eval-freq", "128",
                   "--eval-episodes", "1", "--n-startup-trials", "1", "--json", "tune.json"])
    assert rc == 0
    summary = yaml.safe_load((tmp_path / "tune.json").read_text())
    assert summary["out"] == "runs/tune-ppo.yml" and (tmp_path / "runs" / "tune-ppo.yml").is_file()
    assert summary["storage"] == "sqlite:///runs/tune-ppo.db" and (tmp_path / "runs" / "tune-ppo.db").is_file()
    assert summary["eval_seeds"] == [VALIDATION_SEED0, VALIDATION_SEED0]
    assert summary["trials_complete"] + summary["trials_pruned"] == 2
    header = (tmp_path / "runs" / "tune-ppo.yml").read_text().splitlines()[5]
    assert header.startswith("# command: ") and "--trials 2" in header


@pytest.mark.parametrize("name", ["ppo-tuned.yml", "ppo-tuned-lin.yml"])
def test_the_shipped_tuned_files_load_and_say_where_they_come_from(name):
    from agents.hyperparameters import DEFAULT_HYPERPARAMS_DIR

    path = DEFAULT_HYPERPARAMS_DIR / name
    hp = load_hyperparams("ppo", path)
    assert hp.n_envs == 8 and hp.normalize is not None and hp.normalize["gamma"] == hp.algo_kwargs["gamma"]
    header = "\n".join(line for line in path.read_text().splitlines() if line.startswith("#"))
    assert "13 trials complete, 17 pruned" in header and "150000 env steps per trial" in header
    assert "command: mjs-ism tune" in header


def test_sigterm_in_a_trials_final_validation_fails_the_trial_and_exits_143(tmp_path, monkeypatch):
    """``kill PID`` while the finished model is scored: the trial is FAIL (never left RUNNING), the
    result names the signal, and the exit status is 143 (128 + SIGTERM)."""
    import os
    import signal
    import time

    import optuna

    from agents import tune as tune_mod
    from agents.tune import tune

    def killed(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends
        raise AssertionError("SIGTERM was not handled")

    monkeypatch.setattr(tune_mod, "validation_cost", killed)
    before = signal.getsignal(signal.SIGTERM)
    stopped = tune(_fast(tmp_path, pruner="none", trials=1))
    assert stopped["interrupted"] and stopped["signal"] == "SIGTERM"
    assert tune_mod.exit_code(stopped) == 143
    assert [t.state for t in _study(tmp_path).trials] == [optuna.trial.TrialState.FAIL]
    assert signal.getsignal(signal.SIGTERM) is before  # our handler is gone afterwards


@pytest.mark.slow  # a study, then two refused resumes
def test_a_study_refuses_to_resume_with_other_settings(tmp_path):
    from agents.tune import tune

    tune(_fast(tmp_path, pruner="none", trials=1))
    stored = _study(tmp_path).user_attrs["config"]
    assert stored["timesteps"] == 256 and stored["algo"] == "ppo" and stored["eval_episodes"] == 1
    with pytest.raises(ValueError, match=r"timesteps: 256 in the study, 512 now"):
        tune(_fast(tmp_path, pruner="none", trials=2, timesteps=512, out=tmp_path / "b.yml"))
    with pytest.raises(ValueError, match=r"env_kwargs"):
        tune(_fast(tmp_path, pruner="none", trials=2, env_kwargs={"y_h": 10.0}, out=tmp_path / "b.yml"))
    assert len(_study(tmp_path).trials) == 1  # nothing ran


@pytest.mark.slow  # three studies, two refused
def test_each_study_has_its_own_trials_folder(tmp_path, monkeypatch):
    from agents import tune as tune_mod
    from agents.tune import TuneConfig, tune

    monkeypatch.chdir(tmp_path)
    assert TuneConfig(algo="ppo").runs_path == tune_mod.Path("runs") / "tune-ppo"
    assert TuneConfig(algo="ppo", study_name="wide").runs_path == tune_mod.Path("runs") / "wide"
    tune(_fast(tmp_path, pruner="none", trials=1))
    assert json.loads((tmp_path / "trials" / tune_mod.STUDY_FILE).read_text())["study_name"] == "tune-ppo"
    model = (tmp_path / "trials" / "trial-0" / "model.zip").read_bytes()
    with pytest.raises(FileExistsError, match="another study"):
        tune(_fast(tmp_path, pruner="none", trials=1, study_name="other", out=tmp_path / "b.yml"))
    assert (tmp_path / "trials" / "trial-0" / "model.zip").read_bytes() == model  # not overwritten
    # A study begun before the folder was claimed (no study.json): its own trial folders are no reason
    # to refuse it, and the folder is claimed now.
    (tmp_path / "trials" / tune_mod.STUDY_FILE).unlink()
    tune(_fast(tmp_path, pruner="none", trials=2, out=tmp_path / "c.yml"))
    assert (tmp_path / "trials" / tune_mod.STUDY_FILE).is_file()


@pytest.mark.slow  # two drivers on one study of three trials
def test_two_drivers_stop_at_the_trials_asked_in_all(tmp_path, monkeypatch):
    """Another driver finishing a trial meanwhile counts: the study ends at ``trials`` complete."""
    import optuna

    from agents import tune as tune_mod
    from agents.tune import tune

    real = tune_mod.validation_cost
    calls = []

    def with_a_second_driver(*args, **kwargs):
        if not calls:  # while our first trial is scored, the other driver completes one
            _study(tmp_path).add_trial(optuna.trial.create_trial(value=1e9, params={}, distributions={}))
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(tune_mod, "validation_cost", with_a_second_driver)
    result = tune(_fast(tmp_path, pruner="none", trials=3))
    assert result["trials_complete"] == 3 and len(_study(tmp_path).trials) == 3  # without the callback: 4
    assert sorted(p.name for p in (tmp_path / "trials").glob("trial-*")) == ["trial-0", "trial-2"]
