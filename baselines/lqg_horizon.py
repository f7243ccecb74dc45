"""The episode-length law of ``jump-lqg``: the finite-horizon coupled Riccati recursion on the extended state.

The env's episodes last a known number of steps (the time limit, :data:`mjs_env.protocol.MAX_EPISODE_STEPS`
= 1000 by default). The stationary (average-cost) law is optimal for an infinite horizon; over a 10 s
episode it is not, because the integral ``xi`` has a tiny weight and so a closed-loop time constant far
above 10 s: the stationary law hedges for a long-run average that the episode never reaches. The
optimal linear law for the episode's total cost is time-varying, and its gains come from the backward
dynamic programme over the episode (Costa, Fragoso, Marques 2005, ch. 4, finite horizon).

State of the recursion: ``zeta = [x_bar; w; y_h]`` (the plant with its disturbance model, and the
reference as a constant state), whose one-step transitions per ``(i, j, q)`` of
:func:`baselines.lqg.extended_model` are::

    zeta' = A_ijq zeta + B_ijq u,   A = [[Phi, Gam_w, Href], [0, S_w, 0], [0, 0, I]],   B = [Gam; 0; 0]

The cost of a step is charged on ``e`` at its end, in the mode at the end (``j``), and on ``u``::

    c = (x_bar' - X_bar_j y_h)^T Q_j (x_bar' - X_bar_j y_h) + u^T R u = zeta'^T Qe_j zeta' + u^T R u

With ``V_T = 0`` and ``Pn_j = Qe_j + P_{k+1,j}`` the recursion is, for ``k = T-1 .. 0`` and each mode ``i``::

    G = R + sum_{jq} w_ijq B^T Pn_j B,    Hk = sum_{jq} w_ijq B^T Pn_j A,    K_k,i = -G^-1 Hk
    P_k,i = sum_{jq} w_ijq A^T Pn_j A + Hk^T K_k,i

and ``V_k,i(zeta) = zeta^T P_k,i zeta`` is the optimal expected cost-to-go of the model from step ``k``.
The law is ``u_k = K_k,i zeta_k`` (in the observed mode ``i``, on the filter's estimates): one gain holds
the state feedback, the disturbance feedforward and the reference term at once. Far from the end the
gains approach the stationary design's ``[K, N_w, N_ff]`` (tested).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjs_env._checks import as_int

FloatArray = NDArray[np.float64]

__all__ = ["HorizonLaw", "extended_transitions", "horizon_law", "step_weights"]


@dataclass(frozen=True)
class HorizonLaw:
    """Time-varying gains of the episode: ``u_k = K[k, i] @ [x_bar; w; y_h]``.

    Attributes
    ----------
    K : ndarray (T, N, p, n_zeta)
        Gain at step ``k`` (0 = the episode's first step) in mode ``i``.
    P0 : ndarray (N, n_zeta, n_zeta)
        Cost-to-go of the whole episode from step 0: ``E[cost] = zeta_0^T P0_i zeta_0`` in mode ``i``.
    steps : int
        The horizon ``T``.
    K_after : ndarray (N, p, n_zeta)
        The gains past the horizon (an episode longer than the design's): the stationary law of the
        same model, which its certificate covers (the frozen first gains need not be stabilizing: the
        integral's mode has not settled in ``T`` steps).
    """

    K: FloatArray
    P0: FloatArray
    steps: int
    K_after: FloatArray

    def gain(self, k: NDArray[np.int64]) -> FloatArray:
        """Gains at the steps ``k`` (per env, shape (B,)), ``K_after`` from step ``steps`` on.
        Shape (B, N, p, n_zeta)."""
        k = np.asarray(k, dtype=np.int64)
        out = self.K[np.minimum(k, self.steps - 1)]
        out[k >= self.steps] = self.K_after
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the first step's gains; the full table is ``steps`` times as long)."""
        return {"steps": self.steps, "K0": self.K[0].tolist()}


def extended_transitions(Phi: FloatArray, Gam: FloatArray, Gam_w: FloatArray, Href: FloatArray,
                         S_w: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(A, B)`` of ``zeta = [x_bar; w; y_h]`` (module docstring) from the blocks of
    :class:`baselines.lqg.ExtendedModel`, shapes (..., n_zeta, n_zeta) and (..., n_zeta, p)."""
    na, nw, ny, p = Phi.shape[-1], S_w.shape[-1], Href.shape[-1], Gam.shape[-1]
    lead = Phi.shape[:-2]
    nzeta = na + nw + ny
    A = np.zeros((*lead, nzeta, nzeta))
    A[..., :na, :na] = Phi
    A[..., :na, na:na + nw] = Gam_w
    A[..., :na, na + nw:] = Href
    A[..., na:na + nw, na:na + nw] = S_w
    A[..., na + nw:, na + nw:] = np.eye(ny)
    B = np.zeros((*lead, nzeta, p))
    B[..., :na, :] = Gam
    return A, B


def step_weights(Q: FloatArray, X_bar: FloatArray, n_w: int) -> FloatArray:
    """``Qe_j`` of the module docstring: ``Q_j`` on ``x_bar - X_bar_j y_h``, lifted to ``zeta``.

    Q : (N, n_aug, n_aug); X_bar : (N, n_aug, n_y) the per-mode targets. Shape (N, n_zeta, n_zeta).
    """
    N, na, ny = X_bar.shape
    if Q.shape != (N, na, na):
        raise ValueError(f"Q: expected shape {(N, na, na)}, got {Q.shape}")
    E = np.zeros((N, na, na + n_w + ny))
    E[:, :, :na] = np.eye(na)
    E[:, :, na + n_w:] = -X_bar
    return np.asarray(np.transpose(E, (0, 2, 1)) @ Q @ E, dtype=np.float64)


def horizon_law(A: FloatArray, B: FloatArray, w: FloatArray, Qe: FloatArray, R: FloatArray,
                steps: int, K_after: FloatArray) -> HorizonLaw:
    """The backward recursion of the module docstring over ``steps`` steps.

    Parameters
    ----------
    A, B : ndarray (N, N, n_q, n_zeta, n_zeta), (N, N, n_q, n_zeta, p)
        Transitions per ``(i, j, q)`` (:func:`extended_transitions`).
    w : ndarray (N, N, n_q)
        Their probabilities given the mode at the sample (rows sum to one over ``j, q``).
    Qe : ndarray (N, n_zeta, n_zeta)
        Cost of the state at the end of a step, in the mode at the end (:func:`step_weights`).
    R : ndarray (p, p)
        Input weight per step.
    steps : int
        Horizon ``T >= 1``.
    K_after : ndarray (N, p, n_zeta)
        The law past the horizon (:attr:`HorizonLaw.K_after`).
    """
    T = as_int("steps", steps, low=1)
    N, nzeta, p = A.shape[0], A.shape[-1], B.shape[-1]
    if A.shape[:2] != (N, N) or A.shape[-2:] != (nzeta, nzeta):
        raise ValueError(f"A: expected shape (N, N, n_q, n, n), got {A.shape}")
    if B.shape != (*A.shape[:-1], p):
        raise ValueError(f"B: expected shape {(*A.shape[:-1], p)}, got {B.shape}")
    if w.shape != A.shape[:3]:
        raise ValueError(f"w: expected shape {A.shape[:3]}, got {w.shape}")
    if Qe.shape != (N, nzeta, nzeta) or R.shape != (p, p):
        raise ValueError(f"Qe, R: expected shapes {(N, nzeta, nzeta)} and {(p, p)}, got {Qe.shape} "
                         f"and {R.shape}")
    if K_after.shape != (N, p, nzeta):
        raise ValueError(f"K_after: expected shape {(N, p, nzeta)}, got {K_after.shape}")
    K = np.zeros((T, N, p, nzeta))
    P = np.zeros((N, nzeta, nzeta))
    for k in range(T - 1, -1, -1):
        Pn = Qe + P
        PB = np.einsum("jab,ijqbr->ijqar", Pn, B)
        G = R[None] + np.einsum("ijq,ijqap,ijqar->ipr", w, B, PB)
        Hk = np.einsum("ijq,ijqar,ijqac->irc", w, PB, A)
        K[k] = -np.linalg.solve(G, Hk)
        P = np.einsum("ijq,ijqba,jbc,ijqcd->iad", w, A, Pn, A) + np.transpose(Hk, (0, 2, 1)) @ K[k]
        P = 0.5 * (P + np.transpose(P, (0, 2, 1)))
    return HorizonLaw(K=K, P0=np.asarray(P, dtype=np.float64), steps=T,
                      K_after=np.asarray(K_after, dtype=np.float64))
