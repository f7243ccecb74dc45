"""Jump-aware linear-quadratic design on the sampled plant: the coupled discrete-time Riccati equations.

The env holds ``u`` over ``dt`` and the mode is observed at every sample, so the design model is the
discrete-time MJLS ``x_bar_{k+1} = A_d,r x_bar_k + B_d,r u_k`` (exact ZOH of the augmented system (5),
:func:`~baselines.stability.zoh_augmented`) with mode chain ``P = expm(Pi dt)`` (DESIGN-NOTES 2). For
the cost ``E sum_k x_bar^T Q_r x_bar + u^T R u`` the optimal law is ``u = K_i x_bar`` with
``K_i = -(R + B_i^T E_i(P) B_i)^-1 B_i^T E_i(P) A_i``, ``E_i(P) = sum_j p_ij P_j``, and ``P`` solving
the coupled Riccati equations [1, Ch. 4]::

    P_i = Q_i + A_i^T E_i(P) A_i - A_i^T E_i(P) B_i (R + B_i^T E_i(P) B_i)^-1 B_i^T E_i(P) A_i.

We solve them by value iteration until the gains are mean-square stabilizing, then by Lyapunov
(policy, Newton-Kleinman) iterations, each of which solves the coupled Lyapunov equations exactly as one
linear system; the result's ``residual`` is the largest relative Frobenius residual of the equations.

Regulation about the steady state (DESIGN-NOTES 3). Each mode has its own equilibrium for ``y = y_h``:
``A_i x_ss,i + B_i u_ss,i = 0``, ``D_i x_ss,i = y_h`` (:meth:`MJSPlant.steady_state`). The law is::

    u = u_ss,i + K_i (x_bar - x_bar_ss,i),    x_bar_ss,i = [x_ss,i, 0]
      = K_i x_bar + u_ff,i,                   u_ff,i = u_ss,i - K_i x_bar_ss,i

The integral's equilibrium value is free in every mode; we fix it to 0 in all modes so that the law is
consistent across switches (the only offset that changes at a jump is ``x_ss``, which the plant itself
imposes) and the integrator's job is to reject what the model does not know (disturbances, model
error), not to supply the nominal input. ZOH preserves equilibria, so the same ``x_ss, u_ss`` hold for
the sampled plant. :func:`affine_terms` computes them for any gains (LMI ones too). This is the
``jump-lq-ff`` baseline (and the nominal of ``ism-lq``).

Exact reference terms (the ``jump-lq`` baseline, docs/jump-lq.md). The sampled model with the reference
is affine, ``x_bar_{k+1} = A_i x_bar_k + B_i u_k + H_i y_h`` (:func:`zoh_reference`), and the stage cost
``(x_bar - x_bar_ss,i)^T Q_i (x_bar - x_bar_ss,i) + u^T R u`` is the reward's ``(e/10)^2`` on the output of
the mode the sample is in (plus the integral weight) and penalizes ``u`` itself, as the reward does. The
relative value function is ``V_i(x_bar) = x_bar^T P_i x_bar + 2 s_i^T x_bar + const`` with the same
``P_i``, and ``s_i`` solves the coupled linear equations::

    s_i = -Q_i x_bar_ss,i + (A_i + B_i K_i)^T (E_i(P) H_i y_h + sum_j p_ij s_j),

so the law is ``u = K_i x_bar + k_i``, ``k_i = -(R + B_i^T E_i(P) B_i)^-1 B_i^T (E_i(P) H_i y_h +
sum_j p_ij s_j)`` (:func:`tracking_terms`): the reference term weighs the next sample's possible modes
by ``p_ij``, so it hedges between the modes' outputs instead of aiming at the current mode's
equilibrium alone.

Jumps inside the step. The env switches the dynamics at the jump instant, not at the next sample.
:func:`step_model` ``(jumps="within-step")`` models that: given one jump ``i -> j`` in the interval, the
jump time has density proportional to ``exp(pi_ii tau + pi_jj (dt - tau))`` and a Gauss-Legendre
quadrature in ``tau`` turns the step into a few transitions per mode pair, with probabilities adding up to
``p_ij``. The coupled Riccati and affine equations keep their form with ``sum_j p_ij (.)`` replaced by the
sum over those transitions; :func:`jump_lq_tracking` solves them by Newton iterations from the held
design. The certificate stays :func:`baselines.stability.ms_stability_sampled` on the held model, and
:func:`ms_stability_model` checks the loop in the within-step model as well.

References
----------
[1] O.L.V. Costa, M.D. Fragoso, R.P. Marques, *Discrete-Time Markov Jump Linear Systems*, Springer 2005.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm, solve_discrete_are

from baselines._plant_checks import as_gain_stack, check_dt, check_plant
from baselines.stability import (
    StabilityResult,
    jump_probabilities,
    ms_stability_sampled,
    zoh_augmented,
)
from baselines.step_model import JUMP_MODELS, WITHIN_STEP_NODES, StepModel, ms_radius, step_model
from mjs_env._checks import as_int, one_of, positive
from mjs_env.plant import MJSPlant

FloatArray = NDArray[np.float64]

__all__ = ["affine_terms", "coupled_lyapunov", "default_weights", "jump_lq", "jump_lq_tracking",
           "JUMP_MODELS", "LQDesign", "ms_stability_model", "per_mode_lqr", "step_model", "StepModel",
           "tracking_terms", "TrackingTerms", "zoh_reference"]

# Default weights, per second of the env's reward -dt*((e/10)^2 + 0.01 (u/u_max)^2) (docs/synthesis.md):
# the error weight is the reward's 1/10^2 on e = D_i (x - x_ss,i); the integral, which the reward does not
# see, gets XI_WEIGHT (it must be > 0 for detectability, and sets the offset-rejection speed); the input
# weight is R_WEIGHT / u_max^2, a hundred times the reward's 0.01 / u_max^2. With the reward's own weight
# the design costs 2 % less on the test seeds and peaks higher in |u| (docs/synthesis.md, section 5);
# the larger weight is kept because every published figure of this project is measured with it.
E_WEIGHT = 1.0 / 10.0**2
XI_WEIGHT = 1e-2
R_WEIGHT = 1.0
U_MAX = 100.0
# Weights of the ``jump-lq`` baseline (exact reference terms), chosen on the validation seeds
# (docs/jump-lq.md, section 4): the input weight 0.1 / u_max^2, ten times the reward's own, ties with the
# reward's weight on the default task and costs less where the switching is faster than the model's; the
# integral, which the reward does not see, gets 1e-4, a hundred times less than before (smaller weights
# gain nothing more and bring the mean-square spectral radius closer to 1).
TRACKING_R_WEIGHT = 0.1
TRACKING_XI_WEIGHT = 1e-4


@dataclass(frozen=True)
class LQDesign:
    """A sampled-data LQ design for the jump system.

    Attributes
    ----------
    K : ndarray (N, p, n_aug)
        Feedback gains, ``u = K_i x_bar + u_ff_i``.
    x_ss : ndarray (N, n_aug)
        Per-mode equilibrium ``x_bar_ss,i = [x_ss,i, 0]`` for the plant's ``y_h``.
    u_ss : ndarray (N, p)
        Per-mode equilibrium input.
    u_ff : ndarray (N, p)
        Affine term ``u_ss,i - K_i x_bar_ss,i``.
    P : ndarray (N, n_aug, n_aug)
        Cost-to-go matrices.
    residual : float
        Largest relative Frobenius residual of the (coupled, for ``jump_lq``) Riccati equations.
    iterations : int
        Value plus Lyapunov iterations (0 for ``per_mode_lqr``).
    ms_stable : StabilityResult
        Sampled mean-square test of ``A_d,i + B_d,i K_i`` with ``expm(Pi dt)``.
    dt : float
    method : str
    Q, R : ndarray
        The weights used, per step: Q (N, n_aug, n_aug), R (p, p).
    jumps : str
        The sampled model the equations were solved for: ``"held"`` (mode held over the step, jumps at
        the samples) or ``"within-step"`` (the dynamics switch at the jump instant, :func:`step_model`).
    ms_model : StabilityResult or None
        For ``jumps="within-step"``: the mean-square test of the closed loop in that model
        (``ms_stable`` stays the certificate of :func:`baselines.stability.ms_stability_sampled`).
    """

    K: FloatArray
    x_ss: FloatArray
    u_ss: FloatArray
    u_ff: FloatArray
    P: FloatArray
    residual: float
    iterations: int
    ms_stable: StabilityResult
    dt: float
    method: str
    Q: FloatArray
    R: FloatArray
    jumps: str = "held"
    ms_model: StabilityResult | None = None

    def control(self, mode: int, x_bar: ArrayLike) -> FloatArray:
        """``u = K_i x_bar + u_ff,i`` (physical units, unsaturated)."""
        return np.asarray(self.K[mode] @ np.asarray(x_bar, dtype=np.float64) + self.u_ff[mode])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "method": self.method,
            "dt": self.dt,
            "K": self.K.tolist(),
            "u_ff": self.u_ff.tolist(),
            "x_ss": self.x_ss.tolist(),
            "u_ss": self.u_ss.tolist(),
            "residual": self.residual,
            "iterations": self.iterations,
            "ms_stable": self.ms_stable.to_dict(),
            "jumps": self.jumps,
            "ms_model": None if self.ms_model is None else self.ms_model.to_dict(),
        }


def default_weights(plant: MJSPlant, dt: float, u_max: float = U_MAX, r_weight: float = R_WEIGHT,
                    xi_weight: float = XI_WEIGHT) -> tuple[FloatArray, FloatArray]:
    """Per-step weights ``Q_i = dt (E_WEIGHT D_bar_i^T D_bar_i + xi_weight e_xi e_xi^T)``,
    ``R = dt r_weight / u_max^2 I``.

    The defaults are those of ``jump_lq``'s published design (and of ``ism-lq``'s nominal);
    ``r_weight=TRACKING_R_WEIGHT, xi_weight=TRACKING_XI_WEIGHT`` with the env's ``u_max`` are the
    ``jump-lq`` baseline's.
    """
    check_plant(plant)
    h = check_dt(dt)
    um = positive("u_max", u_max)
    rw = positive("r_weight", r_weight)
    xw = positive("xi_weight", xi_weight)
    N, n, na, p = plant.n_modes, plant.n_states, plant.n_aug, plant.n_inputs
    Db = plant.D_bar
    Q = np.empty((N, na, na))
    for i in range(N):
        Q[i] = E_WEIGHT * Db[i].T @ Db[i]
        Q[i, n:, n:] += xw * np.eye(na - n)
    return h * Q, h * (rw / um**2) * np.eye(p)


def affine_terms(plant: MJSPlant, K: ArrayLike, y_h: ArrayLike | None = None
                 ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(x_bar_ss, u_ss, u_ff)`` per mode for ``u = K_i x_bar + u_ff,i`` to hold ``y = y_h``.

    ``x_bar_ss,i = [x_ss,i, 0]`` (integral equilibrium fixed to 0 in every mode), ``u_ff,i = u_ss,i -
    K_i x_bar_ss,i``; shapes (N, n_aug), (N, p), (N, p).
    """
    check_plant(plant)
    N, n, na, p = plant.n_modes, plant.n_states, plant.n_aug, plant.n_inputs
    Kg = as_gain_stack("K", K, (N, p, na))
    x_ss = np.zeros((N, na))
    u_ss = np.zeros((N, p))
    for i in range(N):
        xs, us = plant.steady_state(i, y_h)
        x_ss[i, :n], u_ss[i] = xs, us
    u_ff = u_ss - np.einsum("ipk,ik->ip", Kg, x_ss)
    return x_ss, u_ss, u_ff


def _weights(plant: MJSPlant, dt: float, Q: ArrayLike | None, R: ArrayLike | None
             ) -> tuple[FloatArray, FloatArray]:
    Qd, Rd = default_weights(plant, dt)
    N, na, p = plant.n_modes, plant.n_aug, plant.n_inputs
    if Q is not None:
        Qd = as_gain_stack("Q", Q, (N, na, na))
        if not np.allclose(Qd, np.transpose(Qd, (0, 2, 1))) or np.any(np.linalg.eigvalsh(Qd) < -1e-12):
            raise ValueError("Q: expected symmetric positive semidefinite (N, n_aug, n_aug) weights")
    if R is not None:
        Rd = np.array(R, dtype=np.float64)
        if Rd.shape != (p, p):
            raise ValueError(f"R: expected shape ({p}, {p}), got {Rd.shape}")
        if not np.allclose(Rd, Rd.T) or float(np.min(np.linalg.eigvalsh(Rd))) <= 0:
            raise ValueError("R: expected a symmetric positive definite (p, p) weight")
    return Qd, Rd


def _gains(A: FloatArray, B: FloatArray, E: FloatArray, R: FloatArray) -> FloatArray:
    """``K_i = -(R + B_i^T E_i B_i)^-1 B_i^T E_i A_i`` per mode."""
    BtE = np.transpose(B, (0, 2, 1)) @ E
    return np.asarray(-np.linalg.solve(R[None] + BtE @ B, BtE @ A), dtype=np.float64)


def _riccati_map(A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, Pm: FloatArray,
                 P: FloatArray) -> tuple[FloatArray, FloatArray]:
    E = np.einsum("ij,jab->iab", Pm, P)
    K = _gains(A, B, E, R)
    At = np.transpose(A, (0, 2, 1))
    # A^T E A + A^T E B K  is the Riccati right-hand side minus Q (K is the minimizer).
    new = Q + At @ E @ A + At @ E @ B @ K
    return 0.5 * (new + np.transpose(new, (0, 2, 1))), K


def coupled_lyapunov(Phi: FloatArray, S: FloatArray, Pm: FloatArray) -> FloatArray:
    """Solve ``P_i = S_i + Phi_i^T (sum_j p_ij P_j) Phi_i`` exactly as one linear system."""
    N, n, _ = Phi.shape
    m = n * n
    big = np.eye(N * m)
    for i in range(N):
        kr = np.kron(Phi[i].T, Phi[i].T)  # vec_r(Phi^T X Phi) = (Phi^T (x) Phi^T) vec_r(X)
        for j in range(N):
            big[i * m:(i + 1) * m, j * m:(j + 1) * m] -= Pm[i, j] * kr
    P = np.linalg.solve(big, S.reshape(N * m)).reshape(N, n, n)
    return np.asarray(0.5 * (P + np.transpose(P, (0, 2, 1))))


def _residual(A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, Pm: FloatArray,
              P: FloatArray) -> float:
    new, _ = _riccati_map(A, B, Q, R, Pm, P)
    num = np.linalg.norm(new - P, axis=(1, 2))
    den = np.maximum(np.linalg.norm(P, axis=(1, 2)), 1e-300)
    return float(np.max(num / den))


def jump_lq(
    plant: MJSPlant,
    dt: float,
    Q: ArrayLike | None = None,
    R: ArrayLike | None = None,
    tol: float = 1e-10,
    max_iter: int = 10000,
) -> LQDesign:
    """Jump-aware LQ gains from the coupled discrete-time Riccati equations of the sampled MJLS.

    Parameters
    ----------
    plant : MJSPlant
    dt : float
        Control (hold) interval, seconds.
    Q : array_like (N, n_aug, n_aug), optional
        Per-step state weights; default :func:`default_weights`.
    R : array_like (p, p), optional
        Per-step input weight; default :func:`default_weights`.
    tol : float
        Stop when the relative residual of the coupled equations is below ``tol``.
    max_iter : int
        Cap on value plus Lyapunov iterations.

    Returns
    -------
    LQDesign

    Raises
    ------
    RuntimeError
        If the iterations do not reach ``tol`` (the message gives the residual reached).
    """
    check_plant(plant)
    h = check_dt(dt)
    Qw, Rw = _weights(plant, h, Q, R)
    A, B = zoh_augmented(plant, h)
    Pm = jump_probabilities(plant.Pi, h)
    N, na, _ = A.shape
    P = np.broadcast_to(Qw, (N, na, na)).copy()
    it = 0
    # Value iteration until the greedy gains stabilize in the mean-square sense. The test is an
    # eigenvalue problem of N n^2 second moments: checked at iterations 25, 50, 100, 200, ... so that
    # its cost stays a log factor of the iterations (60 modes: seconds each).
    K = _gains(A, B, np.einsum("ij,jab->iab", Pm, P), Rw)
    check_at = 25
    while it < max_iter:
        P, K = _riccati_map(A, B, Qw, Rw, Pm, P)
        it += 1
        if it == check_at:
            check_at *= 2
            if ms_stability_sampled(A + B @ K, Pm).stable:
                break
    # Lyapunov (Newton-Kleinman) iterations: quadratic convergence from a stabilizing gain.
    res = _residual(A, B, Qw, Rw, Pm, P)
    while res > tol and it < max_iter:
        Phi = A + B @ K
        S = Qw + np.transpose(K, (0, 2, 1)) @ Rw[None] @ K
        P = coupled_lyapunov(Phi, S, Pm)
        K = _gains(A, B, np.einsum("ij,jab->iab", Pm, P), Rw)
        res = _residual(A, B, Qw, Rw, Pm, P)
        it += 1
    if res > tol:
        raise RuntimeError(f"jump_lq: the coupled Riccati iterations stopped at residual {res:.3g} > tol "
                           f"{tol:g} after {it} iterations; raise max_iter or check stabilizability")
    K = _gains(A, B, np.einsum("ij,jab->iab", Pm, P), Rw)
    ms = ms_stability_sampled(A + B @ K, Pm)
    x_ss, u_ss, u_ff = affine_terms(plant, K)
    return LQDesign(K=K, x_ss=x_ss, u_ss=u_ss, u_ff=u_ff, P=P, residual=res, iterations=it, ms_stable=ms,
                    dt=h, method="jump_lq (coupled discrete-time Riccati, ZOH, expm(Pi dt))", Q=Qw, R=Rw)


def per_mode_lqr(plant: MJSPlant, dt: float, Q: ArrayLike | None = None, R: ArrayLike | None = None
                 ) -> LQDesign:
    """Discrete-time LQR per mode that ignores the jumps (``solve_discrete_are`` on each ``A_d,i``).

    Kept as the cautionary baseline of DESIGN-NOTES 1: on the paper plant its integral gains have
    opposite signs in the two modes and the switched loop is mean-square unstable.
    """
    check_plant(plant)
    h = check_dt(dt)
    Qw, Rw = _weights(plant, h, Q, R)
    A, B = zoh_augmented(plant, h)
    Pm = jump_probabilities(plant.Pi, h)
    N = A.shape[0]
    P = np.stack([solve_discrete_are(A[i], B[i], Qw[i], Rw) for i in range(N)])
    K = _gains(A, B, P, Rw)
    # Residual of each mode's own Riccati equation (no coupling: p_ij = delta_ij).
    res = _residual(A, B, Qw, Rw, np.eye(N), P)
    ms = ms_stability_sampled(A + B @ K, Pm)
    x_ss, u_ss, u_ff = affine_terms(plant, K)
    return LQDesign(K=K, x_ss=x_ss, u_ss=u_ss, u_ff=u_ff, P=P, residual=res, iterations=0, ms_stable=ms,
                    dt=h, method="per_mode_lqr (solve_discrete_are per mode, jumps ignored)", Q=Qw, R=Rw)


# --------------------------------------------------------------------------- exact reference terms
@dataclass(frozen=True)
class TrackingTerms:
    """Affine part of the coupled Riccati value function for tracking a constant reference.

    With the stage cost ``(x_bar - X_bar_i y_h)^T Q_i (x_bar - X_bar_i y_h) + u^T R u`` in the mode of
    the sample and the affine sampled model ``x_bar' = A_i x_bar + B_i u + H_i y_h`` (or the transitions of
    the within-step model, :func:`step_model`), the relative value
    function is ``V_i(x_bar) = x_bar^T P_i x_bar + 2 y_h^T S_i^T x_bar + const`` and the optimal law is
    ``u = K_i x_bar + N_i y_h`` (module docstring of :mod:`baselines.riccati`, docs/jump-lq.md).

    Attributes
    ----------
    S : ndarray (N, n_aug, n_y)
        Linear value term per unit reference, ``s_i = S_i y_h``.
    N_ff : ndarray (N, p, n_y)
        Reference feedforward, ``k_i = N_ff,i y_h``.
    H : ndarray (N, n_aug, n_y)
        Exact ZOH of the reference input, ``c_i = H_i y_h`` (:func:`zoh_reference`).
    X_bar : ndarray (N, n_aug, n_y)
        The per-mode targets, ``x_bar_ss,i = X_bar_i y_h`` (``[X_i; 0]``).
    residual : float
        Largest relative residual of the coupled linear equations for ``S``.
    """

    S: FloatArray
    N_ff: FloatArray
    H: FloatArray
    X_bar: FloatArray
    residual: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"S": self.S.tolist(), "N_ff": self.N_ff.tolist(), "residual": self.residual}


def zoh_reference(plant: MJSPlant, dt: float) -> FloatArray:
    """Exact ZOH of the reference input ``H_bar_i y_h`` of (5) over ``dt``: ``H_i``, shape (N, n_aug, n_y).

    ``H_i = int_0^dt expm(A_bar_i s) ds H_bar_i`` by Van Loan's block exponential. For the augmented
    system it is ``[0; -dt I]`` (the plant rows of ``expm(A_bar s)`` do not see the integral), which the
    tests check.
    """
    check_plant(plant)
    h = check_dt(dt)
    Ab, Hb = plant.A_bar, plant.H_bar
    N, na, ny = Hb.shape
    out = np.empty((N, na, ny))
    for i in range(N):
        big = np.zeros((na + ny, na + ny))
        big[:na, :na] = Ab[i]
        big[:na, na:] = Hb[i]
        out[i] = expm(big * h)[:na, na:]
    return out


def _steady_targets(plant: MJSPlant) -> FloatArray:
    """``X_bar_i`` with ``x_bar_ss,i = X_bar_i y_h = [x_ss,i; 0]``, shape (N, n_aug, n_y)."""
    N, n, na, ny = plant.n_modes, plant.n_states, plant.n_aug, plant.n_outputs
    X = np.zeros((N, na, ny))
    for i in range(N):
        for k in range(ny):
            X[i, :n, k] = plant.steady_state(i, np.eye(ny)[k])[0]
    return X


def _sm_terms(M: StepModel, R: FloatArray, P: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``G_i = R + sum w Gam^T P_j Gam``, ``L_i = sum w Gam^T P_j Phi``, ``F_i = sum w Phi^T P_j Phi``."""
    PG = np.einsum("jab,ijqbp->ijqap", P, M.Gam)
    PF = np.einsum("jab,ijqbc->ijqac", P, M.Phi)
    G = R[None] + np.einsum("ijq,ijqbp,ijqbr->ipr", M.w, M.Gam, PG)
    L = np.einsum("ijq,ijqbp,ijqba->ipa", M.w, PG, M.Phi)
    F = np.einsum("ijq,ijqba,ijqbc->iac", M.w, M.Phi, PF)
    return G, L, F


def _sm_riccati_map(M: StepModel, Q: FloatArray, R: FloatArray, P: FloatArray
                    ) -> tuple[FloatArray, FloatArray]:
    G, L, F = _sm_terms(M, R, P)
    K = -np.linalg.solve(G, L)
    new = Q + F + np.transpose(L, (0, 2, 1)) @ K
    return 0.5 * (new + np.transpose(new, (0, 2, 1))), np.asarray(K, dtype=np.float64)


def _sm_closed(M: StepModel, K: FloatArray) -> FloatArray:
    """Closed-loop transitions ``Phi[i, j, q] + Gam[i, j, q] K_i``."""
    return np.asarray(M.Phi + M.Gam @ K[:, None, None], dtype=np.float64)


def _sm_lyapunov(M: StepModel, K: FloatArray, S: FloatArray) -> FloatArray:
    """Solve ``P_i = S_i + sum_{j,q} w_ijq Phi_cl,ijq^T P_j Phi_cl,ijq`` as one linear system."""
    C = _sm_closed(M, K)
    N, na = S.shape[0], S.shape[1]
    m = na * na
    big = np.eye(N * m)
    for i in range(N):
        for j in range(N):
            for q in range(M.w.shape[2]):
                Ct = C[i, j, q].T
                big[i * m:(i + 1) * m, j * m:(j + 1) * m] -= M.w[i, j, q] * np.kron(Ct, Ct)
    P = np.linalg.solve(big, S.reshape(N * m)).reshape(N, na, na)
    return np.asarray(0.5 * (P + np.transpose(P, (0, 2, 1))))


def ms_stability_model(M: StepModel, K: ArrayLike) -> StabilityResult:
    """Mean-square test of ``u = K_i x_bar`` in the step model: spectral radius of
    ``X_j <- sum_{i,q} w_ijq Phi_cl,ijq X_i Phi_cl,ijq^T`` (below one iff stable)."""
    N = M.w.shape[0]
    na, p = M.Gam.shape[3], M.Gam.shape[4]
    return ms_radius(_sm_closed(M, as_gain_stack("K", K, (N, p, na))), M.w)


def _within_step(plant: MJSPlant, held: LQDesign, nodes: int, tol: float, max_iter: int) -> LQDesign:
    """Newton-Kleinman iterations on the step model's coupled Riccati equations from the held design."""
    M = step_model(plant, held.dt, "within-step", nodes)
    Q, R = held.Q, held.R
    K, P = held.K, held.P
    model_ms = ms_stability_model(M, K)
    if not model_ms.stable:
        raise RuntimeError(f"jump_lq: the held-model gains do not stabilize the within-step model "
                           f"(spectral radius {model_ms.abscissa_or_radius:.6g}); use jumps='held'")

    def residual(P: FloatArray) -> float:
        new, _ = _sm_riccati_map(M, Q, R, P)
        return float(np.max(np.linalg.norm(new - P, axis=(1, 2)) / np.linalg.norm(P, axis=(1, 2))))

    res = residual(P)
    it = held.iterations
    while res > tol and it < max_iter:
        P = _sm_lyapunov(M, K, Q + np.transpose(K, (0, 2, 1)) @ R[None] @ K)
        _, K = _sm_riccati_map(M, Q, R, P)
        res = residual(P)
        it += 1
    if res > tol:
        raise RuntimeError(f"jump_lq: the within-step Riccati iterations stopped at residual {res:.3g} > "
                           f"tol {tol:g} after {it} iterations")
    _, K = _sm_riccati_map(M, Q, R, P)
    A, B = zoh_augmented(plant, held.dt)
    ms = ms_stability_sampled(A + B @ K, jump_probabilities(plant.Pi, held.dt))
    x_ss, u_ss, u_ff = affine_terms(plant, K)
    return LQDesign(K=K, x_ss=x_ss, u_ss=u_ss, u_ff=u_ff, P=P, residual=res, iterations=it, ms_stable=ms,
                    dt=held.dt, method=f"jump_lq (coupled Riccati, ZOH, dynamics switched within the step, "
                    f"{nodes} nodes)", Q=Q, R=R, jumps="within-step", ms_model=ms_stability_model(M, K))


def tracking_terms(plant: MJSPlant, design: LQDesign, nodes: int = WITHIN_STEP_NODES) -> TrackingTerms:
    """The exact reference terms ``(S_i, N_i)`` of the jump system for the gains of ``design``.

    Solves the coupled linear equations of the affine value term (docs/jump-lq.md, eq. (3)), in the
    sampled model ``design`` was solved for (``design.jumps``, :func:`step_model`)::

        s_i = -Q_i X_bar_i y_h + sum_{j,q} w_ijq Phi_cl,ijq^T (P_j Href_ijq y_h + s_j)
        k_i = -G_i^-1 sum_{j,q} w_ijq Gam_ijq^T (P_j Href_ijq y_h + s_j)

    with ``Phi_cl = Phi + Gam K_i``, ``G_i = R + sum w Gam^T P_j Gam``. For the held model (one transition
    per mode pair) this is ``s_i = -Q_i X_bar_i y_h + (A_i + B_i K_i)^T (E_i(P) H_i y_h + sum_j p_ij s_j)``.
    They have a unique solution when the closed loop is mean-square stable (the first-moment operator
    then has spectral radius below one), so no discount is needed: the average-cost relative value
    function has this linear term.

    Parameters
    ----------
    plant : MJSPlant
        The plant ``design`` was computed for.
    design : LQDesign
        From :func:`jump_lq` (its ``K``, ``P``, ``Q``, ``R``, ``dt`` and ``jumps`` are used).
    nodes : int
        Quadrature nodes of the within-step model (ignored for ``jumps="held"``).

    Raises
    ------
    ValueError
        If ``design`` is not mean-square stable (the equations then need not have a solution).
    """
    check_plant(plant)
    if not isinstance(design, LQDesign):
        raise TypeError(f"design: expected an LQDesign, got {type(design).__name__}")
    ms = design.ms_stable if design.ms_model is None else design.ms_model
    if not (design.ms_stable.stable and ms.stable):
        raise ValueError(f"design: expected a mean-square stable design, got spectral radius "
                         f"{max(design.ms_stable.abscissa_or_radius, ms.abscissa_or_radius):.6g} >= 1")
    M = step_model(plant, design.dt, design.jumps, nodes)
    X = _steady_targets(plant)
    N, na, ny = X.shape
    K, P, Q, R = design.K, design.P, design.Q, design.R
    C = _sm_closed(M, K)
    PH = np.einsum("jab,ijqbc->ijqac", P, M.Href)
    # Unknown: S stacked (N na, ny). S_i - sum w C^T S_j = -Q_i X_i + sum w C^T P_j Href.
    big = np.eye(N * na)
    rhs = np.empty((N * na, ny))
    for i in range(N):
        rhs[i * na:(i + 1) * na] = -Q[i] @ X[i] + np.einsum("jq,jqba,jqbc->ac", M.w[i], C[i], PH[i])
        for j in range(N):
            big[i * na:(i + 1) * na, j * na:(j + 1) * na] -= np.einsum("q,qba->ab", M.w[i, j], C[i, j])
    S = np.asarray(np.linalg.solve(big, rhs), dtype=np.float64).reshape(N, na, ny)
    G, _, _ = _sm_terms(M, R, P)
    W = PH + S[None, :, None]  # P_j Href_ijq + S_j, shape (N, N, n_q, na, ny)
    Bw = np.einsum("ijq,ijqbp,ijqbc->ipc", M.w, M.Gam, W)
    N_ff = -np.linalg.solve(G, Bw)
    res = big @ S.reshape(N * na, ny) - rhs
    residual = float(np.linalg.norm(res) / max(float(np.linalg.norm(rhs)), 1e-300))
    Hd = zoh_reference(plant, design.dt)
    return TrackingTerms(S=S, N_ff=np.asarray(N_ff, dtype=np.float64), H=Hd, X_bar=X, residual=residual)


def jump_lq_tracking(plant: MJSPlant, dt: float, u_max: float = U_MAX, Q: ArrayLike | None = None,
                     R: ArrayLike | None = None, jumps: str = "within-step", nodes: int = WITHIN_STEP_NODES,
                     tol: float = 1e-10, max_iter: int = 10000) -> tuple[LQDesign, TrackingTerms]:
    """The ``jump-lq`` design: coupled Riccati gains and the exact reference terms of the jump system.

    Parameters
    ----------
    plant : MJSPlant
    dt : float
        Control (hold) interval, seconds.
    u_max : float
        Actuator limit of the env (the input weight is ``TRACKING_R_WEIGHT / u_max^2`` per second).
    Q, R : array_like, optional
        Per-step weights; default :func:`default_weights` with ``r_weight=TRACKING_R_WEIGHT``,
        ``xi_weight=TRACKING_XI_WEIGHT`` and this ``u_max``.
    jumps : {"within-step", "held"}
        The sampled model (:func:`step_model`): ``"within-step"`` switches the dynamics at the jump
        instant as the env does; ``"held"`` is :func:`jump_lq`'s model.
    nodes : int
        Quadrature nodes in the jump time for ``"within-step"``.
    tol, max_iter
        As in :func:`jump_lq`.

    Returns
    -------
    (LQDesign, TrackingTerms)
        The law is ``u = K_i x_bar + N_ff,i y_h``. ``design.ms_stable`` is the certificate of
        :func:`baselines.stability.ms_stability_sampled`; ``design.ms_model`` the test in the
        within-step model.
    """
    check_plant(plant)
    h = check_dt(dt)
    one_of("jumps", jumps, JUMP_MODELS)
    Qd, Rd = default_weights(plant, h, u_max, r_weight=TRACKING_R_WEIGHT, xi_weight=TRACKING_XI_WEIGHT)
    design = jump_lq(plant, h, Q=Qd if Q is None else Q, R=Rd if R is None else R, tol=tol, max_iter=max_iter)
    if jumps == "within-step":
        design = _within_step(plant, design, as_int("nodes", nodes, low=1), tol, max_iter)
    return design, tracking_terms(plant, design, nodes)
