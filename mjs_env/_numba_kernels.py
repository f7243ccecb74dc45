"""The compiled kernels of :mod:`mjs_env._kernels` (this module imports Numba: load it through
:func:`mjs_env._kernels.load`). Module-level functions, so that ``cache=True`` can cache them."""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

__all__ = ["bracket", "finish", "stage", "two_mode_jumps"]

_njit = numba.njit(cache=True, nogil=True)

@_njit  # type: ignore[misc]
def stage(S_prev: Any, S: Any, W: Any, mode: Any, a: Any, u_max: float, u_raw: Any, u0: int,
          d0: int, chunked: bool, dflat: Any, didx: Any, k: Any, dt: float, next_time: Any,
          t: Any, jump: Any) -> None:  # pragma: no cover - compiled
    """S = S_prev with this step's u (clipped u_max a) and d (chunk gather); W its block-product
    input (block mode[i] holds column i, the others 0); t = k dt; jump = a jump within the step.

    Loops run row by row (copies innermost): the arrays are (rows, N) in C order.
    """
    ns, N = S.shape
    n_modes = W.shape[0]
    p = a.shape[1]
    n_d = dflat.shape[0]
    for r in range(ns):
        for i in range(N):
            S[r, i] = S_prev[r, i]
    for j in range(p):
        for i in range(N):
            v = np.float64(a[i, j]) * u_max
            u_raw[i, j] = v
            S[u0 + j, i] = max(min(v, u_max), -u_max)
    if chunked:
        for j in range(n_d):
            for i in range(N):
                S[d0 + j, i] = dflat[j, didx[i]]
        for i in range(N):
            didx[i] += N
    for i in range(N):
        ti = k[i] * dt
        t[i] = ti
        jump[i] = next_time[i] <= ti + dt
    for m in range(n_modes):
        for r in range(ns):
            for i in range(N):
                W[m, r, i] = S[r, i] if mode[i] == m else 0.0


@_njit  # type: ignore[misc]
def _bracket_column(H: Any, h: float, grid_n: int, S: Any, W: Any, c: int, a: int, b: int,
                    tau: float, s: Any, out: Any) -> None:  # pragma: no cover - compiled
    """S[:, c] = F_b(-tau) F_a(tau) S[:, c] from the Taylor table H (mjs_env.vector), and the
    column's blocks of W moved to mode b."""
    ns = S.shape[0]
    m1 = H.shape[3] // ns
    # tau = j h + r with r exact (fmod), as numpy's divmod gives them for tau >= 0
    r = np.fmod(tau, h)
    qd = (tau - r) / h
    j = int(math.floor(qd))
    if qd - j > 0.5:
        j += 1
    j = min(j, grid_n)
    for e in range(ns):
        s[e] = S[e, c]
        out[e] = 0.0
    Hab = H[a, b, j]
    w = 1.0
    for i in range(m1):
        base = i * ns
        for e in range(ns):
            acc = 0.0
            for f in range(ns):
                acc += Hab[base + e, f] * s[f]
            out[e] += w * acc
        w *= r
    for m in range(W.shape[0]):
        for e in range(ns):
            W[m, e, c] = 0.0
    for e in range(ns):
        S[e, c] = out[e]
        W[b, e, c] = out[e]


@_njit  # type: ignore[misc]
def bracket(H: Any, h: float, grid_n: int, S: Any, W: Any, cols: Any, mode_a: Any, mode_b: Any,
            tau: Any) -> None:  # pragma: no cover - compiled
    """:func:`_bracket_column` for every copy of ``cols``."""
    ns = S.shape[0]
    s = np.empty(ns)
    out = np.empty(ns)
    for q in range(cols.shape[0]):
        _bracket_column(H, h, grid_n, S, W, cols[q], mode_a[q], mode_b[q], tau[q], s, out)


@_njit  # type: ignore[misc]
def two_mode_jumps(ix: Any, mode: Any, onehot: Any, next_time: Any, hold_E: Any, hold_pos: Any,
                   hold_n: Any, hold_means: Any, t: Any, dt: float, jumps: Any, H: Any, h: float,
                   grid_n: int, S: Any, W: Any, t_jump: Any, more: Any, refill: Any
                   ) -> tuple[int, int]:  # pragma: no cover - compiled
    """Copies ``ix`` (two-mode chains) take their pending jump: the other mode, the next holding
    time from their pre-drawn standard exponentials (``t_jump + mean * E``, the chain's float
    operations), and the bracket of the jump for those with no second jump in the step.

    Writes ``t_jump[q]`` (the jump's time) for each ``q``; returns ``(n_more, n_refill)``: the
    positions in ``ix`` of the copies with another jump in the step (``more[:n_more]``, for the
    split of ``BatchedModes.finish_jumps``) and the copies whose pre-drawn holding times are used up
    (``refill[:n_refill]``: the caller draws more before their next jump).
    """
    ns = S.shape[0]
    s = np.empty(ns)
    out = np.empty(ns)
    n_more = 0
    n_refill = 0
    for q in range(ix.shape[0]):
        c = ix[q]
        a = mode[c]
        tj = next_time[c]
        t_jump[q] = tj
        p = hold_pos[c]
        E = hold_E[c, p]
        p += 1
        hold_pos[c] = p
        if p >= hold_n[c]:
            refill[n_refill] = c
            n_refill += 1
        b = 1 - a
        nxt = tj + hold_means[c, b] * E
        mode[c] = b
        onehot[a, c] = 0.0
        onehot[b, c] = 1.0
        next_time[c] = nxt
        jumps[c] = 1
        t0 = t[c]
        if nxt <= t0 + dt:
            more[n_more] = q
            n_more += 1
        else:
            _bracket_column(H, h, grid_n, S, W, c, a, b, tj - t0, s, out)
    return n_more, n_refill


@_njit  # type: ignore[misc]
def finish(R: Any, n_xbar: int, e0: int, e1: int, u0: int, u1: int, inv_e2: float, r_u: float,
           inv_u2: float, c_max: float, dt: float, obs0: int, k_obs: int, mode0_row: int,
           mode: Any, obs: Any, cost: Any, reward: Any, norm2: Any) -> float:  # pragma: no cover
    """Per copy: ||x_bar||^2, the cost and reward, the one-hot mode rows of R and the float32
    observation; returns the largest ||x_bar||^2 (NaN if any is NaN)."""
    N = R.shape[1]
    n_onehot = obs0 + k_obs - mode0_row
    su = np.zeros(N)
    for i in range(N):
        norm2[i] = 0.0
        cost[i] = 0.0
    for r in range(n_xbar):
        for i in range(N):
            norm2[i] += R[r, i] * R[r, i]
    for r in range(e0, e1):
        for i in range(N):
            cost[i] += R[r, i] * R[r, i]
    for r in range(u0, u1):
        for i in range(N):
            su[i] += R[r, i] * R[r, i]
    worst = 0.0
    nan = False
    for i in range(N):
        v = norm2[i]
        if v > worst:
            worst = v
        elif v != v:
            nan = True
        c = cost[i] * inv_e2 + r_u * su[i] * inv_u2
        if not c <= c_max:  # c_max where cost > c_max or NaN, as np.fmin
            c = c_max
        cost[i] = c
        reward[i] = c * -dt
    for m in range(n_onehot):
        for i in range(N):
            R[mode0_row + m, i] = 1.0 if mode[i] == m else 0.0
    # The transpose to (N, k_obs) float32, in tiles of 64 copies (both sides stay in cache).
    for i0 in range(0, N, 64):
        i1 = min(i0 + 64, N)
        for o in range(k_obs):
            for i in range(i0, i1):
                obs[i, o] = np.float32(R[obs0 + o, i])
    return math.nan if nan else worst
