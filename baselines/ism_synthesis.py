"""The ISM scheme's design: observer (8) and nominal controller (30) together, as named designs.

:func:`synthesize` solves both LMIs of the :mod:`baselines.lmi` package for a named design of
:data:`DESIGNS`, certifies the result (continuous and sampled mean-square tests), falls back to the
earlier design with a :class:`SynthesisFallbackWarning` when no scale of the design's cost weights is
certified, and, where the unbounded design asks for more than the actuator at the start, bounds the
nominal input (:mod:`baselines.lmi_actuator`, docs/synthesis.md 3.2). It lives apart from the LMI plumbing
so that the actuator bound can build on the :mod:`baselines.lmi` modules without an import cycle.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.errors import SynthesisError
from baselines.lmi.controller import COUPLED_DECAY_DEFAULT, synthesize_controller
from baselines.lmi.cost import GuaranteedCost
from baselines.lmi.observer_gains import synthesize_observer
from baselines.lmi.solve import MISSING, LMIResult
from baselines.stability import (
    StabilityResult,
    closed_loop_continuous,
    closed_loop_sampled,
    jump_probabilities,
    ms_stability_continuous,
    ms_stability_sampled,
)
from mjs_env._checks import one_of, positive
from mjs_env.plant import MJSPlant

FloatArray = NDArray[np.float64]

__all__ = ["DEFAULT_DESIGN", "DESIGNS", "ISMDesign", "SynthesisFallbackWarning", "synthesize"]

# The named designs of the ISM scheme (``synthesize(plant, design=...)``). Each entry gives the observer
# decay of (8) and the keywords of synthesize_controller; explicit keywords override them.
#
# "guaranteed-cost" (default, the ``ism`` baseline): K minimizes the guaranteed-cost bound of
#   GuaranteedCost inside the coupled LMI (30) at decay 0; the weights xi_weight = 3, u_weight = 1e-4
#   were chosen on validation seeds (benchmarks/ism_design_search.py, docs/synthesis.md section 3.1),
#   observer decay 2 (docs/controller.md section 5). The bound presses the solution onto (30); with the
#   certificate's entries of order 1e3-1e5 Clarabel's answers missed the default margin 1e-6 by solver
#   precision (re-check failures of 1e-4 absolute), so this design asks for margin 1e-3 (solve 1e-2).
# "feasibility-0.25": the design shipped before, kept reproducible (the ``ism-feasibility`` baseline):
#   (30) coupled as a feasibility problem at decay 0.25, observer decay 0.
DESIGNS: dict[str, dict[str, Any]] = {
    "guaranteed-cost": {"observer_decay": 2.0, "decay": 0.0, "cost": GuaranteedCost(), "margin": 1e-3},
    "feasibility-0.25": {"observer_decay": 0.0, "decay": COUPLED_DECAY_DEFAULT, "cost": None},
}
DEFAULT_DESIGN = "guaranteed-cost"
# Scales of the design's cost weights tried in turn by synthesize() (1 on the Section 6 plant).
_COST_SCALES = (1.0, 0.1, 0.01, 1e-3)
# The controller synthesize() falls back to (with a SynthesisFallbackWarning) when no scale is certified.
_FALLBACK_DESIGN = "feasibility-0.25"


class SynthesisFallbackWarning(UserWarning):
    """The requested design had no certified solution; an earlier design was used (and recorded)."""


@dataclass(frozen=True)
class ISMDesign:
    """Observer and nominal controller of the ISM scheme, with the stability verdicts.

    Attributes
    ----------
    L : ndarray (N, q, n_aug)
        Observer gains (6).
    K : ndarray (N, p, n_aug)
        Nominal controller gains, ``u1 = +K_i x_bar - K_hi h_hat`` (16).
    observer, controller : LMIResult
    mean_square_stable : bool
        Continuous-time second-moment test of ``A_bar_i + B_bar_i K_i`` (undisturbed ISM sliding motion)
        and, when ``dt`` was given, the sampled test of the same gains under a ``dt`` hold.
    ms_stability : StabilityResult
        The continuous test.
    status : str
        ``"ok"`` when both syntheses passed their re-checks and the loop is mean-square stable, else a
        short reason.
    recheck_ok : bool
    solve_time_s : float
        Observer plus controller, construction included.
    design : str
        The name of the design in :data:`DESIGNS` (``"custom"`` when keywords changed it).
    ms_sampled : StabilityResult or None
        Sampled second-moment test (spectral radius) at the ``dt`` given to :func:`synthesize`.
    actuator : dict or None
        With ``u_max`` given to :func:`synthesize`: the actuator-bound record of
        :func:`baselines.lmi_actuator.bound_input` (``certified``, ``active``, the ``budget`` split,
        ``bound`` per mode, ``u1_at_0``, ``reason``, ``ran``, ``first_input``, ``feedforward``); None
        without.
    feedforward : ndarray (N, p, n_y) or None
        Reference feedforward of the nominal, ``u1 += N_i y_h`` with ``N_i = U_i - K_i [X_i; 0]``, where
        the actuator bound ran (docs/synthesis.md 3.2, note 25c); None otherwise (the paper's (16)).
    """

    L: FloatArray
    K: FloatArray
    observer: LMIResult
    controller: LMIResult
    mean_square_stable: bool
    ms_stability: StabilityResult
    status: str
    recheck_ok: bool
    solve_time_s: float
    design: str = DEFAULT_DESIGN
    ms_sampled: StabilityResult | None = None
    actuator: dict[str, Any] | None = None
    feedforward: FloatArray | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "design": self.design,
            "K": self.K.tolist(),
            "L": self.L.tolist(),
            "status": self.status,
            "recheck_ok": self.recheck_ok,
            "mean_square_stable": self.mean_square_stable,
            "ms_abscissa": self.ms_stability.abscissa_or_radius,
            "ms_sampled_radius": None if self.ms_sampled is None else self.ms_sampled.abscissa_or_radius,
            "solve_time_s": self.solve_time_s,
            "observer": self.observer.to_dict(),
            "controller": self.controller.to_dict(),
            "actuator": self.actuator,
            "feedforward": None if self.feedforward is None else self.feedforward.tolist(),
        }


def synthesize(
    plant: MJSPlant,
    lam1: float = 0.8,
    observer_decay: float | None = None,
    design: str = DEFAULT_DESIGN,
    dt: float | None = None,
    u_max: float | None = None,
    actuator: str = "auto",
    **controller_kwargs: Any,
) -> ISMDesign:
    """Observer (Theorem 1) and nominal controller (Theorem 3/4) for ``plant``.

    Parameters
    ----------
    plant : MJSPlant
    lam1 : float
        Observer's ``lambda_1`` in (8).
    observer_decay : float, optional
        Observer's certified decay rate; default: the design's (2 for ``"guaranteed-cost"``, 0 for
        ``"feasibility-0.25"``).
    design : str
        A key of :data:`DESIGNS`: ``"guaranteed-cost"`` (default) or ``"feasibility-0.25"`` (the
        earlier default). Its controller keywords are defaults that ``controller_kwargs`` override.
    dt : float, optional
        Control interval: also run the sampled mean-square test of ``K`` under a ``dt`` hold (an
        unstable verdict makes ``status`` say so).
    u_max : float, optional
        Actuator limit (> 0; the env's ``config.u_max``): bound the nominal input over an ellipsoid
        containing ``x_bar(0)`` (:func:`baselines.lmi_actuator.bound_input`, docs/synthesis.md 3.2), or
        warn (:class:`~baselines.lmi_actuator.ActuatorBoundWarning`) and record it in
        ``ISMDesign.actuator`` where that cannot be certified. None (default): no bound, the design as
        before this option existed (the coupled form without Theorem 4 only).
    actuator : {"auto", "always"}
        With ``u_max``: ``"auto"`` (default) runs the bound only where the unbounded design's first input
        exceeds the budget, ``||K_m0 x_bar(0)|| > u1_max`` (elsewhere the design is exactly the one with
        ``u_max=None``; the check is recorded in ``ISMDesign.actuator``); ``"always"`` runs it whatever
        the first input. Where the bound runs, the design also carries the reference feedforward
        (``ISMDesign.feedforward``).
    **controller_kwargs
        Passed to :func:`synthesize_controller` (``form``, ``decay``, ``lambdas``, ``theorem4``, ``beta``,
        ``zeta``, ``cost``, ``normalization``, ``solver``, ``margin``); ``solver`` and ``margin`` also
        apply to the observer.

    Returns
    -------
    ISMDesign
    """
    one_of("design", design, tuple(DESIGNS))
    from baselines.lmi_actuator import ACTUATOR_MODES

    one_of("actuator", actuator, ACTUATOR_MODES)
    if u_max is None and actuator != "auto":
        raise ValueError(f"actuator={actuator!r} needs u_max (the actuator limit); u_max=None never bounds")
    if u_max is not None:
        from baselines.lmi_actuator import check_u_max

        u_max = check_u_max(u_max)
        if controller_kwargs.get("form") == "printed" or controller_kwargs.get("theorem4") \
                or controller_kwargs.get("zeta") is not None:
            raise ValueError("u_max: the actuator bound is built for the coupled form without Theorem 4; "
                             "expected u_max=None with form='printed', theorem4 or zeta")
    preset = dict(DESIGNS[design])
    preset_obs_decay = preset.pop("observer_decay")
    obs_decay = preset_obs_decay if observer_decay is None else observer_decay
    if controller_kwargs.get("form") == "printed" or controller_kwargs.get("theorem4") \
            or controller_kwargs.get("zeta") is not None:
        preset.pop("cost", None)  # the printed form and Theorem 4 have no guaranteed-cost variant
        if controller_kwargs.get("form") == "printed":
            preset.pop("decay", None)  # the printed form's own default decay
    kwargs = {**preset, **controller_kwargs}
    same = (observer_decay is None or observer_decay == DESIGNS[design]["observer_decay"]) and all(
        k in ("solver", "margin") or DESIGNS[design].get(k, MISSING) == v
        for k, v in controller_kwargs.items())
    name = design if same else "custom"
    t0 = time.perf_counter()
    obs_kwargs = {k: controller_kwargs[k] for k in ("solver", "margin") if k in controller_kwargs}
    observer = synthesize_observer(plant, lam1=lam1, decay=obs_decay, **obs_kwargs)
    cost = kwargs.get("cost")
    if cost is not None and "cost" not in controller_kwargs:
        # The design's weights may be more than the lambda columns of (30) admit on another plant
        # (note 25): retry with the weights scaled down (same criterion up to a factor) before failing.
        controller = None
        used: dict[str, Any] = kwargs
        last_error = SynthesisError("synthesize", "no scale of the cost weights was tried")
        for factor in _COST_SCALES:
            try:
                # Clarabel alone unless told otherwise: SCS takes a minute or more to declare a scale
                # infeasible (the work has to stay bounded), and Clarabel certifies the paper plant's design.
                used = {"fallback": False, **kwargs, "cost": cost.scaled(factor)}
                controller = synthesize_controller(plant, **used)
            except SynthesisError as exc:
                last_error = exc
                continue
            controller.params["cost_scale"] = factor
            break
        if controller is None:
            # No scale of the weights is certified on this plant (e.g. a badly conditioned cost LMI):
            # fall back to the earlier feasibility design, said loudly and recorded, never silently.
            fallback = {k: v for k, v in DESIGNS[_FALLBACK_DESIGN].items() if k != "observer_decay"}
            try:
                used = {"fallback": False, **kwargs, **fallback}  # Clarabel alone here too
                controller = synthesize_controller(plant, **used)
            except SynthesisError:
                raise last_error from None
            warnings.warn(f"synthesize: the {design!r} design has no certified solution on this plant "
                          f"({last_error.reason}); using the {_FALLBACK_DESIGN!r} controller instead "
                          "(recorded as params['fallback'])", SynthesisFallbackWarning, stacklevel=2)
            controller.params["cost_scale"] = 0.0
            controller.params["fallback"] = _FALLBACK_DESIGN
            name = f"{design} (fallback: {_FALLBACK_DESIGN})"
    else:
        used = kwargs
        controller = synthesize_controller(plant, **kwargs)
    record = None
    feedforward = None
    if u_max is not None:
        from baselines.linear import reference_feedforward
        from baselines.lmi_actuator import bound_input

        controller, record = bound_input(plant, controller, u_max, used, mode=actuator)
        if record["feedforward"]:
            feedforward = reference_feedforward(plant, controller.gains)
    ms = ms_stability_continuous(closed_loop_continuous(plant, controller.gains), plant.Pi)
    ms_s = None
    if dt is not None:
        h = positive("dt", dt)
        ms_s = ms_stability_sampled(closed_loop_sampled(plant, h, controller.gains),
                                    jump_probabilities(plant.Pi, h))
    recheck = observer.recheck_ok and controller.recheck_ok
    stable = ms.stable and (ms_s is None or ms_s.stable)
    if not recheck:
        status = "re-check failed"
    elif not ms.stable:
        status = "mean-square unstable (printed form gives no jump-system guarantee)"
    elif ms_s is not None and not ms_s.stable:
        status = (f"mean-square unstable under the {dt:g} s hold "
                  f"(sampled radius {ms_s.abscissa_or_radius:.6g})")
    else:
        status = "ok"
    return ISMDesign(
        L=observer.gains,
        K=controller.gains,
        observer=observer,
        controller=controller,
        mean_square_stable=stable,
        ms_stability=ms,
        status=status,
        recheck_ok=recheck,
        solve_time_s=time.perf_counter() - t0,
        design=name,
        ms_sampled=ms_s,
        actuator=record,
        feedforward=feedforward,
    )
