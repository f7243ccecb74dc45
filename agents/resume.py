"""What a resumed run keeps: the run's :class:`agents.train.TrainConfig`, recorded and restored.

A new run records every field of its config in ``run.json`` under ``"config"`` (``n_envs`` as resolved
from the hyperparameter file, ``bc_log_std`` NaN as ``"keep"``, an expert object as None), and each
invocation (the first one and every resume) under ``"invocations"``.

On ``resume`` the recorded fields are restored, with one rule for each of them: a field left at its
default takes the recorded value; a field given with the recorded value is accepted; a field given
with another value is refused (ValueError naming the field, its flag and the recorded value), since a
resumed run that silently trained on other settings than it records would misreport itself. Only the
fields in :data:`FREE` may change on resume (``timesteps`` is the new total). ``init_model`` is
recorded but not restored: a resume starts from the run's own checkpoint (``freeze_obs_stats`` is
restored, and keeps the statistics the run started from fixed).

Records written before ``"config"`` existed are restored from their top-level keys (``seed``,
``n_envs``, ``env_kwargs``, ``params``, ``hyperparams_file``, ...).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
from pathlib import Path
from typing import Any

from mjs_env.jsonio import to_jsonable

__all__ = ["FREE", "config_record", "invocation", "restore_config"]

FREE = ("timesteps", "out", "force", "resume", "command", "callbacks", "progress_bar", "verbose")
"""fields a resume may set to anything (the rest are restored from the record)"""
_NOT_RESTORED = ("init_model",)
# Top-level keys of records written before "config" (field -> key).
_LEGACY = {"algo": "algo", "seed": "seed", "n_envs": "n_envs", "env_kwargs": "env_kwargs",
           "eval_env_kwargs": "eval_env_kwargs", "hyperparams": "hyperparams_file", "params": "params",
           "validation_seed": "eval_seed", "bc_warmstart": "bc_warmstart", "vec_env": "vec_env",
           "frame_stack": "frame_stack", "residual": "residual"}


def _encode(name: str, value: Any) -> Any:
    """``value`` of field ``name`` as JSON holds it (the form compared and recorded)."""
    if name == "bc_log_std" and isinstance(value, float) and math.isnan(value):
        return "keep"
    if name == "expert" and not isinstance(value, str):
        return None  # an object: documented by the record's command, not restorable
    if isinstance(value, Path):
        value = str(value)
    return json.loads(json.dumps(to_jsonable(value), default=str))


def _decode(name: str, value: Any) -> Any:
    return float("nan") if name == "bc_log_std" and value == "keep" else value


def config_record(config: Any, n_envs: int) -> dict[str, Any]:
    """Every field of ``config`` (a TrainConfig) but ``callbacks`` and the derived ones (``start``),
    JSON-ready; ``n_envs`` resolved."""
    fields = {f.name: _encode(f.name, getattr(config, f.name)) for f in dataclasses.fields(config)
              if f.name != "callbacks" and f.init}
    fields["n_envs"] = int(n_envs)
    return fields


def invocation(config: Any, commit: str | None) -> dict[str, Any]:
    """One entry of the record's ``invocations``: the command line, the commit, when, the total asked."""
    return {"command": config.command, "commit": commit, "resume": bool(config.resume),
            "timesteps": config.timesteps,
            "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


# Keys of a record's "config" spelled as the fields were named in mjs-ism 0.1.0 before 2026-12-21
# (CHANGELOG.md): the record's key -> the field.
_RECORD_KEYS = {"eval_freq": "validation_freq", "eval_episodes": "validation_episodes",
                "eval_seed": "validation_seed", "final_eval_episodes": "test_episodes"}


def _recorded(record: dict[str, Any]) -> dict[str, Any]:
    if isinstance(record.get("config"), dict):
        return {_RECORD_KEYS.get(key, key): value for key, value in record["config"].items()}
    return {name: record[key] for name, key in _LEGACY.items() if key in record}


def restore_config(config: Any, record: dict[str, Any], out: Path) -> Any:
    """``config`` (a TrainConfig with ``resume``) with the fields of the run's ``record`` restored.

    Raises
    ------
    ValueError
        A field outside :data:`FREE` is given with a value other than its default and the recorded one.
    """
    defaults = type(config)()
    recorded = _recorded(record)
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        name = f.name
        if name in FREE or name in _NOT_RESTORED or name not in recorded or not f.init:
            continue
        rec = recorded[name]
        if name == "expert" and rec is None:
            continue
        given = _encode(name, getattr(config, name))
        if given == rec:
            continue
        if given == _encode(name, getattr(defaults, name)):
            changes[name] = _decode(name, rec)
            continue
        flag = f.metadata.get("flag", f"--{name.replace('_', '-')}")
        raise ValueError(f"resume: {out} is a run with {name} {_decode(name, rec)!r}, got {name} "
                         f"{getattr(config, name)!r} ({flag}); a resumed run keeps the "
                         f"settings in its record: leave {name} out, or start a new run")
    return dataclasses.replace(config, **changes) if changes else config
