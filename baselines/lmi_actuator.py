"""Actuator bound in the LMI synthesis of the ISM nominal control (DESIGN-NOTES 11).

The LMIs (30) of the paper, with or without the guaranteed-cost columns, do not look at ``u_max``: a
design can be certified and still ask for inputs far beyond the actuator (on a 3-state user plant the
first ``u1`` was -2000 against ``u_max = 100``). Following Boyd et al. (1994), ch. 7, the nominal input
``u1 = K_i x_bar`` is bounded over an ellipsoid that contains the initial state. With ``Q_i = P_i^-1``
the certificate of (30), ``T_2i = K_i Q_i`` and a level ``gamma > 0`` of ``V = x_bar^T P_r x_bar``, let
``E_i = {x_bar : x_bar^T (gamma Q_i)^-1 x_bar <= 1}`` (the level set ``V <= gamma`` of mode ``i``).
Then, for the initial mode ``m0`` and every mode ``i``::

    [[gamma, x_bar(0)^T], [x_bar(0), Q_m0]] > 0         x_bar(0) in E_m0 (Schur complement)
    [[(u1_max^2 / gamma) I, T_2i], [T_2i^T, Q_i]] > 0    gamma K_i Q_i K_i^T < u1_max^2 I

so ``max over E_i of |K_i x_bar| = sqrt(gamma K_i Q_i K_i^T) < u1_max`` (for ``p = 1``; the 2-norm for
``p > 1``). Both are linear in ``(Q_i, T_2i)`` for a fixed ``gamma``, which is searched on a grid (as
``zeta`` in Theorem 4). The split of the actuator (:class:`InputBudget`)::

    u_max = u1_max + u2_max + uh_max,    u2_max = max_i ||G_i||   (switching term (18), |u2| <= ||G_i||)
                                         uh_max = max_i ||K_h,i|| h_max   (the observer's -K_h h_hat)

with ``G_i`` at the ISM layer's default ``alpha = epsilon = d_bound = 1`` and ``h_max`` the peak of
``|V_i e^{W_i t} sigma(0)|`` over the horizon (the nominal exosystem from the plant's ``sigma(0)``).

When it runs (:func:`bound_input`): only where the unbounded design's first input exceeds the budget,
``||K_m0 x_bar(0)|| > u1_max`` (``actuator="always"`` forces it). Where it runs, the nominal also gets the
reference feedforward ``N_i = U_i - K_i [X_i; 0]`` (not in the paper's (16); docs/synthesis.md note 25c):
``u1 = u_ss,i + K_i (x_bar - [x_ss,i; 0])``, so the ellipsoid contains ``x_bar(0) - [x_ss,m0; 0]``
instead of ``x_bar(0)`` and ``K_i x`` gets ``u1_max - max_i ||u_ss,i||`` (:func:`steady_offset`).

What is certified, and what is not (docs/synthesis.md 3.2): for the undisturbed loop with constant
``y_h`` in one mode the level set about ``[x_ss,i; 0]`` is invariant in expectation (the coupled (30)
makes ``E V`` decrease), and inside it ``u1`` never saturates. Not covered: the switches (the centre
moves with the mode, and ``V_r`` jumps when ``P_i != P_j``, so the set is not invariant path by path),
the disturbances, and a randomized ``y_h``. The certificate always bounds the first input, ``|u1(0)| <
u1_max``; saturation later must be checked in simulation.

References
----------
S. Boyd, L. El Ghaoui, E. Feron, V. Balakrishnan, *Linear Matrix Inequalities in System and Control
Theory*, SIAM 1994, sections 7.2.1 (invariant ellipsoids) and 7.2.3 (input constraints).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from baselines.errors import SynthesisError
from baselines.lmi.controller import synthesize_controller
from baselines.lmi.solve import LMI, LMIResult, sym_bmat
from mjs_env._checks import positive
from mjs_env.plant import MJSPlant

FloatArray = NDArray[np.float64]

__all__ = [
    "ACTUATOR_MODES",
    "GAMMA_GRID",
    "WEIGHT_PATH",
    "ActuatorBoundWarning",
    "InputBudget",
    "actuator_certificate",
    "actuator_lmis",
    "bound_input",
    "check_u_max",
    "input_budget",
    "steady_offset",
]

# Levels gamma tried, relative to V(0) of the unbounded design (the natural scale of the certificate:
# the guaranteed-cost P_i is a cost-to-go, so gamma is of the order of the cost bound).
GAMMA_GRID = (0.1, 1.0, 10.0, 100.0, 1000.0)
# Where the design's own weights admit no bounded solution, the integral weight is lowered and the input
# weight raised, in this order (factors on xi_weight, u_weight): without a reference feedforward (16)
# u1(0) = K_x x(0), and a large integral weight makes K_x large (on the user plant of
# tests/data/user-3state-unstable.yaml: |u1(0)| = 2008 at the design's weights).
WEIGHT_PATH = ((1.0, 1.0), (0.1, 10.0), (0.01, 10.0))


class ActuatorBoundWarning(UserWarning):
    """The actuator bound could not be certified; the design is used anyway and the failure recorded."""


def check_u_max(u_max: object) -> float:
    """``u_max`` as a finite float > 0 (input units).

    Raises
    ------
    ValueError
        ``u_max`` is not finite or not > 0.
    TypeError
        ``u_max`` is not a real number (strings and bools are refused).
    """
    return positive("u_max", u_max, unit="(actuator limit, input units)")


@dataclass(frozen=True)
class InputBudget:
    """The split of the actuator limit between the terms of ``u = u1 + u2`` (16), (18).

    Attributes
    ----------
    u_max : float
        The actuator limit (``EnvConfig.u_max``).
    u2_max : float
        Bound on the switching term: ``|u2| <= max_i ||G_i||`` for both switching laws.
    uh_max : float
        Bound on the observer's disturbance compensation ``K_h,i h_hat`` (``max_i ||K_h,i|| h_max``).
    u1_max : float
        What is left for the feedback ``K_i x_bar``: ``u_max - u2_max - uh_max`` (may be <= 0: then
        nothing can be certified).
    h_max : float
        Peak of the nominal ``|h(t)|`` used for ``uh_max``.
    """

    u_max: float
    u2_max: float
    uh_max: float
    u1_max: float
    h_max: float

    def to_dict(self) -> dict[str, float]:
        """JSON-ready form."""
        return {"u_max": self.u_max, "u2_max": self.u2_max, "uh_max": self.uh_max, "u1_max": self.u1_max,
                "h_max": self.h_max}


def input_budget(plant: MJSPlant, u_max: float, horizon: float = 10.0, alpha: float = 1.0,
                 epsilon: float = 1.0, d_bound: float = 1.0) -> InputBudget:
    """The :class:`InputBudget` of ``plant`` under the actuator limit ``u_max``.

    Parameters
    ----------
    plant : MJSPlant
    u_max : float
        Actuator limit (> 0).
    horizon : float
        Seconds over which the peak of the nominal disturbance ``h = V_i sigma`` is taken.
    alpha, epsilon, d_bound : float
        The ISM layer's switching parameters (:class:`baselines.ism.ISMPolicy` defaults).
    """
    from baselines.ism import surface_matrices, switching_gains  # lazy: ism imports the observer

    u_max = check_u_max(u_max)
    horizon = positive("horizon", horizon, unit="seconds")
    G = switching_gains(plant, surface_matrices(plant), alpha, epsilon, d_bound)
    u2_max = max(float(np.linalg.norm(G[i], 2)) for i in range(plant.n_modes))
    ts = np.linspace(0.0, horizon, 1001)
    h_max = 0.0
    for i in range(plant.n_modes):
        step = expm(plant.W[i] * (ts[1] - ts[0]))
        sigma = np.asarray(plant.sigma0, dtype=np.float64)
        for _ in ts:
            h_max = max(h_max, float(np.linalg.norm(plant.V[i] @ sigma)))
            sigma = step @ sigma
    Kh = [np.linalg.pinv(plant.B_bar[i]) @ plant.C_bar[i] for i in range(plant.n_modes)]
    uh_max = max(float(np.linalg.norm(k, 2)) for k in Kh) * h_max
    return InputBudget(u_max, u2_max, uh_max, u_max - u2_max - uh_max, h_max)


def _x_bar0(plant: MJSPlant) -> FloatArray:
    return np.concatenate([np.asarray(plant.x0, dtype=np.float64), np.zeros(plant.n_outputs)])


def steady_offset(plant: MJSPlant) -> tuple[FloatArray, float]:
    """``(x_bar(0) - [x_ss,m0; 0], max_i ||u_ss,i||)`` at the plant's nominal ``y_h``.

    With the reference feedforward ``N_i = U_i - K_i [X_i; 0]`` the nominal input is ``u1 = u_ss,i +
    K_i (x_bar - [x_ss,i; 0])``: the ellipsoid must contain the start's deviation from the initial mode's
    steady state, and ``max_i ||u_ss,i||`` (``u_ss,i = U_i y_h``) comes off the budget of ``K_i x``.
    """
    from baselines.linear import steady_state_maps  # lazy: linear imports the policy machinery

    X, U = steady_state_maps(plant)
    y_h = np.asarray(plant.y_h, dtype=np.float64)
    x_ss = X[plant.mode0] @ y_h
    u_ss = max(float(np.linalg.norm(U[i] @ y_h)) for i in range(plant.n_modes))
    return _x_bar0(plant) - np.concatenate([x_ss, np.zeros(plant.n_outputs)]), u_ss


def actuator_lmis(plant: MJSPlant, u1_max: float, gamma: float,
                  x0: FloatArray | None = None) -> list[LMI]:
    """The two LMIs of the module docstring for every mode, as ``LMI`` objects of :mod:`baselines.lmi.solve`.

    They read ``Q_i`` and ``T2_i`` from the value map (the variables of
    :func:`baselines.lmi.controller.synthesize_controller`) and are re-checked in numpy with the others.
    ``x0``: the point the ellipsoid must contain (default ``x_bar(0)``; with the reference feedforward,
    the deviation of :func:`steady_offset`).
    """
    u1_max = positive("u1_max", u1_max)
    gamma = positive("gamma", gamma)
    N, p = plant.n_modes, plant.n_inputs
    x0 = (_x_bar0(plant) if x0 is None else np.asarray(x0, dtype=np.float64)).reshape(-1, 1)
    m0 = plant.mode0

    def bound(i: int) -> Callable[[dict[str, Any], Callable[..., Any]], Any]:
        # [[(u1_max^2 / gamma) I, T2_i], [T2_i^T, Q_i]] > 0  <=>  gamma K_i Q_i K_i^T < u1_max^2 I.
        return lambda v, bmat: sym_bmat([(u1_max**2 / gamma) * np.eye(p), v[f"T2_{i + 1}"]],
                                         [v[f"Q_{i + 1}"]], bmat)

    def contains(v: dict[str, Any], bmat: Callable[..., Any]) -> Any:
        # [[gamma, x0^T], [x0, Q_m0]] > 0  <=>  x0^T Q_m0^-1 x0 < gamma.
        return sym_bmat([np.array([[gamma]]), x0.T], [v[f"Q_{m0 + 1}"]], bmat)

    out = [LMI(f"|K_{i + 1} x| <= u1_max on E_{i + 1}", +1, bound(i)) for i in range(N)]
    out.append(LMI(f"x_bar(0) in E_{m0 + 1}", +1, contains))
    return out


def actuator_certificate(plant: MJSPlant, K: FloatArray, Q: FloatArray, u1_max: float,
                         gamma: float | None = None, x0: FloatArray | None = None) -> dict[str, Any]:
    """Re-check in numpy the actuator bound of gains ``K`` with the certificate ``Q`` of (30).

    Parameters
    ----------
    plant : MJSPlant
    K : ndarray (N, p, n_aug)
        Gains, ``u1 = +K_i x_bar``.
    Q : ndarray (N, n_aug, n_aug)
        ``Q_i = P_i^-1`` of (30).
    u1_max : float
        Budget of the feedback term.
    gamma : float, optional
        Level of ``V``; default: the smallest that puts ``x_bar(0)`` in ``E_m0``, ``x_bar(0)^T P_m0
        x_bar(0)``.
    x0 : ndarray (n_aug,), optional
        The point to contain instead of ``x_bar(0)`` (:func:`steady_offset` with the feedforward).

    Returns
    -------
    dict
        ``gamma``; ``E`` (N, n_aug, n_aug), the ellipsoids' shape matrices ``gamma Q_i`` (``E_i =
        {x : x^T E^-1 x <= 1}``); ``x0_level`` ``= x_bar(0)^T E_m0^-1 x_bar(0)`` (<= 1 when contained);
        ``bound`` (N,), ``max over E_i of ||K_i x|| = sqrt(||K_i E_i K_i^T||)``; ``u1_at_0`` ``=
        ||K_m0 x_bar(0)||``; ``ok`` (contained and every bound <= ``u1_max``).
    """
    x0 = _x_bar0(plant)
    m0 = plant.mode0
    if gamma is None:
        gamma = float(x0 @ np.linalg.solve(Q[m0], x0))
    E = gamma * np.asarray(Q, dtype=np.float64)
    level = float(x0 @ np.linalg.solve(E[m0], x0))
    bound = np.array([np.sqrt(float(np.linalg.norm(K[i] @ E[i] @ K[i].T, 2))) for i in range(len(K))])
    return {"gamma": float(gamma), "E": E, "x0_level": level, "bound": bound,
            "u1_at_0": float(np.linalg.norm(K[m0] @ x0)),
            "ok": bool(level <= 1.0 + 1e-9 and np.all(bound <= u1_max))}


ACTUATOR_MODES = ("auto", "always")


def bound_input(plant: MJSPlant, controller: LMIResult, u_max: float,
                controller_kwargs: dict[str, Any], mode: str = "auto") -> tuple[LMIResult, dict[str, Any]]:
    """Make the nominal controller respect the actuator, or say loudly that it cannot.

    0. Activation (``mode="auto"``): the bound runs only where the unbounded design asks for more than
       the actuator at the start, ``||K_m0 x_bar(0)|| > u1_max`` (``m0 = plant.mode0``, ``u1_max`` of
       :func:`input_budget`). Otherwise ``controller`` is returned unchanged, without feedforward (the
       Section 6 plant: 39.9 < 98.3, so ``ism`` there is the design of before). ``mode="always"`` runs
       the bound whatever the first input.
    1. Where it runs, the nominal also gets the reference feedforward ``N_i = U_i - K_i [X_i; 0]``
       (``record["feedforward"] = True``; :func:`baselines.ism_synthesis.synthesize` computes ``N_i`` from the
       final gains), so the ellipsoid must contain the deviation ``x_bar(0) - [x_ss,m0; 0]`` and the
       budget of ``K_i x`` is ``u1_max - max_i ||u_ss,i||`` (:func:`steady_offset`; docs/synthesis.md
       3.2 and note 25c). The given gains are kept if their certificate already meets that bound.
    2. Otherwise :func:`baselines.lmi.controller.synthesize_controller` is solved again with
       ``controller_kwargs`` plus :func:`actuator_lmis` for ``gamma = gamma_0 g``, ``g`` in
       :data:`GAMMA_GRID`; the certified solution with the lowest cost bound (the first one for a
       feasibility design) is returned. With a guaranteed cost, the weights are moved along
       :data:`WEIGHT_PATH` until a level is certified
       (the factors used are recorded as ``weights``; an :class:`ActuatorBoundWarning` says so when they
       are not the design's own).
    3. If still none is certified, the same search runs without the cost (a feasibility design,
       ``weights: "feasibility"``, with a warning); if that fails too, or the budget is <= 0, an
       :class:`ActuatorBoundWarning` is issued and the unbounded gains are kept (with the feedforward);
       the record says so (``certified: False``).

    Returns
    -------
    (LMIResult, dict)
        The controller and the record stored in :attr:`baselines.ism_synthesis.ISMDesign.actuator`: ``mode``,
        ``ran`` (the bound ran), ``first_input`` (``||K_m0 x_bar(0)||`` of the unbounded design, the
        activation check), the ``budget`` (with ``u_ss_max`` and ``u1_ff_max``, the budget of ``K x``
        where the feedforward is on), ``feedforward``, ``certified`` (the ellipsoid bound holds for the
        returned gains; where the bound did not run, whether it would have held), ``active`` (the bound
        changed the gains), ``gamma``, ``bound`` (per mode), ``u1_at_0`` (``||K_m0 x0||`` at the point
        contained), ``x0_level``, ``reason``, ``grid_tried``.
    """
    if mode not in ACTUATOR_MODES:
        raise ValueError(f"actuator: expected one of {ACTUATOR_MODES}, got {mode!r}")
    horizon = float(getattr(controller_kwargs.get("cost"), "horizon", 10.0))
    budget = input_budget(plant, u_max, horizon=horizon)
    K, Q = controller.gains, controller.certificates["Q"]
    first = float(np.linalg.norm(K[plant.mode0] @ _x_bar0(plant)))
    offset, u_ss_max = steady_offset(plant)
    u1_ff = budget.u1_max - u_ss_max
    record: dict[str, Any] = {"mode": mode, "first_input": first,
                              "budget": {**budget.to_dict(), "u_ss_max": u_ss_max, "u1_ff_max": u1_ff},
                              "ran": mode == "always" or first > budget.u1_max, "feedforward": False,
                              "active": False, "grid_tried": 0}

    def finish(res: LMIResult, cert: dict[str, Any], certified: bool, reason: str) -> tuple[LMIResult,
                                                                                             dict[str, Any]]:
        record.update(certified=certified, reason=reason, gamma=cert["gamma"], bound=cert["bound"].tolist(),
                      u1_at_0=cert["u1_at_0"], x0_level=cert["x0_level"])
        res.params["actuator"] = {k: v for k, v in record.items() if k != "budget"}
        return res, record

    if not record["ran"]:
        cert0 = actuator_certificate(plant, K, Q, max(budget.u1_max, 0.0))
        return finish(controller, cert0, bool(cert0["ok"]),
                      f"not needed: the unbounded design's first input |K x_bar(0)| = {first:.4g} <= "
                      f"u1_max = {budget.u1_max:.4g}")
    record["feedforward"] = True
    cert0 = actuator_certificate(plant, K, Q, max(u1_ff, 0.0), x0=offset)
    if u1_ff <= 0.0:
        reason = (f"u_max = {budget.u_max:g} leaves nothing for the feedback u1 after the switching term "
                  f"({budget.u2_max:.3g}), the disturbance compensation ({budget.uh_max:.3g}) and the "
                  f"steady-state input ({u_ss_max:.3g})")
        warnings.warn(f"synthesize: actuator bound not certified: {reason}; the unbounded design is used",
                      ActuatorBoundWarning, stacklevel=3)
        return finish(controller, cert0, False, reason)
    if cert0["ok"]:
        return finish(controller, cert0, True, "the unbounded gains meet the bound (with feedforward)")
    cost = controller_kwargs.get("cost")
    steps: list[tuple[Any, dict[str, Any]]] = []
    if cost is not None:
        for xs, us in WEIGHT_PATH:
            w = type(cost)(cost.e_weight, cost.xi_weight * xs, cost.u_weight * us, cost.horizon)
            steps.append(((xs, us), {**controller_kwargs, "cost": w}))
    steps.append(("feasibility", {**controller_kwargs, "cost": None}))
    best: tuple[LMIResult, dict[str, Any]] | None = None
    errors: list[str] = []
    gamma0 = cert0["gamma"]
    for label, kw in steps:
        kwargs = {**kw, "fallback": False}  # SCS is slow to declare infeasible grid points
        for g in GAMMA_GRID:
            gamma = gamma0 * g
            record["grid_tried"] += 1
            try:
                res = synthesize_controller(plant, **kwargs,
                                            extra_lmis=actuator_lmis(plant, u1_ff, gamma, x0=offset))
            except SynthesisError as exc:
                errors.append(f"{label}, gamma={gamma:.3g}: {exc.reason}")
                continue
            cert = actuator_certificate(plant, res.gains, res.certificates["Q"], u1_ff, gamma, x0=offset)
            if not cert["ok"]:  # the LMI re-check passed; this is the same bound from K and Q directly
                errors.append(f"{label}, gamma={gamma:.3g}: numpy bound {cert['bound'].max():.4g} > "
                              f"{u1_ff:.4g}")
                continue
            if best is None or res.params.get("cost_bound", 0.0) < best[0].params.get("cost_bound", 0.0):
                best = (res, cert)
            if "cost_bound" not in res.params:
                break  # feasibility design: the first certified level will do
        if best is not None:
            record["weights"] = label if isinstance(label, str) else {"xi_weight_factor": label[0],
                                                                       "u_weight_factor": label[1]}
            break
    if best is None:
        reason = (f"no level gamma in {gamma0:.3g} * {GAMMA_GRID} gives |K x| <= {u1_ff:.4g} "
                  f"on an ellipsoid containing x_bar(0) - x_ss, with any weights of {WEIGHT_PATH} or none "
                  f"(unbounded design: max |K x| = {cert0['bound'].max():.4g}, |K x_bar(0)| = "
                  f"{first:.4g}); " + "; ".join(errors[:2]))
        warnings.warn(f"synthesize: actuator bound not certified: {reason}; the unbounded design is used",
                      ActuatorBoundWarning, stacklevel=3)
        return finish(controller, cert0, False, reason)
    if record["weights"] != {"xi_weight_factor": 1.0, "u_weight_factor": 1.0} and cost is not None:
        warnings.warn(f"synthesize: the design's cost weights admit no input-bounded solution on this plant "
                      f"(|K x_bar(0)| = {first:.4g} > u1_max = {budget.u1_max:.4g}); certified with "
                      f"weights {record['weights']} instead (recorded in ISMDesign.actuator)",
                      ActuatorBoundWarning, stacklevel=3)
    record["active"] = True
    return finish(best[0], best[1], True, f"bounded: |K x_bar(0)| was {first:.4g}")
