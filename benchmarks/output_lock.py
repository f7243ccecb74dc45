"""An exclusive lock on an output folder, so that two runs cannot write into one folder at once.

``fcntl.flock`` on ``<folder>/.lock``: the kernel drops it when the holder dies, so a killed run
never leaves a stale lock. The file records who holds it (pid and host) for the message.
"""

from __future__ import annotations

import fcntl
import os
import socket
from pathlib import Path
from types import TracebackType
from typing import Any

__all__ = ["LOCK_NAME", "OutputInUseError", "OutputLock"]

LOCK_NAME = ".lock"


class OutputInUseError(FileExistsError):
    """Another run holds the output folder's lock."""

    def __init__(self, folder: Path, holder: str, flag: str) -> None:
        super().__init__(f"{flag}: {folder} is in use by another run ({holder}); wait for it to finish "
                         f"or choose another {flag}")
        self.folder, self.holder = folder, holder


class OutputLock:
    """Hold ``folder``'s lock (the folder is created) until :meth:`release` or the ``with`` block ends.

    Parameters
    ----------
    folder : path
        The output folder.
    flag : str
        The option that named it, for the message.
    path : path, optional
        The lock file (default ``<folder>/.lock``); another lock built on this one (the sweep's
        :class:`~benchmarks.sweep.store.DriverLock`) names its own and overrides :meth:`busy`.

    Raises
    ------
    OutputInUseError
        Another process (or another open of the lock in this one) holds it.
    """

    def __init__(self, folder: str | Path, flag: str = "--out", path: str | Path | None = None) -> None:
        self.folder, self.flag = Path(folder), flag
        self.path = self.folder / LOCK_NAME if path is None else Path(path)
        self.folder.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+")  # noqa: SIM115 (held open while the lock is held)
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            fh.close()
            raise self.busy(holder) from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        fh.flush()
        self._fh: Any = fh

    def busy(self, holder: str) -> Exception:
        """The error raised when ``holder`` (``pid N on HOST``, or ``"unknown"``) holds the lock."""
        return OutputInUseError(self.folder, holder, self.flag)

    def release(self) -> None:
        if self._fh is not None:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()
