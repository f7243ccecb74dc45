"""A command's options derived from a config dataclass: one option per field, so that adding a field
adds its flag.

A field says how it is spelled on the command line in its ``metadata`` (plain keys, so the library
that defines the dataclass needs no ``argparse``):

``help``
    The option's help text; a field with it is an option.
``not_a_flag``
    Instead of ``help``: why the field has no option of its own (set by the command from other
    options, by the CLI's ``--force``, or only from Python).
``flag``
    The spelling (default ``--`` and the name with dashes; ``--no-NAME`` for a bool field whose
    default is True, which the option then turns off); the metavar follows the spelling.
``dest``
    The ``Namespace`` attribute (default the field's name; ``no_NAME`` for a ``--no-NAME`` option).
``argparse``
    Further keywords of ``add_argument`` (``metavar``, ``nargs``, ``choices``, and ``default`` or
    ``type`` where the option reads another form than the field holds, converted by the command).

The type comes from the annotation: ``int`` and ``float`` (also ``X | None``) convert, a ``bool``
is a switch (``store_true``), anything else stays the string given.
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["add_config_arguments", "config_values", "flag_of"]


def _plain_type(annotation: Any) -> Any:
    """``int`` of ``int | None``; the annotation itself when it is no optional."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return annotation


def _inverted(f: dataclasses.Field[Any], hint: Any) -> bool:
    return _plain_type(hint) is bool and f.default is True


def flag_of(f: dataclasses.Field[Any]) -> str | None:
    """The option that sets field ``f`` (``"--eval-freq"``), None for a field that is not a flag."""
    if "help" not in f.metadata:
        return None
    if "flag" in f.metadata:
        return str(f.metadata["flag"])
    name = f.name.replace("_", "-")
    return f"--no-{name}" if f.default is True else f"--{name}"


def _dest_of(f: dataclasses.Field[Any], inverted: bool) -> str:
    return str(f.metadata.get("dest", f"no_{f.name}" if inverted else f.name))


def add_config_arguments(parser: argparse.ArgumentParser, config: type,
                         own: Mapping[str, Callable[[argparse.ArgumentParser], None]] | None = None) -> None:
    """One option per field of the dataclass ``config`` that has a ``help``, in field order.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        Receives the options.
    config : type
        A dataclass whose fields carry the metadata of the module docstring.
    own : mapping, optional
        Field name -> a function adding the options the command writes itself for that field (e.g. a
        pair of mutually exclusive options), called at the field's place in the order.

    Raises
    ------
    TypeError
        ``config`` is no dataclass, or a field has neither ``help`` nor ``not_a_flag``.
    """
    if not (isinstance(config, type) and dataclasses.is_dataclass(config)):
        raise TypeError(f"config: expected a dataclass type, got {config!r}")
    hints = typing.get_type_hints(config)
    own = dict(own or {})
    for f in dataclasses.fields(config):
        if f.name in own:
            own.pop(f.name)(parser)
            continue
        spelling = flag_of(f)
        if spelling is None:
            if not f.init or "not_a_flag" in f.metadata:
                continue
            raise TypeError(f"{config.__name__}.{f.name}: expected metadata 'help' (an option) or "
                            "'not_a_flag' (the reason it is none)")
        hint = _plain_type(hints[f.name])
        inverted = _inverted(f, hints[f.name])
        kwargs: dict[str, Any] = {"dest": _dest_of(f, inverted), "help": f.metadata["help"]}
        if hint is bool:
            kwargs["action"] = "store_true"
        else:
            if hint in (int, float):
                kwargs["type"] = hint
            kwargs["default"] = None if f.default is dataclasses.MISSING else f.default
            if "flag" in f.metadata:  # argparse's metavar comes from the spelling, not the field's name
                kwargs["metavar"] = spelling.lstrip("-").replace("-", "_").upper()
        kwargs.update(f.metadata.get("argparse", {}))
        parser.add_argument(spelling, **kwargs)
    if own:
        raise TypeError(f"own: expected fields of {config.__name__}, got {sorted(own)}")


def config_values(config: type, args: argparse.Namespace) -> dict[str, Any]:
    """The fields of ``config`` that ``args`` holds, by field name (a ``--no-NAME`` switch turned back
    into the field's bool); the values are as parsed, before any conversion the command does."""
    hints = typing.get_type_hints(config)
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        if flag_of(f) is None:
            continue
        inverted = _inverted(f, hints[f.name])
        dest = _dest_of(f, inverted)
        if hasattr(args, dest):
            value = getattr(args, dest)
            out[f.name] = (not value) if inverted else value
    return out
