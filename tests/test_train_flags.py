"""``mjs-ism train``'s options come from :class:`agents.train.TrainConfig`'s fields.

The flag set below is the public contract as it stood when the parser started being derived from
the dataclass: a field added to ``TrainConfig`` must either add its flag here (and in the README or
docs where it is shown) or say in its metadata why it is not a flag.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
from pathlib import Path

from agents.train import TrainConfig
from mjs_ism.commands import train as train_command

TRAIN_FLAGS = {
    "--algo", "--timesteps", "--seed", "--n-envs", "--env-kwargs", "--eval-env-kwargs", "--scenario",
    "--scenario-file", "--reward-transform", "--hyperparams", "--params", "--out", "--resume",
    "--bc-warmstart", "--expert", "--bc-episodes", "--bc-epochs", "--bc-value-warmup", "--residual",
    "--bc-log-std", "--eval-freq", "--eval-episodes", "--eval-seed", "--final-eval-episodes",
    "--checkpoint-freq", "--torch-threads", "--vec-env", "--frame-stack", "--init-model", "--freeze-obs-stats",
    "--no-progress-bar", "--verbose",
}
"""``mjs-ism train``'s own options (``--json``, ``--force`` and ``-q`` come from the CLI)."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mjs-ism train")
    train_command.add_arguments(parser)
    return parser


def _flags(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings if s not in ("-h", "--help")}


def test_train_flags_are_todays_set() -> None:
    assert _flags(_parser()) == TRAIN_FLAGS


def test_every_field_is_a_flag_or_says_why_not() -> None:
    from mjs_ism.config_flags import config_values, flag_of

    parser = _parser()
    flags = _flags(parser)
    defaults = config_values(TrainConfig, parser.parse_args([]))
    for f in dataclasses.fields(TrainConfig):
        if "not_a_flag" in f.metadata:
            assert f.metadata["not_a_flag"].strip(), f"{f.name}: the reason it is not a flag is empty"
            continue
        assert "help" in f.metadata, f"{f.name}: no help text and not marked as not a flag"
        spelling = flag_of(f)
        assert spelling in flags, f"{f.name}: no option of mjs-ism train sets it (expected {spelling})"
        assert f.name in defaults, f"{f.name}: the parsed arguments do not carry it back"


def test_a_new_field_adds_its_flag() -> None:
    """The derivation is generic: a subclass with one more field gets one more flag, typed."""
    from mjs_ism.config_flags import add_config_arguments, config_values

    @dataclasses.dataclass
    class Bigger(TrainConfig):
        extra_steps: int = dataclasses.field(default=7, metadata={"help": "some steps (default 7)"})

    parser = argparse.ArgumentParser()
    add_config_arguments(parser, Bigger, own={"scenario": train_command.add_scenario_flags})
    assert _flags(parser) == TRAIN_FLAGS | {"--extra-steps"}
    args = parser.parse_args(["--extra-steps", "3", "--no-progress-bar"])
    values = config_values(Bigger, args)
    assert values["extra_steps"] == 3 and values["progress_bar"] is False


def test_train_help_is_unchanged() -> None:
    """Every flag's spelling, default, metavar and help text, in today's order."""
    env = {**os.environ, "COLUMNS": "100", "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    out = subprocess.run([sys.executable, "-m", "mjs_ism", "train", "--help"], capture_output=True, text=True,
                         env=env, check=True).stdout
    assert out == (Path(__file__).parent / "data" / "train_help.txt").read_text()


def test_a_record_with_the_earlier_key_names_restores_and_names_the_flag(tmp_path: Path) -> None:
    """run.json files written while the fields were ``eval_freq``, ``eval_episodes``, ``eval_seed`` and
    ``final_eval_episodes`` (CHANGELOG.md) resume with those settings; a clash names the flag."""
    import pytest

    from agents.resume import restore_config

    record = {"config": {"eval_freq": 640, "eval_episodes": 3, "eval_seed": 2_000_100,
                         "final_eval_episodes": 4}}
    restored = restore_config(TrainConfig(resume=True), record, tmp_path)
    assert (restored.validation_freq, restored.validation_episodes, restored.validation_seed,
            restored.test_episodes) == (640, 3, 2_000_100, 4)
    with pytest.raises(ValueError, match=r"validation_freq 640, got validation_freq 100 \(--eval-freq\)"):
        restore_config(TrainConfig(resume=True, validation_freq=100), record, tmp_path)
