"""Batched exact propagation of ``s' = S_mode s``: the batched env's matrix exponentials and jump splits.

:func:`expm_stack` forms many matrix exponentials at once; :class:`JumpSplit` holds the tables that
propagate a batch of states over arbitrary sub-intervals of one control interval (the splits at mode
jumps) without forming an exponential per state. Neither knows the env: they take the augmented
generators ``S`` (shape (modes, n_s, n_s)) and the control interval ``dt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

__all__ = ["JumpSplit", "expm_stack", "jump_split", "taylor_terms"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Pade [13/13] coefficients and the 1-norm bound up to which it is accurate to unit roundoff
# (Higham, "The scaling and squaring method for the matrix exponential revisited", SIMAX 2005).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def expm_stack(A: FloatArray) -> FloatArray:
    """Matrix exponentials of a stack ``A`` of shape (K, n, n), all at once.

    Scaling and squaring with the [13/13] Pade approximant (Higham 2005), with one scaling for the
    whole stack chosen from its largest 1-norm: each slice is then approximated to unit roundoff, as
    by :func:`scipy.linalg.expm`, but the K exponentials cost a handful of batched products instead
    of K Python-level calls. The results agree with SciPy's to rounding, not bit for bit.
    """
    A = np.asarray(A, dtype=np.float64)
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ValueError(f"A: expected a stack of square matrices (K, n, n), got shape {A.shape}")
    K, n, _ = A.shape
    if K == 0:
        return A.copy()
    norm = float(np.max(np.sum(np.abs(A), axis=1)))
    s = max(0, math.ceil(math.log2(norm / _THETA13))) if norm > _THETA13 else 0
    if s:
        A = A / 2.0**s
    b = _PADE13
    eye = np.eye(n)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2
             + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    E = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        E = E @ E
    return np.asarray(E, dtype=np.float64)


def taylor_terms(nu: float) -> int:
    """Terms of the Taylor series of ``expm(A) v`` with ``||A||_1 <= nu <= 1`` for unit roundoff.

    The remainder after ``m`` terms is at most ``nu^(m+1) / (m+1)! e^nu ||v||``; ``m`` is the first
    that brings it below ``2^-56``.
    """
    m, bound = 0, math.e * nu
    while bound > 2.0**-56:
        m += 1
        bound *= nu / (m + 1)
    return m


@dataclass(frozen=True, eq=False)
class JumpSplit:
    """Tables for exact propagation over sub-intervals ``0 <= tau <= dt``, built by :func:`jump_split`.

    Attributes
    ----------
    S : ndarray, shape (modes, n_s, n_s)
        The continuous-time augmented generators.
    grid_n : int
        Grid points per interval; the grid step is ``grid_h = dt / grid_n``.
    grid_h : float
        The grid step.
    taylor_m : int
        Taylor terms of ``G`` (0: a plant too fast for the grid; :meth:`propagate` then forms the
        exponentials).
    G : ndarray, shape (modes, grid_n + 1, (taylor_m + 1) n_s, n_s)
        ``G[mode, j, i] = F_mode(j h) S_mode^i / i!``.
    powers_of_r : ndarray of int
        ``0..taylor_m``.
    H : ndarray, shape (modes, modes, grid_n + 1, (m + 1) n_s, n_s), or None
        Taylor terms of ``F_b(-tau) F_a(tau)`` about ``tau = j h`` (None: no table, see
        :func:`jump_split`).
    H_powers : ndarray of int
        ``0..m`` for ``H``.
    """

    S: FloatArray
    grid_n: int
    grid_h: float
    taylor_m: int
    G: FloatArray
    powers_of_r: IntArray
    H: FloatArray | None
    H_powers: IntArray

    def propagate(self, s: FloatArray, mode: IntArray, tau: FloatArray) -> FloatArray:
        """Exact ``expm(S_mode tau) @ s`` per row of ``s`` (shape (K, n_s)), batched, ``0 <= tau <= dt``.

        ``tau = j h + r`` with ``h`` the grid step and ``0 <= r < h``; then
        ``expm(S tau) s = sum_i r^i G[mode, j, i] s`` with the tabulated ``G = F(j h) S^i / i!``: one
        gathered matrix-vector product per row and a weighted sum, whatever the batch. ``tau = 0``
        gives ``s`` exactly (``G[mode, 0, 0]`` is the identity and the other weights are 0).
        """
        if self.taylor_m == 0:  # a plant too fast for the grid: form the exponentials
            A = self.S[mode] * tau[:, None, None]
            return np.asarray(np.matmul(expm_stack(A), s[:, :, None])[:, :, 0], dtype=np.float64)
        j = (tau * (1.0 / self.grid_h)).astype(np.int64)
        np.minimum(j, self.grid_n, out=j)  # tau >= 0, so j >= 0
        r = tau - j * self.grid_h
        K, ns = s.shape
        Y = np.matmul(self.G[mode, j], s[:, :, None]).reshape(K, -1, ns)
        w = r[:, None] ** self.powers_of_r
        return np.asarray(np.matmul(w[:, None, :], Y)[:, 0], dtype=np.float64)

    def bracket(self, s: FloatArray, mode_a: IntArray, mode_b: IntArray, tau: FloatArray
                ) -> FloatArray:
        """``F_b(-tau) F_a(tau) s`` per row of ``s`` (K, n_s), ``0 <= tau <= dt``, from ``H``."""
        if self.H is None:
            raise ValueError("JumpSplit.bracket: no bracket table for this plant (H is None)")
        # tau = j h + r exactly (divmod's remainder is exact); j <= grid_n since tau <= dt.
        q, r = np.divmod(tau, self.grid_h)
        j = q.astype(np.int64)
        K, ns = s.shape
        Y = np.matmul(self.H[mode_a, mode_b, j], s[:, :, None]).reshape(K, -1, ns)
        w = r[:, None] ** self.H_powers
        return np.asarray(np.matmul(w[:, None, :], Y)[:, 0], dtype=np.float64)


def jump_split(S: FloatArray, dt: float) -> JumpSplit:
    """Tabulate the :class:`JumpSplit` of the generators ``S`` over one interval ``dt``.

    ``G``: ``h = dt / n`` with ``n`` such that ``||S_mode h||_1 <= 1/32`` (within a memory cap), and
    ``i = 0..m`` with ``m`` the Taylor terms that make ``expm(S r) = sum_i (S r)^i / i!`` exact to
    unit roundoff for ``|r| <= h`` (:func:`taylor_terms`). ``F_mode(j h)`` is SciPy's expm.

    ``H``: ``F_b(-(jh + r)) F_a(jh + r) = e^(-S_b r) E_j e^(S_a r)`` with ``E_j = F_b(-jh) F_a(jh)``,
    so the coefficient of ``r^i`` is ``sum_(k + l = i) (-S_b)^k / k! E_j S_a^l / l!``; ``i = 0..m``
    with ``m`` the terms that reach unit roundoff for ``(||S_a|| + ||S_b||) h``. Only for plants with
    ``||S_mode dt||_1 <= 1`` (then ``F_b(-tau)`` grows nothing by more than e, and the bracket is as
    well conditioned as the split) and up to 4 modes; else ``H`` is None and every jump takes the
    split of :meth:`JumpSplit.propagate`.
    """
    n_modes, ns = S.shape[0], S.shape[1]
    norm = float((np.abs(S).sum(axis=1).max(axis=1)).max())  # the largest 1-norm of the S_mode
    cap = max(16, int(32e6 // (n_modes * 8 * ns * ns * 8)))  # ~32 MB at m = 7
    grid_n = int(min(cap, max(16, math.ceil(32 * norm * dt))))
    h = dt / grid_n
    nu = norm * h
    m = taylor_terms(nu) if nu <= 1.0 else 0
    G = np.zeros((n_modes, grid_n + 1, (m + 1) * ns, ns))
    for mode in range(n_modes):
        powers = [np.eye(ns)]
        for i in range(1, m + 1):
            powers.append(powers[-1] @ S[mode] / i)
        for j in range(grid_n + 1):
            F = expm(S[mode] * (j * h))
            for i in range(m + 1):
                G[mode, j, i * ns : (i + 1) * ns] = F @ powers[i]
    H, m_H = _bracket_table(S, norm, dt, grid_n, h)
    return JumpSplit(S=S, grid_n=grid_n, grid_h=h, taylor_m=m, G=G, powers_of_r=np.arange(m + 1),
                     H=H, H_powers=np.arange(m_H + 1))


def _bracket_table(S: FloatArray, norm: float, dt: float, n: int, h: float
                   ) -> tuple[FloatArray | None, int]:
    """``H`` of :func:`jump_split` and its Taylor order (None, 0 where the plant takes no table)."""
    n_modes, ns = S.shape[0], S.shape[1]
    if n_modes > 4 or norm * dt > 1.0:
        return None, 0
    m = taylor_terms(2.0 * norm * h)
    H = np.zeros((n_modes, n_modes, n + 1, (m + 1) * ns, ns))
    fact = [float(math.factorial(i)) for i in range(m + 1)]
    pw = [[np.linalg.matrix_power(S[q], i) / fact[i] for i in range(m + 1)] for q in range(n_modes)]
    for a in range(n_modes):
        for b in range(n_modes):
            if a == b:
                continue
            neg = [(-1.0) ** k * pw[b][k] for k in range(m + 1)]
            for j in range(n + 1):
                E = expm(-S[b] * (j * h)) @ expm(S[a] * (j * h))
                for i in range(m + 1):
                    H[a, b, j, i * ns : (i + 1) * ns] = sum(
                        neg[k] @ E @ pw[a][i - k] for k in range(i + 1))
    return H, m
