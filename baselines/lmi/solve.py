"""The plumbing of every LMI synthesis: the solve, its fallback solver, the margins and the re-check.

An :class:`LMI` is a named builder; :func:`solve` imposes each strictly with a margin beyond the
solver tolerance, tries the fallback solver, and accepts a solution only when :func:`recheck` finds
every block's largest eigenvalue ``< -margin`` in numpy.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from baselines.errors import SynthesisError
from mjs_env._checks import positive
from mjs_env.plant import MJSPlant, paper_plant

FloatArray = NDArray[np.float64]

__all__ = [
    "LMI",
    "MISSING",
    "Builder",
    "LMIResult",
    "Solution",
    "at_least_identity",
    "check_common",
    "is_paper_plant",
    "np_bmat",
    "recheck",
    "solve",
    "solver_hints",
    "sym_bmat",
]

# Lower bound on the Lyapunov matrices: (8) and (30) are not homogeneous, so some normalization is
# needed to keep the solution away from singular matrices; P_1i >= I and Q_i >= I fix the scale.
_NORMALIZATION = 1.0

# The solver sees every strict LMI as ``<= -10 margin I`` and the numpy re-check asks ``< -margin``:
# objectives such as beta in Theorem 4 push the solution onto the constraints, and on this badly
# conditioned plant (ERRATA 18) Clarabel then lands within about 1e-6 of the bound. With a factor of
# 2 the re-check failed on numpy 2.5 / scipy 1.18 (largest eigenvalue -7e-7 against -1e-6).
_SOLVE_MARGIN_FACTOR = 10.0

MISSING = object()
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



class Solution(NamedTuple):
    """What :func:`solve` accepted: the numpy values, the solver and its status, the margins, the time."""

    values: dict[str, Any]
    solver: str
    status: str
    margins: dict[str, float]
    solve_time_s: float

    def result(self, gains: FloatArray, certificates: dict[str, FloatArray], theorem: str,
               params: dict[str, Any], margins: dict[str, float] | None = None) -> LMIResult:
        """The :class:`LMIResult` of these gains and certificates (``margins``: a later re-check's)."""
        return LMIResult(gains, certificates, self.solver, self.status, self.solve_time_s,
                         self.margins if margins is None else margins, True, theorem, params)


@dataclass(frozen=True)
class LMI:
    """One matrix inequality ``build(v) < 0`` (sense -1) or ``> 0`` (sense +1)."""

    name: str
    sense: int
    build: Builder


def sym_bmat(row: Sequence[Any], diag: Sequence[Any], bmat: Callable[..., Any]) -> Any:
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


def np_bmat(rows: list[list[Any]]) -> FloatArray:
    return np.asarray(np.block([[np.asarray(b, dtype=np.float64) for b in r] for r in rows]))


def recheck(lmis: Sequence[LMI], values: dict[str, Any], margin: float) -> dict[str, float]:
    """Largest eigenvalue of ``sense * (-M)`` sign-normalized, per LMI, from numpy values."""
    out: dict[str, float] = {}
    for lmi in lmis:
        M = np.asarray(lmi.build(values, np_bmat), dtype=np.float64)
        M = 0.5 * (M + M.T)
        # For "M < 0" report lambda_max(M); for "M > 0" report lambda_max(-M): both must be < -margin.
        out[lmi.name] = float(np.max(np.linalg.eigvalsh(-lmi.sense * M)))
    return out


def solver_hints(hints: Sequence[str], tried: Sequence[str]) -> list[str]:
    """``hints`` plus the supported solvers that were not tried (built from data, not from text)."""
    out = list(hints)
    out += [f"solver={name!r}" for name in _SUPPORTED_SOLVERS if name not in tried]
    return out


def solve(
    lmis: Sequence[LMI],
    variables: dict[str, Any],
    objective: Any,
    solver: str,
    margin: float,
    theorem: str,
    hints: Sequence[str],
    extra: Sequence[Any] = (),
    fallback: bool = True,
) -> Solution:
    """Solve with ``solver`` then the fallback; return the numpy values, solver, status, margins, time.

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
        margins = recheck(lmis, values, margin)
        bad = {k: m for k, m in margins.items() if not m < -margin}
        if bad:
            worst = ", ".join(f"{k}: {m:.3g}" for k, m in bad.items())
            report.append((name, "recheck failed", f"status {status!r}; {worst} >= -{margin:g}"))
            continue
        return Solution(values, name, status, margins, time.perf_counter() - t0)
    raise SynthesisError(theorem, "no certified solution", report, solver_hints(hints, tries))


def check_common(solver: str, margin: float) -> str:
    if not isinstance(solver, str) or solver.upper() not in _SUPPORTED_SOLVERS:
        raise ValueError(f"solver: expected one of {_SUPPORTED_SOLVERS}, got {solver!r}")
    positive("margin", margin)
    return solver.upper()


def is_paper_plant(plant: MJSPlant) -> bool:
    """True when ``plant`` has the Section 6 matrices (the measured feasibility limits apply to it)."""
    ref = paper_plant()
    pairs = ((plant.A, ref.A), (plant.B, ref.B), (plant.D, ref.D), (plant.Pi, ref.Pi))
    return all(a.shape == b.shape and np.allclose(a, b, rtol=0, atol=1e-12) for a, b in pairs)

def at_least_identity(name: str, N: int, size: int, scale: float = 1.0) -> list[LMI]:
    """The normalization ``<name>_i >= scale I`` (default ``_NORMALIZATION``) of every mode's certificate."""
    level = _NORMALIZATION * scale

    def pos(i: int) -> Builder:
        return lambda v, bmat: v[f"{name}_{i + 1}"] - level * np.eye(size)

    return [LMI(f"{name}_{i + 1} > I", +1, pos(i)) for i in range(N)]
