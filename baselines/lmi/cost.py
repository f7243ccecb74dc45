"""The guaranteed-cost objective of the controller LMI: :class:`GuaranteedCost`, :func:`cost_directions`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mjs_env._checks import nonneg, positive
from mjs_env.plant import MJSPlant

FloatArray = NDArray[np.float64]

__all__ = ["GuaranteedCost", "cost_directions"]


@dataclass(frozen=True)
class GuaranteedCost:
    """Weights of the guaranteed-cost (H2-type) criterion that chooses ``K`` inside LMI (30).

    With ``z = x_bar - x_bar_eq,r`` the deviation from the closed loop's equilibrium of the current mode,
    the env's stage cost is ``(e/10)^2 + 0.01 (u/u_max)^2`` with ``e = D-bar_r z``. The bound certifies,
    for the undisturbed coupled loop ``z' = (A-bar_r + B-bar_r K_r) z``::

        E int_0^inf (z^T C_z,r^T C_z,r z + u_weight |K_r z|^2) dt  <=  z(0)^T P_r(0) z(0),
        C_z,i = [sqrt(e_weight) D-bar_i; sqrt(xi_weight) E_xi]    (E_xi selects the integral states)

    whenever ``sym(P_i A_cl,i) + sum_j pi_ij P_j + C_z,i^T C_z,i + u_weight K_i^T K_i < 0`` (the generator
    of ``z^T P_r z`` is below minus the stage cost); in ``Q_i = P_i^-1`` these are the extra columns of
    (30) (Schur complement). The objective is ``sum_i tr(G_i^T P_i G_i)`` with the directions of
    :func:`cost_directions`: the initial deviation of the plant state from its mode's equilibrium, and,
    weighted by the expected number of jumps in ``horizon`` seconds, the jump of that equilibrium at each
    switch.

    Attributes
    ----------
    e_weight : float
        Weight of ``|e|^2`` (the env's ``1/10^2``).
    xi_weight : float
        Weight of ``|xi|^2`` (the integral of ``e``). The env does not charge it; it must be > 0 for the
        bound to be finite and it sets the speed of the integral action (the design parameter searched
        on validation seeds, docs/synthesis.md).
    u_weight : float
        Weight of ``|u|^2`` (the env's is ``0.01 / u_max^2 = 1e-6``; a larger one keeps the gains and
        the sampled loop moderate).
    horizon : float
        Seconds over which jumps are counted in the objective (the episode length).
    """

    e_weight: float = 0.01
    xi_weight: float = 3.0
    u_weight: float = 1e-4
    horizon: float = 10.0

    def __post_init__(self) -> None:
        positive("e_weight", self.e_weight)
        positive("xi_weight", self.xi_weight)
        positive("u_weight", self.u_weight)
        nonneg("horizon", self.horizon)

    def output_matrix(self, plant: MJSPlant, mode: int) -> FloatArray:
        """``C_z,i`` of mode ``mode``, shape (2 n_y, n_aug)."""
        n, ny = plant.n_states, plant.n_outputs
        E_xi = np.hstack([np.zeros((ny, n)), np.eye(ny)])
        return np.asarray(np.vstack([np.sqrt(self.e_weight) * plant.D_bar[mode],
                                     np.sqrt(self.xi_weight) * E_xi]), dtype=np.float64)

    def to_dict(self) -> dict[str, float]:
        """JSON-ready form."""
        return {"e_weight": self.e_weight, "xi_weight": self.xi_weight, "u_weight": self.u_weight,
                "horizon": self.horizon}

    def scaled(self, factor: float) -> GuaranteedCost:
        """The same criterion with every weight multiplied by ``factor`` (> 0): the same ranking of
        gains, but a bound ``factor`` times smaller, which the lambda columns of (30) may admit where
        the unscaled one is infeasible (docs/controller.md note 25)."""
        c = positive("factor", factor)
        return GuaranteedCost(self.e_weight * c, self.xi_weight * c, self.u_weight * c, self.horizon)


def cost_directions(plant: MJSPlant, horizon: float) -> list[FloatArray]:
    """Per mode ``i``, the columns ``G_i`` (n_aug, k_i) whose ``tr(G_i^T P_i G_i)`` the design minimizes.

    * initial mode: ``x_bar(0) - [x_ss,m0; 0]``, the paper's initial state minus the mode's equilibrium
      for the nominal ``y_h`` (plant part; the integral part of the equilibrium depends on ``K`` and is
      left out, which keeps the objective convex);
    * every mode ``i`` and ``j != i`` with ``pi_ji > 0``: ``sqrt(horizon mu_j pi_ji) [x_ss,j - x_ss,i; 0]``,
      the jump of the equilibrium at a switch ``j -> i``, weighted by the expected number of such
      switches in ``horizon`` seconds (``mu`` the stationary law).

    Modes without any column get a zero column (no contribution).
    """
    N, n, na = plant.n_modes, plant.n_states, plant.n_aug
    mu = plant.stationary_distribution()
    x_ss = [np.concatenate([plant.steady_state(i)[0], np.zeros(na - n)]) for i in range(N)]
    out = []
    for i in range(N):
        cols = []
        if i == plant.mode0:
            cols.append(np.concatenate([plant.x0, np.zeros(na - n)]) - x_ss[i])
        for j in range(N):
            if j != i and plant.Pi[j, i] > 0:
                cols.append(np.sqrt(horizon * mu[j] * plant.Pi[j, i]) * (x_ss[j] - x_ss[i]))
        out.append(np.array(cols).T if cols else np.zeros((na, 1)))
    return out
