"""Theorems 3 and 4: the nominal controller from LMI (30) (coupled or printed form), (37) and (38).

:func:`synthesize_controller` solves for the gains (optionally with the guaranteed-cost objective of
:mod:`baselines.lmi.cost`), :func:`certify_gains` searches a certificate for given gains.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from baselines._plant_checks import as_gain_stack, check_plant
from baselines.errors import SynthesisError
from baselines.lmi.cost import GuaranteedCost, cost_directions
from baselines.lmi.solve import (
    LMI,
    Builder,
    LMIResult,
    at_least_identity,
    check_common,
    is_paper_plant,
    solve,
    solver_hints,
    sym_bmat,
)
from baselines.stability import (
    StabilityResult,
    closed_loop_continuous,
    ms_stability_continuous,
)
from mjs_env._checks import as_bool, nonneg, positive
from mjs_env.plant import MJSPlant

FloatArray = NDArray[np.float64]

__all__ = ["COUPLED_DECAY_DEFAULT", "PRINTED_DECAY", "certify_gains", "synthesize_controller"]

# Decay rate of the coupled form by default. On the Section 6 plant the coupled LMI is feasible (Clarabel,
# margins re-checked) up to about 0.357 and infeasible from about 0.36 on; the gains grow without bound
# towards that limit (docs/synthesis.md), so we take 0.25, about 70% of it: solid margins, moderate gains.
COUPLED_DECAY_DEFAULT = 0.25
# The paper's "+Q_i" in (30).
PRINTED_DECAY = 1.0


def synthesize_controller(
    plant: MJSPlant,
    form: str = "coupled",
    decay: float | None = None,
    lambdas: Sequence[float] = (0.8, 0.8, 0.8),
    theorem4: bool = False,
    beta: float | None = None,
    zeta: float | None = None,
    solver: str = "CLARABEL",
    margin: float = 1e-6,
    fallback: bool = True,
    cost: GuaranteedCost | None = None,
    normalization: float = 1.0,
    extra_lmis: Sequence[LMI] = (),
) -> LMIResult:
    """Nominal controller gains ``K_i`` from Theorem 3, LMI (30) (ERRATA 10), optionally Theorem 4.

    For each mode ``i``, with ``G_h = (I - B_bar B_bar^+) C_bar``, ``G_d = (I - B_bar B_bar^+) C_bar_d``::

        [[X_i,  G_h,          G_d,          H_bar,        sqrt(pi_ij) Q_i ...],
         [*,   -lam1^2 I,     0,            0,            0                 ],
         [*,    *,           -lam2^2 I,     0,            0                 ],
         [*,    *,            *,           -lam3^2 I,     0                 ],
         [*,    *,            *,            *,           -Q_j ...           ]] < 0,    Q_i >= I

    with ``X_i = sym(A_bar_i Q_i + B_bar_i T_2i) + decay Q_i (+ pi_ii Q_i)``. The bracketed terms and the
    last block row/column (``j != i`` with ``pi_ij > 0``) are present only in ``form="coupled"``
    (ERRATA 12). ``K_i = T_2i Q_i^-1``, ``u1 = +K_i x_bar``.

    Parameters
    ----------
    plant : MJSPlant
    form : {"coupled", "printed"}
        ``"coupled"`` (default) certifies mean-square stability of the jump system; ``"printed"`` is
        the paper's uncoupled LMI, kept for reproduction (its gains need not stabilize the jump system).
    decay : float, optional
        Certified decay rate of ``V = x_bar^T Q_i^-1 x_bar`` (>= 0). Default: ``COUPLED_DECAY_DEFAULT``
        (0.25) for the coupled form, the paper's ``PRINTED_DECAY`` (1.0) for the printed one.
    lambdas : (lam1, lam2, lam3)
        The weights of ``h``, ``d`` and ``y_h`` in (30), all > 0.
    theorem4 : bool
        Also impose Theorem 4 as corrected by ERRATA 11 and minimize ``beta``::

            [[Q_i, Q_i D_bar_i^T], [*, (y_h^2 / zeta) I]] > 0                       (37)
            [[zeta, x_bar0^T], [x_bar0, Q_m0]] >= 0      (x_bar0^T P_2 x_bar0 <= zeta, initial mode)
            [[Q_i, 0, Q_i D_bar_di^T], [*, (beta - zeta) I, E_bar_di^T], [*, *, beta I]] > 0   (38)

    beta : float, optional
        With ``theorem4``: a fixed ``beta`` (feasibility) instead of minimizing it.
    zeta : float, optional
        With ``theorem4``: the fixed ``zeta``; default: the best of a logarithmic grid.
    solver : {"CLARABEL", "SCS"}
    margin : float
    fallback : bool
        Try SCS when the first solver fails (default True). The Theorem 4 zeta grid turns it off: SCS
        takes tens of seconds to declare the infeasible grid points infeasible.
    cost : GuaranteedCost, optional
        Choose ``K`` by a guaranteed-cost criterion instead of feasibility (coupled form only, not with
        Theorem 4): add the cost columns to (30) and minimize the bound, see :class:`GuaranteedCost`.
        ``params`` then holds ``cost_bound`` and the weights.
    normalization : float
        The lower bound ``Q_i >= normalization I`` that fixes the scale of the certificate (> 0).
    extra_lmis : sequence of LMI
        Further LMIs in ``Q_i``, ``T2_i``, solved and re-checked with the others (the actuator bound of
        :mod:`baselines.lmi_actuator`).

    Returns
    -------
    LMIResult
        ``gains`` is ``K`` (N, p, n_aug); certificates ``Q``, ``T2``, ``P2``; ``params`` holds ``form``,
        ``decay``, ``lambdas``, ``ms_abscissa`` (continuous second-moment test of
        ``A_bar + B_bar K``) and, with ``theorem4``, ``beta`` and ``zeta`` (``||y_d||_inf <= beta``).

    Raises
    ------
    SynthesisError
        Infeasible, or no solution passed the re-check, or (coupled form) the certified gains fail the
        independent mean-square test, which would mean a numerical failure.
    """
    check_plant(plant)
    solver = check_common(solver, margin)
    if form not in ("coupled", "printed"):
        raise ValueError(f"form: expected 'coupled' or 'printed', got {form!r}")
    if decay is None:
        decay = COUPLED_DECAY_DEFAULT if form == "coupled" else PRINTED_DECAY
    decay = nonneg("decay", decay)
    lam = tuple(lambdas)
    if len(lam) != 3:
        raise ValueError(f"lambdas: expected 3 values (lam1, lam2, lam3), got {len(lam)}")
    lam1, lam2, lam3 = (positive(f"lambdas[{k}]", x) for k, x in enumerate(lam))
    theorem4 = as_bool("theorem4", theorem4)
    normalization = positive("normalization", normalization)
    if cost is not None:
        if not isinstance(cost, GuaranteedCost):
            raise TypeError(f"cost: expected a GuaranteedCost or None, got {type(cost).__name__}")
        if form != "coupled":
            raise ValueError("cost: the guaranteed-cost bound needs form='coupled' (the printed form "
                             "certifies no jump-system cost), got form='printed'")
        if theorem4 or zeta is not None:
            raise ValueError("cost: the guaranteed-cost design and Theorem 4 are separate objectives; "
                             "expected theorem4=False and zeta=None with a cost")
    if theorem4 and zeta is None:
        return _theorem4_grid(plant, form, decay, (lam1, lam2, lam3), beta, solver, margin)
    if zeta is not None:
        zeta = positive("zeta", zeta)
    if beta is not None:
        beta = positive("beta", beta)

    N, na, p = plant.n_modes, plant.n_aug, plant.n_inputs
    coupled = form == "coupled"
    Q = {f"Q_{i + 1}": cp.Variable((na, na), symmetric=True, name=f"Q_{i + 1}") for i in range(N)}
    T = {f"T2_{i + 1}": cp.Variable((p, na), name=f"T2_{i + 1}") for i in range(N)}
    variables: dict[str, Any] = {**Q, **T}
    lmis = _controller_lmis(plant, coupled, decay, (lam1, lam2, lam3), cost, normalization) + list(extra_lmis)
    label = "coupled form (ERRATA 10, 12)" if coupled else "printed uncoupled form (ERRATA 10)"
    theorem = f"Theorem 3, LMI (30), {label}, decay={decay:g}, lambdas=({lam1:g}, {lam2:g}, {lam3:g})"
    if extra_lmis:
        theorem += ", + " + ", ".join(lmi.name for lmi in extra_lmis)
    objective: Any = 0
    extra: list[Any] = []
    params: dict[str, Any] = {"form": form, "decay": decay, "lambdas": [lam1, lam2, lam3], "margin": margin,
                              "normalization": normalization}
    directions: list[FloatArray] = []
    if cost is not None:
        theorem += (f", guaranteed cost (e_weight={cost.e_weight:g}, xi_weight={cost.xi_weight:g}, "
                    f"u_weight={cost.u_weight:g}, horizon={cost.horizon:g})")
        directions = cost_directions(plant, cost.horizon)
        for i, G in enumerate(directions):
            Z = cp.Variable((G.shape[1], G.shape[1]), symmetric=True, name=f"Z_{i + 1}")
            # [[Z, G^T], [G, Q_i]] >= 0  <=>  Z >= G^T Q_i^-1 G (Schur), so tr Z bounds tr(G^T P_i G).
            extra.append(cp.bmat([[Z, G.T], [G, Q[f"Q_{i + 1}"]]]) >> 0)
            objective = objective + cp.trace(Z)
        params["cost"] = cost.to_dict()
    if zeta is not None:
        theorem = theorem.replace("Theorem 3", "Theorems 3 and 4").replace(
            "LMI (30)", "LMIs (30), (37), (38) (ERRATA 11)"
        ) + f", zeta={zeta:g}"
        beta_var = cp.Variable(name="beta")
        if beta is None:
            variables["beta"] = beta_var
            objective = beta_var
        lmis += _theorem4_lmis(plant, zeta, beta)
        params["zeta"] = zeta
    if theorem4 or zeta is not None:
        # A larger zeta loosens the initial-state bound but tightens (37) and (38) (y_h^2 / zeta and
        # beta - zeta shrink): either direction can fail, so the hint names the search.
        hints = ["another zeta (zeta=None searches a grid)", "a larger beta", "a smaller decay rate",
                 "other lambdas"]
    else:
        limits = ""
        if is_paper_plant(plant):
            # Measured on the Section 6 plant only (docs/synthesis.md, section 3).
            limits = (" (on the paper plant the coupled form is feasible up to about 0.35, the printed "
                      "form only up to about 0.1, not at the paper's 1)")
        hints = [f"a smaller decay rate{limits}", "other lambdas"]
        if cost is not None:
            hints.append("cost=None (feasibility only)")
    solution = solve(lmis, variables, objective, solver, margin, theorem, hints, extra, fallback)
    values = solution.values
    Qs = np.stack([values[f"Q_{i + 1}"] for i in range(N)])
    T2 = np.stack([values[f"T2_{i + 1}"] for i in range(N)])
    K = np.linalg.solve(Qs, np.transpose(T2, (0, 2, 1))).transpose(0, 2, 1)  # T Q^-1, Q symmetric
    ms: StabilityResult = ms_stability_continuous(closed_loop_continuous(plant, K), plant.Pi)
    params["ms_abscissa"] = ms.abscissa_or_radius
    P2 = np.linalg.inv(Qs)
    if cost is not None:
        # The bound in numpy from the certificate itself (the solver's tr Z is only an upper bound).
        params["cost_bound"] = float(sum(np.trace(G.T @ P2[i] @ G) for i, G in enumerate(directions)))
    if zeta is not None:
        params["beta"] = float(values["beta"]) if beta is None else beta
    if coupled and not ms.stable:
        raise SynthesisError(
            theorem,
            f"the certificate passed its re-check but the second-moment test finds the loop mean-square "
            f"unstable (abscissa {ms.abscissa_or_radius:.3g}): a numerical failure",
            [(solution.solver, solution.status, "")], solver_hints(hints, [solution.solver]),
        )
    return solution.result(K, {"Q": Qs, "T2": T2, "P2": P2}, theorem, params)


def certify_gains(
    plant: MJSPlant,
    K: Any,
    form: str = "coupled",
    decay: float = 0.0,
    lambdas: Sequence[float] = (0.8, 0.8, 0.8),
    solver: str = "CLARABEL",
    margin: float = 1e-6,
    fallback: bool = True,
) -> LMIResult:
    """Search a certificate ``Q_i`` of LMI (30) for given gains ``K`` (``T_2i = K_i Q_i``, linear in Q).

    Used to ask which conditions the paper's printed gains satisfy (ERRATA 13).

    Returns
    -------
    LMIResult
        With ``gains = K`` and the certificate ``Q``.

    Raises
    ------
    SynthesisError
        If no ``Q`` satisfies the LMIs with these gains.
    """
    check_plant(plant)
    solver = check_common(solver, margin)
    if form not in ("coupled", "printed"):
        raise ValueError(f"form: expected 'coupled' or 'printed', got {form!r}")
    decay = nonneg("decay", decay)
    lam = tuple(lambdas)
    if len(lam) != 3:
        raise ValueError(f"lambdas: expected 3 values (lam1, lam2, lam3), got {len(lam)}")
    lams = tuple(positive(f"lambdas[{k}]", x) for k, x in enumerate(lam))
    N, na, p = plant.n_modes, plant.n_aug, plant.n_inputs
    Kg = as_gain_stack("K", K, (N, p, na))
    Q = {f"Q_{i + 1}": cp.Variable((na, na), symmetric=True, name=f"Q_{i + 1}") for i in range(N)}
    variables: dict[str, Any] = dict(Q)
    variables.update({f"T2_{i + 1}": Kg[i] @ Q[f"Q_{i + 1}"] for i in range(N)})
    lmis = _controller_lmis(plant, form == "coupled", decay, (lams[0], lams[1], lams[2]))
    theorem = f"Theorem 3, LMI (30), {form} form, decay={decay:g}, for the given gains K"
    solution = solve(
        lmis, variables, 0, solver, margin, theorem, ["a smaller decay rate", "the other form"], (), fallback
    )
    Qs = np.stack([solution.values[f"Q_{i + 1}"] for i in range(N)])
    return solution.result(Kg, {"Q": Qs, "P2": np.linalg.inv(Qs)}, theorem,
                           {"form": form, "decay": decay, "lambdas": list(lams), "margin": margin})


def _controller_lmis(plant: MJSPlant, coupled: bool, decay: float, lambdas: tuple[float, float, float],
                     cost: GuaranteedCost | None = None, normalization: float = 1.0) -> list[LMI]:
    """LMI (30) per mode (printed or coupled form) and the normalization ``Q_i >= normalization I``.

    With ``cost``, each mode's block gains the columns ``Q_i C_z,i^T`` and ``sqrt(u_weight) T_2i^T``
    against ``-I`` (:class:`GuaranteedCost`): the same LMI then also certifies the cost bound.

    The builders read ``Q_i`` and ``T2_i`` from the value map: variables when solving for the gains,
    ``T2_i = K_i Q_i`` when certifying given gains (:func:`certify_gains`).
    """
    N, na = plant.n_modes, plant.n_aug
    Ab, Bb, Cb, Cdb, Hb, Pi = plant.A_bar, plant.B_bar, plant.C_bar, plant.C_d_bar, plant.H_bar, plant.Pi
    lam1, lam2, lam3 = lambdas
    proj = [np.eye(na) - Bb[i] @ np.linalg.pinv(Bb[i]) for i in range(N)]
    Gh = [proj[i] @ Cb[i] for i in range(N)]
    Gd = [proj[i] @ Cdb[i] for i in range(N)]

    def lmi30(i: int) -> Builder:
        def build(v: dict[str, Any], bmat: Callable[..., Any]) -> Any:
            Qi = v[f"Q_{i + 1}"]
            M = Ab[i] @ Qi + Bb[i] @ v[f"T2_{i + 1}"]
            X = M + M.T + decay * Qi
            if coupled:
                X = X + Pi[i, i] * Qi
            row: list[Any] = [X]
            diag: list[Any] = []
            for G, lam_k in ((Gh[i], lam1), (Gd[i], lam2), (Hb[i], lam3)):
                if G.shape[1] > 0:
                    row.append(G)
                    diag.append(-(lam_k**2) * np.eye(G.shape[1]))
            if coupled:
                for j in range(N):
                    if j != i and Pi[i, j] > 0:
                        row.append(np.sqrt(Pi[i, j]) * Qi)
                        diag.append(-v[f"Q_{j + 1}"])
            if cost is not None:
                Cz = cost.output_matrix(plant, i)
                row.append(Qi @ Cz.T)
                diag.append(-np.eye(Cz.shape[0]))
                row.append(np.sqrt(cost.u_weight) * v[f"T2_{i + 1}"].T)
                diag.append(-np.eye(plant.n_inputs))
            return sym_bmat(row, diag, bmat)

        return build

    name = "(30) + cost" if cost is not None else "(30)"
    return ([LMI(f"{name} mode {i + 1}", -1, lmi30(i)) for i in range(N)]
            + at_least_identity("Q", N, na, normalization))


def _theorem4_lmis(plant: MJSPlant, zeta: float, beta: float | None) -> list[LMI]:
    """(37), the initial-state bound and (38) as corrected by ERRATA 11, for every mode."""
    N, na = plant.n_modes, plant.n_aug
    ny, nd = plant.n_outputs, plant.D_d.shape[1]
    Db, Ddb, Ed = plant.D_bar, plant.D_d_bar, plant.E_d
    yh2 = float(plant.y_h @ plant.y_h)
    if yh2 <= 0:
        raise ValueError("theorem4: (37) needs a nonzero reference y_h, got y_h = 0")
    x_bar0 = np.concatenate([plant.x0, np.zeros(ny)]).reshape(-1, 1)
    m0 = plant.mode0

    def lmi37(i: int) -> Builder:
        def build(v: dict[str, Any], bmat: Callable[..., Any]) -> Any:
            Qi = v[f"Q_{i + 1}"]
            return sym_bmat([Qi, Qi @ Db[i].T], [(yh2 / zeta) * np.eye(ny)], bmat)

        return build

    def lmi38(i: int) -> Builder:
        def build(v: dict[str, Any], bmat: Callable[..., Any]) -> Any:
            Qi = v[f"Q_{i + 1}"]
            b = v["beta"] if beta is None else beta
            e_p = Ed.shape[2]
            top = [Qi, np.zeros((na, e_p)), Qi @ Ddb[i].T]
            mid = [np.zeros((e_p, na)), (b - zeta) * np.eye(e_p), Ed[i].T]
            bot = [Ddb[i] @ Qi, Ed[i], b * np.eye(nd)]
            M = bmat([top, mid, bot])
            return M

        return build

    def initial(v: dict[str, Any], bmat: Callable[..., Any]) -> Any:
        # [[zeta, x0^T], [x0, Q]] >= 0  <=>  x0^T Q^-1 x0 <= zeta (Schur complement).
        return sym_bmat([np.array([[zeta]]), x_bar0.T], [v[f"Q_{m0 + 1}"]], bmat)

    out = [LMI(f"(37) mode {i + 1}", +1, lmi37(i)) for i in range(N)]
    out += [LMI(f"(38) mode {i + 1}", +1, lmi38(i)) for i in range(N)]
    out.append(LMI(f"x_bar(0)^T P_2,{m0 + 1} x_bar(0) <= zeta", +1, initial))
    return out


def _theorem4_grid(
    plant: MJSPlant,
    form: str,
    decay: float,
    lambdas: tuple[float, float, float],
    beta: float | None,
    solver: str,
    margin: float,
) -> LMIResult:
    """Theorem 4 with zeta searched on a logarithmic grid (zeta makes (37)/(38) non-convex jointly)."""
    x_bar0 = np.concatenate([plant.x0, np.zeros(plant.n_outputs)])
    base = max(float(x_bar0 @ x_bar0), 1.0)  # x0^T P x0 <= |x0|^2 since Q >= I
    best: LMIResult | None = None
    errors: list[str] = []
    t0 = time.perf_counter()
    for zeta in base * np.logspace(-3, 0, 7):
        try:
            res = synthesize_controller(plant, form, decay, lambdas, False, beta, float(zeta), solver, margin,
                                        fallback=False)
        except SynthesisError as exc:
            outcome = ", ".join(f"{s} {st}" for s, st, _ in exc.tries) or exc.reason
            errors.append(f"zeta={zeta:.3g}: {outcome}")
            continue
        if best is None or res.params["beta"] < best.params["beta"]:
            best = res
    if best is None:
        raise SynthesisError(
            "Theorems 3 and 4 (ERRATA 11)",
            f"infeasible for every zeta on the grid {base:.3g} * logspace(-3, 0, 7): "
            + "; ".join(errors[:2]),
            (), ["a smaller decay rate", "other lambdas", "a given zeta/beta"],
        )
    params = dict(best.params, zeta_search="logspace grid of 7 values, best beta kept")
    return dataclasses.replace(best, solve_time_s=time.perf_counter() - t0, params=params)
