"""``python -m benchmarks.hidden_mode``: its arguments; the run is
:func:`benchmarks.hidden_mode.measure_all`."""

from __future__ import annotations

import argparse
import ast
from collections.abc import Sequence
from typing import Any

from baselines.mode_estimation import HIDDEN_BASELINES
from benchmarks.hidden_mode import measure_all
from mjs_env.protocol import SEED_RANGES, check_seed_block, seed_range_of
from mjs_ism.commands._common import add_output_flags, check_json_target, tool_parser, write_json_result

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("policies", nargs="*", default=list(HIDDEN_BASELINES), metavar="POLICY",
                        help=f"hidden-mode policies (default: {', '.join(HIDDEN_BASELINES)})")
    parser.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    parser.add_argument("--seed0", type=int, default=SEED_RANGES["validation"].start,
                        help="first seed, in the validation or the test range (default: the first "
                             "validation seed)")
    parser.add_argument("--max-steps", type=int, default=1000, help="episode length (default 1000)")
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                        help="a gym.make keyword for both runs, VALUE a Python literal, repeatable "
                             "(e.g. rate_scale_range=(5,5), disturbance_amplitude=3.0)")
    parser.add_argument("--no-output-equation", action="store_true",
                        help="estimator without the output equation (the one-step residual alone)")
    parser.add_argument("--no-dynamics", action="store_true",
                        help="estimator without the one-step residual (the output equation alone)")
    parser.add_argument("--jump-nodes", type=float, nargs="+", default=None, metavar="S",
                        help="jump instants within a step, fractions of dt in (0, 1] "
                             "(default 0.125 0.375 0.625 0.875; 1 alone: every step explained by its "
                             "start mode)")
    add_output_flags(parser, "write the results to this JSON file", "overwrite an existing --json file")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.hidden_mode``: the hidden-mode policies against the mode-observed ones."""
    parser = tool_parser("python -m benchmarks.hidden_mode", main.__doc__, add_arguments)
    args = parser.parse_args(argv)
    where = seed_range_of(args.seed0)
    if where not in ("validation", "test"):
        parser.error(f"--seed0: expected a seed in the validation or the test range, got {args.seed0}")
    seeds = check_seed_block(args.seed0, args.seeds, where, name="--seed0")
    env_kwargs: dict[str, Any] = {}
    for item in args.env:
        key, sep, text = item.partition("=")
        try:
            env_kwargs[key.strip()] = ast.literal_eval(text.strip())
        except (ValueError, SyntaxError):
            parser.error(f"--env: expected KEY=VALUE with VALUE a Python literal, got {item!r}")
        if not sep or not key.strip():
            parser.error(f"--env: expected KEY=VALUE with VALUE a Python literal, got {item!r}")
        if key.strip() == "observe_mode":
            parser.error("--env: observe_mode is set by the measurement (False, then True)")
    estimator: dict[str, Any] = {"use_output": not args.no_output_equation,
                                 "use_dynamics": not args.no_dynamics}
    if args.jump_nodes is not None:
        estimator["jump_nodes"] = tuple(args.jump_nodes)
    check_json_target(args.json, args.force)  # before the episodes: an existing file costs no run
    results = measure_all(args.policies, seeds, args.max_steps, env_kwargs, estimator, where)
    write_json_result(args, results)
    return 0
