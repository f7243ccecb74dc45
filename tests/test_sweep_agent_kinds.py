"""The sweep's newer agent kinds (issue 13): a hyperparameter file, randomized training episodes, a
residual on an expert, a hidden-mode DAgger student, the critic's warm-up; their validation, their
training specs, and one tiny real sweep with all of them, checked against independent rollouts."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from benchmarks.sweep import DEFAULT_CONFIG, QUICK_CONFIG
from benchmarks.sweep.config import load_config, parse_config
from benchmarks.sweep.grid import expand

ROOT = Path(__file__).resolve().parent.parent
TUNED = ROOT / "agents" / "hyperparams" / "ppo-tuned-lin.yml"
TINY_PPO = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}


def _config(agents: list[dict[str, Any]], **evaluate: Any) -> dict[str, Any]:
    cfg = yaml.safe_load(QUICK_CONFIG.read_text())
    cfg["train"]["agents"] = agents
    cfg["train"]["seeds"] = [0]
    cfg["evaluate"].update(evaluate)
    return cfg


def _train_specs(cfg: dict[str, Any], base: Path | None = None) -> dict[str, dict[str, Any]]:
    return {t.spec["label"]: t.spec for t in expand(parse_config(cfg, base)) if t.kind == "train"}


def test_default_config_has_every_agent_kind_of_the_frontier() -> None:
    cfg = load_config(DEFAULT_CONFIG)
    by = {a.label: a for a in cfg.agents}
    assert by["ppo-tuned"].train["hyperparams"] == str(TUNED.resolve())
    fast = by["ppo-fast"].train  # the fast recipe on its batched env, in the time-to-quality table
    # the recipe of its report (docs/sweep-suite-report.md): the first fast PPO, by name
    assert fast["hyperparams"] == str((TUNED.parent / "ppo-fast-64.yml").resolve()) and fast["eval_freq"] == 100_000
    assert by["ppo"].train["eval_freq"] == cfg.validation_freq == 10_000  # the train section's
    residual = by["residual-lq"].train
    assert residual["residual"] == "jump-lq" and residual["bc_value_warmup"] == 20_000
    assert by["bc-lq+ppo-rand"].randomize and by["bc-lq-rand"].randomize
    hidden = by["dagger-hidden"]
    assert hidden.start == "dagger" and not hidden.observe_mode and hidden.train["frame_stack"] == 4
    ppo_hidden = by["dagger+ppo-hidden"]  # the recipe of the shipped ppo-hidden
    assert ppo_hidden.train["freeze_obs_stats"] and ppo_hidden.timesteps == 150_000
    assert ppo_hidden.train["bc_log_std"] == -2.0 and ppo_hidden.dagger_iterations == 6
    assert "mode-hidden" in cfg.scenarios and "jump-lq-hidden" in cfg.baselines
    assert not any(a.algo in ("sac", "td3") for a in cfg.agents)  # their own config (docs/offpolicy.md)
    specs = {t.spec["label"]: t.spec for t in expand(cfg) if t.kind == "train"}
    # randomized training episodes, the learning curve on the task itself
    from benchmarks.ship import RANDOMIZED_ENV_KWARGS

    rand = specs["bc-lq+ppo-rand"]
    assert rand["eval_env_kwargs"] == {} and set(RANDOMIZED_ENV_KWARGS) <= set(rand["env_kwargs"])
    assert rand["bc_episodes"] == 128 and rand["bc_epochs"] == 50
    assert specs["dagger-hidden"]["env_kwargs"] == {"observe_mode": False}
    # the keys of an older config's agents are the same as before these kinds existed
    assert set(specs["ppo"]) == {"label", "algo", "start", "timesteps", "seed", "params", "n_envs",
                                 "env_kwargs", "expert", "bc_episodes", "bc_epochs", "eval_freq",
                                 "eval_episodes", "run_dir"}


def test_earlier_headline_config_still_parses() -> None:
    cfg = load_config(DEFAULT_CONFIG.parent / "sweep-default-v1.yaml")
    assert [a.label for a in cfg.agents] == ["ppo", "bc", "bc+ppo", "sac", "bc-lq", "bc-lq+ppo"]
    assert cfg.output == Path("runs/sweep-default-v1")


def test_hyperparams_path_is_relative_to_the_config_file(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    (tmp_path / "hp").mkdir()
    (tmp_path / "hp" / "mine.yml").write_text(TUNED.read_text())
    cfg = _config([{"label": "p", "algo": "ppo", "timesteps": 512, "hyperparams": "hp/mine.yml"}])
    spec = _train_specs(cfg, tmp_path)["p"]
    assert spec["hyperparams"] == str((tmp_path / "hp" / "mine.yml").resolve())
    assert len(spec["hyperparams_digest"]) == 16
    with pytest.raises(FileNotFoundError, match=r"train\.agents\[0\]\.hyperparams: no file .*nope\.yml"):
        parse_config(_config([{"label": "p", "algo": "ppo", "timesteps": 512, "hyperparams": "nope.yml"}]),
                     tmp_path)
    # a parameter the file's algorithm does not take is refused with the file as the base
    with pytest.raises(ValueError, match=r"unknown hyperparameter\(s\) \['tau'\]"):
        parse_config(_config([{"label": "p", "algo": "ppo", "timesteps": 512, "hyperparams": "hp/mine.yml",
                               "params": {"tau": 0.1}}]), tmp_path)


@pytest.mark.parametrize(
    ("agent", "message"),
    [
        ({"start": "dagger", "timesteps": 0}, r"agents\[0\]\.observe_mode: DAgger trains a student"),
        ({"start": "bc", "freeze_obs_stats": True},
         r"agents\[0\]\.freeze_obs_stats: keeps the DAgger student's statistics during PPO"),
        ({"start": "dagger", "timesteps": 0, "observe_mode": False, "freeze_obs_stats": True},
         r"freeze_obs_stats: .*only meaningful with start: dagger and timesteps > 0"),
        ({"algo": "sac", "start": "dagger", "timesteps": 0, "observe_mode": False},
         r"the dagger start is implemented for ppo only"),
        ({"residual": "jump-lq", "start": "bc"}, r"agents\[0\]\.residual: .*expected algo ppo and start scratch"),
        ({"residual": "jump-lq", "frame_stack": 2}, r"residual: not with frame stacking"),
        ({"residual": "oracle"}, r"agents\[0\]\.residual: unknown policy 'oracle'"),
        ({"bc_value_warmup": 100}, r"bc_value_warmup: the critic's warm-up before PPO; only meaningful"),
        ({"start": "bc", "bc_value_warmup": 512}, r"bc_value_warmup: expected fewer steps than timesteps"),
        ({"bc_episodes": 4}, r"agents\[0\]\.bc_episodes: only meaningful with start: bc or dagger"),
        ({"bc_log_std": -2.0}, r"bc_log_std: PPO's log_std after cloning"),
        ({"start": "bc", "dagger_iterations": 2}, r"dagger_iterations: only meaningful with start: dagger"),
        ({"randomize": "yes"}, r"agents\[0\]\.randomize: expected a bool"),
        ({"observe_mode": 0}, r"agents\[0\]\.observe_mode: expected a bool"),
        ({"frame_stack": 0}, r"agents\[0\]\.frame_stack: expected an int >= 1 and <= 64, got 0"),
        ({"frame_stack": 65}, r"agents\[0\]\.frame_stack: expected an int >= 1 and <= 64, got 65"),
        ({"frame_stack": 2.0}, r"agents\[0\]\.frame_stack: expected an int"),
        ({"start": "dagger", "timesteps": 0, "observe_mode": False, "randomize": True},
         r"randomize: not implemented for a dagger start"),
        ({"colour": 1}, r"agents\[0\]: unknown key\(s\) \['colour'\]"),
    ],
)
def test_bad_agent_kinds_refused(agent: dict[str, Any], message: str) -> None:
    row = {"label": "a", "algo": "ppo", "start": "scratch", "timesteps": 512, **agent}
    with pytest.raises((ValueError, TypeError), match=message):
        parse_config(_config([row]))


@pytest.mark.slow  # a sweep that trains one agent of every kind
def test_tiny_sweep_of_every_agent_kind(tmp_path: Path, serial_sweep: Any) -> None:
    """Residual, randomized clone, hidden-mode DAgger and a hyperparameter file, trained for real (tiny
    budgets), evaluated on `default` and `mode-hidden`; the stored numbers against rollouts of our own."""
    pytest.importorskip("stable_baselines3")
    from agents.evaluation import evaluate_cost
    from agents.load import load_policy
    from benchmarks.ship import RANDOMIZED_ENV_KWARGS
    from mjs_env.protocol import VALIDATION_SEED0

    agents = [
        {"label": "res", "algo": "ppo", "residual": "jump-lq", "timesteps": 256, "bc_value_warmup": 128,
         "n_envs": 2, "params": TINY_PPO},
        {"label": "bcr", "algo": "ppo", "start": "bc", "timesteps": 0, "expert": "jump-lq", "randomize": True,
         "bc_episodes": 2, "bc_epochs": 1},
        {"label": "dag", "algo": "ppo", "start": "dagger", "timesteps": 0, "expert": "jump-lq",
         "observe_mode": False, "frame_stack": 2, "bc_episodes": 1, "bc_epochs": 1, "dagger_iterations": 1},
        {"label": "tuned", "algo": "ppo", "timesteps": 256, "n_envs": 2, "hyperparams": str(TUNED),
         "params": TINY_PPO},
        {"label": "dagppo", "algo": "ppo", "start": "dagger", "timesteps": 256, "expert": "jump-lq",
         "observe_mode": False, "frame_stack": 2, "bc_episodes": 1, "bc_epochs": 1, "dagger_iterations": 0,
         "freeze_obs_stats": True, "bc_log_std": -2.0, "bc_value_warmup": 128, "n_envs": 2, "eval_freq": 64,
         "params": TINY_PPO},
        {"label": "bcpr", "algo": "ppo", "start": "bc", "timesteps": 256, "expert": "jump-lq", "randomize": True,
         "bc_episodes": 1, "bc_epochs": 1, "bc_value_warmup": 128, "n_envs": 2, "params": TINY_PPO},
    ]
    cfg = _config(agents, baselines=["jump-lq", "jump-lq-hidden"], scenarios=["default", "mode-hidden"])
    cfg["output"] = str(tmp_path / "s")
    cfg["report"]["references"] = ["jump-lq"]
    config, out, data = serial_sweep(cfg)
    table = data["table"]

    # the hidden-mode student runs where the mode is hidden only; the others only where it is seen
    for label in ("dag", "dagppo"):
        assert table[f"{label}|default"]["status"] == "n/a" and table[f"{label}|mode-hidden"]["n_runs"] == 1
    for label in ("res", "bcr", "tuned", "bcpr", "jump-lq"):
        assert table[f"{label}|mode-hidden"]["status"] == "n/a", label
        assert table[f"{label}|default"]["n_runs"] == 1, label
    assert table["jump-lq-hidden|default"]["n_runs"] == 1  # it drops an observed mode and estimates it

    # the hidden-mode section: ratios to jump-lq-hidden and to jump-lq on the twin scenario (same
    # episodes, mode observed), from the table's own costs
    hidden = data["hidden_mode"]["mode-hidden"]
    assert hidden["twin"] == "default"
    dag = table["dag|mode-hidden"]["cost"]["median"]
    ref_h = table["jump-lq-hidden|mode-hidden"]["cost"]["median"]
    ref_m = table["jump-lq|default"]["cost"]["median"]
    row = hidden["rows"]["dag"]
    assert row["jump-lq-hidden"]["median"] == pytest.approx(dag / ref_h, rel=1e-12)
    assert row["jump-lq with the mode (default)"]["median"] == pytest.approx(dag / ref_m, rel=1e-12)
    # on the same episodes the causal estimate of this plant's mode is exact (docs/hidden-mode.md)
    assert ref_h == pytest.approx(ref_m, rel=1e-6)
    report = (out / "report.md").read_text()
    assert "## Hidden mode: scenario `mode-hidden`" in report

    # the randomized clone trained on randomized episodes, its learning curve is on the task: the
    # stored step-0 point equals its cost on the validation seeds of the plain training scenario
    run = json.loads((out / "runs" / "bcr-seed0" / "run.json").read_text())
    assert set(RANDOMIZED_ENV_KWARGS) <= set(run["env_kwargs"])
    bcr = load_policy(out / "runs" / "bcr-seed0" / "model.zip")
    want = float(np.mean(evaluate_cost(bcr, config.validation_episodes, VALIDATION_SEED0,
                                       {"max_episode_steps": config.train_max_episode_steps})))
    assert data["learning_curves"]["bcr"]["median"][0] == pytest.approx(want, rel=1e-6)

    # PPO after a randomized clone: randomized training envs, periodic evaluations on the task
    bcpr = json.loads((out / "runs" / "bcpr-seed0" / "run.json").read_text())
    assert set(RANDOMIZED_ENV_KWARGS) <= set(bcpr["env_kwargs"])
    assert bcpr["eval_env_kwargs"] == {"max_episode_steps": config.train_max_episode_steps}

    # the residual agent starts at its expert: after a critic-only warm-up and 128 PPO steps at the
    # quick config's learning rate it is still a residual (the loader rebuilds expert + residual)
    res_run = json.loads((out / "runs" / "res-seed0" / "run.json").read_text())
    assert res_run["residual"] == "jump-lq"
    from agents.residual import ResidualPolicy

    assert isinstance(load_policy(out / "runs" / "res-seed0" / "model.zip"), ResidualPolicy)
    assert res_run["hyperparams_file"] is None
    tuned_run = json.loads((out / "runs" / "tuned-seed0" / "run.json").read_text())
    assert tuned_run["hyperparams_file"] == str(TUNED.resolve())
    assert tuned_run["hyperparams"]["gamma"] == 0.98  # the file's, not agents/hyperparams/ppo.yml's
    dag_run = json.loads((out / "runs" / "dag-seed0" / "run.json").read_text())
    assert dag_run["frame_stack"] == 2
    # PPO from the DAgger student: started from it (same frame stack), its observation statistics kept
    dagppo = json.loads((out / "runs" / "dagppo-seed0" / "run.json").read_text())
    assert dagppo["frame_stack"] == 2 and dagppo["init_model"].endswith("dagger/model.zip")
    assert dagppo["env_kwargs"]["observe_mode"] is False
    assert len(data["learning_curves"]["dagppo"]["timesteps"]) >= 1
    assert "dagppo" in hidden["rows"]
    assert math.isfinite(data["training"]["dag"]["wall_s"]["median"])
    variants = {k: v["variant"] for k, v in data["training"].items()}
    assert variants == {"res": "default; residual on jump-lq", "bcr": "default, randomized; expert jump-lq",
                        "dag": "default; mode hidden; frame stack 2; expert jump-lq",
                        "tuned": "default; ppo-tuned-lin.yml",
                        "bcpr": "default, randomized; expert jump-lq",
                        "dagppo": "default; mode hidden; frame stack 2; expert jump-lq"}


def test_train_scores_on_eval_env_kwargs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """agents.train: training envs on env_kwargs, the periodic and final evaluations on eval_env_kwargs."""
    pytest.importorskip("stable_baselines3")
    import agents.callbacks as callbacks_mod
    import agents.train as train_mod
    from agents.train import TrainConfig, train

    seen: dict[str, Any] = {}
    real_episodes, real_cost = callbacks_mod.run_episodes, train_mod.evaluate_cost
    real_train_env = train_mod.make_train_env

    def episodes(policy: Any, seeds: Any, env_kwargs: dict[str, Any], *a: Any, **k: Any) -> Any:
        seen["periodic"] = dict(env_kwargs)
        return real_episodes(policy, seeds, env_kwargs, *a, **k)

    def train_env(n: int, seed: int, env_kwargs: dict[str, Any], *a: Any, **k: Any) -> Any:
        seen["train"] = dict(env_kwargs)
        return real_train_env(n, seed, env_kwargs, *a, **k)

    def cost(policy: Any, n: int, seed: int, env_kwargs: dict[str, Any], *a: Any, **k: Any) -> Any:
        seen["final"] = dict(env_kwargs)
        return real_cost(policy, n, seed, env_kwargs, *a, **k)

    monkeypatch.setattr(callbacks_mod, "run_episodes", episodes)
    monkeypatch.setattr(train_mod, "make_train_env", train_env)
    monkeypatch.setattr(train_mod, "evaluate_cost", cost)
    result = train(TrainConfig(timesteps=128, n_envs=2, params=TINY_PPO, out=tmp_path / "r", validation_freq=64,
                               validation_episodes=1, test_episodes=1, checkpoint_freq=10**9,
                               progress_bar=False, env_kwargs={"y_h": 10.0, "max_episode_steps": 50},
                               eval_env_kwargs={"max_episode_steps": 50}))
    assert seen == {"train": {"y_h": 10.0, "max_episode_steps": 50}, "periodic": {"max_episode_steps": 50},
                    "final": {"max_episode_steps": 50}}
    assert math.isfinite(result["eval_cost_mean"])
    record = json.loads((tmp_path / "r" / "run.json").read_text())
    assert record["eval_env_kwargs"] == {"max_episode_steps": 50}
    with pytest.raises(ValueError, match=r"max_episode_steps"):
        TrainConfig(eval_env_kwargs={"max_episode_steps": -1})
