"""What every command shares: the config built from the parsed arguments, and the ``python -m``
tools' ``--json``/``--force`` flags, the check of the ``--json`` target before any work
(:func:`mjs_env.jsonio.check_json_target`, which ``compare`` uses too) and their exit status 2."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import inspect
import logging
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TextIO, TypeVar

from mjs_env.jsonio import STDOUT, check_json_target, write_json
from mjs_env.outputs import OutputWriteError

__all__ = ["ERRORS", "PROGRESS_FLAGS", "STDOUT", "add_output_flags", "add_quiet_flag", "check_json_target",
           "config_from", "json_tool", "quiet_run", "redirect_stdout", "run_tool", "tool_parser",
           "write_json_result"]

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


PROGRESS_FLAGS = ("no_progress", "no_progress_bar")
"""The commands' own "no progress bar" options, which ``--quiet`` sets."""


def add_quiet_flag(parser: argparse.ArgumentParser) -> None:
    """``-q/--quiet``: no progress bars or informational output; errors, warnings and the requested
    ``--json`` output stay."""
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print nothing but errors and warnings (on stderr) and the --json output: "
                        "no progress bars, no tables or summaries")


@contextlib.contextmanager
def redirect_stdout(target: TextIO) -> Iterator[None]:
    """Send standard output to ``target``: ``sys.stdout`` and, where both are real files, file
    descriptor 1 too (C libraries and child processes write there)."""
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # a stream without a descriptor (pytest's capsys)
        fd = -1
    try:
        target_fd = target.fileno()
    except (AttributeError, OSError, ValueError):
        target_fd = -1
    saved = os.dup(fd) if fd >= 0 and target_fd >= 0 else -1
    try:
        if saved >= 0:
            os.dup2(target_fd, fd)
        with contextlib.redirect_stdout(target):
            yield
    finally:
        target.flush()
        if saved >= 0:
            os.dup2(saved, fd)
            os.close(saved)


@contextlib.contextmanager
def quiet_run(args: argparse.Namespace) -> Iterator[None]:
    """With ``args.quiet``: the command's progress options set (:data:`PROGRESS_FLAGS`), standard
    output discarded and library logging below WARNING (Optuna's trial lines) off while it runs.
    Errors and warnings go to standard error as always; the ``--json`` result is written after."""
    if not getattr(args, "quiet", False):
        yield
        return
    for flag in PROGRESS_FLAGS:
        if hasattr(args, flag):
            setattr(args, flag, True)
    previous = logging.root.manager.disable
    logging.disable(logging.INFO)
    try:
        with open(os.devnull, "w") as sink, redirect_stdout(sink):
            yield
    finally:
        logging.disable(previous)


def tool_parser(prog: str, description: str | None,
                add_arguments: Callable[[argparse.ArgumentParser], None]) -> argparse.ArgumentParser:
    """The parser of the ``python -m`` tool ``prog``, with the tool's arguments and ``-q/--quiet``."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    add_arguments(parser)
    if not any("--quiet" in a.option_strings for a in parser._actions):
        add_quiet_flag(parser)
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
        with quiet_run(args):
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
