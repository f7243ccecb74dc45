"""``python -m benchmarks.mismatch_crossover``: its arguments; the run is
:func:`benchmarks.mismatch_crossover.run_crossover`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from benchmarks import mismatch_crossover as study
from mjs_ism.commands._common import add_output_flags, run_tool, tool_parser, write_json_result

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--levels", type=float, nargs="+", default=list(study.DEFAULT_LEVELS), metavar="F",
                        help="perturbation levels in (0, 1) (default: "
                             f"{' '.join(f'{f:g}' for f in study.DEFAULT_LEVELS)})")
    parser.add_argument("--timesteps", type=int, default=study.ResidualRecipe.timesteps,
                        help="PPO steps per residual agent (default %(default)s)")
    parser.add_argument("--learning-rate", type=float, default=study.RECIPE_F["learning_rate"],
                        help="PPO learning rate of the agents (default %(default)s, recipe F)")
    parser.add_argument("--seed", type=int, default=study.ResidualRecipe.seed,
                        help="training seed of the agents (default %(default)s)")
    parser.add_argument("--runs", default="runs/mismatch",
                        help="folder of the agents' run folders; finished runs are reused "
                             "(default %(default)s)")
    parser.add_argument("--test-episodes", type=int, default=20, help="test seeds scored (default 20)")
    parser.add_argument("--validation-episodes", type=int, default=20,
                        help="validation seeds for the checkpoint choice (default 20)")
    parser.add_argument("--no-agents", action="store_true", help="the experts only (no training)")
    parser.add_argument("--figure", default="docs/figures/mismatch-crossover.png",
                        help="where the PNG goes (default %(default)s; 'none': no figure)")
    add_output_flags(parser, "also write the results to this JSON file",
                     "retrain existing agent runs and replace an existing --json file")


def _run(args: argparse.Namespace) -> int:
    recipe = study.ResidualRecipe(timesteps=args.timesteps, seed=args.seed,
                                  params={**study.RECIPE_F, "learning_rate": args.learning_rate})
    result = study.run_crossover(tuple(args.levels), recipe, args.runs, args.test_episodes,
                                 args.validation_episodes, force=args.force, train_agents=not args.no_agents)
    result["argv"] = args.argv
    print()
    print(study.format_table(result["levels"]))
    if args.figure != "none":
        print(f"wrote {study.plot_crossover(result, args.figure)}")
    write_json_result(args, result, announce=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.mismatch_crossover``: residual agents trained on the perturbed plant against
    the experts designed on the nominal one, per perturbation level (cost / jump-lqg, paired 95 %)."""
    parser = tool_parser("python -m benchmarks.mismatch_crossover", main.__doc__, add_arguments)
    return run_tool(parser, argv, _run)
