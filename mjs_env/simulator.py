"""Exact zero-order-hold propagation of the jump system, split at every jump instant.

The simulated state is ``z = [x, xi, sigma]`` with ``xi`` the integral of ``e = D_i x - y_h`` and
``sigma`` the exosystem state. Over an interval where the mode is ``i`` and the inputs
``w = [u, d, y_h]`` are held, ``z' = M_i z + G_i w`` with::

    M_i = [[A_i, 0, C_i V_i],      G_i = [[B_i, C_d,i,  0],
           [D_i, 0, 0      ],             [0,   0,    -I],
           [0,   0, W_i    ]]             [0,   0,     0]]

so ``z(t + tau) = Phi_i(tau) z(t) + Gamma_i(tau) w`` with ``[Phi, Gamma] = expm([[M, G], [0, 0]] tau)``
(Van Loan). The full-interval pair is precomputed per mode; a step that contains jumps is split at
them and the partial intervals are exponentiated on the fly. There is no integration error: the
only error is floating-point rounding.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from mjs_env import _checks
from mjs_env.markov import ModeChain
from mjs_env.plant import MJSPlant

__all__ = ["JumpSimulator", "continuous_matrices", "discretize"]

FloatArray = NDArray[np.float64]


def continuous_matrices(plant: MJSPlant) -> tuple[FloatArray, FloatArray]:
    """Per-mode ``(M, G)`` of ``z' = M_i z + G_i [u; d; y_h]``, shapes (N, nz, nz) and (N, nz, nw)."""
    N, n, ny, q = plant.n_modes, plant.n_states, plant.n_outputs, plant.n_exo
    p, pd = plant.n_inputs, plant.n_d
    nz, nw = n + ny + q, p + pd + ny
    M = np.zeros((N, nz, nz))
    G = np.zeros((N, nz, nw))
    M[:, :n, :n] = plant.A
    M[:, :n, n + ny :] = plant.C @ plant.V
    M[:, n : n + ny, :n] = plant.D
    M[:, n + ny :, n + ny :] = plant.W
    G[:, :n, :p] = plant.B
    G[:, :n, p : p + pd] = plant.C_d
    G[:, n : n + ny, p + pd :] = -np.eye(ny)
    return M, G


def expm_small(A: FloatArray) -> FloatArray:
    """Matrix exponential of a small matrix by scaling and squaring of a degree-16 Taylor series.

    Used for the partial intervals split at jump instants. It calls nothing but ``np.matmul``:
    ``scipy.linalg.expm`` goes through multi-threaded BLAS/LAPACK paths that, on a loaded machine,
    can cost milliseconds per call in thread wake-ups (measured: 6.3 ms against 41 us single-threaded
    on 2 busy cores), which would dominate the env step. The Taylor remainder after scaling to
    ``||A||_inf <= 1/2`` is below ``0.5^17 / 17! < 2e-20`` relative, far under double rounding.
    """
    norm = float(np.abs(A).sum(axis=1).max())
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    X = A / 2.0**squarings
    eye = np.eye(A.shape[0])
    E = eye + X / 16.0
    for k in range(15, 0, -1):  # Horner: E = I + X E / k
        E = eye + (X @ E) / k
    for _ in range(squarings):
        E = E @ E
    return E


def discretize(M: FloatArray, G: FloatArray, tau: float) -> tuple[FloatArray, FloatArray]:
    """Exact ZOH pair ``(Phi, Gamma)`` of one mode's ``(M, G)`` over ``tau`` seconds (Van Loan)."""
    nz, nw = G.shape
    big = np.zeros((nz + nw, nz + nw))
    big[:nz, :nz] = M
    big[:nz, nz:] = G
    E = expm(big * tau)
    return E[:nz, :nz], E[:nz, nz:]


class JumpSimulator:
    """Exact sampled-data simulator of an :class:`~mjs_env.plant.MJSPlant`.

    Internally it propagates the augmented vector ``s = [z, w]`` whose input part is constant over an
    interval: ``s(t + tau) = F_i(tau) s(t)`` with ``F_i(tau) = expm([[M_i, G_i], [0, 0]] tau)``. One
    matrix-vector product per step then covers the plant, the error integral, the exosystem and the
    held inputs, which is what makes the env's step cheap.

    Parameters
    ----------
    plant : MJSPlant
        The jump system.
    dt : float
        Control interval in seconds (> 0); inputs are held over it.

    Attributes
    ----------
    Phi, Gamma : ndarray, shapes (N, nz, nz) and (N, nz, nw)
        The full-interval ZOH transition matrices per mode.
    F : ndarray, shape (N, nz + nw, nz + nw)
        ``[[Phi, Gamma], [0, I]]`` per mode.
    """

    def __init__(self, plant: MJSPlant, dt: float) -> None:
        if not isinstance(plant, MJSPlant):
            raise TypeError(f"plant: expected an MJSPlant, got {type(plant).__name__}")
        self.plant = plant
        self.dt = _checks.positive("dt", dt, unit="seconds")
        n, ny, q = plant.n_states, plant.n_outputs, plant.n_exo
        p, pd = plant.n_inputs, plant.n_d
        self.n_z = n + ny + q
        self.n_w = p + pd + ny
        self.n_s = self.n_z + self.n_w
        self.x_slice = slice(0, n)
        self.xi_slice = slice(n, n + ny)
        self.x_bar_slice = slice(0, n + ny)
        self.sigma_slice = slice(n + ny, n + ny + q)
        self.u_slice = slice(self.n_z, self.n_z + p)
        self.d_slice = slice(self.n_z + p, self.n_z + p + pd)
        self.y_h_slice = slice(self.n_z + p + pd, self.n_s)
        self.M, self.G = continuous_matrices(plant)
        N = plant.n_modes
        self.S = np.zeros((N, self.n_s, self.n_s))
        self.S[:, : self.n_z, : self.n_z] = self.M
        self.S[:, : self.n_z, self.n_z :] = self.G
        self.F = np.stack([expm(self.S[i] * self.dt) for i in range(N)])
        self.Phi = self.F[:, : self.n_z, : self.n_z].copy()
        self.Gamma = self.F[:, : self.n_z, self.n_z :].copy()

    def initial_state(self, x0: FloatArray, sigma0: FloatArray) -> FloatArray:
        """Stack ``z(0) = [x0, 0, sigma0]`` (the error integral starts at zero)."""
        z = np.zeros(self.n_z)
        z[self.x_slice] = x0
        z[self.sigma_slice] = sigma0
        return z

    def step(
        self, z: FloatArray, t: float, chain: ModeChain, w: FloatArray
    ) -> tuple[FloatArray, int]:
        """Advance ``z`` from ``t`` to ``t + dt`` with held inputs ``w``, taking every jump of ``chain``.

        Returns the new state and the number of jumps taken. ``chain.mode`` is the mode at the end.
        """
        s_new, jumps = self.step_augmented(np.concatenate([z, w]), t, chain)
        return s_new[: self.n_z], jumps

    def step_augmented(self, s: FloatArray, t: float, chain: ModeChain) -> tuple[FloatArray, int]:
        """Advance the augmented ``s = [z, w]`` by one interval; returns a new array and the jumps."""
        t_end = t + self.dt
        if chain.next_time > t_end:  # the common case: no jump inside the interval
            return self.F[chain.mode] @ s, 0
        jumps = 0
        while chain.next_time <= t_end:
            t_jump = chain.next_time
            s = self.propagate_augmented(s, chain.mode, t_jump - t)
            t = t_jump
            chain.jump()
            jumps += 1
        return self.propagate_augmented(s, chain.mode, t_end - t), jumps

    def propagate_augmented(self, s: FloatArray, mode: int, tau: float) -> FloatArray:
        """Exact ``F_mode(tau) @ s`` for ``tau >= 0``."""
        if tau <= 0.0:
            return s
        return expm_small(self.S[mode] * tau) @ s

    def propagate(self, z: FloatArray, mode: int, tau: float, w: FloatArray) -> FloatArray:
        """Exact solution after ``tau`` seconds in ``mode`` with held ``w`` (``tau`` >= 0)."""
        return self.propagate_augmented(np.concatenate([z, w]), mode, tau)[: self.n_z]
