"""How a training run starts (:mod:`agents.start`): the command line's flags and the sweep's ``start``
map to one typed value, the combinations no run can carry out are refused with the messages of
``TrainConfig``, and the values round trip through JSON and the sweep's task specs."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import pytest

import agents.train
from agents.start import (
    Clone,
    Dagger,
    FromModel,
    Residual,
    Resume,
    Scratch,
    start_from_dict,
    start_to_dict,
    train_fields,
)
from agents.train import TrainConfig
from benchmarks.sweep.starts import spec_start, start_spec
from mjs_ism.commands import train as train_command


def _config(argv: list[str], monkeypatch: pytest.MonkeyPatch) -> TrainConfig:
    """The TrainConfig ``mjs-ism train ARGV`` would run (``train`` itself replaced)."""
    parser = argparse.ArgumentParser()
    train_command.add_arguments(parser)
    args = parser.parse_args(argv)
    seen: list[TrainConfig] = []
    monkeypatch.setattr(agents.train, "train", lambda config: seen.append(config) or {})
    train_command.run(args)
    return seen[0]


@pytest.mark.parametrize(("argv", "start"), [
    ([], Scratch()),
    (["--bc-warmstart"], Clone()),
    (["--bc-warmstart", "--expert", "jump-lq", "--bc-episodes", "4", "--bc-epochs", "2",
      "--bc-value-warmup", "64", "--bc-log-std", "-1.5"], Clone("jump-lq", 4, 2, 64, -1.5)),
    (["--residual", "jump-lq", "--bc-value-warmup", "32"], Residual("jump-lq", 32)),
    (["--init-model", "runs/x"], FromModel("runs/x")),
    (["--init-model", "runs/x", "--freeze-obs-stats", "--bc-log-std", "-2"], FromModel("runs/x", True, 0, -2.0)),
    (["--resume", "--out", "runs/r"], Resume("runs/r")),
    (["--resume", "--out", "runs/r", "--freeze-obs-stats"], Resume("runs/r")),  # restored from the record
    (["--algo", "sac"], Scratch()),
])
def test_each_flag_combination_maps_to_its_start(argv: list[str], start: Any,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    config = _config(argv, monkeypatch)
    assert config.start == start
    # and back: the start's keywords give a config with the same start
    again = TrainConfig(algo=config.algo, **train_fields(start))
    assert again.start == start


def test_log_std_keep_is_nan_in_the_start(monkeypatch: pytest.MonkeyPatch) -> None:
    start = _config(["--bc-warmstart", "--bc-log-std", "keep"], monkeypatch).start
    assert isinstance(start, Clone) and start.log_std is not None and math.isnan(start.log_std)
    assert start_to_dict(start)["log_std"] == "keep"
    back = start_from_dict(json.loads(json.dumps(start_to_dict(start))))
    assert isinstance(back, Clone) and back.log_std is not None and math.isnan(back.log_std)


@pytest.mark.parametrize(("argv", "error", "message"), [
    (["--algo", "sac", "--bc-warmstart"], ValueError, "bc_warmstart: only implemented for ppo, got algo 'sac'"),
    (["--algo", "td3", "--residual", "jump-lq"], ValueError, "residual: only implemented for ppo"),
    (["--residual", "jump-lq", "--bc-warmstart"], ValueError,
     "residual: a residual agent starts from its expert itself; expected bc_warmstart False, got True"),
    (["--residual", "jump-lq", "--vec-env", "batched"], ValueError, "residual: needs one gym env per copy"),
    (["--residual", "jump-lq", "--frame-stack", "2"], ValueError, "residual: not with frame stacking"),
    (["--residual", "nope"], ValueError, "residual: expected one of"),
    (["--init-model", "m", "--bc-warmstart"], ValueError,
     "init_model: starts from a saved model; expected bc_warmstart False with it, got True"),
    (["--init-model", "m", "--resume"], ValueError,
     "init_model: starts from a saved model; expected resume False with it, got True"),
    (["--init-model", "m", "--residual", "jump-lq"], ValueError,
     "init_model: starts from a saved model; expected residual None with it, got 'jump-lq'"),
    (["--init-model", "m", "--algo", "sac"], ValueError, "init_model: only implemented for ppo, got algo 'sac'"),
    (["--freeze-obs-stats"], ValueError,
     "freeze_obs_stats: keeps init_model's statistics; expected init_model set with it, got None"),
])
def test_invalid_combinations_are_refused_as_before(argv: list[str], error: type, message: str,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(error) as info:
        _config(argv, monkeypatch)
    assert message in str(info.value)


def test_init_model_must_be_a_path() -> None:
    with pytest.raises(TypeError, match="init_model: expected a path, a shipped name or None, got 3"):
        TrainConfig(init_model=3)  # type: ignore[arg-type]


STARTS = [Scratch(), Clone(), Clone("jump-lq", 3, 4, 10, -1.0), Residual("jump-lq"), Residual("ism", 5),
          FromModel("a/b.zip", True, 7, 0.5), Resume(), Resume("runs/x"), Dagger(),
          Dagger("jump-lqg", 2, 3, 4, True, 9, -0.5)]


@pytest.mark.parametrize("start", STARTS)
def test_starts_round_trip_through_json(start: Any) -> None:
    assert start_from_dict(json.loads(json.dumps(start_to_dict(start)))) == start


@pytest.mark.parametrize("start", [s for s in STARTS if not isinstance(s, (FromModel, Resume))])
def test_sweep_starts_round_trip_through_the_task_spec(start: Any) -> None:
    spec = start_spec(start)
    assert spec["start"] in ("scratch", "bc", "dagger")
    assert spec_start(json.loads(json.dumps(spec))) == start


def test_the_grids_specs_read_as_their_starts(tmp_path: Path) -> None:
    """The specs the grid writes for each kind of agent give the start the agent asked for, and that
    start gives back the spec's entries."""
    from benchmarks.sweep.config import parse_config
    from benchmarks.sweep.grid import expand

    raw = {"name": "t", "output": str(tmp_path / "o"),
           "train": {"scenario": "default", "seeds": [0], "expert": "jump-lq", "agents": [
               {"label": "s", "algo": "ppo", "start": "scratch", "timesteps": 64},
               {"label": "b", "algo": "ppo", "start": "bc", "timesteps": 64, "bc_value_warmup": 16},
               {"label": "r", "algo": "ppo", "start": "scratch", "timesteps": 64, "residual": "jump-lq"},
               {"label": "d", "algo": "ppo", "start": "dagger", "timesteps": 0, "observe_mode": False,
                "dagger_iterations": 2}]},
           "evaluate": {"baselines": ["zero"], "seeds": {"first": 1_000_000, "count": 1}}}
    specs = {t.spec["label"]: t.spec for t in expand(parse_config(raw, tmp_path)) if t.kind == "train"}
    want = {"s": Scratch(), "b": Clone("jump-lq", 16, 30, 16), "r": Residual("jump-lq"),
            "d": Dagger("jump-lq", 16, 30, 2)}
    for label, start in want.items():
        got = spec_start(specs[label])
        assert type(got) is type(start) and got.__dict__.keys() == start.__dict__.keys(), label
        assert all(specs[label][k] == v for k, v in start_spec(got).items()), label
    assert spec_start(specs["r"]) == Residual("jump-lq") and spec_start(specs["b"]).value_warmup == 16
    assert spec_start(specs["d"]).iterations == 2


def test_a_bad_kind_is_named() -> None:
    with pytest.raises(ValueError, match=r"start: kind: expected one of .*got 'teleport'"):
        start_from_dict({"kind": "teleport"})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['speed'\]"):
        start_from_dict({"kind": "scratch", "speed": 1})
    with pytest.raises(ValueError, match="start: expected one of"):
        spec_start({"start": "teleport"})
    with pytest.raises(TypeError, match="not a TrainConfig start"):
        train_fields(Dagger())
