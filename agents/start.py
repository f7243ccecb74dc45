"""How a training run starts, as one tagged value: :data:`Start`.

``Scratch()`` (random initialization), ``Clone(expert, ...)`` (behaviour cloning of an expert into
PPO's actor first, ``bc_warmstart``), ``Residual(expert)`` (PPO learns a residual on the expert's
action, its mean started at 0), ``FromModel(path, ...)`` (a saved PPO-format model's weights and
statistics, ``init_model``) and ``Resume(path)`` (the run in ``path`` from its latest checkpoint; how
it first started is in its record). ``Dagger(...)`` is the sweep's start: a DAgger student of the
expert, then PPO from it (a ``FromModel`` of the student).

:class:`agents.train.TrainConfig` keeps its keywords (``bc_warmstart``, ``residual``, ``init_model``,
``freeze_obs_stats``, ``resume``, ``expert``, ``bc_*``: the command line's flags and ``run.json``'s keys)
and derives its :attr:`~agents.train.TrainConfig.start` from them with :func:`start_of`, the one place
that refuses the combinations no run can carry out; :func:`train_fields` is the way back, and
:func:`start_to_dict` / :func:`start_from_dict` carry a start through JSON (``run.json``'s ``start``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

__all__ = ["KINDS", "START_KEYWORDS", "Clone", "Dagger", "FromModel", "Residual", "Resume", "Scratch",
           "Start", "start_from_dict", "start_of", "start_to_dict", "train_fields"]


@dataclass(frozen=True)
class Scratch:
    """Random initialization."""


@dataclass(frozen=True)
class Clone:
    """PPO only: behaviour-clone ``expert`` into the actor, then (``value_warmup`` steps) fit the critic
    with the actor frozen; ``log_std`` None chooses PPO's log_std after cloning, NaN keeps the YAML's."""

    expert: Any = "ism"
    episodes: int = 16
    epochs: int = 30
    value_warmup: int = 0
    log_std: float | None = None


@dataclass(frozen=True)
class Residual:
    """PPO only: learn a residual on the baseline ``expert``'s action, its mean started at 0."""

    expert: str
    value_warmup: int = 0


@dataclass(frozen=True)
class FromModel:
    """PPO only: start from the saved PPO-format model ``path`` (its weights and statistics);
    ``freeze_obs_stats`` keeps those statistics fixed; ``log_std`` a float sets its log_std."""

    path: str
    freeze_obs_stats: bool = False
    value_warmup: int = 0
    log_std: float | None = None


@dataclass(frozen=True)
class Resume:
    """Continue the run in ``path`` (None: the run's default folder) from its latest checkpoint."""

    path: str | None = None


@dataclass(frozen=True)
class Dagger:
    """The sweep's start: a DAgger student of ``expert`` (``iterations`` rounds after the first fit),
    then PPO from it; ``freeze_obs_stats`` keeps the student's statistics during PPO."""

    expert: str = "ism"
    episodes: int = 16
    epochs: int = 30
    iterations: int = 6
    freeze_obs_stats: bool = False
    value_warmup: int = 0
    log_std: float | None = None


Start = Union[Scratch, Clone, Residual, FromModel, Resume, Dagger]  # noqa: UP007 - a runtime alias
KINDS: dict[str, type] = {"scratch": Scratch, "clone": Clone, "residual": Residual, "from_model": FromModel,
                          "resume": Resume, "dagger": Dagger}
_KIND_OF = {cls: kind for kind, cls in KINDS.items()}
START_KEYWORDS = ("algo", "bc_warmstart", "residual", "init_model", "freeze_obs_stats", "resume", "out",
                  "expert", "bc_episodes", "bc_epochs", "bc_value_warmup", "bc_log_std", "vec_env",
                  "frame_stack")
"""the :class:`agents.train.TrainConfig` fields :func:`start_of` reads (the keywords of :func:`start_of`)"""


def start_to_dict(start: Start) -> dict[str, Any]:
    """``{"kind": ..., **fields}``, JSON-ready (``log_std`` NaN as ``"keep"``, an expert object as its
    ``str``)."""
    if type(start) not in _KIND_OF:
        raise TypeError(f"start: expected one of {[c.__name__ for c in KINDS.values()]}, got {start!r}")
    out: dict[str, Any] = {"kind": _KIND_OF[type(start)]}
    for f in dataclasses.fields(start):
        value = getattr(start, f.name)
        if f.name == "log_std" and isinstance(value, float) and math.isnan(value):
            value = "keep"
        elif f.name == "expert" and not isinstance(value, str):
            value = str(value)
        out[f.name] = value
    return out


def start_from_dict(data: Mapping[str, Any]) -> Start:
    """The start of :func:`start_to_dict`'s ``data`` (ValueError naming an unknown kind or field)."""
    if not isinstance(data, Mapping) or "kind" not in data:
        raise TypeError(f"start: expected a mapping with a 'kind', got {data!r}")
    kind = data["kind"]
    if kind not in KINDS:
        raise ValueError(f"start: kind: expected one of {sorted(KINDS)}, got {kind!r}")
    cls = KINDS[kind]
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names - {"kind"})
    if unknown:
        raise ValueError(f"start: unknown key(s) {unknown} for kind {kind!r}; expected some of "
                         f"{sorted(names)}")
    values = {k: v for k, v in data.items() if k != "kind"}
    if values.get("log_std") == "keep":
        values["log_std"] = float("nan")
    start: Start = cls(**values)
    return start


def start_of(*, algo: str = "ppo", bc_warmstart: bool = False, residual: str | None = None,
             init_model: str | Path | None = None, freeze_obs_stats: bool = False, resume: bool = False,
             out: str | Path | None = None, expert: Any = "ism", bc_episodes: int = 16, bc_epochs: int = 30,
             bc_value_warmup: int = 0, bc_log_std: float | None = None, vec_env: str | None = None,
             frame_stack: int = 1) -> Start:
    """The :data:`Start` that :class:`agents.train.TrainConfig`'s start keywords describe.

    Raises
    ------
    ValueError
        A combination no run can carry out: a PPO-only start with another algorithm, two starts at once
        (``residual`` or ``init_model`` with ``bc_warmstart``, ``init_model`` with ``resume`` or
        ``residual``), ``freeze_obs_stats`` without ``init_model`` (unless resuming: the record restores
        it), a residual with the batched VecEnv or with frame stacking.
    TypeError
        ``init_model`` not a path, ``residual`` not a baseline name.
    """
    if bc_warmstart and algo != "ppo":
        raise ValueError(f"bc_warmstart: only implemented for ppo, got algo {algo!r}")
    if residual is not None:
        from agents.residual import check_residual

        check_residual(residual)
        if algo != "ppo":
            raise ValueError(f"residual: only implemented for ppo, got algo {algo!r}")
        if bc_warmstart:
            raise ValueError("residual: a residual agent starts from its expert itself; expected "
                             "bc_warmstart False, got True")
        if vec_env == "batched":
            raise ValueError("residual: needs one gym env per copy; expected vec_env 'dummy' or "
                             "'subproc', got 'batched'")
        if frame_stack != 1:  # the expert reads one observation, the residual k of them
            raise ValueError(f"residual: not with frame stacking; expected frame_stack 1, got "
                             f"{frame_stack!r}")
    if init_model is not None:
        if not isinstance(init_model, (str, Path)):
            raise TypeError(f"init_model: expected a path, a shipped name or None, got {init_model!r}")
        if algo != "ppo":
            raise ValueError(f"init_model: only implemented for ppo, got algo {algo!r}")
        # Each of these starts the actor some other way (or from the run's own checkpoint).
        for name, value in (("bc_warmstart", bc_warmstart), ("resume", resume), ("residual", residual)):
            if value not in (False, None):
                raise ValueError(f"init_model: starts from a saved model; expected {name} "
                                 f"{'None' if name == 'residual' else 'False'} with it, got {value!r}")
        return FromModel(str(init_model), bool(freeze_obs_stats), bc_value_warmup, bc_log_std)
    if freeze_obs_stats and not resume:  # a resume restores it with the run's record
        raise ValueError("freeze_obs_stats: keeps init_model's statistics; expected init_model set "
                         "with it, got None")
    if resume:
        return Resume(None if out is None else str(out))
    if residual is not None:
        return Residual(residual, bc_value_warmup)
    if bc_warmstart:
        return Clone(expert, bc_episodes, bc_epochs, bc_value_warmup, bc_log_std)
    return Scratch()


def train_fields(start: Start) -> dict[str, Any]:
    """The :class:`agents.train.TrainConfig` keywords of ``start`` (the inverse of :func:`start_of`;
    a :class:`Dagger` start is the sweep's: train from the student with a :class:`FromModel`)."""
    if isinstance(start, Scratch):
        return {}
    if isinstance(start, Clone):
        return {"bc_warmstart": True, "expert": start.expert, "bc_episodes": start.episodes,
                "bc_epochs": start.epochs, "bc_value_warmup": start.value_warmup, "bc_log_std": start.log_std}
    if isinstance(start, Residual):
        return {"residual": start.expert, "bc_value_warmup": start.value_warmup}
    if isinstance(start, FromModel):
        return {"init_model": start.path, "freeze_obs_stats": start.freeze_obs_stats,
                "bc_value_warmup": start.value_warmup, "bc_log_std": start.log_std}
    if isinstance(start, Resume):
        return {"resume": True, **({} if start.path is None else {"out": start.path})}
    raise TypeError(f"start: a {type(start).__name__} start is not a TrainConfig start (the sweep trains "
                    "its DAgger student first, then PPO from it)")
