"""``python -m benchmarks.disturbance_agents``: its arguments; the run is
:func:`benchmarks.disturbance_agents.build`."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from benchmarks import disturbance_agents
from mjs_ism.commands._common import add_output_flags, run_tool, tool_parser

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_output_flags(parser, None, f"replace the studies' run folders and the shipped "
                     f"{disturbance_agents.SHIPPED_NAME} (without it, existing ones are refused)")


def _run(args: argparse.Namespace) -> int:
    out = disturbance_agents.build(force=args.force)
    for study in out["studies"]:
        print(json.dumps({"scenario": study["scenario"], "chosen_k": study["chosen_k"],
                          "validation": {k: v["validation_cost_mean"] for k, v in study["runs"].items()}}))
    print(f"shipped {out['card']['name']}: test cost {out['card']['eval']['cost_mean']:.4g}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.disturbance_agents [--force]``: both studies on the validation seeds, then
    ship the disturbance-dominant student (benchmarks.disturbance_agents.build)."""
    parser = tool_parser("python -m benchmarks.disturbance_agents", main.__doc__, add_arguments)
    return run_tool(parser, argv, _run)
