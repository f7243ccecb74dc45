"""The per-step tables of ``MJS-ISM-v0``: :func:`step_tables` -> :class:`StepTables`.

The per-mode output maps, the no-jump step matrices, the index slices, the observation bounds and
the cost constants, built once from the :class:`~mjs_env.settings.EnvSettings` and read by both
envs; a change here changes both alike.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjs_env.settings import EnvSettings
from mjs_env.simulator import JumpSimulator

__all__ = ["StepTables", "observation_bound", "step_tables"]

FloatArray = NDArray[np.float64]
_F32_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True, eq=False)
class StepTables:
    """Per-mode tables of one step of ``MJS-ISM-v0``, built once by :func:`step_tables`.

    ``s = [x, xi, sigma, u, d, y_h]`` is the simulator's augmented state (its slices are those of
    ``sim``). ``Y = out[mode] @ s`` stacks what the observation, the reward and the info need:
    ``Y[:obs_dim]`` is the observation before float32 rounding (the one-hot mode entries are 0 in
    ``out`` and set by the env), then ``y``, ``e``, ``h`` and ``y_d`` (``rows``). Every array is
    read-only.

    Attributes
    ----------
    sim : JumpSimulator
        The exact simulator (``F``, ``S``, slices, the jump split).
    n_s : int
        Size of ``s``.
    out : ndarray, shape (N, n_Y, n_s)
        Outputs of a state, per mode.
    out_F : ndarray, shape (N, n_s + n_Y, n_s)
        ``[F_i; out_i F_i]``: the state after one interval without a jump and its outputs, in one
        product.
    obs_dim : int
        Length of the observation.
    mode_start : int
        Index of the first one-hot mode entry in the observation, -1 if the mode is not observed.
    rows : mapping
        Slices ``"y"``, ``"e"``, ``"h"``, ``"y_d"`` of ``Y``.
    obs_low, obs_high : ndarray (float32)
        The observation space's bounds.
    n_x_bar : int
        ``s[:n_x_bar]`` is ``x_bar = [x, xi]``, whose norm decides divergence.
    divergence_bound, divergence_bound2 : float
        The bound on ``||x_bar||_2`` and its square.
    dt, u_max, r_u, c_max, divergence_penalty : float
        The settings of the same names.
    inv_e2, inv_u2 : float
        ``1 / e_scale**2`` and ``1 / u_max**2``: ``c = min(|e|^2 inv_e2 + r_u |u|^2 inv_u2, c_max)``.
    """

    sim: JumpSimulator
    n_s: int
    out: FloatArray
    out_F: FloatArray
    obs_dim: int
    mode_start: int
    rows: Mapping[str, slice]
    obs_low: NDArray[np.float32]
    obs_high: NDArray[np.float32]
    n_x_bar: int
    divergence_bound: float
    divergence_bound2: float
    dt: float
    u_max: float
    r_u: float
    c_max: float
    divergence_penalty: float
    inv_e2: float
    inv_u2: float

    # Copies (pickle, deepcopy) stay read-only: ``rows`` (a mappingproxy, which neither pickles nor
    # deep-copies) travels as a dict, and unpickled arrays come back writeable.
    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "rows": dict(self.rows)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, rows=MappingProxyType(state["rows"]))
        for arr in (self.out, self.out_F, self.obs_low, self.obs_high):
            arr.setflags(write=False)


def observation_bound(settings: EnvSettings) -> float:
    """Half-width ``b`` of the continuous entries of the observation space (see
    :class:`~mjs_env.env.MJSISMEnv`).

    ``b = 2 (max(1, ||D_i||_2) R + max|y_h|) / obs_scale`` with ``R = max(divergence_bound, the
    largest ||x(0)|| that x0_range allows)``: the bounds hold while ``||x_bar|| <= divergence_bound``
    and at every reset, with a factor 2 to spare.
    """
    plant = settings.plant
    d_norm = max(1.0, max(float(np.linalg.norm(Di, 2)) for Di in plant.D))
    yh_max = float(np.max(np.abs(plant.y_h)))
    if settings.y_h_range is not None:
        yh_max = max(yh_max, *(abs(v) for v in settings.y_h_range))
    reach = max(settings.divergence_bound,
                float(np.linalg.norm(np.abs(plant.x0) + settings.x0_range)))
    bound = 2.0 * (d_norm * reach + yh_max) / settings.obs_scale
    if not bound <= _F32_MAX / 2:
        raise ValueError(
            f"divergence_bound, x0_range, y_h, obs_scale: the observation bound 2 (max(1, ||D||) "
            f"max(divergence_bound, max ||x(0)||) + max|y_h|) / obs_scale = {bound:.3g} exceeds the "
            "float32 range of the observations; lower the bound, the ranges or raise obs_scale")
    return bound


def step_tables(settings: EnvSettings) -> StepTables:
    """Build the :class:`StepTables` of ``settings`` (one simulator, its matrix exponentials)."""
    plant, cfg = settings.plant, settings.config
    sim = JumpSimulator(plant, settings.dt)
    sl, sc = cfg.obs_slices(), settings.obs_scale
    N, k, ny = plant.n_modes, cfg.obs_dim, plant.n_outputs
    n_Y = k + 2 * ny + plant.n_h + plant.D_d.shape[1]
    out = np.zeros((N, n_Y, sim.n_s))
    xs, yh = sim.x_slice, sim.y_h_slice
    for i in range(N):
        if "x" in sl:
            out[i, sl["x"], xs] = np.eye(plant.n_states) / sc
        else:
            out[i, sl["y"], xs] = plant.D[i] / sc
        out[i, sl["xi"], sim.xi_slice] = np.eye(ny) / sc
        out[i, sl["e"], xs] = plant.D[i] / sc
        out[i, sl["e"], yh] = -np.eye(ny) / sc
        out[i, sl["y_h"], yh] = np.eye(ny) / sc
        r = k
        out[i, r : r + ny, xs] = plant.D[i]  # y
        out[i, r + ny : r + 2 * ny, xs] = plant.D[i]  # e
        out[i, r + ny : r + 2 * ny, yh] = -np.eye(ny)
        r += 2 * ny
        out[i, r : r + plant.n_h, sim.sigma_slice] = plant.V[i]  # h
        r += plant.n_h
        out[i, r:, xs] = plant.D_d[i]  # y_d
        out[i, r:, sim.d_slice] = plant.E_d[i]
    rows = {
        "y": slice(k, k + ny),
        "e": slice(k + ny, k + 2 * ny),
        "h": slice(k + 2 * ny, k + 2 * ny + plant.n_h),
        "y_d": slice(k + 2 * ny + plant.n_h, n_Y),
    }
    # Outputs after one interval without a jump, stacked under the state: one product per step.
    out_F = np.concatenate([sim.F, out @ sim.F], axis=1)
    bound = observation_bound(settings)
    high = np.full(k, bound, dtype=np.float32)
    low = -high
    if "mode" in sl:
        low[sl["mode"]] = 0.0
        high[sl["mode"]] = 1.0
    for arr in (out, out_F, low, high):
        arr.setflags(write=False)
    return StepTables(
        sim=sim, n_s=sim.n_s, out=out, out_F=out_F, obs_dim=k,
        mode_start=sl["mode"].start if "mode" in sl else -1, rows=MappingProxyType(rows),
        obs_low=low, obs_high=high, n_x_bar=plant.n_aug,
        divergence_bound=settings.divergence_bound,
        divergence_bound2=settings.divergence_bound**2,
        dt=settings.dt, u_max=settings.u_max, r_u=settings.r_u, c_max=settings.c_max,
        divergence_penalty=settings.divergence_penalty,
        inv_e2=1.0 / settings.e_scale**2, inv_u2=1.0 / settings.u_max**2,
    )
