"""Tests of ``benchmarks.ship`` (and ``agents.ship``): the one-command build of the shipped agents, their selection and cards,
and the floors of the shipped PPO agent (issue 13, "agents that generalize").

The build runs here on a tiny recipe (2 expert episodes, a few hundred PPO steps, 2 seeds per
scenario): it checks the machinery. The shipped models themselves are checked against their cards and
against the floors on a couple of test seeds, with the costs recomputed through the scenario path
(``benchmarks.scenarios``) that ``mjs-ism compare`` uses, independent of the card's own code path.
"""

from __future__ import annotations

import argparse
import json
import shlex
from importlib.util import find_spec

import numpy as np
import pytest

if find_spec("stable_baselines3") is None or find_spec("torch") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3, torch)", allow_module_level=True)

from agents.hyperparameters import parse_env_kwargs  # noqa: E402
from agents.load import PRETRAINED_DIR, load_policy, pretrained_names  # noqa: E402
from agents.ship import task_env_kwargs  # noqa: E402
from baselines.registry import make_baseline  # noqa: E402
from benchmarks.scenarios import episode_cost, get_scenario  # noqa: E402
from benchmarks.ship import RANDOMIZED_ENV_KWARGS, ShipRecipe, build, select_model  # noqa: E402
from mjs_env.protocol import TEST_SEED0, VALIDATION_SEED0  # noqa: E402
from mjs_ism.commands.benchmarks_ship import main  # noqa: E402

TINY_PPO = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "policy_kwargs": "dict(net_arch=[8])",
            "learning_rate": 3e-5}
# Floors of issue 13 for the shipped PPO agent: mean cost / jump-lq's mean cost on the same seeds.
FLOORS = {"default": 2.0, "y_h-10": 3.0, "y_h-50": 3.0}


def _jump_lq_cost(scenario_name: str, seed: int) -> float:
    scenario = get_scenario(scenario_name)
    return episode_cost(make_baseline("jump-lq", scenario.policy_config()), scenario, seed)


@pytest.fixture(scope="module")
def tiny_build(tmp_path_factory):
    root = tmp_path_factory.mktemp("ship")
    recipe = ShipRecipe(runs=root / "runs", bc_episodes=2, bc_epochs=2, timesteps=512, bc_value_warmup=128,
                        bc_log_std=-2.5, ppo_params=dict(TINY_PPO), n_envs=2, checkpoint_freq=256,
                        eval_freq=256, eval_episodes=1, select_episodes=2, test_episodes=2)
    cards = build(recipe, dest=root / "pretrained")
    return root, recipe, cards


@pytest.mark.slow  # builds and ships two agents (BC, PPO, validation): tens of seconds
def test_build_ships_both_agents_trained_on_randomized_episodes(tiny_build):
    root, recipe, cards = tiny_build
    dest = root / "pretrained"
    for name in ("bc-pretrained", "ppo-pretrained"):
        for suffix in (".zip", "_vecnormalize.pkl", ".json"):
            assert (dest / f"{name}{suffix}").is_file(), (name, suffix)
        card = json.loads((dest / f"{name}.json").read_text())
        assert card == json.loads(json.dumps(cards[name]))  # the file is the returned card
        assert card["randomized"] is True and card["task_env_kwargs"] == {}
        assert card["env_kwargs"]["y_h_range"] == [5.0, 60.0] and card["env_kwargs"]["random_mode0"] is True
        assert set(card["scenarios"]) == {"default", "y_h-10", "y_h-50"}
        assert card["eval"]["costs"] == card["scenarios"]["default"]["costs"]  # the task is the default
        assert card["compare_command"].startswith(f"mjs-ism compare agents/pretrained/{name}.zip jump-lq")
    assert cards["bc-pretrained"]["algo"] == "bc" and cards["ppo-pretrained"]["algo"] == "ppo"
    assert cards["ppo-pretrained"]["bc"]["log_std"] == -2.5 and cards["ppo-pretrained"]["timesteps"] == 512


@pytest.mark.slow  # builds and ships two agents (BC, PPO, validation): tens of seconds
def test_build_ships_the_model_the_validation_selection_chose(tiny_build):
    root, _, cards = tiny_build
    sel = cards["ppo-pretrained"]["selection"]
    assert sel["seeds"] == [VALIDATION_SEED0, VALIDATION_SEED0 + 1]
    scores = [c["score"] for c in sel["candidates"]]
    assert len(scores) >= 3  # the checkpoints at 256 and 512 steps and the best model
    assert sel["chosen"] == sel["candidates"][int(np.argmin(scores))]["model"]
    for c in sel["candidates"]:
        assert c["score"] == max(c["ratios"].values())
    # Byte for byte, the shipped zip is the chosen one.
    from pathlib import Path

    assert (root / "pretrained" / "ppo-pretrained.zip").read_bytes() == Path(sel["chosen"]).read_bytes()
    # A candidate's ratio, recomputed on its own through the scenario path.
    c = sel["candidates"][0]
    policy = load_policy(c["model"])
    ratio = (np.mean([episode_cost(policy, get_scenario("y_h-50"), VALIDATION_SEED0 + k) for k in range(2)])
             / np.mean([_jump_lq_cost("y_h-50", VALIDATION_SEED0 + k) for k in range(2)]))
    assert c["ratios"]["y_h-50"] == pytest.approx(ratio, rel=1e-6)
    assert select_model(root / "runs" / "ppo", episodes=2)["chosen"] == sel["chosen"]  # deterministic


@pytest.mark.slow  # builds and ships two agents (BC, PPO, validation): tens of seconds
def test_build_card_scores_are_those_of_the_scenario_path(tiny_build):
    root, _, cards = tiny_build
    for name, card in cards.items():
        policy = load_policy(root / "pretrained" / f"{name}.zip")
        for s in ("default", "y_h-10", "y_h-50"):
            entry = card["scenarios"][s]
            assert entry["costs"][1] == pytest.approx(episode_cost(policy, get_scenario(s), TEST_SEED0 + 1),
                                                      rel=1e-6)
            assert entry["reference"]["costs"][0] == pytest.approx(_jump_lq_cost(s, TEST_SEED0), rel=1e-9)


@pytest.mark.slow  # builds and ships two agents (BC, PPO, validation): tens of seconds
def test_build_records_equivalent_standalone_commands(tiny_build):
    from mjs_ism.commands.train import add_arguments

    _, recipe, cards = tiny_build
    ppo = shlex.split(cards["ppo-pretrained"]["command"])
    assert ppo[:2] == ["mjs-ism", "train"]
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(ppo[2:])
    assert parse_env_kwargs(args.env_kwargs) == RANDOMIZED_ENV_KWARGS
    assert parse_env_kwargs(args.params) == TINY_PPO
    assert (args.bc_warmstart, args.expert, args.timesteps, args.bc_episodes, args.bc_value_warmup,
            args.n_envs, float(args.bc_log_std)) == (True, "jump-lq", 512, 2, 128, 2, -2.5)
    bc = shlex.split(cards["bc-pretrained"]["command"])
    assert bc[:3] == ["python", "-m", "agents.bc"]
    i = bc.index("--env-kwargs")
    assert parse_env_kwargs(bc[i + 1:]) == recipe.env_kwargs
    assert cards["ppo-pretrained"]["recipe"]["bc_episodes"] == 2


@pytest.mark.slow  # builds and ships two agents (BC, PPO, validation): tens of seconds
def test_build_refuses_to_replace_shipped_models_without_force(tiny_build):
    root, recipe, _ = tiny_build
    before = (root / "pretrained" / "ppo-pretrained.zip").read_bytes()
    with pytest.raises(FileExistsError, match="--force"):
        build(recipe, dest=root / "pretrained")
    assert (root / "pretrained" / "ppo-pretrained.zip").read_bytes() == before


def test_ship_cli_needs_a_run_or_build(capsys):
    with pytest.raises(SystemExit):
        main([])
    assert "expected RUN_DIR NAME, or --build" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["runs/x", "name", "--build"])
    assert "--build takes no RUN_DIR NAME" in capsys.readouterr().err


# ------------------------------------------------------------------------------ the shipped models
def _shipped_card(name: str) -> dict:
    if name not in pretrained_names():
        pytest.skip(f"{name} is not shipped")
    return json.loads((PRETRAINED_DIR / f"{name}.json").read_text())


@pytest.mark.parametrize("name", ["ppo-pretrained", "bc-pretrained"])
def test_shipped_agents_were_trained_on_randomized_episodes_covering_the_test_scenarios(name):
    card = _shipped_card(name)
    assert card["randomized"] is True
    low, high = card["env_kwargs"]["y_h_range"]
    assert low <= 10.0 and 50.0 <= high  # y_h-10 and y_h-50 lie inside the training range
    assert "--env-kwargs" in card["command"] and "y_h_range" in card["command"]
    assert card["built_by"].startswith("python -m benchmarks.ship --build")
    assert task_env_kwargs(card["env_kwargs"]) == card["task_env_kwargs"] == {}


@pytest.mark.slow  # scores the shipped PPO on its card's episodes
def test_shipped_ppo_meets_the_floors_on_its_card_and_on_two_test_seeds_now():
    card = _shipped_card("ppo-pretrained")
    assert card["algo"] == "ppo" and card["timesteps"] > card["recipe"]["bc_value_warmup"]  # PPO-trained
    for s, floor in FLOORS.items():  # the card's 20 test seeds
        assert card["scenarios"][s]["reference"]["name"] == "jump-lq"
        assert card["scenarios"][s]["reference"]["ratio_of_means"] <= floor, s
        assert len(card["scenarios"][s]["costs"]) == 20
    policy = load_policy("ppo-pretrained")
    seeds = [TEST_SEED0, TEST_SEED0 + 1]
    for s, floor in FLOORS.items():  # recomputed now through the scenario path
        agent = np.mean([episode_cost(policy, get_scenario(s), k) for k in seeds])
        expert = np.mean([_jump_lq_cost(s, k) for k in seeds])
        assert agent <= floor * expert, (s, agent, expert)


@pytest.mark.slow  # builds and ships two agents (BC, PPO, validation): tens of seconds
def test_agents_ship_scores_the_task_without_its_randomization(tiny_build, tmp_path):
    from agents.ship import ship

    root, _, cards = tiny_build
    card = ship(root / "runs" / "bc", "clone", episodes=2, dest=tmp_path)
    assert card["randomized"] is True and card["task_env_kwargs"] == {} and "scenarios" not in card
    # The task of the randomized run is the paper's: the same costs as the build's default scenario.
    assert card["eval"]["costs"] == pytest.approx(cards["bc-pretrained"]["scenarios"]["default"]["costs"],
                                                  rel=1e-12)
    assert card["eval"]["reference"]["name"] == "jump-lq"
    with pytest.raises(FileExistsError, match="--force"):
        ship(root / "runs" / "bc", "clone", episodes=2, dest=tmp_path)
