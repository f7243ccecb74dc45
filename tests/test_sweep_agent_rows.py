"""A sweep's agent rows take their training keys from ``agents.train.TrainConfig``: one field list for
the dataclass, ``mjs-ism train``'s options and the sweep (``benchmarks.sweep.agent_rows``)."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
import yaml

from agents.train import TrainConfig
from benchmarks.sweep import QUICK_CONFIG
from benchmarks.sweep.agent_rows import SWEEP_KEYS, TRAIN_SECTION_DEFAULTS, train_keys
from benchmarks.sweep.config import parse_config
from benchmarks.sweep.grid import expand
from mjs_ism.config_flags import flag_of

FIELDS = {f.name: f for f in dataclasses.fields(TrainConfig)}


def _config(agent: dict[str, Any], **train: Any) -> dict[str, Any]:
    cfg = yaml.safe_load(QUICK_CONFIG.read_text())
    cfg["train"]["agents"] = [agent]
    cfg["train"]["seeds"] = [0]
    cfg["train"].update(train)
    return cfg


def test_training_keys_are_trainconfig_fields_spelled_as_their_options() -> None:
    keys = train_keys()
    assert [k.name for k in keys] == [n for n, f in FIELDS.items() if "sweep" in f.metadata]
    for k in keys:
        # the row's key is the option without its dashes: --eval-freq is eval_freq, the field validation_freq
        assert f"--{k.key.replace('_', '-')}" == flag_of(FIELDS[k.name])
        assert k.default == FIELDS[k.name].default and k.low == FIELDS[k.name].metadata.get("low")
    assert {k.key: k.name for k in keys}["eval_freq"] == "validation_freq"
    assert {k.key for k in keys} & set(SWEEP_KEYS) == set()
    assert {k.key for k in keys if k.role == "train"} == {"expert", "bc_episodes", "bc_epochs", "eval_freq"}


def test_a_row_refuses_a_trainconfig_field_without_a_sweep_role() -> None:
    assert "vec_env" in FIELDS and "sweep" not in FIELDS["vec_env"].metadata
    with pytest.raises(ValueError, match=r"train\.agents\[0\]: unknown key.*vec_env"):
        parse_config(_config({"algo": "ppo", "timesteps": 64, "vec_env": "dummy"}))


@pytest.mark.parametrize("key, low", [(k.key, k.low) for k in train_keys()
                                      if k.low is not None and k.key != "timesteps"])
def test_a_training_keys_bound_is_its_fields(key: str, low: int) -> None:
    """Below its bound a key is refused by the sweep, as TrainConfig refuses its field (``timesteps``
    alone has the sweep's bound, 0: imitation only)."""
    name = next(k.name for k in train_keys() if k.key == key)
    with pytest.raises(ValueError, match=rf"expected an int >= {low}"):
        TrainConfig(**{name: low - 1})
    row = {"algo": "ppo", "start": "bc", "timesteps": 64, key: low - 1}
    with pytest.raises(ValueError, match=rf"train\.agents\[0\]\.{key}: expected an int >= {low}, got {low - 1}"):
        parse_config(_config(row))


def test_timesteps_may_be_zero_in_a_row() -> None:
    assert parse_config(_config({"algo": "ppo", "start": "bc", "timesteps": 0})).agents[0].timesteps == 0
    with pytest.raises(ValueError, match=r"train\.agents\[0\]\.timesteps: expected an int >= 0, got -1"):
        parse_config(_config({"algo": "ppo", "start": "bc", "timesteps": -1}))


def test_row_defaults_come_from_the_train_section_then_trainconfig() -> None:
    row = {"label": "b", "algo": "ppo", "start": "bc", "timesteps": 0}
    (a,) = parse_config(_config(row, expert="jump-lq", bc_epochs=7)).agents
    assert a.train["expert"] == "jump-lq" and a.train["bc_epochs"] == 7  # the section's
    assert a.train["frame_stack"] == FIELDS["frame_stack"].default == 1  # TrainConfig's
    assert a.train["residual"] is None and a.train["params"] == {} and a.given == frozenset(row)
    raw = _config(row)
    raw["train"].pop("eval_freq", None)
    (b,) = parse_config(raw).agents
    assert b.train["eval_freq"] == TRAIN_SECTION_DEFAULTS["eval_freq"] != FIELDS["validation_freq"].default
    (c,) = parse_config(_config({**row, "bc_epochs": 3}, bc_epochs=7)).agents
    assert c.train["bc_epochs"] == 3  # the row's own value wins
    # null (docs/sweep.md's template) is the section's value, for every key the section sets
    nulls = {"expert": None, "bc_episodes": None, "bc_epochs": None, "eval_freq": None}
    (d,) = parse_config(_config({**row, **nulls}, expert="jump-lq", bc_epochs=7)).agents
    assert d.train == a.train and d.given == a.given


def test_the_training_spec_carries_every_key_the_grid_uses() -> None:
    row = {"label": "r", "algo": "ppo", "start": "scratch", "timesteps": 640, "residual": "jump-lq",
           "bc_value_warmup": 64}
    (spec,) = [t.spec for t in expand(parse_config(_config(row))) if t.kind == "train"]
    always = {k.key for k in train_keys() if k.role in ("spec", "train")}
    assert always <= set(spec) and {"residual", "bc_value_warmup"} <= set(spec)
    # the others of role extra are left out at their defaults (the specs of older configs unchanged)
    assert not {"frame_stack", "bc_log_std", "freeze_obs_stats", "hyperparams", "dagger_iterations"} & set(spec)
    assert spec["residual"] == "jump-lq" and spec["bc_value_warmup"] == 64 and spec["timesteps"] == 640
