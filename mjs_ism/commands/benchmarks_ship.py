"""``python -m benchmarks.ship``: its arguments; the runs are :func:`benchmarks.ship.build` (``--build``)
and :func:`benchmarks.ship.ship_with_scores` (``RUN_DIR NAME``)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from agents.hyperparameters import parse_env_kwargs
from benchmarks import ship as module
from benchmarks.ship import RANDOMIZED_ENV_KWARGS, ShipRecipe, build, print_card, ship_with_scores
from mjs_ism.commands._common import add_output_flags, run_tool, tool_parser

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", nargs="?", help="a run folder to ship (not with --build)")
    parser.add_argument("name", nargs="?", help="its shipped name")
    parser.add_argument("--build", action="store_true",
                        help="train, select and ship ppo-pretrained and bc-pretrained (ShipRecipe)")
    parser.add_argument("--runs", default="runs/ship", help="--build: folder of the training runs")
    parser.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY=VALUE",
                        help="--build: training episodes' gym.make keywords instead of the randomization "
                        f"{RANDOMIZED_ENV_KWARGS} (given alone: the paper's task only)")
    parser.add_argument("--episodes", type=int, default=20, help="test episodes per scenario of the card")
    parser.add_argument("--reference", default="jump-lq",
                        help="baseline scored on the same seeds ('' for none)")
    add_output_flags(parser, None, "replace existing runs and shipped files")


def main(argv: Sequence[str] | None = None) -> int:
    parser = tool_parser("python -m benchmarks.ship", (module.__doc__ or "").splitlines()[0], add_arguments)

    def body(args: argparse.Namespace) -> int:
        if args.build:
            if args.run_dir is not None:
                parser.error("--build takes no RUN_DIR NAME")
            recipe = ShipRecipe(runs=args.runs, test_episodes=args.episodes)
            if args.env_kwargs is not None:
                recipe.env_kwargs = parse_env_kwargs(args.env_kwargs)
            for card in build(recipe, args.force, command=" ".join(args.argv)).values():
                print_card(card)
            return 0
        if args.run_dir is None or args.name is None:
            parser.error("expected RUN_DIR NAME, or --build")
        print_card(ship_with_scores(args.run_dir, args.name, args.episodes, args.reference, args.force))
        return 0

    return run_tool(parser, argv, body)
