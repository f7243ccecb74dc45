"""Disturbance observer (6) of Shen, Zhang and Yi (2021), with the errata, sampled on the control grid.

Continuous-time form (ERRATA 2: the reference term is ``H-bar_i y_h``)::

    h_hat     = V_i sigma_hat
    sigma_hat = omega - L_i x_bar
    omega'    = L_i (A-bar_i x_bar + B-bar_i u + H-bar_i y_h) + (W_i + L_i C-bar_i V_i)(omega - L_i x_bar)

so that ``e_sigma = sigma - sigma_hat`` obeys ``e_sigma' = (W_i + L_i C-bar_i V_i) e_sigma + L_i C-bar_d,i d``
between jumps (7).

Sampling. ``omega`` is linear with inputs ``x_bar(t)``, ``u`` and ``y_h``::

    omega' = W_L omega + M x_bar(t) + L (B-bar u + H-bar y_h),   W_L = W + L C-bar V,  M = L A-bar - W_L L

``u`` and ``y_h`` are held over a control interval, so their contribution is integrated exactly. ``x_bar``
is only known at the sample instants. Between them it is reconstructed as the model's disturbance-free
response plus a linear correction that meets the next sample (a model-based first-order hold)::

    x_bar(s) = x_nom(s) + (s / dt) r,   x_nom(s) = e^{A s} x_bar_k + int_0^s e^{A r} dr (B u + H y_h),
    r = x_bar_{k+1} - x_nom(dt)          (the one-step residual: the effect of h and d)

and the integral is then evaluated exactly (block matrix exponentials). The reconstruction is exact for
the part of the path fixed by ``x_bar_k`` and the held inputs; only the disturbance-driven part
``int_0^s e^{A (s-r)} (C-bar h + C-bar_d d) dr`` is approximated linearly, with error
``O(dt^2 max|d/dt (C h + C_d d)|)`` on the interval. Hence: exact when ``h`` and ``d`` vanish, local
error ``O(dt^3)`` and global error ``O(dt^2)`` (second order) otherwise, with a constant set by how fast
the disturbance varies, not by the plant's (fast, large) transient. The update of interval k is made
when observation k+1 arrives, which keeps it causal. The tests measure the order.

Jumps (ERRATA 14). The state kept is ``sigma_hat`` itself, so re-initializing ``omega = sigma_hat +
L_j x_bar`` at a jump to mode j, which keeps ``sigma_hat`` continuous, is simply "keep ``sigma_hat``".
The literal reading of (6) (``omega`` continuous, so ``sigma_hat`` jumps by ``(L_i - L_j) x_bar``) is
available with ``reinit_at_jumps=False``. The env reports the mode at sample instants only, so a jump
inside an interval is seen at its end; the interval is propagated with the mode at its start.

References
----------
H. Shen, X. Zhang, Y. Yi, Electronics 10(9):1075, 2021, Section 3 and ERRATA 2, 3, 14.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from baselines._plant_checks import check_dt
from mjs_env._checks import as_bool
from mjs_env.plant import MJSPlant

__all__ = ["DisturbanceObserver", "foh_integrals", "place_gains"]

FloatArray = NDArray[np.float64]


def foh_integrals(A: FloatArray, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(Ad, G0, G1)`` with ``Ad = expm(A dt)``, ``G0 = int_0^dt expm(A (dt-s)) ds`` and
    ``G1 = int_0^dt expm(A (dt-s)) s/dt ds`` (one block exponential, Van Loan).

    ``int_0^dt expm(A (dt-s)) (f0 + (f1 - f0) s/dt) ds = (G0 - G1) f0 + G1 f1``.
    """
    n = A.shape[0]
    big = np.zeros((3 * n, 3 * n))
    big[:n, :n] = A * dt
    big[:n, n : 2 * n] = np.eye(n) * dt
    big[n : 2 * n, 2 * n :] = np.eye(n)  # (1/dt) * dt: the ramp s/dt
    E = expm(big)
    return E[:n, :n], E[:n, n : 2 * n], E[:n, 2 * n :]


def place_gains(plant: MJSPlant, poles: ArrayLike) -> FloatArray:
    """Observer gains L_i with ``eig(W_i + L_i C-bar_i V_i) = poles`` in every mode (pole placement).

    An alternative to the LMI (8) when a prescribed estimation rate is wanted. The injection
    ``l_i = L_i C-bar_i`` is placed on the pair (W_i, V_i) (observable by Assumption 1, ERRATA 4) and
    ``L_i = l_i C-bar_i^+`` is its minimum-norm lift (only ``L_i C-bar_i`` matters, ERRATA 3).

    Parameters
    ----------
    plant : MJSPlant
    poles : array_like (q,)
        Desired eigenvalues (a complex pair as conjugates), real parts < 0.
    """
    from scipy.signal import place_poles

    P = np.asarray(poles)
    if P.shape != (plant.n_exo,):
        raise ValueError(f"poles: expected shape ({plant.n_exo},), got {P.shape}")
    out = []
    for i in range(plant.n_modes):
        gain = place_poles(plant.W[i].T, plant.V[i].T, P).gain_matrix
        out.append(-gain.T @ np.linalg.pinv(plant.C_bar[i]))
    return np.array(out)


def _coupled_integrals(W_L: FloatArray, M: FloatArray, A: FloatArray, Bw: FloatArray,
                       dt: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(Phi, Gamma_w, E_x, E_w)`` of ``o' = W_L o + M x``, ``x' = A x + Bw w``, ``w' = 0`` over ``dt``:
    ``x(dt) = Phi x(0) + Gamma_w w`` and, from ``o(0) = 0``, ``o(dt) = E_x x(0) + E_w w`` (Van Loan)."""
    q, na, nw = W_L.shape[0], A.shape[0], Bw.shape[1]
    big = np.zeros((q + na + nw, q + na + nw))
    big[:q, :q] = W_L
    big[:q, q : q + na] = M
    big[q : q + na, q : q + na] = A
    big[q : q + na, q + na :] = Bw
    E = expm(big * dt)
    return (E[q : q + na, q : q + na], E[q : q + na, q + na :], E[:q, q : q + na], E[:q, q + na :])


class DisturbanceObserver:
    """Sampled disturbance observer (6) with mode-dependent gains, batched over envs.

    Parameters
    ----------
    plant : MJSPlant
        The plant model (augmented matrices of (5), ERRATA 1 applied).
    L : array_like, shape (N, q, n + n_y)
        Observer gains L_i. Only ``L_i C-bar_i`` enters the error dynamics (ERRATA 3).
    dt : float
        Control interval, s.
    reinit_at_jumps : bool
        Keep ``sigma_hat`` continuous at a jump (default, ERRATA 14) instead of ``omega``.

    Attributes
    ----------
    W_L : ndarray (N, q, q)
        Error dynamics ``W_i + L_i C-bar_i V_i`` of (7).
    Phi, Gamma_w : ndarray (N, n_aug, n_aug), (N, n_aug, p + n_y)
        Exact disturbance-free one-interval map ``x_bar_{k+1} = Phi x_bar_k + Gamma_w [u; y_h]``.
    """

    def __init__(self, plant: MJSPlant, L: ArrayLike, dt: float, reinit_at_jumps: bool = True) -> None:
        if not isinstance(plant, MJSPlant):
            raise TypeError(f"plant: expected an MJSPlant, got {type(plant).__name__}")
        N, q, na = plant.n_modes, plant.n_exo, plant.n_aug
        Lm = np.array(L, dtype=np.float64)
        if Lm.shape != (N, q, na):
            raise ValueError(f"L: expected shape ({N}, {q}, {na}) (modes, exosystem states, n + n_y), "
                             f"got {np.shape(L)}")
        if not np.all(np.isfinite(Lm)):
            raise ValueError("L: every entry must be finite")
        self.plant, self.L, self.dt = plant, Lm, check_dt(dt)
        self.reinit_at_jumps = as_bool("reinit_at_jumps", reinit_at_jumps)
        A, B, C, H = plant.A_bar, plant.B_bar, plant.C_bar, plant.H_bar
        V, W = plant.V, plant.W
        self.W_L = W + Lm @ C @ V
        M = Lm @ A - self.W_L @ Lm
        p, ny = plant.n_inputs, plant.n_outputs
        Bw = np.concatenate([B, H], axis=2)  # held inputs w = [u, y_h]
        nw = p + ny
        self.S_sig = np.empty((N, q, q))
        self.S_x0 = np.empty((N, q, na))
        self.S_x1 = np.empty((N, q, na))
        self.S_w = np.empty((N, q, nw))
        self.Phi = np.empty((N, na, na))
        self.Gamma_w = np.empty((N, na, nw))
        for i in range(N):
            Ad, G0, G1 = foh_integrals(self.W_L[i], self.dt)
            Phi, Gw, Ex, Ew = _coupled_integrals(self.W_L[i], M[i], A[i], Bw[i], self.dt)
            self.Phi[i], self.Gamma_w[i] = Phi, Gw
            # omega_{k+1} = Ad omega_k + Ex x_k + Ew w + G0 L Bw w + G1 M r,  r = x_{k+1} - Phi x_k - Gw w;
            # sigma_hat = omega - L x_bar.
            self.S_sig[i] = Ad
            self.S_x0[i] = Ad @ Lm[i] + Ex - G1 @ M[i] @ Phi
            self.S_x1[i] = G1 @ M[i] - Lm[i]
            self.S_w[i] = Ew + G0 @ Lm[i] @ Bw[i] - G1 @ M[i] @ Gw
        self.W_d = np.stack([expm(Wi * self.dt) for Wi in W])  # exosystem over one interval
        # Held-input response of the plant over one interval, G0_i = int_0^dt expm(A_i s) ds: a constant h
        # moves x_bar by G0 C-bar h, a constant d by G0 C-bar_d d (for the residual test).
        G0s = np.stack([foh_integrals(A[i], self.dt)[1] for i in range(N)])
        self.Gamma_h = G0s @ C  # (N, n_aug, p_h)
        self.Gamma_d = G0s @ plant.C_d_bar  # (N, n_aug, p_d)
        self.S_u = self.S_w[:, :, :p]
        self.S_y = self.S_w[:, :, p:]
        self.V = V

    def poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``W_i + L_i C-bar_i V_i`` per mode, shape (N, q) (complex)."""
        return np.asarray(np.linalg.eigvals(self.W_L))

    def step(self, sigma_hat: FloatArray, x0: FloatArray, x1: FloatArray, u: FloatArray,
             y_h: FloatArray, mode: NDArray[np.int64]) -> FloatArray:
        """``sigma_hat`` at the next sample from the interval's end points (batched, leading n_envs axis).

        ``x0``, ``x1``: ``x_bar`` at the start and end of the interval; ``u`` the applied (held) input;
        ``mode`` the mode at the start of the interval.
        """
        w = np.concatenate([u, y_h], axis=1)
        return (np.einsum("bij,bj->bi", self.S_sig[mode], sigma_hat)
                + np.einsum("bij,bj->bi", self.S_x0[mode], x0)
                + np.einsum("bij,bj->bi", self.S_x1[mode], x1)
                + np.einsum("bij,bj->bi", self.S_w[mode], w))

    def residual_bound(self, epsilon: float, d_bound: float) -> FloatArray:
        """Per mode, ``||Gamma_h,i|| epsilon + ||Gamma_d,i|| d_bound`` (N,): the largest one-step residual
        left once ``h_hat`` is accounted for, when ``||h - h_hat|| <= epsilon`` (Assumption 3) and
        ``||d|| <= d_bound`` are held over the interval (2-norms)."""
        nh = np.array([np.linalg.norm(G, 2) for G in self.Gamma_h])
        nd = np.array([np.linalg.norm(G, 2) if G.size else 0.0 for G in self.Gamma_d])
        return np.asarray(nh * epsilon + nd * d_bound, dtype=np.float64)

    def unexplained_residual(self, sigma_hat: FloatArray, x0: FloatArray, x1: FloatArray, u: FloatArray,
                             y_h: FloatArray, mode: NDArray[np.int64]) -> FloatArray:
        """``||x_bar_1 - Phi_i x_bar_0 - Gamma_w,i [u; y_h] - Gamma_h,i V_i sigma_hat||`` per row (n_envs,).

        What the model, the held inputs and the current estimate do not explain of the last interval in
        mode ``mode``: the effect of ``h - h_hat`` and ``d``, or of a jump the samples did not show.
        """
        w = np.concatenate([u, y_h], axis=1)
        r = (x1 - np.einsum("bij,bj->bi", self.Phi[mode], x0) - np.einsum("bij,bj->bi", self.Gamma_w[mode], w)
             - np.einsum("bij,bj->bi", self.Gamma_h[mode] @ self.V[mode], sigma_hat))
        return np.asarray(np.linalg.norm(r, axis=1), dtype=np.float64)

    def update(self, sigma_hat: FloatArray, x0: FloatArray, x1: FloatArray, u: FloatArray,
               y_h: FloatArray, mode0: NDArray[np.int64], mode1: NDArray[np.int64],
               predict_only: NDArray[np.bool_] | None = None) -> FloatArray:
        """``sigma_hat`` at the next sample, with the mode observed at both ends of the interval.

        Where ``mode0 == mode1`` (and not ``predict_only``): :meth:`step`. Where they differ, a jump
        happened at an unknown instant inside the interval; the residual of that interval is dominated
        by the unknown switching time (``O(||A_i - A_j|| ||x_bar|| dt)``, far above the disturbance), so
        it is not used: ``sigma_hat`` is predicted with the exosystem, ``expm(W_i dt) sigma_hat``, then
        :meth:`at_jump` applies. One sample of information is lost per jump. ``predict_only`` marks
        further rows treated the same way: intervals whose residual shows a jump the mode samples did
        not (``i -> j -> i`` inside one interval, see :class:`baselines.ism.ISMPolicy`).
        """
        out = self.step(sigma_hat, x0, x1, u, y_h, mode0)
        jumped = mode0 != mode1
        if predict_only is not None:
            jumped = jumped | predict_only
        if np.any(jumped):
            pred = np.einsum("bij,bj->bi", self.W_d[mode0[jumped]], sigma_hat[jumped])
            out[jumped] = self.at_jump(pred, x1[jumped], mode0[jumped], mode1[jumped])
        return out

    def at_jump(self, sigma_hat: FloatArray, x_bar: FloatArray, mode_from: NDArray[np.int64],
                mode_to: NDArray[np.int64]) -> FloatArray:
        """``sigma_hat`` after a jump ``mode_from -> mode_to`` (rows without a jump are unchanged)."""
        if self.reinit_at_jumps:
            return sigma_hat
        # omega continuous: sigma_hat_new = omega - L_j x = sigma_hat + (L_i - L_j) x.
        return sigma_hat + np.einsum("bij,bj->bi", self.L[mode_from] - self.L[mode_to], x_bar)

    def h_hat(self, sigma_hat: FloatArray, mode: NDArray[np.int64]) -> FloatArray:
        """``h_hat = V_i sigma_hat``, shape (n_envs, p_h)."""
        return np.einsum("bij,bj->bi", self.V[mode], sigma_hat)
