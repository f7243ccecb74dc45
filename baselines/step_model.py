"""The sampled jump system as a finite set of one-step transitions (docs/jump-lq.md, section 5).

The env holds ``u`` (and the bounded disturbance ``d``) over ``dt`` and switches the dynamics at the jump
instant. Seen from the samples, one step from mode ``i`` to mode ``j`` is a random affine map. With one
jump ``i -> j`` in the interval, the jump time ``tau`` has density proportional to
``exp(pi_ii tau + pi_jj (dt - tau))``; ``nodes`` Gauss-Legendre nodes in ``tau`` turn the step into a few
transitions per mode pair, weighted so that their probabilities add to ``p_ij = expm(Pi dt)_ij``.
Paths with several jumps in one step (probability ``O(dt^2)``) are lumped with the single-jump ones
that end in the same mode. ``jumps="held"`` keeps the mode of the sample over the whole step (one
transition per mode pair: the exact ZOH of mode ``i``).

:func:`transitions` does this for any continuous-time stack ``x' = A_i x + B_i v + H_i r`` (the Riccati
design uses the augmented plant; ``jump-lqg`` the plant extended with the exosystem);
:func:`step_model` for the augmented plant of (5); :func:`ms_radius` is the mean-square test of any
set of transitions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigs

from baselines._plant_checks import check_dt, check_plant
from baselines.stability import DENSE_LIMIT, StabilityResult, jump_probabilities
from mjs_env._checks import as_int, one_of
from mjs_env.plant import MJSPlant

FloatArray = NDArray[np.float64]

__all__ = ["JUMP_MODELS", "WITHIN_STEP_NODES", "StepModel", "ms_radius", "step_model", "transitions"]

JUMP_MODELS = ("held", "within-step")
WITHIN_STEP_NODES = 6


@dataclass(frozen=True)
class StepModel:
    """The sampled jump system as a finite set of one-step transitions.

    From mode ``i`` (observed at the sample) the next sample sees mode ``j`` and the state
    ``x' = Phi[i, j, q] x + Gam[i, j, q] u + Href[i, j, q] r`` with probability ``w[i, j, q]``
    (``sum_q w[i, j, q] = p_ij``). Shapes (N, N, n_q, n_x, n_x), (N, N, n_q, n_x, p),
    (N, N, n_q, n_x, n_r) and (N, N, n_q).
    """

    Phi: FloatArray
    Gam: FloatArray
    Href: FloatArray
    w: FloatArray
    jumps: str


def _zoh_full(A: FloatArray, B: FloatArray, H: FloatArray, t: float
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact ZOH over ``t`` of ``x' = A x + B v + H r`` (Van Loan's block exponential)."""
    n, p = B.shape
    big = np.zeros((n + p + H.shape[1], n + p + H.shape[1]))
    big[:n, :n] = A
    big[:n, n:n + p] = B
    big[:n, n + p:] = H
    E = expm(big * t)
    return E[:n, :n], E[:n, n:n + p], E[:n, n + p:]


def transitions(A: FloatArray, B: FloatArray, H: FloatArray, Pi: FloatArray, dt: float,
                jumps: str = "held", nodes: int = WITHIN_STEP_NODES) -> StepModel:
    """The one-step transitions of ``x' = A_i x + B_i v + H_i r`` (``v``, ``r`` held) under the chain ``Pi``.

    Parameters
    ----------
    A, B, H : ndarray (N, n_x, n_x), (N, n_x, p), (N, n_x, n_r)
        Continuous-time matrices per mode.
    Pi : ndarray (N, N)
        Generator of the mode chain.
    dt : float
        Hold interval, s.
    jumps : {"held", "within-step"}
    nodes : int
        Gauss-Legendre nodes in the jump time (``"within-step"`` only).
    """
    h = check_dt(dt)
    one_of("jumps", jumps, JUMP_MODELS)
    n_q = 1 if jumps == "held" else as_int("nodes", nodes, low=1)
    Pm = jump_probabilities(Pi, h)
    N, nx, p = B.shape
    nr = H.shape[2]
    Phi = np.empty((N, N, n_q, nx, nx))
    Gam = np.empty((N, N, n_q, nx, p))
    Href = np.empty((N, N, n_q, nx, nr))
    w = np.empty((N, N, n_q))
    xg, wg = np.polynomial.legendre.leggauss(n_q)
    tau = 0.5 * h * (xg + 1.0)
    held = [_zoh_full(A[i], B[i], H[i], h) for i in range(N)]
    if jumps == "within-step" and N > 1:
        # One exponential per mode and node (before the jump over tau_q, after it over h - tau_q); the
        # pairs (i, j) are products of those: 2 N n_q exponentials, not 2 N^2 n_q (60 modes: seconds).
        first = [[_zoh_full(A[i], B[i], H[i], float(t)) for t in tau] for i in range(N)]
        second = [[_zoh_full(A[j], B[j], H[j], h - float(t)) for t in tau] for j in range(N)]
        F1, G1, H1 = (np.array([[f[k] for f in row] for row in first]) for k in range(3))
        F2, G2, H2 = (np.array([[f[k] for f in row] for row in second]) for k in range(3))
        # [i, j, q]: F2[j, q] @ (F1, G1, H1)[i, q] (+ G2, H2 of j)
        Phi[:] = np.einsum("jqab,iqbc->ijqac", F2, F1)
        Gam[:] = np.einsum("jqab,iqbc->ijqac", F2, G1) + G2[None]
        Href[:] = np.einsum("jqab,iqbc->ijqac", F2, H1) + H2[None]
    for i in range(N):
        for j in range(N):
            if i == j or jumps == "held":
                Phi[i, j], Gam[i, j], Href[i, j] = held[i]
                w[i, j] = Pm[i, j] / n_q
                continue
            dens = wg * np.exp(Pi[i, i] * tau + Pi[j, j] * (h - tau))
            w[i, j] = Pm[i, j] * dens / dens.sum()
    return StepModel(Phi=Phi, Gam=Gam, Href=Href, w=w, jumps=jumps)


def step_model(plant: MJSPlant, dt: float, jumps: str = "held", nodes: int = WITHIN_STEP_NODES) -> StepModel:
    """The one-step transitions of the sampled augmented plant (5): state ``x_bar``, input ``u``,
    reference ``y_h`` (:func:`transitions` with ``A_bar``, ``B_bar``, ``H_bar``).

    ``jumps="held"`` is the model of :func:`baselines.riccati.jump_lq` and
    :func:`baselines.stability.ms_stability_sampled`; ``"within-step"`` is what the env does.
    """
    check_plant(plant)
    return transitions(plant.A_bar, plant.B_bar, plant.H_bar, plant.Pi, dt, jumps, nodes)


def ms_radius(C: FloatArray, w: FloatArray) -> StabilityResult:
    """Mean-square test of the transitions ``x' = C[i, j, q] x`` taken with probability ``w[i, j, q]``:
    the spectral radius of ``X_j <- sum_{i,q} w_ijq C_ijq X_i C_ijq^T`` (below one iff stable)."""
    N, _, n_q, nx, _ = C.shape
    m = nx * nx
    if N * m > DENSE_LIMIT:
        radius = _dominant_radius(C, w)
        if radius is not None:
            return StabilityResult(stable=radius < 1.0, abscissa_or_radius=radius, kind="sampled")
    T = np.zeros((N * m, N * m))
    for i in range(N):
        for j in range(N):
            for q in range(n_q):
                T[j * m:(j + 1) * m, i * m:(i + 1) * m] += w[i, j, q] * np.kron(C[i, j, q], C[i, j, q])
    radius = float(np.max(np.abs(np.linalg.eigvals(T))))
    return StabilityResult(stable=radius < 1.0, abscissa_or_radius=radius, kind="sampled")


def _dominant_radius(C: FloatArray, w: FloatArray) -> float | None:
    """ARPACK on the second-moment map applied matrix-free (None if it does not converge). The map
    keeps the PSD cone, so its dominant eigenvalue is real and non-negative (Krein-Rutman)."""
    N, _, n_q, nx, _ = C.shape
    wC = np.sqrt(w)[..., None, None] * C  # w C X C^T = (sqrt(w) C) X (sqrt(w) C)^T

    def apply(v: FloatArray) -> FloatArray:
        X = v.reshape(N, nx, nx)
        return np.einsum("ijqab,ibc,ijqdc->jad", wC, X, wC, optimize=True).ravel()

    op = LinearOperator((N * nx * nx, N * nx * nx), matvec=apply, dtype=np.float64)
    try:
        vals = eigs(op, k=1, which="LM", tol=1e-12, maxiter=20000, return_eigenvectors=False)
    except (ArpackNoConvergence, ArpackError):
        return None
    return float(abs(vals[0]))
