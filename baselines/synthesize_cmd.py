"""``mjs-ism synthesize``: solve the observer and controller LMIs for the paper's Section 6 plant."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from mjs_env import paper_plant

# baselines.ism_synthesis.DESIGNS and DEFAULT_DESIGN, spelled here so that the CLI starts without cvxpy
# (tests/test_lmi.py checks they agree).
DESIGN_NAMES = ("guaranteed-cost", "feasibility-0.25")

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``synthesize`` subcommand."""
    parser.add_argument("--design", choices=DESIGN_NAMES, default=DESIGN_NAMES[0],
                        help="named design (default guaranteed-cost, the ism baseline's; feasibility-0.25 "
                             "is the earlier default, the ism-feasibility baseline's); the options below "
                             "override its values")
    parser.add_argument("--form", choices=("coupled", "printed"), default="coupled",
                        help="LMI (30) with the mode coupling of ERRATA 12 (default) or as printed")
    parser.add_argument("--decay", type=float, default=None,
                        help="certified decay rate of the Lyapunov function (default: the design's, 0 for "
                             "guaranteed-cost, 0.25 for feasibility-0.25; 1.0 with --form printed, the "
                             "paper's value, infeasible on this plant)")
    parser.add_argument("--lambdas", type=float, nargs=3, default=(0.8, 0.8, 0.8),
                        metavar=("LAM1", "LAM2", "LAM3"), help="lambda_1..3 of (30) (default 0.8 0.8 0.8)")
    parser.add_argument("--lam1-observer", type=float, default=0.8, help="lambda_1 of the observer LMI (8)")
    parser.add_argument("--observer-decay", type=float, default=None,
                        help="certified decay rate of the observer error (default: the design's, 2 for "
                             "guaranteed-cost, 0 (the paper's (8)) for feasibility-0.25)")
    parser.add_argument("--theorem4", action="store_true",
                        help="also impose (37)/(38) as corrected by ERRATA 11 and minimize beta")
    parser.add_argument("--solver", choices=("CLARABEL", "SCS"), default="CLARABEL",
                        help="first solver to try; SCS is the fallback (with SCS first, no fallback)")
    parser.add_argument("--u-max", type=float, default=100.0,
                        help="actuator limit for the input bound (docs/synthesis.md 3.2; default 100, the "
                             "env's); 0 for no bound (the unbounded design of before)")
    parser.add_argument("--actuator", choices=("auto", "always"), default="auto",
                        help="auto (default): the bound runs only where the unbounded design's first input "
                             "exceeds its budget (not on the paper plant); always: force it (with the "
                             "reference feedforward), docs/synthesis.md 3.2")


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Solve, print a summary, and return the result (gains, status, checks, timing)."""
    from baselines.errors import SynthesisError
    from baselines.ism_synthesis import synthesize

    if args.decay is not None and not (np.isfinite(args.decay) and args.decay >= 0):
        raise ValueError(f"--decay: expected a float >= 0, got {args.decay!r}")
    plant = paper_plant()
    # Only what the user set overrides the design (an explicit default would make it "custom").
    kwargs: dict[str, Any] = {"form": args.form, "solver": args.solver}
    if args.form == "coupled":
        kwargs.pop("form")
    if args.decay is not None:
        kwargs["decay"] = args.decay
    if tuple(args.lambdas) != (0.8, 0.8, 0.8):
        kwargs["lambdas"] = tuple(args.lambdas)
    if args.theorem4:
        kwargs["theorem4"] = True
    if args.solver == "CLARABEL":
        kwargs.pop("solver")
    if args.u_max != 0 and args.form == "coupled" and not args.theorem4:
        kwargs["u_max"] = args.u_max  # the ism baseline's bound (registry.ism_design passes config.u_max)
        if args.actuator != "auto":
            kwargs["actuator"] = args.actuator
    try:
        design = synthesize(plant, lam1=args.lam1_observer, observer_decay=args.observer_decay,
                            design=args.design, dt=0.01, **kwargs)
    except SynthesisError as exc:
        # An infeasible LMI is a result the user asked about, not a crash: report it as bad input.
        raise ValueError(str(exc)) from exc
    c, o = design.controller, design.observer
    np.set_printoptions(precision=4, suppress=True, linewidth=110)
    print(f"observer:   {o.theorem}; {o.solver} {o.status}; min margin {-max(o.margins.values()):.3g}")
    for i, L in enumerate(design.L):
        print(f"  L_{i + 1} = {L.tolist()}")
    print(f"controller: {c.theorem}; {c.solver} {c.status}; min margin {-max(c.margins.values()):.3g}")
    for i, K in enumerate(design.K):
        print(f"  K_{i + 1} = {np.round(K, 4).tolist()}   (u1 = +K x_bar)")
    if design.actuator is not None:
        a = design.actuator
        print(f"actuator bound: ran {a['ran']} (|K x_bar(0)| of the unbounded design {a['first_input']:.4g}, "
              f"u1_max {a['budget']['u1_max']:.4g}, mode {a['mode']}); {a['reason']}")
    if design.feedforward is not None:
        for i, N in enumerate(design.feedforward):
            print(f"  N_{i + 1} = {np.round(N, 4).tolist()}   (u1 += N y_h, reference feedforward)")
    if "beta" in c.params:
        print(f"  Theorem 4: beta = {c.params['beta']:.4g}, zeta = {c.params['zeta']:.4g}")
    ms = design.ms_stability
    print(f"design: {design.design}")
    if "cost_bound" in c.params:
        print(f"  guaranteed-cost bound {c.params['cost_bound']:.4g} (weights {c.params['cost']})")
    radius = "n/a" if design.ms_sampled is None else f"{design.ms_sampled.abscissa_or_radius:.6g}"
    print(f"mean-square stable (continuous A_bar + B_bar K, and sampled at dt = 0.01 s): "
          f"{design.mean_square_stable} (second-moment abscissa {ms.abscissa_or_radius:.4g}, "
          f"sampled radius {radius})")
    print(f"re-check ok: {design.recheck_ok}; status: {design.status}; "
          f"solve time {design.solve_time_s:.3f} s")
    return design.to_dict()
