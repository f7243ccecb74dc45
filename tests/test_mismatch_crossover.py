"""Tests of the mismatch crossover (benchmarks.mismatch_crossover) and of a residual expert that keeps the
nominal model while the env runs a perturbed plant (agents.residual ``expert_plant``).

Budgets are tiny (a few hundred env steps, 2 test seeds): the machinery, not the learning. The study's
numbers come from ``python -m benchmarks.mismatch_crossover`` (docs/mismatch.md).
"""

from __future__ import annotations

import json
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import pytest

if find_spec("stable_baselines3") is None or find_spec("torch") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3, torch)", allow_module_level=True)

import mjs_env  # noqa: E402,F401
from agents.residual import ResidualEnvFactory, expert_config  # noqa: E402
from agents.train import TrainConfig  # noqa: E402
from baselines.registry import make_baseline  # noqa: E402
from benchmarks import mismatch_crossover as study  # noqa: E402
from benchmarks.bench.suite import get_suite  # noqa: E402
from mjs_env.protocol import VALIDATION_SEED0  # noqa: E402

TINY = study.ResidualRecipe(timesteps=256, n_envs=2, value_warmup=0, eval_freq=0, checkpoint_freq=128,
                            params={"n_steps": 64, "batch_size": 64, "n_epochs": 1,
                                    "policy_kwargs": "dict(net_arch=[8], log_std_init=-3.0)"})


def test_levels_are_the_suite_tasks_where_it_has_them() -> None:
    suite = get_suite()
    for f in (0.1, 0.2):
        assert study.level_scenario(f) == suite.task(f"mismatch-{f:g}").scenario
    other = study.level_scenario(0.3)
    assert (other.perturbation, other.perturbation_seed) == (0.3, suite.task("mismatch-0.2").scenario
                                                             .perturbation_seed)
    for bad in (0.0, 1.0, float("nan")):
        with pytest.raises(ValueError, match="level"):
            study.level_scenario(bad)


def test_residual_expert_keeps_the_nominal_model_on_a_perturbed_env() -> None:
    sc = study.level_scenario(0.2)
    env = ResidualEnvFactory("jump-lq", sc.env_keywords(), sc.nominal())()
    obs, _ = env.reset(seed=VALIDATION_SEED0)
    nominal = make_baseline("jump-lq", sc.policy_config())
    true = make_baseline("jump-lq", expert_config(sc.env_keywords()))
    assert np.allclose(env.unwrapped.config.plant.A, sc.env_plant().A)  # the env runs the perturbed plant
    for _ in range(20):
        want = nominal.predict(obs)[0]
        obs, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
        assert np.allclose(info["expert_action"], want, atol=1e-6)
    assert not np.allclose(nominal.K, true.K)  # so the test above tells the two designs apart
    with pytest.raises(ValueError, match="residual_plant"):
        TrainConfig(residual_plant=sc.nominal())
    with pytest.raises(TypeError, match="residual_plant"):
        TrainConfig(residual="jump-lq", residual_plant="paper plant")


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_tiny_crossover_trains_reuses_and_reports(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    result = study.run_crossover((0.2,), TINY, runs, test_episodes=2, validation_episodes=1)
    (level,) = result["levels"]
    by = {row["policy"]: row for row in level["rows"]}
    assert set(by) == {"jump-lqg", "jump-lq", "ism-lq", "jump-lq-true", "jump-lqg-true",
                       "residual-jump-lq (final)", "residual-jump-lq (val-chosen)"}
    assert by["jump-lqg"]["ratio"] == pytest.approx(1.0) and by["jump-lqg"]["ratio_ci"] == [1.0, 1.0]
    for row in by.values():  # each ratio is the mean cost over the yardstick's on the same seeds
        assert row["ratio"] == pytest.approx(row["cost_mean"] / level["yardstick_cost"])
        assert row["ratio_ci"][0] <= row["ratio"] <= row["ratio_ci"][1]
    sc = study.level_scenario(0.2)
    yard = np.mean(list(study.seed_costs(make_baseline("jump-lqg", sc.policy_config()), sc,
                                     [1_000_000, 1_000_001]).values()))
    assert level["yardstick_cost"] == pytest.approx(yard, rel=1e-12)
    agent = level["agent"]
    assert agent["trained"] and agent["chosen"] in agent["validation_cost"]
    assert "model.zip" in agent["validation_cost"] and len(agent["validation_cost"]) >= 2
    final = by["residual-jump-lq (final)"]  # the residual over its own expert, on the same seeds
    assert final["ratio_to_expert"] == pytest.approx(final["cost_mean"] / by["jump-lq"]["cost_mean"])
    assert json.loads((Path(agent["run"]) / "run.json").read_text())["status"] == "done"

    again = study.run_crossover((0.2,), TINY, runs, test_episodes=2, validation_episodes=1)
    assert not again["levels"][0]["agent"]["trained"]  # a finished run is reused, not retrained
    assert again["levels"][0]["rows"][-1]["costs"] == level["rows"][-1]["costs"]
    record_path = Path(agent["run"]) / "run.json"  # an unfinished run in the folder is refused, untouched
    record = json.loads(record_path.read_text())
    record_path.write_text(json.dumps({**record, "status": "running"}))
    with pytest.raises(FileExistsError, match="force"):
        study.run_crossover((0.2,), TINY, runs, test_episodes=2, validation_episodes=1)
    assert json.loads(record_path.read_text())["status"] == "running"

    table = study.format_table(result["levels"])
    assert table.splitlines()[2].startswith("| 0.2 | ") and "`residual-jump-lq (final)` / jump-lqg" in table
    png = study.plot_crossover(result, tmp_path / "fig.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_command_writes_table_json_and_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mjs_ism.commands.mismatch_crossover import main

    out, fig = tmp_path / "r.json", tmp_path / "f.png"
    assert main(["--levels", "0.05", "--no-agents", "--test-episodes", "2", "--json", str(out),
                 "--figure", str(fig)]) == 0
    data = json.loads(out.read_text())
    assert [lv["level"] for lv in data["levels"]] == [0.05] and data["levels"][0]["agent"] is None
    assert fig.is_file() and "| 0.05 |" in capsys.readouterr().out
    assert main(["--levels", "1.5", "--no-agents"]) == 2


def test_train_cli_designs_a_residual_expert_on_a_perturbed_scenario_s_nominal_plant(monkeypatch) -> None:
    from benchmarks.scenarios import get_scenario
    from mjs_ism.commands import train as command

    seen = []
    monkeypatch.setattr(command.library, "train", lambda config: seen.append(config) or {})
    for residual in (["--residual", "jump-lq"], []):
        command.run(command_args(command, ["--scenario", "perturbed-plant", *residual]))
    sc = get_scenario("perturbed-plant")
    assert seen[0].residual_plant is sc.nominal() and seen[1].residual_plant is None
    assert np.allclose(seen[0].env_kwargs["plant"].A, sc.env_plant().A)  # the env keeps the perturbed plant


def command_args(command, argv):
    import argparse

    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(argv)
    args.argv = ["mjs-ism", "train", *argv]
    return args
