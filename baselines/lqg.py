"""``jump-lqg``: the jump-aware LQ law on the plant extended with its disturbance model, and a Kalman filter.

The disturbances are states the designer knows the model of (DESIGN-NOTES 9): the exosystem
``sigma' = W_i sigma`` enters through ``C_i V_i``, the bounded ``d`` (held over each step) through
``C_d,i``. Extended with ``w = [sigma; d]`` the sampled plant is (exact ZOH, per transition of
:func:`baselines.step_model.transitions`, so jumps inside the step are modelled as in ``jump-lq``)::

    x_bar' = Phi x_bar + Gam u + Gam_w w + Href y_h,       w' = S_w w,   S_w = blkdiag(expm(W dt), I)

``d`` is modelled as a random walk (its mean is held; the env draws it piecewise constant), ``sigma`` by
its own dynamics. The cost is the env's own, per step ``dt ((e / e_scale)^2 + r_u (u / u_max)^2)``
charged on ``e`` at the end of the step (the same optimal law as charging ``e`` at the sample, since the
sums differ by the uncontrolled first term), plus a small weight ``xi_weight`` on the integral (the
reward does not see it; a positive weight keeps the integral's mode detectable and gives the loop
integral action against what the model does not know).

Control law (certainty equivalence on the filter's estimates, in the observed mode ``i``)::

    u = K_i x_bar_hat + N_w,i w_hat + N_ff,i y_h

with ``K``, ``N_ff`` the ``jump-lq`` design (coupled Riccati and exact reference terms,
:func:`baselines.riccati.jump_lq_tracking`) for the env's weights, and ``N_w`` the disturbance
feedforward from the linear part of the value function ``V_i = x^T P_i x + 2 x^T (M_i w + S_i y_h) +
const``. ``M`` solves the coupled Sylvester equations::

    M_i = sum_{j,q} w_ijq Phi_cl,ijq^T (P_j Gam_w,ijq + M_j S_w,ijq),     Phi_cl = Phi + Gam K_i
    N_w,i = -G_i^-1 sum_{j,q} w_ijq Gam_ijq^T (P_j Gam_w,ijq + M_j S_w,ijq),   G_i = R + sum w Gam^T P_j Gam

(unique when the closed loop is mean-square stable: the operator has spectral radius below one since
``S_w`` has none above one).

Estimator: a Kalman filter on ``z = [x_bar; w]`` with the stationary gains of the jump system (coupled
filter Riccati equations, gain of the mode at the sample, :func:`_coupled_filter`), measuring ``x_bar``
(``observation="state"``: with the measurement noise far below the process noise the estimate of
``x_bar`` is the measurement to ~1e-5 and the filter is the disturbance observer driven by the one-step
residual ``x_bar_k - Phi x_bar_{k-1} - Gam u_{k-1} - Href y_h``; the gains are used as designed, so the
certificate is that of the loop that runs) or ``[y; xi]``
(``observation="output"``: the plant state is estimated too). Across a seen jump ``i -> j`` the
prediction is the mean of the within-step transitions and the disturbance estimate is not corrected
from that step's residual (the jump time is unknown inside the step, which would be read as a
disturbance), as the ``ism`` observer is re-initialized at jumps.

Certificate: the closed loop of ``[x_bar; z - z_hat]`` (estimation error) in the held model is block
triangular; :attr:`LQGDesign.ms_stable` is the mean-square test of it (second-moment operator's
spectral radius, numpy), with the filter gain of the mode at the next sample.

References
----------
[1] O.L.V. Costa, M.D. Fragoso, R.P. Marques, *Discrete-Time Markov Jump Linear Systems*, Springer 2005
    (Ch. 4: coupled Riccati control; Ch. 5: the stationary filter with the mode observed).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from baselines._plant_checks import check_dt, check_plant
from baselines.lqg_horizon import HorizonLaw, extended_transitions, horizon_law, step_weights
from baselines.policy import Decoded, ModelPolicy
from baselines.riccati import LQDesign, TrackingTerms, jump_lq_tracking
from baselines.stability import StabilityResult, jump_probabilities
from baselines.step_model import JUMP_MODELS, WITHIN_STEP_NODES, ms_radius, transitions
from mjs_env._checks import as_int, nonneg, one_of, positive
from mjs_env.plant import MJSPlant
from mjs_env.protocol import MAX_EPISODE_STEPS
from mjs_env.settings import OBSERVATIONS, EnvConfig

FloatArray = NDArray[np.float64]

__all__ = ["D_HOLD", "LQGDesign", "LQGPolicy", "LQG_DEFAULTS", "NO_SWITCHING_JUMPS", "Q_X_OUTPUT",
           "Q_X_STATE", "RATES", "d_step", "design_plant", "expected_jumps", "extended_model", "jump_lqg",
           "lqg_weights", "task_plant"]

# Free choices of the design, chosen on the validation seeds (docs/jump-lqg.md). Noise levels are
# standard deviations per step in physical units.
LQG_DEFAULTS: dict[str, Any] = {
    "xi_weight": 1e-4,    # per second, on the integral of e (the reward does not see it)
    "r_scale": 1.0,       # input weight / the reward's r_u (> 1: gentler on the actuator, see the docs)
    "q_x": "auto",        # process noise on x (model error the filter must not read as disturbance):
                          # "auto": Q_X_STATE or Q_X_OUTPUT by what is measured
    "q_sigma": 1e-2,      # process noise on the exosystem state
    "q_d": "auto",        # random-walk step of d; "auto": the task's (see d_step)
    "r_meas": 1e-5,       # measurement noise (the float32 rounding of the observation is ~1e-6)
    "horizon": MAX_EPISODE_STEPS,  # steps of the episode the law is optimal for, or "infinite" (the
                          # stationary law); baselines.lqg_horizon
}


def lqg_weights(plant: MJSPlant, dt: float, u_max: float, e_scale: float, r_u: float,
                xi_weight: float) -> tuple[FloatArray, FloatArray]:
    """Per-step weights of the env's cost: ``Q_i = dt (D_bar_i^T D_bar_i / e_scale^2 + xi_weight I_xi)``,
    ``R = dt r_u / u_max^2 I`` (``e = D_i (x - x_ss,i)`` at the sample, :mod:`baselines.riccati`)."""
    check_plant(plant)
    h = check_dt(dt)
    um, es, ru = positive("u_max", u_max), positive("e_scale", e_scale), positive("r_u", r_u)
    xw = positive("xi_weight", xi_weight)
    n, na = plant.n_states, plant.n_aug
    Db = plant.D_bar
    Q = np.einsum("iya,iyb->iab", Db, Db) / es**2
    Q[:, n:, n:] += xw * np.eye(na - n)
    return h * Q, h * (ru / um**2) * np.eye(plant.n_inputs)


@dataclass(frozen=True)
class ExtendedModel:
    """The one-step transitions of the plant extended with ``w = [sigma; d]`` (see the module docstring).

    Shapes: ``Phi`` (N, N, n_q, n_aug, n_aug), ``Gam`` (..., n_aug, p), ``Gam_w`` (..., n_aug, n_w),
    ``Href`` (..., n_aug, n_y), ``S_w`` (..., n_w, n_w), ``w`` (N, N, n_q).
    """

    Phi: FloatArray
    Gam: FloatArray
    Gam_w: FloatArray
    Href: FloatArray
    S_w: FloatArray
    w: FloatArray



def extended_model(plant: MJSPlant, dt: float, jumps: str = "within-step",
                   nodes: int = WITHIN_STEP_NODES) -> ExtendedModel:
    """Exact sampled transitions of ``[x_bar; sigma]`` with inputs ``[u; d]`` held (Van Loan), split into
    the blocks of :class:`ExtendedModel`."""
    check_plant(plant)
    N, n, na, p = plant.n_modes, plant.n_states, plant.n_aug, plant.n_inputs
    q, pd, ny = plant.n_exo, plant.C_d.shape[2], plant.n_outputs
    A = np.zeros((N, na + q, na + q))
    B = np.zeros((N, na + q, p + pd))
    H = np.zeros((N, na + q, ny))
    A[:, :na, :na] = plant.A_bar
    A[:, :n, na:] = plant.C @ plant.V
    A[:, na:, na:] = plant.W
    B[:, :na, :p] = plant.B_bar
    B[:, :n, p:] = plant.C_d
    H[:, :na] = plant.H_bar
    M = transitions(A, B, H, plant.Pi, dt, jumps, nodes)
    Gam_w = np.concatenate([M.Phi[..., :na, na:], M.Gam[..., :na, p:]], axis=-1)
    S_w = np.zeros((*M.w.shape, q + pd, q + pd))
    S_w[..., :q, :q] = M.Phi[..., na:, na:]
    S_w[..., q:, q:] = np.eye(pd)
    return ExtendedModel(Phi=M.Phi[..., :na, :na], Gam=M.Gam[..., :na, :p], Gam_w=Gam_w,
                         Href=M.Href[..., :na, :], S_w=S_w, w=M.w)


def _disturbance_feedforward(X: ExtendedModel, lq: LQDesign) -> tuple[FloatArray, FloatArray, float]:
    """``(M, N_w, residual)`` of the coupled Sylvester equations (module docstring)."""
    K, P, R = lq.K, lq.P, lq.R
    N, _, n_q, na, nw = X.Gam_w.shape
    C = X.Phi + X.Gam @ K[:, None, None]
    PG = np.einsum("jab,ijqbc->ijqac", P, X.Gam_w)
    m = na * nw
    big = np.eye(N * m)
    rhs = np.zeros(N * m)
    for i in range(N):
        rhs[i * m:(i + 1) * m] = np.einsum("jq,jqba,jqbc->ac", X.w[i], C[i], PG[i]).reshape(m)
        for j in range(N):
            for k in range(n_q):
                # vec_r(C^T M_j S) = (C^T (x) S^T) vec_r(M_j)
                big[i * m:(i + 1) * m, j * m:(j + 1) * m] -= X.w[i, j, k] * np.kron(C[i, j, k].T,
                                                                                   X.S_w[i, j, k].T)
    Mv = np.linalg.solve(big, rhs)
    residual = float(np.linalg.norm(big @ Mv - rhs) / max(float(np.linalg.norm(rhs)), 1e-300))
    Mw: FloatArray = Mv.reshape(N, na, nw).astype(np.float64)
    Wt = PG + np.einsum("jab,ijqbc->ijqac", Mw, X.S_w)  # P_j Gam_w + M_j S_w
    G = R[None] + np.einsum("ijq,ijqbp,jbc,ijqcr->ipr", X.w, X.Gam, P, X.Gam)
    N_w = -np.linalg.solve(G, np.einsum("ijq,ijqbp,ijqbc->ipc", X.w, X.Gam, Wt))
    return Mw, np.asarray(N_w, dtype=np.float64), residual


def _measurement(plant: MJSPlant, observation: str) -> FloatArray:
    """``C_m,i`` with ``m = C_m,i z``, z = [x_bar; w]: all of x_bar, or ``[y; xi]``."""
    N, n, na, ny = plant.n_modes, plant.n_states, plant.n_aug, plant.n_outputs
    nz = na + plant.n_exo + plant.C_d.shape[2]
    if observation == "state":
        Cm = np.zeros((N, na, nz))
        Cm[:, :, :na] = np.eye(na)
        return Cm
    Cm = np.zeros((N, 2 * ny, nz))
    Cm[:, :ny, :n] = plant.D
    Cm[:, ny:, n:na] = np.eye(ny)
    return Cm


def _filter_map(F: FloatArray, Cm: FloatArray, Qz: FloatArray, Rm: FloatArray, Pm: FloatArray,
                pi: FloatArray, Y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """One step of the coupled filter Riccati recursion: ``(Y_new, Lf)`` (see :func:`_coupled_filter`)."""
    CY = Cm @ Y
    Lf = np.transpose(np.linalg.solve(CY @ np.transpose(Cm, (0, 2, 1)) + pi[:, None, None] * Rm,
                                      CY), (0, 2, 1))
    post = Y - Lf @ CY
    new = np.einsum("ij,iab->jab", Pm, F @ post @ np.transpose(F, (0, 2, 1)) + pi[:, None, None] * Qz)
    return 0.5 * (new + np.transpose(new, (0, 2, 1))), np.asarray(Lf, dtype=np.float64)


def _filter_lyapunov(F: FloatArray, Cm: FloatArray, Qz: FloatArray, Rm: FloatArray, Pm: FloatArray,
                     pi: FloatArray, Lf: FloatArray) -> FloatArray:
    """Mode-weighted error covariances of the filter with gains ``Lf``, exactly (one linear system):
    ``Y_j = sum_i p_ij (A_i Y_i A_i^T + pi_i (Q + M_i R M_i^T))``, ``A_i = F_i (I - Lf_i C_i)``,
    ``M_i = F_i Lf_i``."""
    N, nz, _ = F.shape
    A = F @ (np.eye(nz)[None] - Lf @ Cm)
    M = F @ Lf
    m = nz * nz
    big = np.eye(N * m)
    rhs = np.zeros(N * m)
    for i in range(N):
        src = pi[i] * (Qz + M[i] @ Rm @ M[i].T)
        kr = np.kron(A[i], A[i])
        for j in range(N):
            big[j * m:(j + 1) * m, i * m:(i + 1) * m] -= Pm[i, j] * kr
            rhs[j * m:(j + 1) * m] += Pm[i, j] * src.reshape(m)
    Y = np.linalg.solve(big, rhs).reshape(N, nz, nz)
    return np.asarray(0.5 * (Y + np.transpose(Y, (0, 2, 1))))


def _coupled_filter(F: FloatArray, Cm: FloatArray, Qz: FloatArray, Rm: FloatArray, Pm: FloatArray,
                    pi: FloatArray, tol: float = 1e-10, max_iter: int = 20000) -> FloatArray:
    """Stationary Kalman filter gains of the jump system with the mode observed [1, Ch. 5].

    With ``Y_i = E[e e^T 1{r = i}]`` (prediction error, stationary mode law ``pi``), the coupled Riccati
    equations ``Y_j = sum_i p_ij (F_i (Y_i - Lf_i C_i Y_i) F_i^T + pi_i Q)``, ``Lf_i = Y_i C_i^T (C_i Y_i
    C_i^T + pi_i R)^-1`` (the gain of the mode at the sample). Per-mode Kalman gains are not enough: each
    mode's filter is stable, yet switching between them can be mean-square unstable (on the paper plant
    with ``observation="output"`` the second-moment radius is 2.7). Value iteration until the gains are
    mean-square stabilizing, then Lyapunov (Newton) iterations on :func:`_filter_lyapunov`.
    """
    N, nz, _ = F.shape
    Y = np.broadcast_to(pi[:, None, None] * np.eye(nz), (N, nz, nz)).copy()

    def stable(Lf: FloatArray) -> bool:
        # With a margin: the first gains can leave an eigenvalue at 1 to rounding.
        A = F @ (np.eye(nz)[None] - Lf @ Cm)
        radius = ms_radius(np.broadcast_to(A[:, None, None], (N, N, 1, nz, nz)), Pm[:, :, None])
        return radius.abscissa_or_radius < 1.0 - 1e-9

    it = 1
    Y, Lf = _filter_map(F, Cm, Qz, Rm, Pm, pi, Y)
    while it < max_iter and not (it % 50 == 0 and stable(Lf)):
        Y, Lf = _filter_map(F, Cm, Qz, Rm, Pm, pi, Y)
        it += 1
    res = np.inf
    while it < max_iter:
        Y = _filter_lyapunov(F, Cm, Qz, Rm, Pm, pi, Lf)
        new, Lf = _filter_map(F, Cm, Qz, Rm, Pm, pi, Y)
        res = float(np.max(np.linalg.norm(new - Y, axis=(1, 2)) / np.linalg.norm(Y, axis=(1, 2))))
        it += 1
        if res < tol:
            break
    if not (res < tol and stable(Lf)):
        raise ValueError(f"jump_lqg: the coupled filter Riccati iterations stopped at residual {res:.3g} "
                         f"after {it} iterations without mean-square stabilizing gains (is the disturbance "
                         f"model detectable from the measurement?)")
    return Lf


@dataclass(frozen=True)
class LQGDesign:
    """The ``jump-lqg`` design (module docstring).

    Attributes
    ----------
    lq : LQDesign
        Coupled Riccati design for the env's weights (``K``, ``P``, certificate of the state feedback).
    tracking : TrackingTerms
        Exact reference terms (``N_ff``).
    M, N_w : ndarray (N, n_aug, n_w), (N, p, n_w)
        Linear value term and feedforward of the disturbance states ``w = [sigma; d]``.
    F, G, H : ndarray (N, n_z, n_z), (N, n_z, p), (N, n_z, n_y)
        Filter model per mode, no jump: ``z' = F_i z + G_i u + H_i y_h``.
    F_jump, G_jump, H_jump : ndarray (N, N, ...)
        Mean transitions given a jump ``i -> j`` inside the step (equal to the no-jump ones on the
        diagonal).
    Cm, L : ndarray (N, n_m, n_z), (N, n_z, n_m)
        Measurement matrices and steady-state filter gains.
    ms_stable : StabilityResult
        Mean-square test of ``[x_bar; z - z_hat]`` in the held model (block-triangular closed loop).
    residual : float
        Relative residual of the Sylvester equations for ``M``.
    observation : str
    options : dict
        The free choices used (:data:`LQG_DEFAULTS` and ``jumps``, ``nodes``, ``at_jump``).
    law : HorizonLaw or None
        The episode's time-varying gains (``horizon`` steps, :mod:`baselines.lqg_horizon`), which the
        policy applies; None for ``horizon="infinite"`` (the stationary law ``K``, ``N_w``, ``N_ff``).
    """

    lq: LQDesign
    tracking: TrackingTerms
    M: FloatArray
    N_w: FloatArray
    F: FloatArray
    G: FloatArray
    H: FloatArray
    F_jump: FloatArray
    G_jump: FloatArray
    H_jump: FloatArray
    Cm: FloatArray
    L: FloatArray
    ms_stable: StabilityResult
    residual: float
    observation: str
    options: dict[str, Any] = field(default_factory=dict)
    law: HorizonLaw | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"lq": self.lq.to_dict(), "N_ff": self.tracking.N_ff.tolist(), "N_w": self.N_w.tolist(),
                "L": self.L.tolist(), "ms_stable": self.ms_stable.to_dict(), "residual": self.residual,
                "observation": self.observation, "options": dict(self.options),
                "law": None if self.law is None else self.law.to_dict()}


def _stationary(Pm: FloatArray) -> FloatArray:
    """Stationary law of the sampled chain (floored, so that a transient mode keeps a positive weight)."""
    vals, vecs = np.linalg.eig(Pm.T)
    pi = np.abs(np.real(vecs[:, int(np.argmin(np.abs(vals - 1.0)))]))
    pi = np.maximum(pi / pi.sum(), 1e-6)
    return np.asarray(pi / pi.sum(), dtype=np.float64)


def _filter_model(X: ExtendedModel) -> tuple[FloatArray, ...]:
    """No-jump and mean jump transitions of ``z = [x_bar; w]``: ``(F, G, H, F_jump, G_jump, H_jump)``."""
    N, _, _, na, nw = X.Gam_w.shape
    nz = na + nw
    Fz = np.zeros((*X.w.shape, nz, nz))
    Fz[..., :na, :na] = X.Phi
    Fz[..., :na, na:] = X.Gam_w
    Fz[..., na:, na:] = X.S_w
    Gz = np.concatenate([X.Gam, np.zeros((*X.w.shape, nw, X.Gam.shape[-1]))], axis=-2)
    Hz = np.concatenate([X.Href, np.zeros((*X.w.shape, nw, X.Href.shape[-1]))], axis=-2)
    pw = X.w / X.w.sum(axis=2, keepdims=True).clip(min=1e-300)  # weights given the mode pair
    mean = [np.einsum("ijq,ijq...->ij...", pw, T) for T in (Fz, Gz, Hz)]
    diag = np.arange(N)
    return (mean[0][diag, diag], mean[1][diag, diag], mean[2][diag, diag], *mean)


def _certificate(X: ExtendedModel, lq: LQDesign, N_w: FloatArray, F: FloatArray, Cm: FloatArray,
                 L: FloatArray, Pm: FloatArray) -> StabilityResult:
    """Mean-square test of ``[x_bar; e]``, ``e = z - z_hat``, in the held model (jump at the sample)."""
    N = F.shape[0]
    na, nz = lq.K.shape[2], F.shape[1]
    Kz = np.concatenate([lq.K, N_w], axis=2)
    C = np.zeros((N, N, 1, na + nz, na + nz))
    for i in range(N):
        Phi_cl = X.Phi[i, i, 0] + X.Gam[i, i, 0] @ lq.K[i]
        for j in range(N):
            C[i, j, 0, :na, :na] = Phi_cl
            C[i, j, 0, :na, na:] = -X.Gam[i, i, 0] @ Kz[i]
            C[i, j, 0, na:, na:] = (np.eye(nz) - L[j] @ Cm[j]) @ F[i]
    return ms_radius(C, Pm[:, :, None])


Q_X_STATE = 0.1
"""``q_x="auto"`` with ``observation="state"``: the residual of the measured state carries the model's
error, which must not be read as a disturbance (validation seeds: 1e-3 costs 1.024x ``jump-lq`` on
``perturbed-plant``, 0.1 costs 1.007x, with the disturbance tasks within 10 %)."""
Q_X_OUTPUT = 1e-3
"""``q_x="auto"`` with ``observation="output"``: the state is estimated from ``y`` through the model, and a
large process noise makes that estimate follow the noise (validation seeds of ``default`` with
``observation="output"``: 0.106 at 1e-3, 0.121 at 1e-2, 1.73 at 0.1)."""

D_HOLD = 1.0
"""Mean hold time (s) the random-walk model of ``d`` assumes (the env's ``"piecewise"`` disturbance)."""


def d_step(amplitude: float, dt: float, hold: float = D_HOLD) -> float:
    """Standard deviation per step of the random walk that models a piecewise-constant ``d``: a new
    value ``U(-a, a)`` about every ``hold`` s changes ``d`` by a variance of ``2 a^2 / 3`` per jump, so
    ``sqrt(2 a^2 dt / (3 hold))`` per step (0.082 for the default ``a = 1``, ``dt = 0.01``)."""
    a = nonneg("disturbance_amplitude", amplitude)
    return float(np.sqrt(2.0 * a**2 * check_dt(dt) / (3.0 * positive("hold", hold))))


def jump_lqg(plant: MJSPlant, dt: float, u_max: float = 100.0, e_scale: float = 10.0, r_u: float = 0.01,
             observation: str = "state", jumps: str = "within-step", nodes: int = WITHIN_STEP_NODES,
             disturbance_amplitude: float = 1.0, **options: Any) -> LQGDesign:
    """The ``jump-lqg`` design for ``plant`` sampled at ``dt`` with the env's cost weights.

    Parameters
    ----------
    plant : MJSPlant
        The nominal model.
    dt, u_max, e_scale, r_u : float
        The env's control interval and cost (``EnvConfig``).
    disturbance_amplitude : float
        The task's bound on ``d`` (``EnvConfig.disturbance_amplitude``): sets ``q_d="auto"``.
    observation : {"state", "output"}
        What the filter measures: ``x_bar``, or ``[y; xi]``.
    jumps : {"within-step", "held"}
        The sampled model of the Riccati design and of the filter's jump prediction.
    nodes : int
        Quadrature nodes in the jump time.
    **options
        Free choices, defaults :data:`LQG_DEFAULTS`: ``xi_weight``, ``r_scale``, ``q_x``, ``q_sigma``,
        ``q_d``, ``r_meas``, and ``horizon``: the episode's length in steps, for which the law is the
        time-varying optimum of the episode's cost (:mod:`baselines.lqg_horizon`), or ``"infinite"`` for
        the stationary law.

    Raises
    ------
    ValueError
        An unknown option or a bad value (named); a plant whose filter Riccati equation has no
        stabilizing solution (the disturbance model not detectable from the measurement).
    RuntimeError
        The Riccati iterations of the state feedback do not converge (from :func:`jump_lq_tracking`).
    """
    check_plant(plant)
    h = check_dt(dt)
    one_of("observation", observation, OBSERVATIONS)
    one_of("jumps", jumps, JUMP_MODELS)
    unknown = sorted(set(options) - set(LQG_DEFAULTS))
    if unknown:
        raise ValueError(f"jump_lqg: unknown option(s) {unknown}: expected some of {sorted(LQG_DEFAULTS)}")
    opts = {**LQG_DEFAULTS, **options}
    if opts["q_d"] == "auto":
        opts["q_d"] = d_step(disturbance_amplitude, h)
    if opts["q_x"] == "auto":
        opts["q_x"] = Q_X_STATE if observation == "state" else Q_X_OUTPUT
    for key in ("q_x", "q_sigma", "q_d"):
        nonneg(key, opts[key])
    positive("r_meas", opts["r_meas"])
    horizon = check_horizon(opts["horizon"])
    Q, R = lqg_weights(plant, h, u_max, e_scale, r_u * positive("r_scale", opts["r_scale"]),
                       opts["xi_weight"])
    lq, tracking = jump_lq_tracking(plant, h, u_max, Q=Q, R=R, jumps=jumps, nodes=nodes)
    X = extended_model(plant, h, jumps, nodes)
    M, N_w, residual = _disturbance_feedforward(X, lq)
    F, G, H, Fj, Gj, Hj = _filter_model(X)
    n, na, q = plant.n_states, plant.n_aug, plant.n_exo
    pd = plant.C_d.shape[2]
    Qz = np.diag(np.concatenate([np.full(n, opts["q_x"]), np.full(na - n, 1e-3 * opts["q_x"]),
                                 np.full(q, opts["q_sigma"]), np.full(pd, opts["q_d"])]) ** 2)
    Cm = _measurement(plant, observation)
    Rm = opts["r_meas"] ** 2 * np.eye(Cm.shape[1])
    Pm = jump_probabilities(plant.Pi, h)
    try:
        L = _coupled_filter(F, Cm, Qz, Rm, Pm, _stationary(Pm))
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"jump_lqg: the filter's Riccati equations have no solution for "
                         f"observation={observation!r}: {exc}") from exc
    ms = _certificate(X, lq, N_w, F, Cm, L, Pm)
    law = None
    if horizon != "infinite":
        A, B = extended_transitions(X.Phi, X.Gam, X.Gam_w, X.Href, X.S_w)
        stationary = np.concatenate([lq.K, N_w, tracking.N_ff], axis=2)
        law = horizon_law(A, B, X.w, step_weights(Q, tracking.X_bar, N_w.shape[-1]), R, int(horizon),
                          K_after=stationary)
    return LQGDesign(lq=lq, tracking=tracking, M=M, N_w=N_w, F=F, G=G, H=H, F_jump=Fj, G_jump=Gj,
                     H_jump=Hj, Cm=Cm, L=L, ms_stable=ms, residual=residual, observation=observation,
                     options={**opts, "horizon": horizon, "jumps": jumps, "nodes": int(nodes)}, law=law)


def check_horizon(horizon: Any) -> int | str:
    """``horizon``: a number of steps >= 1, or ``"infinite"``."""
    if horizon == "infinite":
        return "infinite"
    if isinstance(horizon, str):
        raise ValueError(f"horizon: expected a number of steps >= 1 or 'infinite', got {horizon!r}")
    return as_int("horizon", horizon, low=1)


RATES = ("auto", "task", "nominal")
NO_SWITCHING_JUMPS = 0.01
"""``rates="auto"`` designs for the task's rates when an episode expects fewer jumps than this."""


def task_plant(config: EnvConfig) -> MJSPlant:
    """``config.plant`` with the task's mean switching rates: ``Pi`` times the mean of
    ``config.rate_scale_range`` (the env's per-episode rate factor, drawn uniformly), or as it is."""
    if config.rate_scale_range is None:
        return config.plant
    lo, hi = config.rate_scale_range
    return config.plant.replace(Pi=config.plant.Pi * (0.5 * (lo + hi)))


def expected_jumps(plant: MJSPlant, duration: float) -> float:
    """Upper bound on the expected mode jumps in ``duration`` s: the largest exit rate times it."""
    return float(np.max(-np.diag(plant.Pi))) * float(duration)


def design_plant(config: EnvConfig, rates: str = "auto", duration: float = MAX_EPISODE_STEPS * 0.01,
                 horizon: int | str = MAX_EPISODE_STEPS) -> MJSPlant:
    """The plant ``jump-lqg`` is designed for: its switching rates are a design choice.

    ``"nominal"``: the model's ``Pi``. ``"task"``: the task's mean rates (:func:`task_plant`).
    ``"auto"`` (default): the task's rates for the episode-length law (``horizon`` a number of steps);
    for the stationary law (``horizon="infinite"``) the task's rates only where an episode of
    ``duration`` s expects fewer than :data:`NO_SWITCHING_JUMPS` jumps, the nominal ``Pi`` otherwise.

    Why the stationary law may not take the task's rates: it is the best for an infinite horizon, not
    for 10 s episodes. On the validation seeds (docs/jump-lqg.md) the stationary design for the true
    rates costs 1.39x ``jump-lq`` on ``fast-switching`` (x5) and, on ``disturbance-switching`` (x0.1),
    gives mode-1 gains that hedge so hard against a long stay in the unstable mode 2 that the first
    input asks for -370 against ``u_max`` 100. The episode-length law has no such trade: for the task's
    rates it is the optimum of the episode's own cost (0.83x ``jump-lq`` on ``fast-switching``).
    """
    one_of("rates", rates, RATES)
    task = task_plant(config)
    if rates == "task" or (rates == "auto" and horizon != "infinite"):
        return task
    if rates == "auto" and expected_jumps(task, duration) < NO_SWITCHING_JUMPS:
        return task
    return config.plant


@dataclass
class _LQGDecoded(Decoded):
    """Decoded observations plus the measurement vector of the filter."""

    meas: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))


class LQGPolicy(ModelPolicy):
    """``u_k = K_k,i [x_bar_hat; w_hat; y_h]`` (the episode law) or ``u = K_i x_bar_hat + N_w,i w_hat +
    N_ff,i y_h`` (``horizon="infinite"``) with the Kalman filter of :func:`jump_lqg`.

    Parameters
    ----------
    config : EnvConfig
        ``env.unwrapped.config``; ``observe_mode=True`` (``jump-lqg-hidden`` supplies a mode estimate);
        ``observation`` "state" or "output".
    design : LQGDesign
        For ``config.plant``, ``config.dt`` and ``config.observation``.
    at_jump : {"predict", "update"}
        Across a seen jump, keep the predicted disturbance estimate (default) or correct it from the
        step's residual as at any other step.
    sigma_prior : {"nominal", "zero"}
        Initial exosystem estimate: the nominal model's ``sigma0`` or zero (``d`` starts at 0, the
        plant state at the measurement, or at the nominal ``x0`` with ``observation="output"``).
    name : str
    """

    name = "jump-lqg"

    def __init__(self, config: EnvConfig, design: LQGDesign, at_jump: str = "predict",
                 sigma_prior: str = "nominal", name: str = "jump-lqg") -> None:
        super().__init__(config, need_state=False, need_mode=True)
        if not isinstance(design, LQGDesign):
            raise TypeError(f"design: expected an LQGDesign, got {type(design).__name__}")
        if design.observation != config.observation:
            raise ValueError(f"design: made for observation={design.observation!r}, but the env has "
                             f"observation={config.observation!r}")
        self.design = design
        self.at_jump = one_of("at_jump", at_jump, ("predict", "update"))
        self.sigma_prior = one_of("sigma_prior", sigma_prior, ("nominal", "zero"))
        self.name = str(name)
        p = self.plant
        self._na, self._p = p.n_aug, p.n_inputs
        self._nz = design.F.shape[1]
        self._Kz = np.concatenate([design.lq.K, design.N_w], axis=2)
        z0 = np.zeros(self._nz)
        z0[: p.n_states] = p.x0
        if self.sigma_prior == "nominal":
            z0[self._na: self._na + p.n_exo] = p.sigma0
        self._z0 = z0
        # Gain that leaves the disturbance estimate alone across a jump.
        self._L_jump = design.L.copy()
        if self.at_jump == "predict":
            self._L_jump[:, self._na:] = 0.0

    # state layout per env: z_hat (n_z) | u_prev (p) | mode_prev (1) | steps since the episode start (1)
    def _state_size(self) -> int:
        return self._nz + self._p + 2

    def decode(self, obs: FloatArray) -> _LQGDecoded:
        base = super().decode(obs)
        sl, sc = self._sl, self._scale
        if self.config.observation == "state":
            meas = base.x_bar
        else:
            meas = np.concatenate([obs[:, sl["y"]] * sc, obs[:, sl["xi"]] * sc], axis=1)
        return _LQGDecoded(x_bar=base.x_bar, y_h=base.y_h, mode=base.mode, meas=meas)

    def _reset_rows(self, state: FloatArray, rows: NDArray[np.bool_], obs: Decoded) -> None:
        na, nz = self._na, self._nz
        z = np.broadcast_to(self._z0, (int(rows.sum()), nz)).copy()
        if self.config.observation == "state":
            z[:, :na] = obs.x_bar[rows]
        else:
            z[:, self.plant.n_states:na] = obs.x_bar[rows, self.plant.n_states:]  # xi is measured
        state[rows, :nz] = z
        state[rows, nz: nz + self._p] = np.nan  # no previous input: the next call starts from the prior
        state[rows, -2] = obs.mode[rows]
        state[rows, -1] = 0.0

    def _control(self, state: FloatArray, obs: Decoded) -> FloatArray:
        meas = cast(_LQGDecoded, obs).meas  # our decode() made it
        d, nz, p = self.design, self._nz, self._p
        z = state[:, :nz]
        u_prev = state[:, nz: nz + p]
        i = state[:, -2].astype(np.int64)
        j = obs.mode
        fresh = np.isnan(u_prev[:, 0])
        moved = ~fresh
        if np.any(moved):
            zi, ui, ii, jj, yh = z[moved], u_prev[moved], i[moved], j[moved], obs.y_h[moved]
            pred = (d.F_jump[ii, jj] @ zi[:, :, None] + d.G_jump[ii, jj] @ ui[:, :, None]
                    + d.H_jump[ii, jj] @ yh[:, :, None])[:, :, 0]
            z[moved] = pred
        # Measurement update with the gain of the mode seen now (no correction of w across a jump).
        L = np.where((i != j)[:, None, None], self._L_jump[j], d.L[j])
        innov = meas - (d.Cm[j] @ z[:, :, None])[:, :, 0]
        z = z + (L @ innov[:, :, None])[:, :, 0]
        state[:, :nz] = z
        state[:, -2] = j
        if d.law is None:
            return (self._Kz[j] @ z[:, :, None] + d.tracking.N_ff[j] @ obs.y_h[:, :, None])[:, :, 0]
        k = state[:, -1].astype(np.int64)
        state[:, -1] += 1.0
        K = d.law.gain(k)[np.arange(len(j)), j]  # (B, p, n_zeta)
        zeta = np.concatenate([z, obs.y_h], axis=1)
        return (K @ zeta[:, :, None])[:, :, 0]

    def _applied_input(self, state: FloatArray, u: FloatArray) -> None:
        state[:, self._nz: self._nz + self._p] = u
