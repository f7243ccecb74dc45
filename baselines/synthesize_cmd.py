"""``mjs-ism synthesize``: solve the observer and controller LMIs for the paper's Section 6 plant.

Its arguments are parsed in :mod:`mjs_ism.commands.synthesize`; :func:`run` takes their values.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mjs_env import paper_plant

# baselines.ism_synthesis.DESIGNS and DEFAULT_DESIGN, spelled here so that the CLI starts without cvxpy
# (tests/test_lmi.py checks they agree).
DESIGN_NAMES = ("guaranteed-cost", "feasibility-0.25")

__all__ = ["DESIGN_NAMES", "run"]


def run(design: str = DESIGN_NAMES[0], form: str = "coupled", decay: float | None = None,
        lambdas: tuple[float, float, float] = (0.8, 0.8, 0.8), lam1_observer: float = 0.8,
        observer_decay: float | None = None, theorem4: bool = False, solver: str = "CLARABEL",
        u_max: float = 100.0, actuator: str = "auto") -> dict[str, Any]:
    """Solve, print a summary, and return the result (gains, status, checks, timing).

    The keywords are those of ``mjs-ism synthesize`` (its ``--help``): the named ``design``, and the
    options that override its values (only those given differ from the defaults here).
    """
    from baselines.errors import SynthesisError
    from baselines.ism_synthesis import synthesize

    if decay is not None and not (np.isfinite(decay) and decay >= 0):
        raise ValueError(f"--decay: expected a float >= 0, got {decay!r}")
    plant = paper_plant()
    # Only what the user set overrides the design (an explicit default would make it "custom").
    kwargs: dict[str, Any] = {"form": form, "solver": solver}
    if form == "coupled":
        kwargs.pop("form")
    if decay is not None:
        kwargs["decay"] = decay
    if tuple(lambdas) != (0.8, 0.8, 0.8):
        kwargs["lambdas"] = tuple(lambdas)
    if theorem4:
        kwargs["theorem4"] = True
    if solver == "CLARABEL":
        kwargs.pop("solver")
    if u_max != 0 and form == "coupled" and not theorem4:
        kwargs["u_max"] = u_max  # the ism baseline's bound (registry.ism_design passes config.u_max)
        if actuator != "auto":
            kwargs["actuator"] = actuator
    try:
        solved = synthesize(plant, lam1=lam1_observer, observer_decay=observer_decay,
                            design=design, dt=0.01, **kwargs)
    except SynthesisError as exc:
        # An infeasible LMI is a result the user asked about, not a crash: report it as bad input.
        raise ValueError(str(exc)) from exc
    c, o = solved.controller, solved.observer
    np.set_printoptions(precision=4, suppress=True, linewidth=110)
    print(f"observer:   {o.theorem}; {o.solver} {o.status}; min margin {-max(o.margins.values()):.3g}")
    for i, L in enumerate(solved.L):
        print(f"  L_{i + 1} = {L.tolist()}")
    print(f"controller: {c.theorem}; {c.solver} {c.status}; min margin {-max(c.margins.values()):.3g}")
    for i, K in enumerate(solved.K):
        print(f"  K_{i + 1} = {np.round(K, 4).tolist()}   (u1 = +K x_bar)")
    if solved.actuator is not None:
        a = solved.actuator
        print(f"actuator bound: ran {a['ran']} (|K x_bar(0)| of the unbounded design {a['first_input']:.4g}, "
              f"u1_max {a['budget']['u1_max']:.4g}, mode {a['mode']}); {a['reason']}")
    if solved.feedforward is not None:
        for i, N in enumerate(solved.feedforward):
            print(f"  N_{i + 1} = {np.round(N, 4).tolist()}   (u1 += N y_h, reference feedforward)")
    if "beta" in c.params:
        print(f"  Theorem 4: beta = {c.params['beta']:.4g}, zeta = {c.params['zeta']:.4g}")
    ms = solved.ms_stability
    print(f"design: {solved.design}")
    if "cost_bound" in c.params:
        print(f"  guaranteed-cost bound {c.params['cost_bound']:.4g} (weights {c.params['cost']})")
    radius = "n/a" if solved.ms_sampled is None else f"{solved.ms_sampled.abscissa_or_radius:.6g}"
    print(f"mean-square stable (continuous A_bar + B_bar K, and sampled at dt = 0.01 s): "
          f"{solved.mean_square_stable} (second-moment abscissa {ms.abscissa_or_radius:.4g}, "
          f"sampled radius {radius})")
    print(f"re-check ok: {solved.recheck_ok}; status: {solved.status}; "
          f"solve time {solved.solve_time_s:.3f} s")
    return solved.to_dict()
