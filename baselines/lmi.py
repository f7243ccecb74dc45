"""LMI synthesis of the disturbance observer (Theorem 1) and the nominal controller (Theorems 3, 4).

The named designs of the ISM scheme and :func:`~baselines.ism_synthesis.synthesize` (both LMIs, the
certificates, the fallback and the actuator bound) are in :mod:`baselines.ism_synthesis`.

Every LMI is a ``cp.bmat`` of named variables with the lower blocks written as transposes of the upper
ones; strict inequalities are imposed with a margin (``<= -10 margin I``) beyond the solver tolerance and
re-checked in numpy after the solve: each block's largest eigenvalue must be ``< -margin``. A solution
that fails its re-check is never returned: :class:`~baselines.errors.SynthesisError` is raised instead.
Clarabel is the default solver and SCS the named fallback.

Corrections to the paper applied here (see ``docs/paper-errata.md`` and ``docs/synthesis.md``):

* (8), ERRATA 3, 4: the term is ``T_1i C_bar_i V_i``; only the first ``n`` columns of ``L_i`` act in the
  error dynamics (7) (``C_bar_i`` has zero rows for the integral), so we fix the free columns to zero by
  writing ``T_1i = [T_x, 0]``; then ``L_i = P_1i^-1 T_1i`` has zero last columns too.
* (30), ERRATA 10: the Schur complement needs ``-lambda^2 I`` on the diagonal.
* (30), ERRATA 12: ``form="coupled"`` (default) adds ``pi_ii Q_i`` to the (1,1) block and the blocks
  ``sqrt(pi_ij) Q_i`` against ``-Q_j`` for ``j != i``: the Schur complement of
  ``sum_{j != i} pi_ij Q_i Q_j^-1 Q_i``, which is what ``Q_i (sum_j pi_ij P_j) Q_i`` contributes.
  ``form="printed"`` keeps the paper's uncoupled LMI for reproduction.
* (37)/(38), ERRATA 11: the dimensionally consistent (38), ``zeta`` fixed (or searched on a grid) and
  ``x_bar(0)^T P_2i x_bar(0) <= zeta`` imposed separately as an LMI.

The decay term: the paper's ``+Q_i`` in (30) is ``Gamma < -P_2i``, i.e. the generator of
``V = x_bar^T P_2i x_bar`` satisfies ``LV <= -V``. We write it ``+decay Q_i`` (and ``+decay P_1i`` in
(8)), so ``decay`` is the certified decay rate of the mean-square Lyapunov function: the second moment
of the undisturbed loop decays at least like ``exp(-decay t)``. ``decay = 1`` is the paper's value.

Sign convention: ``u1 = +K_i x_bar`` (16) with ``K_i = T_2i Q_i^-1``.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from baselines._checks import as_gain_stack, check_plant
from baselines.errors import SynthesisError
from baselines.stability import (
    StabilityResult,
    closed_loop_continuous,
    ms_stability_continuous,
)
from mjs_env._checks import as_bool, nonneg, positive
from mjs_env.plant import MJSPlant, paper_plant

FloatArray = NDArray[np.float64]

__all__ = [
    "COUPLED_DECAY_DEFAULT",
    "GuaranteedCost",
    "cost_directions",
    "LMIResult",
    "PRINTED_DECAY",
    "certify_gains",
    "synthesize_controller",
    "synthesize_observer",
]

# Decay rate of the coupled form by default. On the Section 6 plant the coupled LMI is feasible (Clarabel,
# margins re-checked) up to about 0.357 and infeasible from about 0.36 on; the gains grow without bound
# towards that limit (docs/synthesis.md), so we take 0.25, about 70% of it: solid margins, moderate gains.
COUPLED_DECAY_DEFAULT = 0.25
# The paper's "+Q_i" in (30).
PRINTED_DECAY = 1.0
# Lower bound on the Lyapunov matrices: (8) and (30) are not homogeneous, so some normalization is
# needed to keep the solution away from singular matrices; P_1i >= I and Q_i >= I fix the scale.
_NORMALIZATION = 1.0

# The solver sees every strict LMI as ``<= -10 margin I`` and the numpy re-check asks ``< -margin``:
# objectives such as beta in Theorem 4 push the solution onto the constraints, and on this badly
# conditioned plant (ERRATA 18) Clarabel then lands within about 1e-6 of the bound. With a factor of
# 2 the re-check failed on numpy 2.5 / scipy 1.18 (largest eigenvalue -7e-7 against -1e-6).
_SOLVE_MARGIN_FACTOR = 10.0

_MISSING = object()
_OK_STATUSES = ("optimal", "optimal_inaccurate")
_FALLBACK_SOLVER = "SCS"
_SUPPORTED_SOLVERS = ("CLARABEL", "SCS")

Builder = Callable[[dict[str, Any], Callable[..., Any]], Any]


@dataclass(frozen=True)
class LMIResult:
    """Outcome of one LMI synthesis, with its certificate re-checked in numpy.

    Attributes
    ----------
    gains : ndarray, shape (N, rows, cols)
        Observer gains ``L_i`` (N, q, n_aug) or controller gains ``K_i`` (N, p, n_aug), ``u1 = +K x_bar``.
    certificates : dict[str, ndarray]
        The solved variables, stacked per mode: ``P1``, ``T1`` (observer); ``Q``, ``T2``, ``P2`` (controller).
    solver : str
        Solver that produced the accepted solution (``"CLARABEL"`` or ``"SCS"``).
    status : str
        Its cvxpy status.
    solve_time_s : float
        Wall time of problem construction and solve (all tries), seconds.
    margins : dict[str, float]
        For each LMI block (named by equation and mode), the largest eigenvalue of ``M`` for an LMI
        ``M < 0`` and of ``-M`` for ``M > 0``, evaluated in numpy. Every entry is ``< -margin`` on success.
    recheck_ok : bool
        True: every margin passed (always True on a returned result).
    theorem : str
        Which conditions were solved, e.g. ``"Theorem 3, LMI (30), coupled form (ERRATA 10, 12)"``.
    params : dict
        Parameters (lambdas, decay, form, margin, ...) and derived values (``beta``, ``zeta``,
        ``ms_abscissa``).
    """

    gains: FloatArray
    certificates: dict[str, FloatArray]
    solver: str
    status: str
    solve_time_s: float
    margins: dict[str, float]
    recheck_ok: bool
    theorem: str
    params: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (gains and parameters; certificates left out)."""
        return {
            "gains": self.gains.tolist(),
            "solver": self.solver,
            "status": self.status,
            "solve_time_s": self.solve_time_s,
            "min_margin": float(-max(self.margins.values())),
            "recheck_ok": self.recheck_ok,
            "theorem": self.theorem,
            "params": {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.params.items()},
        }


# ----------------------------------------------------------------------------- guaranteed cost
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


# ----------------------------------------------------------------------------- LMI plumbing
@dataclass(frozen=True)
class _LMI:
    """One matrix inequality ``build(v) < 0`` (sense -1) or ``> 0`` (sense +1)."""

    name: str
    sense: int
    build: Builder


def _sym_bmat(row: Sequence[Any], diag: Sequence[Any], bmat: Callable[..., Any]) -> Any:
    """``[[row0, row1, ...], [row1^T, diag0, 0], [row2^T, 0, diag1], ...]`` with transposed lower blocks."""
    k = len(row)
    rows: list[list[Any]] = [list(row)]
    for a in range(1, k):
        line: list[Any] = [row[a].T]
        for b in range(1, k):
            if a == b:
                line.append(diag[a - 1])
            else:
                line.append(np.zeros((row[a].shape[1], row[b].shape[1])))
        rows.append(line)
    return bmat(rows)


def _np_bmat(rows: list[list[Any]]) -> FloatArray:
    return np.asarray(np.block([[np.asarray(b, dtype=np.float64) for b in r] for r in rows]))


def _recheck(lmis: Sequence[_LMI], values: dict[str, Any], margin: float) -> dict[str, float]:
    """Largest eigenvalue of ``sense * (-M)`` sign-normalized, per LMI, from numpy values."""
    out: dict[str, float] = {}
    for lmi in lmis:
        M = np.asarray(lmi.build(values, _np_bmat), dtype=np.float64)
        M = 0.5 * (M + M.T)
        # For "M < 0" report lambda_max(M); for "M > 0" report lambda_max(-M): both must be < -margin.
        out[lmi.name] = float(np.max(np.linalg.eigvalsh(-lmi.sense * M)))
    return out


def _solver_hints(hints: Sequence[str], tried: Sequence[str]) -> list[str]:
    """``hints`` plus the supported solvers that were not tried (built from data, not from text)."""
    out = list(hints)
    out += [f"solver={name!r}" for name in _SUPPORTED_SOLVERS if name not in tried]
    return out


def _solve(
    lmis: Sequence[_LMI],
    variables: dict[str, Any],
    objective: Any,
    solver: str,
    margin: float,
    theorem: str,
    hints: Sequence[str],
    extra: Sequence[Any] = (),
    fallback: bool = True,
) -> tuple[dict[str, Any], str, str, dict[str, float], float]:
    """Solve with ``solver`` then the fallback; return numpy values, solver, status, margins, time.

    Raises :class:`SynthesisError` with one ``(solver, status, detail)`` entry per try and ``hints``
    followed by every supported solver not tried (so an SCS-only run suggests Clarabel and vice versa).
    """
    t0 = time.perf_counter()
    constraints = list(extra)
    for lmi in lmis:
        M = lmi.build(variables, cp.bmat)
        M = 0.5 * (M + M.T)  # explicit symmetry for cvxpy's PSD cone
        eye = np.eye(M.shape[0])
        if lmi.sense < 0:
            constraints.append(M << -_SOLVE_MARGIN_FACTOR * margin * eye)
        else:
            constraints.append(M >> _SOLVE_MARGIN_FACTOR * margin * eye)
    problem = cp.Problem(cp.Minimize(objective), constraints)
    tries = [solver] + ([_FALLBACK_SOLVER] if fallback and solver != _FALLBACK_SOLVER else [])
    report: list[tuple[str, str, str]] = []
    for name in tries:
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": the status says so and the re-check decides.
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=name)
        except cp.error.SolverError as exc:
            report.append((name, "solver error", str(exc).splitlines()[0]))
            continue
        status = str(problem.status)
        if status not in _OK_STATUSES:
            report.append((name, status, ""))
            continue
        values = {k: np.asarray(v.value, dtype=np.float64) for k, v in variables.items()}
        margins = _recheck(lmis, values, margin)
        bad = {k: m for k, m in margins.items() if not m < -margin}
        if bad:
            worst = ", ".join(f"{k}: {m:.3g}" for k, m in bad.items())
            report.append((name, "recheck failed", f"status {status!r}; {worst} >= -{margin:g}"))
            continue
        return values, name, status, margins, time.perf_counter() - t0
    raise SynthesisError(theorem, "no certified solution", report, _solver_hints(hints, tries))


def _check_common(solver: str, margin: float) -> str:
    if not isinstance(solver, str) or solver.upper() not in _SUPPORTED_SOLVERS:
        raise ValueError(f"solver: expected one of {_SUPPORTED_SOLVERS}, got {solver!r}")
    positive("margin", margin)
    return solver.upper()


def _is_paper_plant(plant: MJSPlant) -> bool:
    """True when ``plant`` has the Section 6 matrices (the measured feasibility limits apply to it)."""
    ref = paper_plant()
    pairs = ((plant.A, ref.A), (plant.B, ref.B), (plant.D, ref.D), (plant.Pi, ref.Pi))
    return all(a.shape == b.shape and np.allclose(a, b, rtol=0, atol=1e-12) for a, b in pairs)


# ----------------------------------------------------------------------------- Theorem 1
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
    solver = _check_common(solver, margin)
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
            return _sym_bmat(row, diag, bmat)

        return build

    lmis = [_LMI(f"(8) mode {i + 1}", -1, lmi8(i)) for i in range(N)]
    lmis += _at_least_identity("P1", N, q)
    theorem = f"Theorem 1, LMI (8) with ERRATA 3, 4 (lam1={lam1:g}, decay={decay:g})"
    hints = ["a smaller decay rate", "a larger lam1"]
    objective = sum(cp.trace(P[f"P1_{i + 1}"]) for i in range(N))  # keeps P bounded, well conditioned
    values, used, status, margins, elapsed = _solve(
        lmis, variables, objective, solver, margin, theorem, hints, (), fallback
    )
    P1 = np.stack([values[f"P1_{i + 1}"] for i in range(N)])
    # L_i enters (7) and (8) only through L_i C_bar_i and L_i C_bar_di. Replace the solver's L by the
    # minimum-norm gain with the same two products: the certificate is unchanged (re-checked below) and
    # no large entries sit in directions that only amplify model error and the jump of sigma_hat at
    # switches (ERRATA 14).
    L = np.zeros((N, q, na))
    for i in range(N):
        Li = np.linalg.solve(P1[i], T1(values, i, _np_bmat))
        G = np.hstack([plant.C[i], plant.C_d[i]])
        L[i, :, :n] = (Li[:, :n] @ G) @ np.linalg.pinv(G)
    T1s = P1 @ L
    values.update({f"T1x_{i + 1}": T1s[i, :, :n] for i in range(N)})
    margins = _recheck(lmis, values, margin)
    bad = {k: m for k, m in margins.items() if not m < -margin}
    if bad:
        worst = ", ".join(f"{k}: {m:.3g}" for k, m in bad.items())
        raise SynthesisError(theorem, "the minimum-norm gain failed the numpy re-check",
                             [(used, "recheck failed", f"{worst} >= -{margin:g}")], hints)
    return LMIResult(
        gains=L,
        certificates={"P1": P1, "T1": T1s},
        solver=used,
        status=status,
        solve_time_s=elapsed,
        margins=margins,
        recheck_ok=True,
        theorem=theorem,
        params={"lam1": lam1, "decay": decay, "margin": margin, "free_columns": "integral columns set to 0"},
    )


# ----------------------------------------------------------------------------- Theorems 3 and 4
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
    extra_lmis: Sequence[_LMI] = (),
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
    extra_lmis : sequence of _LMI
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
    solver = _check_common(solver, margin)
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
        if _is_paper_plant(plant):
            # Measured on the Section 6 plant only (docs/synthesis.md, section 3).
            limits = (" (on the paper plant the coupled form is feasible up to about 0.35, the printed "
                      "form only up to about 0.1, not at the paper's 1)")
        hints = [f"a smaller decay rate{limits}", "other lambdas"]
        if cost is not None:
            hints.append("cost=None (feasibility only)")
    values, used, status, margins, elapsed = _solve(
        lmis, variables, objective, solver, margin, theorem, hints, extra, fallback
    )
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
            [(used, status, "")], _solver_hints(hints, [used]),
        )
    return LMIResult(
        gains=K,
        certificates={"Q": Qs, "T2": T2, "P2": P2},
        solver=used,
        status=status,
        solve_time_s=elapsed,
        margins=margins,
        recheck_ok=True,
        theorem=theorem,
        params=params,
    )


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
    solver = _check_common(solver, margin)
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
    values, used, status, margins, elapsed = _solve(
        lmis, variables, 0, solver, margin, theorem, ["a smaller decay rate", "the other form"], (), fallback
    )
    Qs = np.stack([values[f"Q_{i + 1}"] for i in range(N)])
    return LMIResult(gains=Kg, certificates={"Q": Qs, "P2": np.linalg.inv(Qs)}, solver=used, status=status,
                     solve_time_s=elapsed, margins=margins, recheck_ok=True, theorem=theorem,
                     params={"form": form, "decay": decay, "lambdas": list(lams), "margin": margin})


def _controller_lmis(plant: MJSPlant, coupled: bool, decay: float, lambdas: tuple[float, float, float],
                     cost: GuaranteedCost | None = None, normalization: float = 1.0) -> list[_LMI]:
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
            return _sym_bmat(row, diag, bmat)

        return build

    name = "(30) + cost" if cost is not None else "(30)"
    return ([_LMI(f"{name} mode {i + 1}", -1, lmi30(i)) for i in range(N)]
            + _at_least_identity("Q", N, na, normalization))


def _at_least_identity(name: str, N: int, size: int, scale: float = 1.0) -> list[_LMI]:
    """The normalization ``<name>_i >= scale I`` (default ``_NORMALIZATION``) of every mode's certificate."""
    level = _NORMALIZATION * scale

    def pos(i: int) -> Builder:
        return lambda v, bmat: v[f"{name}_{i + 1}"] - level * np.eye(size)

    return [_LMI(f"{name}_{i + 1} > I", +1, pos(i)) for i in range(N)]


def _theorem4_lmis(plant: MJSPlant, zeta: float, beta: float | None) -> list[_LMI]:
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
            return _sym_bmat([Qi, Qi @ Db[i].T], [(yh2 / zeta) * np.eye(ny)], bmat)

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
        return _sym_bmat([np.array([[zeta]]), x_bar0.T], [v[f"Q_{m0 + 1}"]], bmat)

    out = [_LMI(f"(37) mode {i + 1}", +1, lmi37(i)) for i in range(N)]
    out += [_LMI(f"(38) mode {i + 1}", +1, lmi38(i)) for i in range(N)]
    out.append(_LMI(f"x_bar(0)^T P_2,{m0 + 1} x_bar(0) <= zeta", +1, initial))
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
    return LMIResult(best.gains, best.certificates, best.solver, best.status, time.perf_counter() - t0,
                     best.margins, best.recheck_ok, best.theorem, params)
