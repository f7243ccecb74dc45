"""A sweep agent's ``start`` (``scratch``, ``bc``, ``dagger``, with its keys) as an ``agents.start.Start``.

The training task's spec (:mod:`benchmarks.sweep.grid`) spells a start as the config does: the
``start`` string, ``expert``, ``bc_episodes``, ``bc_epochs``, and where used ``residual``,
``bc_value_warmup``, ``bc_log_std``, ``dagger_iterations``, ``freeze_obs_stats``. :func:`spec_start`
reads them into one typed value, :func:`start_spec` writes one back: the one translation between the
two (``start: scratch`` with a ``residual`` is a :class:`~agents.start.Residual`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from agents.start import Clone, Dagger, Residual, Scratch, Start

__all__ = ["SPEC_STARTS", "spec_start", "start_spec"]

SPEC_STARTS = ("scratch", "bc", "dagger")
"""the values of a sweep agent's ``start``"""


def spec_start(spec: Mapping[str, Any]) -> Start:
    """The start a training task's ``spec`` describes (ValueError for an unknown ``start``)."""
    name = spec["start"]
    warmup = int(spec.get("bc_value_warmup", 0))
    if name == "scratch":
        residual = spec.get("residual")
        return Scratch() if residual is None else Residual(str(residual), warmup)
    if name == "bc":
        return Clone(spec["expert"], int(spec["bc_episodes"]), int(spec["bc_epochs"]), warmup,
                     spec.get("bc_log_std"))
    if name == "dagger":
        return Dagger(spec["expert"], int(spec["bc_episodes"]), int(spec["bc_epochs"]),
                      int(spec.get("dagger_iterations", 6)), bool(spec.get("freeze_obs_stats", False)),
                      warmup, spec.get("bc_log_std"))
    raise ValueError(f"start: expected one of {list(SPEC_STARTS)}, got {name!r}")


def start_spec(start: Start) -> dict[str, Any]:
    """The spec entries of ``start`` (those :func:`spec_start` reads; defaults left out where the grid
    leaves them out)."""
    if isinstance(start, Scratch):
        return {"start": "scratch"}
    if isinstance(start, Residual):
        out: dict[str, Any] = {"start": "scratch", "residual": start.expert}
        if start.value_warmup:
            out["bc_value_warmup"] = start.value_warmup
        return out
    if isinstance(start, (Clone, Dagger)):
        out = {"start": "bc" if isinstance(start, Clone) else "dagger", "expert": start.expert,
               "bc_episodes": start.episodes, "bc_epochs": start.epochs}
        if start.value_warmup:
            out["bc_value_warmup"] = start.value_warmup
        if start.log_std is not None:
            out["bc_log_std"] = start.log_std
        if isinstance(start, Dagger):
            out["dagger_iterations"] = start.iterations
            if start.freeze_obs_stats:
                out["freeze_obs_stats"] = True
        return out
    raise TypeError(f"start: a sweep agent starts from scratch, a clone, a residual or DAgger; got {start!r}")
