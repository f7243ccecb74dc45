"""``mjs-ism`` (also ``python -m mjs_env`` and ``python -m mjs_ism``): one subcommand per job.

Each subcommand's parser lives in :mod:`mjs_ism.commands` (``mjs_ism/commands/<name>.py``), which
exposes two functions::

    add_arguments(parser: argparse.ArgumentParser) -> None
    run(args: argparse.Namespace) -> dict   # prints its own summary; the dict goes to --json

Its ``run`` turns the arguments into the typed call of the library module that owns the job
(``benchmarks.compare.cli.run(CompareRequest(...))``, ``agents.train.train(TrainConfig(...))``);
the library knows no ``argparse``. A command module may also define ``exit_code(result: dict) ->
int``: the exit status once the result is written (``compare`` returns 1 when a policy could not be
loaded). A ``run`` that must exit early with its result (``sweep`` when tasks failed) raises
:class:`mjs_env.jsonio.ResultExit`: the result is written to ``--json`` first. Exit 2: bad arguments
or an error raised by ``run`` (the message, no traceback). An existing ``--json`` without
``--force`` is refused before ``run`` starts, so no work is lost to it. Exit 1 when the work ran but
writing its output failed (:class:`mjs_env.outputs.OutputWriteError`, a full disk): the message names
the file, the files written before it are kept, and the result still goes to ``--json`` if it can.

``--json -`` writes the JSON to standard output, alone: while ``run`` works, everything printed to
standard output (by Python code, a C library or a worker process) goes to standard error instead, so
``mjs-ism compare ... --json - | jq`` reads valid JSON. ``-q/--quiet`` (every subcommand) prints
nothing but errors, warnings and the ``--json`` output. ``mjs-ism --version`` prints the version.

This module only wires them; it imports a subcommand's module (and with it the library) when that
subcommand runs, so ``mjs-ism --help`` stays fast and a missing optional extra (the RL stack) only
affects the commands that need it. JSON goes through :mod:`mjs_env.jsonio` (nan -> null, +-inf ->
"inf"/"-inf").
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.metadata
import importlib.util
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mjs_env import jsonio
from mjs_env.jsonio import STDOUT, ResultExit, check_json_target
from mjs_env.outputs import OutputWriteError
from mjs_ism.commands._common import add_quiet_flag, quiet_run, redirect_stdout

__all__ = ["COMMANDS", "PACKAGES", "STDOUT", "ResultExit", "build_parser", "main", "write_json"]

# name -> one-line help; the subcommand's module is mjs_ism.commands.<name> (dashes as underscores)
COMMANDS: dict[str, str] = {
    "compare": "compare policies against the ISM expert on paired seeds",
    "bench": "score policies on MJS-Bench, the versioned task suite (IQM, profiles)",
    "simulate": "run one seeded episode with a chosen policy, plot it",
    "throughput": "time env steps/s against Gymnasium's Pendulum-v1",
    "synthesize": "solve the observer/controller LMIs for the paper plant",
    "paper": "reproduce Section 6 of the paper: figures and summary.json",
    "train": "train an RL agent (PPO, SAC, TD3) on MJS-ISM-v0",
    "tune": "tune hyperparameters with Optuna on validation seeds, write an rl-zoo3 YAML",
    "sweep": "grid of training runs and paired evaluations, with a report",
}


def command_module(name: str) -> str:
    """The module of the subcommand ``name``: its arguments and its ``run``."""
    return f"mjs_ism.commands.{name.replace('-', '_')}"


def write_json(path: str | Path, data: dict[str, Any], force: bool = False) -> Path:
    """Write ``data`` with :func:`mjs_env.jsonio.write_json`, the error naming ``--json``."""
    return jsonio.write_json(path, data, force=force, name="--json")


# The top-level packages the wheel installs (pyproject's packages.find); generic names a user's own
# folder may well have.
PACKAGES = ("mjs_env", "baselines", "agents", "benchmarks", "mjs_ism")


def _shadowing_packages() -> list[str]:
    """One line per package of ours that another folder or module would be imported in place of:
    found first on ``sys.path`` (``python -m mjs_ism`` puts the current folder first), or in the
    current folder (commands such as ``compare`` add it to ``sys.path`` to import the user's
    policies)."""
    ours = Path(__file__).resolve().parents[1]
    found = []
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        origin = Path(spec.origin).resolve() if spec is not None and spec.origin else None
        here = (Path.cwd() / name / "__init__.py", Path.cwd() / f"{name}.py")
        candidates = [p for p in here if p.is_file()]
        if origin is not None:
            candidates.insert(0, origin)
        for path in candidates:
            where = path.parent if path.name == "__init__.py" else path
            if where.resolve() != ours / name:
                found.append(f"{where} shadows mjs-ism's own package {name!r} ({ours / name})")
                break
    return found


def _version() -> str:
    try:
        return importlib.metadata.version("mjs-ism")
    except importlib.metadata.PackageNotFoundError:  # a source tree that was never installed
        return "unknown (not installed)"


def _emit_json(args: argparse.Namespace, result: dict[str, Any]) -> bool:
    """Write ``result`` to ``--json`` (a file, or standard output for ``-``); False on an error."""
    if not args.json:
        return True
    if args.json == STDOUT:
        sys.stdout.write(jsonio.dumps(result) + "\n")
        sys.stdout.flush()
        return True
    try:
        path = write_json(args.json, result, force=args.force)
    except OSError as exc:
        print(f"mjs-ism {args.command}: error: {exc}", file=sys.stderr)
        return False
    if not getattr(args, "quiet", False):
        print(f"wrote {path}")
    return True


FORCE_HELP = {
    "": "overwrite outputs (the --json file, output folders) that already exist",
    # a sweep's folder is resumed, never overwritten: starting it over is --restart, asked for apart
    "sweep": "overwrite the --json file if it exists (the sweep's folder is resumed; --restart starts "
             "it over)",
}
"""``--force``'s help per subcommand (``""``: the others')."""


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjs-ism",
        description="mjs-ism: a Markovian jump system benchmark with the integral sliding mode expert "
        "of Shen, Zhang and Yi (2021) and RL agents compared against it.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        if name == only:  # only the chosen subcommand's module is imported
            importlib.import_module(command_module(name)).add_arguments(sp)
        sp.add_argument("--json", metavar="PATH", default=None,
                        help="also write the machine-readable result to PATH ('-': standard output, "
                        "alone; the console output then goes to standard error)")
        sp.add_argument("--force", action="store_true", help=FORCE_HELP.get(name, FORCE_HELP[""]))
        add_quiet_flag(sp)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    shadows = _shadowing_packages()
    if shadows:  # refused before anything is imported from the wrong folder
        print("mjs-ism: error: " + "; ".join(shadows) + ". Python would import it instead of ours: rename "
              "it, or run mjs-ism from another folder", file=sys.stderr)
        return 2
    command = next((a for a in argv if a in COMMANDS), None)
    parser = build_parser(only=command)
    args = parser.parse_args(argv)
    args.argv = ["mjs-ism", *argv]  # the command line as typed, for run records (also when called in-process)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        check_json_target(args.json, args.force)
    except FileExistsError as exc:
        print(f"mjs-ism {args.command}: error: {exc}", file=sys.stderr)
        return 2
    module = importlib.import_module(command_module(args.command))
    # --json -: the JSON alone on standard output, the console output on standard error
    console = redirect_stdout(sys.stderr) if args.json == STDOUT else contextlib.nullcontext()
    try:
        with console, quiet_run(args):
            result = module.run(args)
    except ResultExit as exc:
        _emit_json(args, exc.result)
        raise
    except OutputWriteError as exc:  # the work ran; saving it failed: exit 1, what was saved stays
        print(f"mjs-ism {args.command}: error: {exc}; the work ran, the files written before it are "
              "kept", file=sys.stderr)
        if exc.result is not None:
            _emit_json(args, exc.result)
        return 1
    except (ValueError, TypeError, OSError) as exc:  # FileExistsError, FileNotFoundError, permissions
        print(f"mjs-ism {args.command}: error: {exc}", file=sys.stderr)
        return 2
    if not _emit_json(args, result):
        return 1  # the work ran; only its --json could not be written
    exit_code = getattr(module, "exit_code", None)
    return int(exit_code(result)) if exit_code is not None else 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
