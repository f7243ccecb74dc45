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

    Raises
    ------
    OutputInUseError
        Another process (or another open of the lock in this one) holds it.
    """

    def __init__(self, folder: str | Path, flag: str = "--out") -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        fh = open(self.folder / LOCK_NAME, "a+")  # noqa: SIM115 (held open while the lock is held)
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            fh.close()
            raise OutputInUseError(self.folder, holder, flag) from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        fh.flush()
        self._fh: Any = fh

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
