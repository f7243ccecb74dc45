"""``python -m agents.bc --out DIR``: its arguments; the run is :func:`agents.bc.run_bc` with an
:class:`agents.bc.BCConfig`."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from agents.bc import BCConfig, run_bc
from agents.hyperparameters import parse_env_kwargs
from mjs_ism.commands._common import add_output_flags, config_from, run_tool, tool_parser

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--expert", default="ism", help="baseline name (default ism)")
    parser.add_argument("--episodes", type=int, default=16, help="expert episodes (default 16)")
    parser.add_argument("--epochs", type=int, default=30, help="epochs (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    parser.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY=VALUE")
    parser.add_argument("--hyperparams", default=None, help="PPO YAML (network shape; default ours)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--final-eval-episodes", type=int, default=20, dest="test_episodes",
                        metavar="FINAL_EVAL_EPISODES")
    parser.add_argument("--validation-episodes", type=int, default=0,
                        help="student's costs on validation seeds 2000000.. (default 0: none)")
    parser.add_argument("--frame-stack", type=int, default=1, metavar="K",
                        help="stack the last K observations for the student (default 1: none)")
    add_output_flags(parser, None, "replace an existing output folder")


def _run(args: argparse.Namespace) -> int:
    result = run_bc(config_from(BCConfig, args, env_kwargs=parse_env_kwargs(args.env_kwargs),
                                command=" ".join(args.argv)))
    info = result["bc"]
    print(f"cloned {args.expert!r}: loss {info['loss_first']:.3g} -> {info['loss_last']:.3g}; "
          f"expert cost {info['expert_cost_mean']:.4g}; student test cost {result.get('eval_cost_mean')}")
    print(json.dumps({k: v for k, v in result.items() if k != "bc"}, default=str)[:400])
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.bc --out DIR``: clone the expert and save the student as a loadable model."""
    parser = tool_parser("python -m agents.bc", main.__doc__, add_arguments)
    return run_tool(parser, argv, _run)
