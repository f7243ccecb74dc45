"""``mjs-ism synthesize``: its arguments; the run is :func:`baselines.synthesize_cmd.run` (imported
when the command runs: the parser needs no cvxpy)."""

from __future__ import annotations

import argparse
from typing import Any

from baselines.synthesize_cmd import DESIGN_NAMES
from mjs_ism.commands._common import config_from

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``synthesize`` subcommand (the keywords of :func:`baselines.synthesize_cmd.run`)."""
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
    from baselines import synthesize_cmd

    return config_from(synthesize_cmd.run, args)
