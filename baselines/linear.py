"""Linear state-feedback policies: printed gains, jump-aware LQ, per-mode LQR, and the zero input.

Every linear policy applies, in mode ``i`` (the observed mode)::

    u = K_i x_bar + N_i y_h,        N_i = U_i - K_i [X_i; 0]    (reference feedforward, optional)

(``jump-lq`` replaces this ``N_i`` by the exact reference term of the jump system, docs/jump-lq.md),
with ``x_ss = X_i y_h``, ``u_ss = U_i y_h`` the equilibrium of mode i with ``D_i x_ss = y_h``
(:func:`steady_state_maps`), so that ``u = u_ss + K_i (x_bar - [x_ss; 0])``: the loop regulates about the
per-mode steady state instead of making the integral wind up to supply it (DESIGN-NOTES 3). The
feedforward is linear in the observed ``y_h``, so it follows a randomized reference. Gains use the
convention ``u = +K x_bar``; the paper's printed gains are stable as ``u = -K_printed x_bar``
(ERRATA 13). The policies are memoryless.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.policy import Decoded, ModelPolicy
from mjs_env._checks import one_of
from mjs_env.plant import MJSPlant
from mjs_env.settings import EnvConfig

__all__ = ["REFERENCES", "LinearPolicy", "ZeroPolicy", "jump_lq_policy", "per_mode_lqr_policy",
           "printed_gains_policy", "steady_state_maps"]

FloatArray = NDArray[np.float64]


def steady_state_maps(plant: MJSPlant) -> tuple[FloatArray, FloatArray]:
    """``(X, U)`` with ``x_ss = X_i y_h`` and ``u_ss = U_i y_h`` per mode, shapes (N, n, n_y), (N, p, n_y).

    Columns are :meth:`MJSPlant.steady_state` for unit references (the equilibrium is linear in y_h).
    """
    N, n, p, ny = plant.n_modes, plant.n_states, plant.n_inputs, plant.n_outputs
    X, U = np.zeros((N, n, ny)), np.zeros((N, p, ny))
    for i in range(N):
        for k in range(ny):
            x_ss, u_ss = plant.steady_state(i, np.eye(ny)[k])
            X[i, :, k], U[i, :, k] = x_ss, u_ss
    return X, U


def reference_feedforward(plant: MJSPlant, K: FloatArray) -> FloatArray:
    """``N_i = U_i - K_i [X_i; 0]``, shape (N, p, n_y), so ``u = K x_bar + N y_h`` is ``u_ss`` at ``x_ss``."""
    X, U = steady_state_maps(plant)
    X_aug = np.concatenate([X, np.zeros((plant.n_modes, plant.n_outputs, plant.n_outputs))], axis=1)
    return U - K @ X_aug


def _gain_stack(name: str, value: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    arr = np.array(value, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape} (modes, inputs, n + n_y), got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every entry must be finite")
    return arr


class LinearPolicy(ModelPolicy):
    """``u = K_i x_bar + N_i y_h`` in the observed mode i (memoryless).

    Parameters
    ----------
    config : EnvConfig
        ``env.unwrapped.config``; needs ``observation="state"`` and ``observe_mode=True``.
    K : array_like (N, p, n + n_y)
        Gains, convention ``u = +K x_bar``.
    feedforward : "steady_state", None or array_like (N, p, n_y)
        ``N_i``: ``"steady_state"`` for :func:`reference_feedforward`, None for none.
    name : str
        Label used in reports.
    """

    def __init__(self, config: EnvConfig, K: ArrayLike, feedforward: str | ArrayLike | None = None,
                 name: str = "linear") -> None:
        super().__init__(config, need_state=True, need_mode=True)
        plant = self.plant
        N, p, na, ny = plant.n_modes, plant.n_inputs, plant.n_aug, plant.n_outputs
        self.K = _gain_stack("K", K, (N, p, na))
        if feedforward is None:
            self.feedforward: FloatArray = np.zeros((N, p, ny))
        elif isinstance(feedforward, str):
            if feedforward != "steady_state":
                raise ValueError(f"feedforward: expected 'steady_state', None or an array, "
                                 f"got {feedforward!r}")
            self.feedforward = reference_feedforward(plant, self.K)
        else:
            self.feedforward = _gain_stack("feedforward", feedforward, (N, p, ny))
        self.name = str(name)

    def _control(self, state: FloatArray, obs: Decoded) -> FloatArray:
        m = obs.mode
        return (self.K[m] @ obs.x_bar[:, :, None] + self.feedforward[m] @ obs.y_h[:, :, None])[:, :, 0]


class ZeroPolicy(ModelPolicy):
    """``u = 0`` (reads nothing but the batch size; works with any observation)."""

    name = "zero"

    def __init__(self, config: EnvConfig) -> None:
        super().__init__(config, need_state=False, need_mode=False)

    def decode(self, obs: FloatArray) -> Decoded:
        n = obs.shape[0]
        return Decoded(x_bar=np.zeros((n, 0)), y_h=np.zeros((n, 0)), mode=np.zeros(n, dtype=np.int64))

    def _control(self, state: FloatArray, obs: Decoded) -> FloatArray:
        return np.zeros((obs.mode.shape[0], self.plant.n_inputs))


def printed_gains_policy(config: EnvConfig, sign: float = -1.0) -> LinearPolicy:
    """Plain ``u = sign * K_printed x_bar`` (no observer, no ISM, no feedforward); ``sign=-1`` is stable."""
    from baselines.printed import PRINTED_K

    if sign not in (-1.0, 1.0):
        raise ValueError(f"sign: expected -1 or +1, got {sign!r}")
    return LinearPolicy(config, sign * PRINTED_K, feedforward=None, name="printed-gains")


def _lq_policy(config: EnvConfig, design: Any, name: str) -> LinearPolicy:
    return LinearPolicy(config, design.K, feedforward="steady_state", name=name)


REFERENCES = ("value", "feedforward")


def jump_lq_policy(config: EnvConfig, reference: str = "value", **kwargs: Any) -> LinearPolicy:
    """Jump-aware LQ (coupled Riccati on the sampled plant), ``u = K_i x_bar + N_i y_h``.

    Parameters
    ----------
    config : EnvConfig
    reference : {"value", "feedforward"}
        ``"value"`` (the ``jump-lq`` baseline): the exact reference terms of the jump system, from the
        affine part of the coupled Riccati value function, with the weights chosen on validation seeds
        (:func:`baselines.riccati.jump_lq_tracking`, docs/jump-lq.md). ``"feedforward"`` (the
        ``jump-lq-ff`` baseline, this project's design before the exact terms): the per-mode
        steady-state feedforward (:func:`reference_feedforward`) with
        :func:`baselines.riccati.default_weights`.
    **kwargs
        Go to :func:`baselines.riccati.jump_lq_tracking` or :func:`baselines.riccati.jump_lq`
        (``Q``, ``R``, ``tol``, ``max_iter``).
    """
    from baselines.riccati import jump_lq, jump_lq_tracking

    if one_of("reference", reference, REFERENCES) == "value":
        design, terms = jump_lq_tracking(config.plant, config.dt, config.u_max, **kwargs)
        return LinearPolicy(config, design.K, feedforward=terms.N_ff, name="jump-lq")
    return _lq_policy(config, jump_lq(config.plant, config.dt, **kwargs), "jump-lq-ff")


def per_mode_lqr_policy(config: EnvConfig, **kwargs: Any) -> LinearPolicy:
    """Per-mode LQR that ignores the jumps, with the steady-state feedforward."""
    from baselines.riccati import per_mode_lqr

    return _lq_policy(config, per_mode_lqr(config.plant, config.dt, **kwargs), "lqr-per-mode")
