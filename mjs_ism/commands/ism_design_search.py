"""``python -m benchmarks.ism_design_search``: its arguments; the run is
:func:`benchmarks.ism_design_search.search`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from benchmarks import ism_design_search
from mjs_env._checks import as_int
from mjs_env.protocol import VALIDATION_SEED0
from mjs_ism.commands._common import add_output_flags, run_tool, tool_parser, write_json_result

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=20, help="validation episodes per scenario")
    add_output_flags(parser, "write the rows as JSON (refuses an existing file)", "overwrite --json")


def _run(args: argparse.Namespace) -> int:
    episodes = as_int("--episodes", args.episodes, low=1)
    rows = ism_design_search.search(episodes)
    write_json_result(args, {"rows": rows, "seed0": VALIDATION_SEED0, "episodes": episodes})
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = tool_parser("python -m benchmarks.ism_design_search", ism_design_search.__doc__, add_arguments)
    return run_tool(parser, argv, _run)  # an existing --json is refused before the search
