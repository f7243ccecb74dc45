"""What every command shares: the config built from the parsed arguments, and the ``python -m``
tools' ``--json``/``--force`` flags, the check of the ``--json`` target before any work
(:func:`mjs_env.jsonio.check_json_target`, which ``compare`` uses too) and their exit status 2."""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import sys
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from mjs_env.jsonio import STDOUT, check_json_target, write_json
from mjs_env.outputs import OutputWriteError

__all__ = ["ERRORS", "STDOUT", "add_output_flags", "check_json_target", "config_from", "json_tool",
           "run_tool", "tool_parser", "write_json_result"]

ERRORS = (ValueError, TypeError, OSError)
"""What a ``python -m`` tool reports as ``PROG: error: MESSAGE`` with exit status 2."""

T = TypeVar("T")


def config_from(target: Callable[..., T], args: argparse.Namespace, **values: Any) -> T:
    """``target(...)`` called with the attributes of ``args`` named like its parameters (the fields
    of a config dataclass, or a function's keywords); one ``args`` lacks keeps its default, and
    ``values`` go on top. The command's flags are named after the library's parameters, so this is
    the whole of most commands' ``run``."""
    if dataclasses.is_dataclass(target):
        names = {f.name for f in dataclasses.fields(target) if f.init}
    else:
        names = set(inspect.signature(target).parameters)
    given = {name: getattr(args, name) for name in names if hasattr(args, name)}
    return target(**{**given, **values})


def add_output_flags(parser: argparse.ArgumentParser, json_help: str | None, force_help: str | None,
                     json_metavar: str | None = None) -> None:
    """A tool's ``--json PATH`` (when ``json_help`` is given) and ``--force`` (``force_help``)."""
    if json_help is not None:
        parser.add_argument("--json", metavar=json_metavar, default=None, help=json_help)
    if force_help is not None:
        parser.add_argument("--force", action="store_true", help=force_help or None)


def write_json_result(args: argparse.Namespace, data: Any, announce: bool = False) -> None:
    """Write ``data`` to ``args.json`` (when given), refusing an existing file without ``--force``."""
    if args.json:
        path = write_json(args.json, data, force=args.force, name="--json")
        if announce:
            print(f"wrote {path}")


def tool_parser(prog: str, description: str | None,
                add_arguments: Callable[[argparse.ArgumentParser], None]) -> argparse.ArgumentParser:
    """The parser of the ``python -m`` tool ``prog``, with the tool's arguments."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    add_arguments(parser)
    return parser


def run_tool(parser: argparse.ArgumentParser, argv: Sequence[str] | None,
             body: Callable[[argparse.Namespace], int], usage: bool = False) -> int:
    """Parse ``argv``, check ``--json`` (when the tool has one), run ``body``; exit status 2 with
    ``PROG: error: MESSAGE`` on one of :data:`ERRORS` (``usage``: after the usage line, as
    ``parser.error`` does, raising ``SystemExit(2)``), 1 when writing an output failed after the work
    (:class:`mjs_env.outputs.OutputWriteError`)."""
    args = parser.parse_args(argv)
    args.argv = [*parser.prog.split(), *(sys.argv[1:] if argv is None else argv)]  # as typed, for records
    try:
        check_json_target(getattr(args, "json", None), bool(getattr(args, "force", False)))
        return body(args)
    except OutputWriteError as exc:  # the work ran, saving it failed (mjs_env.outputs)
        print(f"{parser.prog}: error: {exc}; the work ran, the files written before it are kept",
              file=sys.stderr)
        return 1
    except ERRORS as exc:
        if usage:
            parser.error(str(exc))
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2


def json_tool(prog: str, description: str | None, add_arguments: Callable[[argparse.ArgumentParser], None],
              run: Callable[[argparse.Namespace], Any], argv: Sequence[str] | None, *, json_help: str,
              force_help: str, json_metavar: str | None = "PATH",
              exit_code: Callable[[Any], int] | None = None) -> int:
    """``python -m MODULE``: an ``mjs-ism``-style command as a tool of its own: its arguments, then
    ``--json PATH`` and ``--force``; ``run(args)``'s result written to ``--json`` ("wrote PATH");
    the exit status ``exit_code(result)`` (default 0), or 2 on an error (:func:`run_tool`)."""
    parser = tool_parser(prog, description, add_arguments)
    add_output_flags(parser, json_help, force_help, json_metavar)

    def body(args: argparse.Namespace) -> int:
        result = run(args)
        write_json_result(args, result, announce=True)
        return 0 if exit_code is None else int(exit_code(result))

    return run_tool(parser, argv, body)
