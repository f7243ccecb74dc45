"""``mjs-ism`` (also ``python -m mjs_env`` and ``python -m mjs_ism``): one subcommand per job.

Each subcommand lives in the module that owns the job and exposes two functions::

    add_arguments(parser: argparse.ArgumentParser) -> None
    run(args: argparse.Namespace) -> dict   # prints its own summary; the dict goes to --json

This module only wires them; it imports a subcommand's module when that subcommand runs, so
``mjs-ism --help`` stays fast and a missing optional extra (the RL stack) only affects the commands
that need it.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["COMMANDS", "build_parser", "main", "write_json"]

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "compare": ("benchmarks.compare", "compare policies against the ISM expert on paired seeds"),
    "simulate": ("benchmarks.simulate", "run one seeded episode with a chosen policy, plot it"),
    "throughput": ("benchmarks.speed.throughput", "time env steps/s against Gymnasium's Pendulum-v1"),
    "synthesize": ("baselines.synthesize_cmd", "solve the observer/controller LMIs for the paper plant"),
    "paper": ("benchmarks.paper", "reproduce Section 6 of the paper: figures and summary.json"),
    "train": ("agents.train", "train an RL agent (PPO, SAC, TD3) on MJS-ISM-v0"),
    "sweep": ("benchmarks.sweep", "grid of training runs and paired evaluations, with a report"),
}


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: str | Path, data: dict[str, Any], force: bool = False) -> Path:
    """Write ``data`` as JSON; an existing file is only replaced with ``force``."""
    p = Path(path)
    if p.exists() and not force:
        raise FileExistsError(f"--json: {p} exists; pass --force to overwrite it")
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=2, allow_nan=False) + "\n")
    tmp.replace(p)
    return p


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjs-ism",
        description="mjs-ism: a Markovian jump system benchmark with the integral sliding mode expert "
        "of Shen, Zhang and Yi (2021) and RL agents compared against it.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        if name == only:  # only the chosen subcommand's module is imported
            importlib.import_module(module).add_arguments(sp)
        sp.add_argument("--json", metavar="PATH", default=None,
                        help="also write the machine-readable result to PATH")
        sp.add_argument("--force", action="store_true",
                        help="overwrite outputs (the --json file, output folders) that already exist")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if a in COMMANDS), None)
    parser = build_parser(only=command)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    module = importlib.import_module(COMMANDS[args.command][0])
    try:
        result = module.run(args)
    except (ValueError, TypeError, FileExistsError, FileNotFoundError) as exc:
        print(f"mjs-ism {args.command}: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        try:
            path = write_json(args.json, result, force=args.force)
        except FileExistsError as exc:
            print(f"mjs-ism {args.command}: error: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
