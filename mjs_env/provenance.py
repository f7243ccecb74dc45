"""Where a result came from: the package's version, its source commit, and hashes of the files it read.

One home for what run records (``run.json``), comparison results (``results.json``) and sweep
invocations write about their origin. The commit is recorded only when the package itself is a git
checkout (the top level of the work tree is the folder that holds ``mjs_env`` and ``pyproject.toml``):
a non-editable install in a virtual environment that lives inside some other repository must not
record that repository's commit as ours.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import subprocess
from pathlib import Path

__all__ = ["DISTRIBUTION", "SourceCommit", "file_sha256", "package_version", "source_commit"]

DISTRIBUTION = "mjs-ism"
"""The name the package is installed under (``pip install mjs-ism``)."""

# The folder that holds the top-level packages (a checkout's root, or site-packages).
_ROOT = Path(__file__).resolve().parent.parent


def package_version() -> str | None:
    """The installed version of ``mjs-ism``, None when the source tree was never installed."""
    try:
        return importlib.metadata.version(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return None


class SourceCommit(str):
    """A commit hash, with ``dirty`` True when tracked files differ from it."""

    dirty: bool

    def __new__(cls, sha: str, dirty: bool) -> SourceCommit:
        obj = super().__new__(cls, sha)
        obj.dirty = bool(dirty)
        return obj

    @property
    def label(self) -> str:
        """``sha`` or ``sha-dirty``."""
        return str(self) + ("-dirty" if self.dirty else "")


def _git(*args: str, root: Path) -> str:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, check=True,
                          timeout=10).stdout.strip()


def source_commit(root: str | Path | None = None) -> SourceCommit | None:
    """The commit of the package's own checkout, or None (not a checkout, no git, a git error).

    Parameters
    ----------
    root : path, optional
        The folder holding the packages; default: where this package is imported from. It counts as
        a checkout only if it is the top level of a git work tree and holds ``pyproject.toml``.
    """
    where = Path(root).resolve() if root is not None else _ROOT
    if not (where / "pyproject.toml").is_file():
        return None  # site-packages or a copied folder: whatever git finds above it is not ours
    try:
        top = Path(_git("rev-parse", "--show-toplevel", root=where)).resolve()
        if top != where:
            return None
        sha = _git("rev-parse", "HEAD", root=where)
        dirty = bool(_git("status", "--porcelain", "--untracked-files=no", root=where))
    except (OSError, subprocess.SubprocessError):
        return None
    return SourceCommit(sha, dirty) if sha else None


def file_sha256(path: str | Path) -> str:
    """``sha256:<hex>`` of a file's bytes (a model zip, its observation statistics)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return "sha256:" + h.hexdigest()
