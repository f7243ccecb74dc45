"""Saturation: how long a policy's applied input sits at the actuator limit after the transient.

A design that ignores the actuator bound can look fine on its certificate and still ride the limit
into a limit cycle on another plant (DESIGN-NOTES 11), so ``compare`` checks it in simulation. Per
episode, over the steps after the initial transient (step ``k`` holds ``u_k`` over ``(t_{k-1}, t_k]``
and counts when ``t_k > T_tr``, the same steps as ``cost_steady``):

* ``saturated_time_s = dt * #{k : t_k > T_tr, some |u_k| >= u_max (1 - AT_LIMIT_RTOL)}``;
* ``saturated_fraction = saturated_time_s / (dt * #{k : t_k > T_tr})`` (nan for an episode that
  ends before ``T_tr``).

``u_k`` is the applied input (``info["u"] = clip(a, -1, 1) u_max``), so the test is
``|clip(a)| >= 1 - 1e-6`` on the action: a squashed action (``tanh``) that stops one float32 step
short of 1 counts. A row whose mean fraction over its non-diverged episodes exceeds
:data:`SATURATED_FRACTION` is flagged (:func:`saturation_note`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from benchmarks.metrics import MetricOptions, Trace

__all__ = ["AT_LIMIT_RTOL", "SATURATED_FRACTION", "SATURATION_KEYS", "episode_saturation", "row_saturation",
           "saturation_note"]

AT_LIMIT_RTOL = 1e-6
"""An input is at its limit when ``|u| >= u_max (1 - AT_LIMIT_RTOL)``."""
SATURATED_FRACTION = 0.2
"""A row is saturated when its input is at the limit more than this fraction of the time after ``T_tr``
(mean over the non-diverged episodes)."""
SATURATION_KEYS = ("saturated_time_s", "saturated_fraction")
"""The per-episode keys :func:`episode_saturation` adds to an episode's metrics."""


def episode_saturation(trace: Trace, options: MetricOptions | None = None) -> dict[str, float]:
    """Time at the limit after the transient, s, and its fraction of the time after the transient.

    Parameters
    ----------
    trace : Trace
        One episode (``trace.u`` the applied input, row 0 the reset's zero).
    options : MetricOptions, optional
        ``options.transient`` is ``T_tr`` (2 s by default).

    Returns
    -------
    dict
        ``{"saturated_time_s": float, "saturated_fraction": float}`` (the fraction is nan when no step
        ends after ``T_tr``).
    """
    opt = options or MetricOptions()
    dt = float(trace.dt)
    after = trace.t[1:] > opt.transient + 1e-9 * dt  # the complement of cost_transient's steps
    at_limit = np.any(np.abs(trace.u[1:]) >= trace.u_max * (1.0 - AT_LIMIT_RTOL), axis=1)
    n_after = int(np.sum(after))
    n_at = int(np.sum(at_limit & after))
    return {"saturated_time_s": n_at * dt, "saturated_fraction": n_at / n_after if n_after else math.nan}


def row_saturation(per_episode: Sequence[Mapping[str, float]]) -> tuple[float, float]:
    """Means of ``saturated_time_s`` and ``saturated_fraction`` over the non-diverged episodes.

    Episodes without the keys (or with nan) are left out of each mean; nan where none is left.
    """
    ok = [m for m in per_episode if not m.get("diverged")]

    def mean(key: str) -> float:
        v = np.array([m.get(key, math.nan) for m in ok], dtype=np.float64)
        v = v[np.isfinite(v)]
        return float(np.mean(v)) if len(v) else math.nan

    return mean("saturated_time_s"), mean("saturated_fraction")


def saturation_note(time_s: float, fraction: float, episodes: int, options: MetricOptions) -> str | None:
    """The reason of a saturated row, or None when ``fraction`` is not above :data:`SATURATED_FRACTION`.

    Examples
    --------
    >>> saturation_note(4.0, 0.5, 3, MetricOptions())
    'input at its limit 4 s after T_tr = 2 s (50% of that time; mean over 3 episodes; flagged above 20%)'
    >>> saturation_note(0.5, 0.0625, 3, MetricOptions()) is None
    True
    """
    if not (math.isfinite(fraction) and fraction > SATURATED_FRACTION):
        return None
    return (f"input at its limit {time_s:.4g} s after T_tr = {options.transient:g} s ({100 * fraction:.3g}% "
            f"of that time; mean over {episodes} episode{'s' if episodes != 1 else ''}; flagged above "
            f"{100 * SATURATED_FRACTION:g}%)")
