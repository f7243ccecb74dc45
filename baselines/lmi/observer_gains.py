"""Theorem 1: the disturbance-observer gains from LMI (8) with ERRATA 3 and 4."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import cvxpy as cp
import numpy as np

from baselines._plant_checks import check_plant
from baselines.errors import SynthesisError
from baselines.lmi.solve import (
    LMI,
    Builder,
    LMIResult,
    at_least_identity,
    check_common,
    np_bmat,
    recheck,
    solve,
    sym_bmat,
)
from mjs_env._checks import nonneg, positive
from mjs_env.plant import MJSPlant

__all__ = ["synthesize_observer"]


def synthesize_observer(
    plant: MJSPlant,
    lam1: float = 0.8,
    decay: float = 0.0,
    solver: str = "CLARABEL",
    margin: float = 1e-6,
    fallback: bool = True,
) -> LMIResult:
    """Disturbance-observer gains from Theorem 1, LMI (8) with ERRATA 3 and 4.

    For each mode ``i``::

        [[sym(P_1i W_i + T_1i C_bar_i V_i) + sum_j pi_ij P_1j + decay P_1i,  T_1i C_bar_di],
         [*,                                                                -lam1^2 I   ]] < 0,
        P_1i >= I,    T_1i = [T_x,i, 0]

    and ``L_i = P_1i^-1 T_1i``. The error dynamics (7) are ``e' = (W_i + L_i C_bar_i V_i) e + ...``; only
    ``L_i C_bar_i = L_i[:, :n] C_i`` acts there, so ``L_i`` is not unique (ERRATA 3); the columns of the
    integral state are fixed to zero. ``decay`` certifies ``E[e^T P_1 e]`` decaying like
    ``exp(-decay t)`` (the paper has ``decay = 0``).

    Parameters
    ----------
    plant : MJSPlant
    lam1 : float
        Attenuation level of ``d`` in the estimation error (> 0).
    decay : float
        Certified decay rate of the Lyapunov function (>= 0).
    solver : {"CLARABEL", "SCS"}
        First solver to try; SCS is the fallback.
    margin : float
        Strictness margin of the LMIs, re-checked in numpy.
    fallback : bool
        Try SCS when the first solver fails.

    Returns
    -------
    LMIResult
        ``gains`` is ``L`` of shape (N, q, n_aug); certificates ``P1`` (N, q, q) and ``T1`` (N, q, n_aug).

    Raises
    ------
    SynthesisError
        If no solver returns a solution that passes the re-check.
    """
    check_plant(plant)
    solver = check_common(solver, margin)
    lam1 = positive("lam1", lam1)
    decay = nonneg("decay", decay)
    N, n, na, q = plant.n_modes, plant.n_states, plant.n_aug, plant.n_exo
    Pi, W, V, Cb, Cdb = plant.Pi, plant.W, plant.V, plant.C_bar, plant.C_d_bar
    P = {f"P1_{i + 1}": cp.Variable((q, q), symmetric=True, name=f"P1_{i + 1}") for i in range(N)}
    Tx = {f"T1x_{i + 1}": cp.Variable((q, n), name=f"T1x_{i + 1}") for i in range(N)}
    variables: dict[str, Any] = {**P, **Tx}

    def T1(v: dict[str, Any], i: int, bmat: Callable[..., Any]) -> Any:
        return bmat([[v[f"T1x_{i + 1}"], np.zeros((q, na - n))]])

    def lmi8(i: int) -> Builder:
        def build(v: dict[str, Any], bmat: Callable[..., Any]) -> Any:
            Pi_ = v[f"P1_{i + 1}"]
            Ti = T1(v, i, bmat)
            M = Pi_ @ W[i] + Ti @ (Cb[i] @ V[i])
            X = M + M.T + decay * Pi_
            for j in range(N):
                X = X + Pi[i, j] * v[f"P1_{j + 1}"]
            row: list[Any] = [X]
            diag: list[Any] = []
            if Cdb.shape[2] > 0:
                row.append(Ti @ Cdb[i])
                diag.append(-(lam1**2) * np.eye(Cdb.shape[2]))
            return sym_bmat(row, diag, bmat)

        return build

    lmis = [LMI(f"(8) mode {i + 1}", -1, lmi8(i)) for i in range(N)]
    lmis += at_least_identity("P1", N, q)
    theorem = f"Theorem 1, LMI (8) with ERRATA 3, 4 (lam1={lam1:g}, decay={decay:g})"
    hints = ["a smaller decay rate", "a larger lam1"]
    objective = sum(cp.trace(P[f"P1_{i + 1}"]) for i in range(N))  # keeps P bounded, well conditioned
    solution = solve(lmis, variables, objective, solver, margin, theorem, hints, (), fallback)
    values = solution.values
    P1 = np.stack([values[f"P1_{i + 1}"] for i in range(N)])
    # L_i enters (7) and (8) only through L_i C_bar_i and L_i C_bar_di. Replace the solver's L by the
    # minimum-norm gain with the same two products: the certificate is unchanged (re-checked below) and
    # no large entries sit in directions that only amplify model error and the jump of sigma_hat at
    # switches (ERRATA 14).
    L = np.zeros((N, q, na))
    for i in range(N):
        Li = np.linalg.solve(P1[i], T1(values, i, np_bmat))
        G = np.hstack([plant.C[i], plant.C_d[i]])
        L[i, :, :n] = (Li[:, :n] @ G) @ np.linalg.pinv(G)
    T1s = P1 @ L
    values.update({f"T1x_{i + 1}": T1s[i, :, :n] for i in range(N)})
    margins = recheck(lmis, values, margin)
    bad = {k: m for k, m in margins.items() if not m < -margin}
    if bad:
        worst = ", ".join(f"{k}: {m:.3g}" for k, m in bad.items())
        raise SynthesisError(theorem, "the minimum-norm gain failed the numpy re-check",
                             [(solution.solver, "recheck failed", f"{worst} >= -{margin:g}")], hints)
    return solution.result(L, {"P1": P1, "T1": T1s}, theorem,
                           {"lam1": lam1, "decay": decay, "margin": margin,
                            "free_columns": "integral columns set to 0"}, margins)
