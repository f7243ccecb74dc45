"""Progress for a log file: plain lines, when standard error is not a terminal.

A progress bar redraws one line with carriage returns; written to a file or a pipe (``mjs-ism train
... 2> train.log``, a batch job) it shows nothing useful until the end. :class:`ProgressLines` prints
a whole line instead, every ``every_fraction`` of the work or every ``every_s`` seconds, whichever
comes first, and once at the end::

    training: 25600/100000 steps (26%), 41 s elapsed, 624 steps/s

:func:`is_terminal` tells which of the two a command should use.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

__all__ = ["ProgressLines", "is_terminal"]


def is_terminal(stream: Any = None) -> bool:
    """Whether ``stream`` (default ``sys.stderr``) is an interactive terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, OSError, ValueError):
        return False


class ProgressLines:
    """Count work done out of ``total``; print a progress line now and then (see the module notes).

    Parameters
    ----------
    total : int
        The units of work in all (> 0).
    desc : str
        What is counted, at the start of each line.
    unit : str
        The unit's name (plural), e.g. ``"steps"``.
    every_fraction : float
        A line each time this fraction of ``total`` more is done (0.1: every 10 %).
    every_s : float
        A line at least this often (seconds) while work is done.
    stream : file, optional
        Where the lines go (default ``sys.stderr``).
    clock : callable, optional
        Seconds, monotonic (default ``time.perf_counter``; a test passes its own).
    start : int
        Units already done before this count began (a resumed run); the rate counts only the new ones.
    """

    def __init__(self, total: int, desc: str, unit: str = "steps", every_fraction: float = 0.1,
                 every_s: float = 30.0, stream: TextIO | None = None,
                 clock: Callable[[], float] = time.perf_counter, start: int = 0) -> None:
        if not (isinstance(total, int) and total > 0):
            raise ValueError(f"total: expected an int > 0, got {total!r}")
        if not 0 < every_fraction <= 1:
            raise ValueError(f"every_fraction: expected a float in (0, 1], got {every_fraction!r}")
        if not every_s > 0:
            raise ValueError(f"every_s: expected seconds > 0, got {every_s!r}")
        self.total, self.desc, self.unit = total, desc, unit
        self.every_n, self.every_s = max(1, int(total * every_fraction)), float(every_s)
        self.stream, self.clock = stream, clock
        if not 0 <= start <= total:
            raise ValueError(f"start: expected an int in [0, total={total}], got {start!r}")
        self.start = self.done = int(start)
        self.t0 = clock()
        self._next_n, self._last_t = (self.done // self.every_n + 1) * self.every_n, self.t0
        self._printed_at = self.done

    def line(self) -> str:
        elapsed = self.clock() - self.t0
        rate = (self.done - self.start) / elapsed if elapsed > 0 else 0.0
        pct = 100.0 * self.done / self.total
        return (f"{self.desc}: {self.done}/{self.total} {self.unit} ({pct:.0f}%), {elapsed:.0f} s elapsed, "
                f"{rate:.3g} {self.unit}/s")

    def _print(self) -> None:
        print(self.line(), file=sys.stderr if self.stream is None else self.stream, flush=True)
        self._printed_at, self._last_t = self.done, self.clock()

    def update(self, n: int = 1) -> None:
        """``n`` more units done (a line when one is due)."""
        self.done = min(self.done + int(n), self.total)
        if self.done >= self._next_n or self.clock() - self._last_t >= self.every_s:
            while self._next_n <= self.done:
                self._next_n += self.every_n
            self._print()

    def set(self, done: int) -> None:
        """The work done so far is ``done`` units (a line when one is due)."""
        self.update(int(done) - self.done)

    def close(self) -> None:
        """The last line, unless it was just printed."""
        if self._printed_at != self.done:
            self._print()
