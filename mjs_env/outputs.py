"""Writing an output file without losing it: atomically, and with a failure that names the file.

Every file a command writes after its work (results, reports, figures, run records) goes through
:func:`atomic_write`: the content goes to ``<name>.tmp`` beside the target and replaces the target
only once it is whole, so a reader never sees half a file and an old file survives a failed write.
When the write fails (a full disk, a lost mount, no permission) the ``.tmp`` is removed and
:class:`OutputWriteError` names the file: ``mjs-ism`` reports it with exit status 1 ("the work ran,
saving its result failed"), not 2 ("bad arguments, nothing run"), and keeps the files written
before it.

Names that become file names (scenario names in figure names, run names) are checked before any
work with :func:`check_file_name`, so an unusable one is refused up front, not after the whole run.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["OutputWriteError", "atomic_write", "check_file_name", "save_png"]


class OutputWriteError(OSError):
    """Writing the output file ``path`` failed after the work was done.

    Attributes
    ----------
    path : Path
        The file that could not be written.
    result : dict or None
        What the command computed, for its ``--json`` (set by the command that catches it on its way
        out; ``mjs-ism`` still writes it there when it can).
    hint : str
        Where the work can still be found, added to the message (set by that command too).
    """

    def __init__(self, path: str | Path, cause: OSError) -> None:
        self.path = Path(path)
        self.cause = cause
        self.result: dict[str, Any] | None = None
        self.hint = ""
        reason = cause.strerror or str(cause)
        super().__init__(cause.errno, f"could not write {self.path}: {reason}")

    def __str__(self) -> str:
        return str(self.args[1]) + (f"; {self.hint}" if self.hint else "")


def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` to write the file's content to ``tmp`` (``<path>.tmp``), then move it to ``path``.

    Raises
    ------
    OutputWriteError
        ``write`` or the move raised an :class:`OSError`; the ``.tmp`` is gone, ``path`` untouched.
    """
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        write(tmp)
        os.replace(tmp, p)
    except OutputWriteError:
        raise
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputWriteError(p, exc) from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


def save_png(figure: Any, path: str | Path, dpi: int = 110) -> Path:
    """``figure.savefig`` (a matplotlib figure) as PNG at ``path`` through :func:`atomic_write`."""
    return atomic_write(path, lambda tmp: figure.savefig(tmp, dpi=dpi, format="png"))


_RESERVED = {".", ".."}


def check_file_name(value: str, name: str) -> str:
    """``value`` if it can be part of a file name on every platform we write to; else ValueError.

    Refused: empty, ``.``/``..``, a path separator (``/`` or ``\\``), a NUL or other control
    character, or more than 100 characters.
    """
    if not isinstance(value, str):
        raise TypeError(f"{name}: expected a str, got {type(value).__name__}")
    bad = [c for c in value if c in "/\\" or ord(c) < 32 or c == "\x7f"]
    if not value or value in _RESERVED or bad or len(value) > 100:
        why = (f"it holds {''.join(sorted(set(bad)))!r}" if bad else
               "it is too long (over 100 characters)" if len(value) > 100 else "it is empty or a dot name")
        raise ValueError(f"{name}: {value!r} cannot be used in a file name ({why}); expected letters, "
                         "digits, '-', '_' or '.', no path separator")
    return value
