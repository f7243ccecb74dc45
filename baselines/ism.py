"""Integral sliding mode (ISM) controller of Shen, Zhang and Yi (2021), Section 4, with the errata.

Implemented equations (mode ``i = r_t``; ``x_bar = [x; xi]``; matrices of the augmented system (5))::

    surface (15), ERRATA 5 (h_hat(tau)) and 15 (s(0) = 0 by default):
        s(t)  = F_i (x_bar(t) - x_ref - I(t)),
        I(t)  = int_0^t (A_r x_bar + B_r u1 + C_r h_hat + H_r y_h) dtau
        x_ref = x_bar(0)  (surface="zero", no reaching phase)   or   0  (surface="printed", s(0) = F x_bar(0))
    nominal control (16):
        u1 = K_i x_bar + N_i y_h - K_h,i h_hat,   K_h,i = B-bar_i^+ C-bar_i   (N_i = 0 in the paper)
    switching control (18), ERRATA 6 (C-bar_i C-bar_i^T in the second term):
        u2 = -G_i s / ||s||       (switching="sign"),     -G_i s / max(||s||, phi)   (switching="boundary")
        G_i = alpha B_i^T F_i^T / ||B_i^T F_i^T||
              + epsilon (F_i B_i)^-1 F_i C_i C_i^T F_i^T / ||C_i^T F_i^T||
              + d_bound (F_i B_i)^-1 F_i C_d,i C_d,i^T F_i^T / ||C_d,i^T F_i^T||
    u = u1 + u2, clipped by the actuator at u_max.

The paper writes ``u1 = K_i x_bar``; its printed gains are stable only as ``u1 = -K_i x_bar`` (ERRATA 13),
so here ``K`` is always the gain of ``u1 = +K x_bar`` and the caller passes ``-K_printed`` for the stable
reading. ``F_i`` defaults to ``B-bar_i^+`` (so ``F_i B-bar_i = I``, ``s`` is in input units times seconds
and ``s' = u2 + B^+ (C e_h + C_d d)`` on the plant); ``"transpose"`` (``B-bar_i^T``) or an explicit
array are accepted, and ``F_i B-bar_i`` must be nonsingular.

Discretization. The policy keeps ``J = x_bar - x_ref - I`` (so ``s = F_i J``), which obeys
``J' = B-bar (u - u1) + C-bar (h - h_hat) + C-bar_d d``. Over interval k (mode i at its start, ``u`` the
applied input and ``u1`` held) the increment of (15) is evaluated with the observer's reconstruction of
``x_bar(t)`` (disturbance-free model response plus a linear correction, see :mod:`baselines.observer`),
which gives, with ``r = x_bar_{k+1} - Phi_i x_bar_k - Gamma_w,i [u; y_h]`` the one-step residual::

    J_{k+1} = J_k + (I - dt/2 A-bar_i) r + dt B-bar_i (u - u1)
              - dt/2 C-bar_i V_i (sigma_hat_k + sigma_hat_{k+1})

exact for the model-determined part of the path and the held inputs, trapezoid on ``h_hat`` and on the
disturbance-driven part: second order overall (tested). ``s`` jumps at a mode jump only through
``F_i`` (``J`` is continuous), see ERRATA 15. The saturation deficit ``u - u1`` enters through the
applied input, so the surface sees exactly what the actuator did.

For ``p = 1`` (the paper's plant) ``s^T F_i B_i u2 = -(alpha |F_i B_i| + epsilon ||F_i C_i|| +
d_bound ||F_i C_d,i||) |s|`` with the sign law, which is what (25) needs. For ``p > 1`` the printed
structure of (18) does not dominate the disturbance terms in general (new erratum, see
docs/controller.md); the tests cover ``p = 1``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.observer import DisturbanceObserver
from baselines.policy import Decoded, ModelPolicy
from mjs_env._checks import as_bool, nonneg, one_of, positive
from mjs_env.plant import MJSPlant
from mjs_env.settings import EnvConfig

__all__ = ["SWITCHING", "SURFACES", "ISMPolicy", "surface_matrices", "switching_gains"]

FloatArray = NDArray[np.float64]
SWITCHING = ("boundary", "sign")
SURFACES = ("zero", "printed")


def surface_matrices(plant: MJSPlant, F: str | ArrayLike = "pinv") -> FloatArray:
    """The surface matrices F-bar_i, shape (N, p, n + n_y), with ``F_i B-bar_i`` checked nonsingular.

    Parameters
    ----------
    plant : MJSPlant
    F : "pinv", "transpose" or array_like (N, p, n + n_y)
        ``"pinv"``: ``F_i = B-bar_i^+`` (``F_i B_i = I``); ``"transpose"``: ``F_i = B-bar_i^T``.

    Raises
    ------
    ValueError
        Unknown choice, wrong shape, or ``F_i B-bar_i`` singular (condition number above 1e12).
    """
    B = plant.B_bar
    N, na, p = B.shape
    if isinstance(F, str):
        if F == "pinv":
            Fm = np.linalg.pinv(B)
        elif F == "transpose":
            Fm = np.transpose(B, (0, 2, 1)).copy()
        else:
            raise ValueError(f"F: expected 'pinv', 'transpose' or an array of shape ({N}, {p}, {na}), "
                             f"got {F!r}")
    else:
        Fm = np.array(F, dtype=np.float64)
        if Fm.shape != (N, p, na):
            raise ValueError(f"F: expected shape ({N}, {p}, {na}) (modes, inputs, n + n_y), got {Fm.shape}")
        if not np.all(np.isfinite(Fm)):
            raise ValueError("F: every entry must be finite")
    for i in range(N):
        FB = Fm[i] @ B[i]
        cond = np.linalg.cond(FB)
        if not np.isfinite(cond) or cond > 1e12:
            raise ValueError(f"F: F-bar_{i} B-bar_{i} must be nonsingular (the surface (15) needs it), got "
                             f"F B = {FB.tolist()} with condition number {cond:.3g} in mode {i}")
    return np.asarray(Fm, dtype=np.float64)


def _unit_gain(M: FloatArray) -> float:
    """``1 / ||M||_2``, or 0 for a zero matrix (that term of (18) then vanishes)."""
    nrm = float(np.linalg.norm(M, 2))
    return 1.0 / nrm if nrm > 0.0 else 0.0


def switching_gains(plant: MJSPlant, F: FloatArray, alpha: float, epsilon: float,
                    d_bound: float) -> FloatArray:
    """The matrices G_i of ``u2 = -G_i s / ||s||`` (18, ERRATA 6), shape (N, p, p)."""
    B, C, Cd = plant.B_bar, plant.C_bar, plant.C_d_bar
    N, p = B.shape[0], B.shape[2]
    G = np.empty((N, p, p))
    for i in range(N):
        FB_inv = np.linalg.inv(F[i] @ B[i])
        BF = B[i].T @ F[i].T
        CF = C[i].T @ F[i].T
        CdF = Cd[i].T @ F[i].T
        G[i] = (alpha * BF * _unit_gain(BF)
                + epsilon * FB_inv @ F[i] @ C[i] @ CF * _unit_gain(CF)
                + d_bound * FB_inv @ F[i] @ Cd[i] @ CdF * _unit_gain(CdF))
    return G


class ISMPolicy(ModelPolicy):
    """Disturbance observer + integral sliding mode controller as an SB3-style stateful policy.

    Parameters
    ----------
    config : EnvConfig
        ``env.unwrapped.config``; needs ``observation="state"`` and ``observe_mode=True`` (the gains,
        the surface and the observer are mode-dependent; no mode estimate is attempted: a clear
        ``ValueError`` is raised otherwise).
    L : array_like (N, q, n + n_y)
        Observer gains.
    K : array_like (N, p, n + n_y)
        Nominal gains, convention ``u1 = +K x_bar`` (pass ``-PRINTED_K`` for the paper's stable reading).
    feedforward : array_like (N, p, n_y), optional
        Reference feedforward of the nominal control: ``u1 += feedforward_i y_h`` (e.g. ``U_i - K_i X_i``
        of the steady state ``x_ss = X_i y_h``, ``u_ss = U_i y_h``, see
        :func:`baselines.linear.steady_state_maps`); default 0 (the paper's (16)).
    F : "pinv", "transpose" or array_like (N, p, n + n_y)
        Surface matrices, see :func:`surface_matrices`.
    alpha : float
        Reaching gain of (18) (> 0), input units; default 1.
    epsilon : float
        Assumed bound on ``||h - h_hat||`` (Assumption 3), default 1.
    d_bound : float
        Bound on ``||d||`` used by the third term of (18), default 1 (the paper's normalization).
    switching : "boundary" or "sign"
        Boundary-layer law (default) or the pure sign law of (18).
    boundary_width : float
        Boundary-layer width ``phi`` in units of ``s`` (input units times seconds with F = B^+),
        default 0.05: inside it the law is linear with time constant ``phi / G`` (about 5 control steps
        on the paper plant), wide enough that the sampled loop does not chatter.
    surface : "zero" or "printed"
        ``s(0) = 0`` (default, ERRATA 15) or the printed ``s(0) = F x_bar(0)``.
    reinit_at_jumps : bool
        Keep ``sigma_hat`` continuous at jumps (default, ERRATA 14).
    unseen_jump_factor : float or None
        Residual test for jumps the mode samples cannot show (``i -> j -> i`` inside one interval, same
        mode at both ends). The unexplained residual of an interval
        (:meth:`~baselines.observer.DisturbanceObserver.unexplained_residual`) is compared with this
        factor times the most that ``||h - h_hat|| <= epsilon`` (Assumption 3) and ``||d|| <= d_bound``
        allow (:meth:`~baselines.observer.DisturbanceObserver.residual_bound`). An isolated outlier is
        treated as a jump interval: its residual is not injected into the observer and the surface
        takes the nominal increment; a second outlier in a row is injected as usual (the estimate, not
        the mode path, is then what is off). Default 1 (exactly the bounds); None turns the test off
        (the paper has no such test).
    sigma_hat0 : "zero" or "omega0"
        Initial estimate: ``sigma_hat(0) = 0`` (default) or the printed ``omega(0) = 0``, i.e.
        ``sigma_hat(0) = -L_i x_bar(0)``.
    name : str
        Label used in reports.

    Attributes
    ----------
    last_h_hat : (n_envs, p_h) disturbance estimate at the last observation.
    last_s, last_u1, last_u2 : (n_envs, p) sliding variable and control parts at the last observation.
    observer : DisturbanceObserver
    """

    name = "ism"

    def __init__(
        self,
        config: EnvConfig,
        L: ArrayLike,
        K: ArrayLike,
        feedforward: ArrayLike | None = None,
        F: str | ArrayLike = "pinv",
        alpha: float = 1.0,
        epsilon: float = 1.0,
        d_bound: float = 1.0,
        switching: str = "boundary",
        boundary_width: float = 0.05,
        surface: str = "zero",
        reinit_at_jumps: bool = True,
        sigma_hat0: str = "zero",
        name: str = "ism",
        unseen_jump_factor: float | None = 1.0,
    ) -> None:
        super().__init__(config, need_state=True, need_mode=True)
        plant = self.plant
        N, p, na = plant.n_modes, plant.n_inputs, plant.n_aug
        Km = np.array(K, dtype=np.float64)
        if Km.shape != (N, p, na):
            raise ValueError(f"K: expected shape ({N}, {p}, {na}) (modes, inputs, n + n_y), got {Km.shape}")
        if not np.all(np.isfinite(Km)):
            raise ValueError("K: every entry must be finite")
        ny = plant.n_outputs
        ff = np.zeros((N, p, ny)) if feedforward is None else np.array(feedforward, dtype=np.float64)
        if ff.shape != (N, p, ny) or not np.all(np.isfinite(ff)):
            raise ValueError(f"feedforward: expected a finite array of shape ({N}, {p}, {ny}), "
                             f"got {ff.shape}")
        one_of("switching", switching, SWITCHING)
        one_of("surface", surface, SURFACES)
        if sigma_hat0 not in ("zero", "omega0"):
            raise ValueError(f"sigma_hat0: expected 'zero' or 'omega0', got {sigma_hat0!r}")
        self.name = str(name)
        self.K, self.feedforward = Km, ff
        self.alpha = positive("alpha", alpha)
        self.epsilon = nonneg("epsilon", epsilon)
        self.d_bound = nonneg("d_bound", d_bound)
        self.switching = switching
        self.boundary_width = positive("boundary_width", boundary_width)
        self.surface = surface
        self.sigma_hat0 = sigma_hat0
        self.observer = DisturbanceObserver(plant, L, self.dt, reinit_at_jumps=as_bool("reinit_at_jumps",
                                                                                    reinit_at_jumps))
        self.unseen_jump_factor = None if unseen_jump_factor is None else positive("unseen_jump_factor",
                                                                                   unseen_jump_factor)
        # Per mode, the residual above which an interval is taken to contain an unseen jump.
        bound = self.observer.residual_bound(self.epsilon, self.d_bound)
        self._jump_threshold = (np.full(N, np.inf) if self.unseen_jump_factor is None
                                else self.unseen_jump_factor * bound)
        self.F = surface_matrices(plant, F)
        self.G = switching_gains(plant, self.F, self.alpha, self.epsilon, self.d_bound)
        self.K_h = np.linalg.pinv(plant.B_bar) @ plant.C_bar  # B-bar^+ C-bar, (N, p, p_h)
        q, ny, ph = plant.n_exo, plant.n_outputs, plant.n_h
        # State layout per env: started flag | sigma_hat | J | x_prev | u_prev | u1_prev | mode_prev |
        # outlier_prev (the last interval's residual failed the test).
        sizes = [("started", 1), ("sigma", q), ("J", na), ("x_prev", na), ("u_prev", p), ("u1_prev", p),
                 ("mode_prev", 1), ("outlier_prev", 1)]
        self._slots: dict[str, slice] = {}
        k = 0
        for key, size in sizes:
            self._slots[key] = slice(k, k + size)
            k += size
        self._k = k
        self._lin = slice(self._slots["sigma"].start, self._slots["u1_prev"].stop)
        self._T = self._update_matrices()
        self._R = self._output_matrices()
        self._q, self._na, self._ph, self._p = q, na, ph, p
        self.last_h_hat: FloatArray = np.zeros((1, ph))
        self.last_s: FloatArray = np.zeros((1, p))
        self.last_u1: FloatArray = np.zeros((1, p))
        self.last_u2: FloatArray = np.zeros((1, p))
        self.last_unseen_jump = np.zeros(1, dtype=bool)

    def _update_matrices(self) -> FloatArray:
        """Per mode i (at the start of the interval), ``[sigma_hat; J]_{k+1} = T_i v`` with
        ``v = [sigma_hat, J, x_prev, u_prev, u1_prev, x, y_h]_k``: the observer step and the surface
        update in one product (the hot path of every evaluation)."""
        plant, ob, dt = self.plant, self.observer, self.dt
        N, q, na, p, ny = plant.n_modes, plant.n_exo, plant.n_aug, plant.n_inputs, plant.n_outputs
        A, B = plant.A_bar, plant.B_bar
        CV = plant.C_bar @ plant.V  # C-bar_i V_i: h_hat = V_i sigma_hat inside the integral (ERRATA 5)
        cols = np.cumsum([0, q, na, na, p, p, na, ny])
        sig, Jc, xp, up, u1p, xc, yc = (slice(a, b) for a, b in zip(cols[:-1], cols[1:], strict=True))
        T = np.zeros((N, q + na, cols[-1]))
        for i in range(N):
            T[i, :q, sig] = ob.S_sig[i]
            T[i, :q, xp] = ob.S_x0[i]
            T[i, :q, up] = ob.S_u[i]
            T[i, :q, xc] = ob.S_x1[i]
            T[i, :q, yc] = ob.S_y[i]
            half = 0.5 * dt * CV[i]
            P = np.eye(na) - 0.5 * dt * A[i]  # r enters as (I - dt/2 A) r
            Gu, Gy = ob.Gamma_w[i][:, :p], ob.Gamma_w[i][:, p:]
            T[i, q:, sig] = -half @ (np.eye(q) + ob.S_sig[i])
            T[i, q:, Jc] = np.eye(na)
            T[i, q:, xp] = -P @ ob.Phi[i] - half @ ob.S_x0[i]
            T[i, q:, up] = -P @ Gu + dt * B[i] - half @ ob.S_u[i]
            T[i, q:, u1p] = -dt * B[i]
            T[i, q:, xc] = P - half @ ob.S_x1[i]
            T[i, q:, yc] = -P @ Gy - half @ ob.S_y[i]
        return T

    def _output_matrices(self) -> FloatArray:
        """Per current mode j, ``[h_hat; u1 - N_j y_h; s] = R_j [sigma_hat, J, x]``."""
        plant = self.plant
        N, q, na, p, ph = plant.n_modes, plant.n_exo, plant.n_aug, plant.n_inputs, plant.n_h
        R = np.zeros((N, ph + 2 * p, q + 2 * na))
        for j in range(N):
            V = plant.V[j]
            R[j, :ph, :q] = V
            R[j, ph : ph + p, :q] = -self.K_h[j] @ V
            R[j, ph : ph + p, q + na :] = self.K[j]
            R[j, ph + p :, q : q + na] = self.F[j]
        return R

    def _state_size(self) -> int:
        return self._k

    def _reset_rows(self, state: FloatArray, rows: NDArray[np.bool_], obs: Decoded) -> None:
        state[rows] = 0.0  # "started" = 0: the next _control call initializes these rows

    def switching_control(self, s: FloatArray, mode: NDArray[np.int64]) -> FloatArray:
        """``u2`` of (18) for a batch of sliding variables ``s`` (n_envs, p)."""
        norm = np.linalg.norm(s, axis=1, keepdims=True)
        if self.switching == "sign":
            den = np.where(norm > 0.0, norm, 1.0)  # sign(0) = 0: s = 0 gives u2 = 0
        else:
            den = np.maximum(norm, self.boundary_width)
        return -np.einsum("bij,bj->bi", self.G[mode], s) / den

    def _propagate(self, state: FloatArray, x: FloatArray, y_h: FloatArray,
                   mode: NDArray[np.int64]) -> None:
        """Advance observer and surface integral over the last interval (rows already started)."""
        sl, q, na = self._slots, self._q, self._na
        m0 = state[:, sl["mode_prev"]][:, 0].astype(np.int64)
        v = np.concatenate([state[:, self._lin], x, y_h], axis=1)
        jumped = m0 != mode
        unseen = np.zeros_like(jumped)
        if self.unseen_jump_factor is not None:
            # Same mode at both ends, but a residual far beyond what |h - h_hat| <= epsilon and
            # |d| <= d_bound allow: a jump and a jump back inside the interval (or a gross model error).
            # Its residual must not reach the observer (it would wreck sigma_hat, as a seen jump would).
            # Only an isolated outlier is skipped: a residual that stays large means the estimate is off
            # (|h - h_hat| > epsilon, e.g. while it converges, or a model error), and the observer must
            # then keep correcting, so the second outlier in a row is injected as usual.
            res = self.observer.unexplained_residual(v[:, :q], state[:, sl["x_prev"]], x,
                                                     state[:, sl["u_prev"]], y_h, m0)
            outlier = ~jumped & (res > self._jump_threshold[m0])
            unseen = outlier & (state[:, sl["outlier_prev"]][:, 0] < 0.5)
            state[:, sl["outlier_prev"]] = outlier[:, None]
            jumped = jumped | unseen
        self.last_unseen_jump = unseen
        new = (self._T[m0] @ v[:, :, None])[:, :, 0]
        if np.any(jumped):
            # A jump inside the interval: its residual is dominated by the unknown jump instant, so it
            # is not used (see DisturbanceObserver.update): the observer predicts with the exosystem and
            # the surface takes the nominal increment dt B (u - u1), as if h_hat and d were exact.
            mj, vj = m0[jumped], v[jumped]
            new[jumped, :q] = self.observer.update(vj[:, :q], state[jumped, sl["x_prev"]], x[jumped],
                                                   state[jumped, sl["u_prev"]], y_h[jumped], mj, mode[jumped],
                                                   predict_only=unseen[jumped])
            du = state[jumped, sl["u_prev"]] - state[jumped, sl["u1_prev"]]
            new[jumped, q:] = vj[:, q : q + na] + self.dt * (self.plant.B_bar[mj] @ du[:, :, None])[:, :, 0]
        state[:, 1 : 1 + q + na] = new

    def _control(self, state: FloatArray, obs: Decoded) -> FloatArray:
        sl, q, na, ph, p = self._slots, self._q, self._na, self._ph, self._p
        x, y_h, mode = obs.x_bar, obs.y_h, obs.mode
        started = state[:, 0] > 0.5
        if np.all(started):
            self._propagate(state, x, y_h, mode)
        else:
            if np.any(started):
                sub = state[started]
                self._propagate(sub, x[started], y_h[started], mode[started])
                state[started] = sub
            fresh = ~started
            if self.sigma_hat0 == "omega0":
                state[fresh, sl["sigma"]] = -(self.observer.L[mode[fresh]] @ x[fresh][:, :, None])[:, :, 0]
            else:
                state[fresh, sl["sigma"]] = 0.0
            # J(0) = x_bar(0) - x_ref: 0 for s(0) = 0, x_bar(0) for the printed s(0) = F x_bar(0).
            state[fresh, sl["J"]] = 0.0 if self.surface == "zero" else x[fresh]
            state[fresh, 0] = 1.0
        w = np.concatenate([state[:, 1 : 1 + q + na], x], axis=1)
        out = (self._R[mode] @ w[:, :, None])[:, :, 0]
        h_hat = out[:, :ph]
        u1 = out[:, ph : ph + p] + (self.feedforward[mode] @ y_h[:, :, None])[:, :, 0]
        s = out[:, ph + p :]
        u2 = self.switching_control(s, mode)
        state[:, sl["x_prev"]] = x
        state[:, sl["u1_prev"]] = u1
        state[:, sl["mode_prev"]] = mode[:, None]
        self.last_h_hat, self.last_s, self.last_u1, self.last_u2 = h_hat, s, u1, u2
        return u1 + u2

    def _applied_input(self, state: FloatArray, u: FloatArray) -> None:
        state[:, self._slots["u_prev"]] = u
