"""``python -m benchmarks.speed.vector_throughput``: its arguments; the run is
:func:`benchmarks.speed.vector_throughput.run` (imported by :func:`main`, after the module that
``python -m`` ran has pinned the BLAS threads)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from mjs_ism.commands._common import add_output_flags, config_from, run_tool, tool_parser, write_json_result

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024],
                        help="numbers of copies of the batched env (default 1 64 1024)")
    parser.add_argument("--steps", type=int, default=20000,
                        help="single-env steps per repeat; the batched env runs max(1200, "
                             "steps / N) batched steps (default 20000)")
    parser.add_argument("--repeats", type=int, default=3, help="alternating repeats (default 3)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the actions and resets")
    parser.add_argument("--ppo", type=int, default=0, metavar="STEPS",
                        help="also train PPO for STEPS env steps on both envs (default 0: skip)")
    parser.add_argument("--ppo-bitwise", action="store_true",
                        help="train the batched PPO run in bitwise mode (identical data)")
    parser.add_argument("--profile", action="store_true",
                        help="print where the batched step at N = 1024 spends its time, then stop")
    parser.add_argument("--no-throughput", action="store_true",
                        help="skip the throughput timings (e.g. with --ppo alone)")


def main(argv: Sequence[str] | None = None) -> int:
    from benchmarks.speed import vector_throughput

    parser = tool_parser("python -m benchmarks.speed.vector_throughput",
                         (vector_throughput.__doc__ or "").split("\n\n")[0], add_arguments)
    add_output_flags(parser, "also write the result dict as JSON", "overwrite an existing --json file",
                     json_metavar="PATH")

    def body(args: argparse.Namespace) -> int:
        write_json_result(args, config_from(vector_throughput.run, args))
        return 0

    return run_tool(parser, argv, body, usage=True)  # an existing --json is refused before the timings
