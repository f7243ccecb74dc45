"""``compare --no-normalization-check``: the CLI's override of the refusal to score an agent whose
VecNormalize statistics are missing (loaded on raw observations, with a warning that names it)."""

from __future__ import annotations

import json
import warnings
from importlib.util import find_spec
from pathlib import Path

import pytest

if find_spec("stable_baselines3") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3)", allow_module_level=True)

from agents.load import MissingNormalizationError, load_policy  # noqa: E402
from mjs_ism.cli import build_parser, main  # noqa: E402

TINY = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"}


@pytest.fixture(scope="module")
def stripped_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run trained with VecNormalize (its run.json says so) whose statistics file is gone."""
    from agents.train import train

    out = tmp_path_factory.mktemp("norm") / "run"
    train(timesteps=64, out=out, n_envs=1, params=TINY, validation_freq=0, test_episodes=0,
          progress_bar=False, checkpoint_freq=10_000)
    assert json.loads((out / "run.json").read_text())["hyperparams"]["normalize"]
    (out / "model_vecnormalize.pkl").unlink()
    return out


def test_the_library_override_loads_raw_with_a_warning(stripped_run: Path) -> None:
    with pytest.raises(MissingNormalizationError, match="--no-normalization-check"):
        load_policy(stripped_run)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        policy = load_policy(stripped_run, check_normalization=False)
    assert policy.obs_mean is None  # raw observations
    assert any("scored on raw observations as asked" in str(w.message) for w in caught)


def test_compare_refuses_it_and_the_flag_overrides(stripped_run: Path, tmp_path: Path,
                                                   capfd: pytest.CaptureFixture[str]) -> None:
    base = ["compare", "ism", f"agent={stripped_run}", "--seeds", "2", "--max-steps", "30", "--workers", "1",
            "--no-progress", "--no-plots", "--allow-training-seeds", "--json", "-"]
    assert main([*base, "--out", str(tmp_path / "refused")]) == 1
    refused = json.loads(capfd.readouterr().out)
    row = next(r for r in refused["results"] if r["policy"] == "agent")
    assert row["status"] == "error" and "trained with VecNormalize" in row["reason"]

    assert main([*base, "--out", str(tmp_path / "raw"), "--no-normalization-check"]) == 0
    cap = capfd.readouterr()
    scored = json.loads(cap.out)
    row = next(r for r in scored["results"] if r["policy"] == "agent")
    assert row["status"] == "ok" and row["cost_mean"] > 0
    assert "scored on raw observations" in cap.err
    assert any("--no-normalization-check" in n for n in scored["meta"]["notes"])


def test_the_flag_is_in_the_help() -> None:
    import argparse

    parser = build_parser(only="compare")
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices["compare"]
    assert "--no-normalization-check" in sub.format_help() and "VecNormalize" in sub.format_help()
