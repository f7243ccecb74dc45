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


def _warm_up(kernels: types.ModuleType) -> None:
    """Call every kernel once on tiny arrays, for float32 and float64 actions (SB3 sends either),
    so that compiling them, or loading them from Numba's cache (~0.1-1 s), happens here and not
    inside a user's first timed or trained steps."""
    import numpy as np

    ns, N, m = 2, 1, 2
    S, W = np.zeros((ns, N)), np.zeros((m, ns, N))
    mode, k = np.zeros(N, dtype=np.int64), np.zeros(N, dtype=np.int64)
    for dtype in (np.float32, np.float64):
        kernels.stage(S, S.copy(), W, mode, np.zeros((N, 1), dtype=dtype), 1.0, np.zeros((N, 1)), 0,
                      1, True, np.zeros((1, N)), np.zeros(N, dtype=np.int64), k, 0.01, np.ones(N),
                      np.zeros(N), np.zeros(N, dtype=bool))
    H = np.zeros((m, m, 1, ns, ns))
    cols = np.zeros(N, dtype=np.int64)
    kernels.bracket(H, 0.01, 0, S, W, cols, mode, mode + 1, np.zeros(N))
    hold = np.ones((N, 2))
    ints = [np.zeros(N, dtype=np.int64) for _ in range(4)]
    kernels.two_mode_jumps(cols, mode.copy(), np.zeros((m, N)), np.zeros(N), hold, ints[0],
                           np.full(N, 2, dtype=np.int64), hold, np.zeros(N), 0.01, ints[1], H, 0.01, 0,
                           S, W, np.zeros(N), ints[2], ints[3])
    R = np.zeros((4, N))
    kernels.finish(R, 1, 1, 2, 2, 3, 1.0, 0.0, 1.0, 1.0, 0.01, 1, 2, 3, mode,
                   np.zeros((N, 2), dtype=np.float32), np.zeros(N), np.zeros(N), np.zeros(N))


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
            _warm_up(_numba_kernels)
            _LOADED = _numba_kernels
    return _LOADED if isinstance(_LOADED, types.ModuleType) else None
