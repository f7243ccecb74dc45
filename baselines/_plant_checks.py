"""Plant-specific input checks of the synthesis modules, built on :mod:`mjs_env._checks`.

The generic checks (floats, ints, bools, choices, matrices) live in :mod:`mjs_env._checks`; this module
only adds what needs the plant model (gain stacks, generators, square stacks)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjs_env._checks import as_matrix, positive
from mjs_env.plant import MJSPlant, validate_generator

FloatArray = NDArray[np.float64]

__all__ = ["as_gain_stack", "as_generator", "as_square_stack", "check_dt", "check_plant"]


def check_plant(plant: object) -> MJSPlant:
    """Return ``plant`` if it is an :class:`~mjs_env.plant.MJSPlant`, else raise TypeError."""
    if not isinstance(plant, MJSPlant):
        raise TypeError(f"plant: expected an mjs_env.MJSPlant, got {type(plant).__name__}")
    return plant


def check_dt(dt: object) -> float:
    """Return ``dt`` as a positive finite float, else raise."""
    return positive("dt", dt, unit="seconds")


def _as_float(name: str, value: ArrayLike) -> FloatArray:
    return as_matrix(name, value)


def as_square_stack(name: str, value: ArrayLike, n_modes: int | None = None) -> FloatArray:
    """Return ``value`` as a float stack of square matrices (N, n, n)."""
    arr = _as_float(name, value)
    if arr.ndim != 3 or arr.shape[1] != arr.shape[2] or arr.shape[1] < 1:
        raise ValueError(f"{name}: expected a stack of square matrices (N, n, n), got shape {arr.shape}")
    if n_modes is not None and arr.shape[0] != n_modes:
        raise ValueError(f"{name}: expected {n_modes} modes (leading axis), got shape {arr.shape}")
    return arr


def as_gain_stack(name: str, value: ArrayLike, shape: tuple[int, int, int]) -> FloatArray:
    """Return ``value`` as a float gain stack of exactly ``shape`` (a 2-D array is used in every mode)."""
    arr = _as_float(name, value)
    if arr.ndim == 2:
        arr = np.broadcast_to(arr, (shape[0], *arr.shape)).copy()
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {np.shape(value)}")
    return arr


def as_generator(name: str, value: ArrayLike, n_modes: int | None = None) -> FloatArray:
    """Validate a CTMC generator (square, rates >= 0 off the diagonal, zero row sums)."""
    Pi = np.array(validate_generator(value, name=name))
    if n_modes is not None and Pi.shape != (n_modes, n_modes):
        raise ValueError(f"{name}: expected shape ({n_modes}, {n_modes}) to match the modes, got {Pi.shape}")
    return Pi
