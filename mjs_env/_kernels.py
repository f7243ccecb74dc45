"""Compiled loops of the batched env's default step (Numba), one pass over the copies each.

The batched env's default step is a few matrix products (BLAS) surrounded by ~40 small NumPy calls
on arrays of ``num_envs`` columns: clipping the actions, gathering the disturbances, testing for jumps,
the tabulated jump brackets, the per-copy cost, the divergence test, the float32 observations. Each
such call costs 1-10 us of overhead at N = 1024, which is most of the step. These kernels do each
group in one loop over the copies; the products stay in BLAS. They are the same formulas, with sums
in a different order, so the default mode's agreement with the single env (~1e-13 relative) is
unchanged; bitwise mode does not use them.

Numba is imported here only, when a default-mode batched env is built (:func:`load`); if it is
missing or fails, :func:`load` returns None and the env steps with its NumPy code (the same numbers,
slower). Compiled code is cached next to this file (``cache=True``): the first process pays ~5 s of
compilation, later ones load it.
"""

from __future__ import annotations

import types

__all__ = ["load"]

_LOADED: types.ModuleType | None | bool = False


def load() -> types.ModuleType | None:
    """The compiled kernels (:mod:`mjs_env._numba_kernels`, imported once per process), or None if
    Numba is missing or cannot be imported."""
    global _LOADED
    if _LOADED is False:
        try:
            from mjs_env import _numba_kernels
        except ImportError:
            _LOADED = None
        else:
            _LOADED = _numba_kernels
    return _LOADED if isinstance(_LOADED, types.ModuleType) else None
