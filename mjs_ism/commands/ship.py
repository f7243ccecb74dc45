"""``python -m agents.ship RUN_DIR NAME``: its arguments; the run is :func:`agents.ship.ship`."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from agents import ship as module
from mjs_ism.commands._common import add_output_flags, run_tool, tool_parser

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir")
    parser.add_argument("name")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--reference", default="jump-lq",
                        help="baseline scored on the same seeds ('' for none)")
    add_output_flags(parser, None, "")


def _run(args: argparse.Namespace) -> int:
    card = module.ship(args.run_dir, args.name, args.episodes, args.reference, args.force)
    ev = card["eval"]
    print(f"shipped {args.name}: test cost mean {ev['cost_mean']:.4g} on seeds {ev['seeds']}; "
          f"reference {json.dumps(ev.get('reference', {}).get('cost_mean'))}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = tool_parser("python -m agents.ship", (module.__doc__ or "").splitlines()[0], add_arguments)
    return run_tool(parser, argv, _run)
