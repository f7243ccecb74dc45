"""Hidden-mode track: a causal mode estimate (sampled Wonham / HMM filter) driving a mode-observing policy.

With ``observe_mode=False`` the env drops the one-hot mode from the observation. The policies here
estimate the mode from what the observation and the nominal model (:class:`~mjs_env.settings.EnvConfig`)
give, never from ``info``, and hand the maximum a posteriori (MAP) mode to a mode-observing baseline
(``jump-lq``, ``ism``, ``ism-lq``) built for the same config with ``observe_mode=True``.

What the estimator reads (``observation="state"``), physical units (observation times ``obs_scale``):
the plant state ``x_k``, the tracking error ``e_k = D_r x_k - y_h`` and the reference ``y_h``, all at
the end of step k (mode ``r_k``), plus the input ``u_{k-1}`` it applied itself. So it sees the
measured output ``y_k = e_k + y_h = D_{r_k} x_k``.

The filter (N modes, ``alpha_k(j) = P(r_k = j | observations up to k)``, in logarithms)::

    prior          alpha_0(j)  ∝ pi0_j L_out,0(j),    pi0 = w e_{mode0} + (1 - w) pi   (pi: stationary law)
    recursion      alpha_k(j)  ∝ L_out,k(j) sum_i alpha_{k-1}(i) P_ij L_dyn,k(i, j),    P = expm(Pi dt)
    estimate       r_hat_k     = argmax_j alpha_k(j)

Output equation (the mode's output matrix applied to the observed state against the observed output;
it identifies the mode exactly wherever ``(D_i - D_j) x_k`` is larger than the float32 rounding of
the observation)::

    rho_k(j)    = y_k - D_j x_k
    L_out,k(j)  = exp(-1/2 min(||rho_k(j) / s_k(j)||^2, chi2_max)),
    s_k(j)      = 2 * 2^-24 (|e_k| + |y_h| + |D_j| |x_k|)  (+ 1e-12)   (two float32 roundings' bound)

One-step prediction under the exact ZOH discretization (the disturbances unknown but bounded,
``||h|| <= h_bound``, ``||d||_inf <= disturbance_bound``; ``w = [h; d]`` held over the step). For
``i = j`` mode i holds over the step; for ``i != j`` the jump happens at ``s dt`` for a node s of
``jump_nodes`` (the jump instant is uniform given one jump, so its likelihood is averaged over the
nodes, a midpoint quadrature)::

    [[Phi_i(h), Gamma_i(h), G_i(h)], [0, I, 0], [0, 0, I]] = expm([[A_i, B_i, [C_i, C_d,i]], 0, 0] h)
    (Phi, Gamma, G)_ii   = (Phi_i, Gamma_i, G_i)(dt)
    (Phi, Gamma, G)_ijs  = (Phi_j(b) Phi_i(a), Phi_j(b) Gamma_i(a) + Gamma_j(b), Phi_j(b) G_i(a) + G_j(b)),
                           a = s dt, b = dt - a
    nu          = x_k - Phi x_{k-1} - Gamma u_{k-1}
    S           = G diag(h_bound^2, disturbance_bound^2) G^T + diag(f^2)
    f           = model_rtol dt (|A| |x_{k-1}| + |B| |u_{k-1}|) + 2^-23 (|x_k| + |Phi| |x_{k-1}|)
                  (|A|, |B|: entrywise, the larger of modes i and j)
    L_dyn       = det(S)^-1/2 exp(-1/2 min(nu^T S^-1 nu, chi2_max))       per hypothesis
    L_dyn,k(i, j) = L_dyn of (i, i)     or     mean over s of L_dyn of (i, j, s)

``S`` is the covariance of a zero-mean disturbance whose entries have standard deviation equal to their
bounds, so for the true hypothesis and an exact model ``nu^T S^-1 nu <= 1 + p_d`` (2 on the paper plant)
whatever the disturbance within its bounds; ``f`` absorbs the model's relative error (default 5 %, the
``perturbed-plant`` scenario's size) and the float32 rounding of ``x``. The cap ``chi2_max`` (default
50, about 7 standard deviations) makes one outlying step (a disturbance larger than assumed, a model
error, a jump between the nodes) cost at most ``chi2_max / 2`` nats instead of annihilating a
hypothesis for good; it also bounds how fast the output equation overrides the prior: one step with
the wrong mode's ``chi2`` at the cap outweighs a transition probability down to ``exp(-25)``.

``observation="output"`` (only ``y, xi, e, y_h``) is refused: ``y`` and ``e`` are the same measurement,
so the output equation says nothing, a residual filter over the output would need a bank of state
observers per mode, and every mode-observing baseline needs ``x`` anyway.

With ``observe_mode=True`` the observed mode entries are dropped and the mode is estimated all the
same, so the hidden-mode policies run (and can be checked against the mode-observing ones) on every
scenario.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from baselines.policy import ModelPolicy
from baselines.stability import jump_probabilities
from mjs_env._checks import as_bool, as_float, one_of, positive
from mjs_env.settings import EnvConfig

__all__ = ["HIDDEN_BASELINES", "HiddenModePolicy", "ModeEstimator", "hidden_mode_policy"]

FloatArray = NDArray[np.float64]

# Name of the hidden-mode policy -> name of the mode-observing baseline it drives.
HIDDEN_BASELINES: dict[str, str] = {
    "jump-lq-hidden": "jump-lq",
    "jump-lqg-hidden": "jump-lqg",
    "jump-lqg-stationary-hidden": "jump-lqg-stationary",
    "ism-hidden": "ism",
    "ism-lq-hidden": "ism-lq",
}

_EPS32 = 2.0**-24  # half an ulp of float32, relative: the rounding of every observation entry
_S_ATOL = 1e-12  # absolute floor of the output-equation scale (physical units)


def _check_estimator_config(config: object, who: str) -> EnvConfig:
    if not isinstance(config, EnvConfig):
        raise TypeError(f"{who}: config: expected an mjs_env.EnvConfig (env.unwrapped.config), "
                        f"got {type(config).__name__}")
    if config.observation != "state":
        raise ValueError(
            f"{who}: config.observation: expected 'state' (the mode estimate needs the plant state x: "
            f"with 'output', y and e are one measurement, so the output equation identifies nothing, and "
            f"every mode-observing baseline needs x), got {config.observation!r}")
    return config


class ModeEstimator:
    """Causal MAP estimate of the mode of a batch of envs, from their observations and the nominal model.

    See the module docstring for the equations. The estimator is stateless itself: every per-env
    quantity lives in a state array of :attr:`state_size` floats per env (the SB3 convention), updated
    in place.

    Parameters
    ----------
    config : EnvConfig
        ``env.unwrapped.config`` (nominal model); needs ``observation="state"``.
    disturbance_bound : float
        Assumed bound on ``||d||_inf`` (>= 0), default 1 (the env's default amplitude).
    h_bound : float or None
        Assumed bound on ``||h||`` (>= 0); None (default): ``max_i ||V_i||_2 ||sigma0||``, exact when
        every ``W_i + W_i^T`` is negative semidefinite (the paper's exosystems: ``||sigma||`` never grows).
    model_rtol : float
        Relative error of the model's ``A_i``, ``B_i`` (>= 0), default 0.05.
    chi2_max : float
        Cap of each squared normalized residual (> 0), default 50.
    mode0_weight : float
        Prior of the first observation: ``mode0_weight`` on the nominal initial mode ``plant.mode0``, the
        rest spread as the stationary law (in [0, 1], default 0.5: the nominal mode is the likeliest,
        a random initial mode is not ruled out).
    jump_nodes : tuple of float
        Where in a step a jump ``i -> j`` may happen, as fractions of ``dt`` in (0, 1]: the likelihood of a
        step with a jump is averaged over them (a quadrature over the jump instant, which is uniform given
        one jump). Default: the 4-node midpoint rule ``(0.125, 0.375, 0.625, 0.875)``; ``(1.0,)`` explains
        every step by its start mode alone (the jump at the end of the step).
    use_output : bool
        Use the output equation (default True).
    use_dynamics : bool
        Use the one-step prediction residual (default True). At least one source must be used.

    Attributes
    ----------
    P : (N, N) transition matrix ``expm(Pi dt)``.
    Phi, Gamma, G : ZOH matrices per mode, shapes (N, n, n), (N, n, p), (N, n, p_h + p_d).
    """

    def __init__(self, config: EnvConfig, disturbance_bound: float = 1.0, h_bound: float | None = None,
                 model_rtol: float = 0.05, chi2_max: float = 50.0, mode0_weight: float = 0.5,
                 jump_nodes: tuple[float, ...] = (0.125, 0.375, 0.625, 0.875), use_output: bool = True,
                 use_dynamics: bool = True) -> None:
        self.config = _check_estimator_config(config, "ModeEstimator")
        plant = config.plant
        self.plant = plant
        self.dt = float(config.dt)
        self.disturbance_bound = as_float("disturbance_bound", disturbance_bound, low=0.0)
        if h_bound is None:
            v_norm = max(float(np.linalg.norm(V, 2)) for V in plant.V)
            h_bound = v_norm * float(np.linalg.norm(plant.sigma0))
        self.h_bound = as_float("h_bound", h_bound, low=0.0)
        self.model_rtol = as_float("model_rtol", model_rtol, low=0.0)
        self.chi2_max = positive("chi2_max", chi2_max)
        self.mode0_weight = as_float("mode0_weight", mode0_weight, low=0.0, high=1.0)
        if isinstance(jump_nodes, (str, bytes)) or not isinstance(jump_nodes, (tuple, list)):
            raise TypeError(f"jump_nodes: expected a tuple of fractions in (0, 1], got {jump_nodes!r}")
        if len(jump_nodes) == 0:
            raise ValueError("jump_nodes: expected at least one fraction in (0, 1] (1: the jump at the end "
                             "of the step), got ()")
        self.jump_nodes = tuple(as_float(f"jump_nodes[{k}]", v, low=0.0, high=1.0, strict_low=True)
                                for k, v in enumerate(jump_nodes))
        self.use_output = as_bool("use_output", use_output)
        self.use_dynamics = as_bool("use_dynamics", use_dynamics)
        if not (self.use_output or self.use_dynamics):
            raise ValueError("use_output, use_dynamics: expected at least one of them True (the estimator "
                             "needs a source of evidence), got both False")
        N, n, p, ny = plant.n_modes, plant.n_states, plant.n_inputs, plant.n_outputs
        self.n_modes, self._n, self._p, self._ny = N, n, p, ny
        self.P = jump_probabilities(plant.Pi, self.dt)
        with np.errstate(divide="ignore"):
            self._logP = np.log(self.P)  # -inf for impossible transitions
            pi0 = np.clip(plant.stationary_distribution(), 0.0, None)
            prior = (1.0 - self.mode0_weight) * pi0 / pi0.sum()
            prior[plant.mode0] += self.mode0_weight
            self._log_prior = np.log(prior)
        # Exact ZOH of x' = A x + B u + [C, C_d] w with u and w held (Van Loan), over a whole step and
        # over the pieces of a step split by a jump at each quadrature node.
        self.Phi, self.Gamma, self.G = self._zoh(self.dt)
        w_var = np.concatenate([np.full(plant.n_h, self.h_bound**2),
                                np.full(plant.n_d, self.disturbance_bound**2)])
        # Hypotheses for one step: (i, i) over the whole step, and (i, j), i != j, with the jump at s dt
        # for every node s (a = s dt, b = dt - a):
        #     x_k = Phi_j(b) (Phi_i(a) x + Gamma_i(a) u + G_i(a) w) + Gamma_j(b) u + G_j(b) w.
        hyp: list[tuple[int, int]] = [(i, i) for i in range(N)]
        mats = [(self.Phi[i], self.Gamma[i], self.G[i], np.abs(plant.A[i]), np.abs(plant.B[i]))
                for i in range(N)]
        pieces = {s: (self._zoh(s * self.dt), self._zoh((1.0 - s) * self.dt)) for s in self.jump_nodes}
        for i in range(N):
            for j in range(N):
                if i == j or self.P[i, j] == 0.0:
                    continue
                for s in self.jump_nodes:
                    (Pa, Ga, Wa), (Pb, Gb, Wb) = pieces[s]
                    hyp.append((i, j))
                    mats.append((Pb[j] @ Pa[i], Pb[j] @ Ga[i] + Gb[j], Pb[j] @ Wa[i] + Wb[j],
                                 np.maximum(np.abs(plant.A[i]), np.abs(plant.A[j])),
                                 np.maximum(np.abs(plant.B[i]), np.abs(plant.B[j]))))
        self._hyp = np.array(hyp, dtype=np.int64)  # (H, 2): start mode, end mode
        self._Phi_h = np.stack([m[0] for m in mats])
        self._Gamma_h = np.stack([m[1] for m in mats])
        G_h = np.stack([m[2] for m in mats])
        self._S_w = np.einsum("hak,k,hbk->hab", G_h, w_var, G_h)  # (H, n, n)
        self._absA_h = np.stack([m[3] for m in mats])
        self._absB_h = np.stack([m[4] for m in mats])
        self._absPhi_h = np.abs(self._Phi_h)
        # log of the quadrature weight of each hypothesis within its pair (1 for (i, i), 1/nodes else).
        counts = np.zeros((N, N))
        for i, j in hyp:
            counts[i, j] += 1
        self._log_w = -np.log(counts[self._hyp[:, 0], self._hyp[:, 1]])
        self._pairs = [(i, j, np.flatnonzero((self._hyp[:, 0] == i) & (self._hyp[:, 1] == j)))
                       for i in range(N) for j in range(N) if counts[i, j] > 0]
        self._absD = np.abs(plant.D)
        # State layout per env: started | log alpha (N) | x_prev (n) | u_prev (p).
        self._sl = {"started": slice(0, 1), "log_alpha": slice(1, 1 + N), "x_prev": slice(1 + N, 1 + N + n),
                    "u_prev": slice(1 + N + n, 1 + N + n + p)}
        self._size = 1 + N + n + p

    @property
    def state_size(self) -> int:
        """Floats of state per env."""
        return self._size

    # ----------------------------------------------------------- likelihoods
    def output_loglik(self, x: FloatArray, y: FloatArray, y_h: FloatArray, e: FloatArray) -> FloatArray:
        """``log L_out(j)`` per env and mode, shape (B, N), for physical ``x`` (B, n), ``y = e + y_h``."""
        D = self.plant.D  # (N, ny, n)
        rho = y[:, None, :] - np.einsum("jon,bn->bjo", D, x)  # (B, N, ny)
        s = (2.0 * _EPS32 * (np.abs(e)[:, None, :] + np.abs(y_h)[:, None, :]
                             + np.einsum("jon,bn->bjo", self._absD, np.abs(x))) + _S_ATOL)
        chi2 = np.sum((rho / s) ** 2, axis=2)
        return -0.5 * np.minimum(chi2, self.chi2_max)

    def _zoh(self, h: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Phi, Gamma, G)`` per mode over ``h`` seconds, shapes (N, n, n), (N, n, p), (N, n, p_h + p_d)."""
        plant = self.plant
        N, n, p = plant.n_modes, plant.n_states, plant.n_inputs
        nw = plant.n_h + plant.n_d
        Phi, Gamma, G = np.empty((N, n, n)), np.empty((N, n, p)), np.empty((N, n, nw))
        for i in range(N):
            big = np.zeros((n + p + nw, n + p + nw))
            big[:n, :n] = plant.A[i]
            big[:n, n : n + p] = plant.B[i]
            big[:n, n + p :] = np.concatenate([plant.C[i], plant.C_d[i]], axis=1)
            E = expm(big * h)
            Phi[i], Gamma[i], G[i] = E[:n, :n], E[:n, n : n + p], E[:n, n + p :]
        return Phi, Gamma, G

    def dynamics_loglik(self, x_prev: FloatArray, u_prev: FloatArray, x: FloatArray) -> FloatArray:
        """``log L_dyn(i, j)`` per env, start mode i and end mode j, shape (B, N, N): the step
        ``x_prev -> x`` with mode i held (i = j) or a jump i -> j inside the step (the likelihood averaged
        over the jump instants ``jump_nodes``); -inf where ``P_ij = 0``."""
        nu = x[:, None, :] - (np.einsum("hab,nb->nha", self._Phi_h, x_prev)
                              + np.einsum("hab,nb->nha", self._Gamma_h, u_prev))  # (B, H, n)
        f = (self.model_rtol * self.dt * (np.einsum("hab,nb->nha", self._absA_h, np.abs(x_prev))
                                          + np.einsum("hab,nb->nha", self._absB_h, np.abs(u_prev)))
             + 2.0 * _EPS32 * (np.abs(x)[:, None, :]
                               + np.einsum("hab,nb->nha", self._absPhi_h, np.abs(x_prev)))
             + _S_ATOL)
        n = self._n
        S = self._S_w[None, :, :, :] + f[:, :, :, None] * f[:, :, None, :] * np.eye(n)  # (B, H, n, n)
        sol = np.linalg.solve(S, nu[..., None])[..., 0]
        chi2 = np.einsum("bha,bha->bh", nu, sol)
        _, logdet = np.linalg.slogdet(S)
        ll_h = -0.5 * (np.minimum(chi2, self.chi2_max) + logdet) + self._log_w  # (B, H)
        B, N = x.shape[0], self.n_modes
        out = np.full((B, N, N), -np.inf)
        for i, j, idx in self._pairs:
            v = ll_h[:, idx]
            m = np.max(v, axis=1)
            out[:, i, j] = m + np.log(np.sum(np.exp(v - m[:, None]), axis=1))
        return out

    # ------------------------------------------------------------ recursion
    def reset(self, state: FloatArray, rows: NDArray[np.bool_]) -> None:
        """Mark the envs ``rows`` as starting an episode: their next :meth:`update` uses the prior."""
        state[rows] = 0.0

    def update(self, state: FloatArray, x: FloatArray, y_h: FloatArray, e: FloatArray) -> FloatArray:
        """Fold the new observation into ``state`` (in place); return the posterior ``alpha_k`` (B, N).

        Parameters
        ----------
        state : (B, state_size)
        x, y_h, e : (B, n), (B, n_y), (B, n_y)
            Physical plant state, reference and tracking error of the observation at step k.
        """
        sl = self._sl
        started = state[:, 0] > 0.5
        y = e + y_h
        log_alpha = np.empty((x.shape[0], self.n_modes))
        ll_out = (self.output_loglik(x, y, y_h, e) if self.use_output
                  else np.zeros((x.shape[0], self.n_modes)))
        fresh = ~started
        if np.any(fresh):
            log_alpha[fresh] = self._log_prior[None, :] + ll_out[fresh]
        if np.any(started):
            # log sum_i exp(log alpha_{k-1}(i) + log P_ij + log L_dyn(i, j)), stabilized by the largest term.
            terms = state[started, sl["log_alpha"]][:, :, None] + self._logP[None, :, :]
            if self.use_dynamics:
                terms = terms + self.dynamics_loglik(state[started, sl["x_prev"]],
                                                     state[started, sl["u_prev"]], x[started])
            m = np.max(terms, axis=(1, 2), keepdims=True)  # finite: the largest alpha with P_ii > 0
            with np.errstate(divide="ignore"):
                pred = np.log(np.sum(np.exp(terms - m), axis=1)) + m[:, 0, :]
            log_alpha[started] = pred + ll_out[started]
        log_alpha -= np.max(log_alpha, axis=1, keepdims=True)
        alpha = np.exp(log_alpha)
        alpha /= alpha.sum(axis=1, keepdims=True)
        state[:, sl["log_alpha"]] = np.log(np.maximum(alpha, 1e-300))
        state[:, sl["x_prev"]] = x
        state[:, 0] = 1.0
        return alpha

    def applied_input(self, state: FloatArray, u: FloatArray) -> None:
        """Store the physical input applied over the next step (B, p)."""
        state[:, self._sl["u_prev"]] = u


class HiddenModePolicy(ModelPolicy):
    """A mode-observing policy driven by the :class:`ModeEstimator`'s MAP mode (SB3 predictor protocol).

    Parameters
    ----------
    config : EnvConfig
        ``env.unwrapped.config`` (``observation="state"``; ``observe_mode`` either way: an observed mode
        is dropped and estimated like a hidden one).
    inner : str
        The mode-observing baseline, one of ``jump-lq``, ``ism``, ``ism-lq``, built by
        :func:`baselines.registry.make_baseline` for ``dataclasses.replace(config, observe_mode=True)``.
    estimator : dict, optional
        Keywords of :class:`ModeEstimator`.
    name : str, optional
        Label (default ``inner + "-hidden"``).
    **inner_kwargs
        Keywords of the inner baseline.

    A :class:`~baselines.policy.ModelPolicy` (the config checks, the decoding and ``state_size``) whose
    :meth:`predict` composes the estimator and the inner policy's own ``predict``.

    Attributes
    ----------
    inner_policy : the mode-observing policy.
    estimator : ModeEstimator
    last_mode_hat : (n_envs,) the MAP mode of the last call.
    last_probabilities : (n_envs, N) the posterior of the last call.
    """

    def __init__(self, config: EnvConfig, inner: str, make_inner: Callable[..., Any],
                 estimator: dict[str, Any] | None = None, name: str | None = None,
                 **inner_kwargs: Any) -> None:
        who = f"{inner}-hidden" if isinstance(inner, str) else "HiddenModePolicy"
        _check_estimator_config(config, who)
        one_of("inner", inner, tuple(HIDDEN_BASELINES.values()))
        if estimator is not None and not isinstance(estimator, dict):
            raise TypeError(f"estimator: expected a dict of ModeEstimator keywords or None, "
                            f"got {estimator!r}")
        super().__init__(config, need_state=True, need_mode=False)
        self.name = str(name) if name is not None else who
        self.estimator = ModeEstimator(config, **dict(estimator or {}))
        self.inner_config = dataclasses.replace(config, observe_mode=True)
        self.inner_policy = make_inner(inner, self.inner_config, **inner_kwargs)
        self._base_dim = self._sl["y_h"].stop  # the entries before the (dropped) mode
        self._k_est = self.estimator.state_size
        self._k_inner = int(getattr(self.inner_policy, "state_size", 0))
        self.last_mode_hat: NDArray[np.int64] = np.zeros(1, dtype=np.int64)
        self.last_probabilities: FloatArray = np.zeros((1, self.estimator.n_modes))

    def _state_size(self) -> int:
        """Floats of state per env: the estimator's, then the inner policy's."""
        return self._k_est + self._k_inner

    @property
    def last_h_hat(self) -> Any:
        """The inner policy's disturbance estimate of the last call (None if it has none)."""
        return getattr(self.inner_policy, "last_h_hat", None)

    def _act(self, obs: FloatArray, st: FloatArray, starts: NDArray[np.bool_]
             ) -> tuple[NDArray[np.float32], FloatArray]:
        """The estimator's mode for the inner policy, then the inner policy's action: ``st`` holds the
        estimator's state, then the inner policy's (updated in place and returned)."""
        B = obs.shape[0]
        est = st[:, : self._k_est]
        if np.any(starts):
            self.estimator.reset(est, starts)
        sl, sc = self._sl, self._scale
        alpha = self.estimator.update(est, obs[:, sl["x"]] * sc, obs[:, sl["y_h"]] * sc, obs[:, sl["e"]] * sc)
        mode_hat = np.argmax(alpha, axis=1)
        onehot = np.zeros((B, self.estimator.n_modes))
        onehot[np.arange(B), mode_hat] = 1.0
        inner_obs = np.concatenate([obs[:, : self._base_dim], onehot], axis=1)
        inner_state = st[:, self._k_est :] if self._k_inner else None
        action, new_inner = self.inner_policy.predict(inner_obs, state=inner_state, episode_start=starts)
        action = np.asarray(action, dtype=np.float32)
        # The input the env applies: clip(a, -1, 1) * u_max of the float32 action.
        self.estimator.applied_input(est, np.clip(action.astype(np.float64), -1.0, 1.0) * self.u_max)
        st[:, : self._k_est] = est
        if self._k_inner:
            st[:, self._k_est :] = new_inner
        self.last_mode_hat, self.last_probabilities = mode_hat, alpha
        return action, st


def hidden_mode_policy(name: str, config: EnvConfig, make_inner: Callable[..., Any],
                       **kwargs: Any) -> HiddenModePolicy:
    """Build the hidden-mode policy ``name`` (a key of :data:`HIDDEN_BASELINES`) for ``config``.

    ``make_inner(inner_name, config, **kw)`` builds the mode-observing baseline (the registry passes
    :func:`baselines.registry.make_baseline`; injected, so this module does not import the registry
    that registers it). ``kwargs``: ``estimator=dict(...)`` for :class:`ModeEstimator`, the rest for
    the inner baseline.
    """
    one_of("name", name, tuple(HIDDEN_BASELINES))
    return HiddenModePolicy(config, HIDDEN_BASELINES[name], make_inner, name=name, **kwargs)
