"""Run folders: create, record, save, find checkpoints. Shared by :mod:`agents.train` and :mod:`agents.bc`.

A run folder holds ``run.json`` (the run record: arguments, hyperparameters, versions, commit,
results) and the models saved by :func:`save_model` (each ``X.zip`` with its ``X_vecnormalize.pkl``).

Status. The record carries ``status``: ``"running"`` while the run works, then ``"done"``,
``"interrupted"`` (Ctrl-C / SIGTERM: a checkpoint was saved, ``--resume`` continues) or
``"crashed"`` (an exception; ``error`` holds its text). :func:`prepare_out` replaces an existing run
folder only with ``force``, except one whose run crashed before it saved any model or checkpoint:
such a folder holds nothing but its own record and logs, so a rerun into it is allowed without
``force`` (a warning says so). A completed run, a run with checkpoints and a folder that is not a
run folder are never deleted without ``force`` (and a folder that is not a run folder not even then).
"""

from __future__ import annotations

import json
import pickle
import platform
import shutil
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjs_env._checks import as_bool, as_int
from mjs_env.jsonio import read_json, to_jsonable, write_json
from mjs_env.outputs import atomic_write
from mjs_env.protocol import TEST_SEED0, check_seed_block
from mjs_env.provenance import package_version, source_commit

__all__ = ["RUN_FILE", "StudentRunFields", "checkpoints", "git_commit", "latest_good_checkpoint",
           "prepare_out", "read_run", "readable_checkpoint", "save_model", "versions", "write_run"]

RUN_FILE = "run.json"
# Files whose presence makes a folder worth keeping: a model or a checkpoint.
_MODEL_GLOBS = ("*.zip", "checkpoints/*.zip")


@dataclass(kw_only=True)
class StudentRunFields:
    """The fields that a cloning pipeline's run shares with the others (:class:`agents.bc.BCConfig`,
    :class:`agents.dagger.DaggerConfig`): where the run folder goes, the student's network, its test.

    Keyword-only, so that each pipeline's own fields keep their order before them.
    """

    out: str | Path
    """output folder (an existing run folder is replaced only with ``force``)"""
    hyperparams: str | Path | None = None
    """PPO rl-zoo3 YAML (file or folder) giving the network and normalization (None: ours)"""
    params: dict[str, Any] | None = None
    """entries replacing those of the hyperparameter file"""
    test_episodes: int = 20
    """test episodes on seeds 1_000_000.. for the saved model (0: none)"""
    force: bool = False
    """replace an existing run folder in ``out``"""
    command: str | None = None
    """the command line, for the run record"""

    def check_run_fields(self) -> None:
        """Check (and normalize) the shared fields; TypeError/ValueError naming the bad one."""
        if not isinstance(self.out, (str, Path)):
            raise TypeError(f"out: expected a path, got {self.out!r}")
        if self.params is not None and not isinstance(self.params, dict):
            raise TypeError(f"params: expected a dict or None, got {self.params!r}")
        self.test_episodes = as_int("test_episodes", self.test_episodes, 0)
        if self.test_episodes:
            check_seed_block(TEST_SEED0, self.test_episodes, "test", "test_episodes")
        as_bool("force", self.force)


def versions() -> dict[str, str | None]:
    """Versions of the packages a result depends on, for run records and model cards."""
    import gymnasium
    import stable_baselines3
    import torch

    import mjs_env

    return {"python": platform.python_version(), "numpy": np.__version__,
            "gymnasium": gymnasium.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "mjs_env": mjs_env.__version__, "mjs-ism": package_version()}


def git_commit() -> str | None:
    """The commit of the package's own checkout (``-dirty`` if tracked files changed), None when the
    package is not a checkout (an installed wheel): :func:`mjs_env.provenance.source_commit`."""
    commit = source_commit()
    return None if commit is None else commit.label


def read_run(out: Path) -> dict[str, Any]:
    """The run record of ``out``; FileNotFoundError if ``out`` holds none."""
    path = Path(out) / RUN_FILE
    if not path.is_file():
        raise FileNotFoundError(f"out: {out} holds no training run ({RUN_FILE} missing)")
    record = read_json(path)
    if not isinstance(record, dict):
        raise ValueError(f"out: {path} is not a run record (expected a JSON object)")
    return record


def write_run(out: Path, record: dict[str, Any]) -> None:
    """Write the run record atomically (``mjs_env.jsonio``: nan -> null, inf -> "inf").

    Values JSON cannot hold otherwise (a policy class in ``policy_kwargs``, a plant object in
    ``env_kwargs``) are recorded as their ``str``: the record documents the run, it is not a pickle.
    """
    plain = json.loads(json.dumps(to_jsonable(record), default=str))
    write_json(Path(out) / RUN_FILE, plain, force=True, name="out")


def _has_models(out: Path) -> bool:
    return any(any(out.glob(g)) for g in _MODEL_GLOBS)


def prepare_out(out: Path, force: bool, resume: bool) -> None:
    """Make ``out`` ready for a new run (or check it holds one to resume); see the module notes.

    Raises
    ------
    FileNotFoundError
        ``resume`` and ``out`` holds no run record.
    FileExistsError
        ``out`` is a file, or a non-empty folder that may only be replaced with ``force`` (or never:
        a folder without a run record).
    """
    out = Path(out)
    if resume:
        if not (out / RUN_FILE).is_file():
            raise FileNotFoundError(f"resume: {out} holds no training run ({RUN_FILE} missing)")
        return
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"out: {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not (out / RUN_FILE).is_file():  # never wipe a folder that is not one of our runs
            raise FileExistsError(f"out: {out} is not a training run folder ({RUN_FILE} missing) and is "
                                  "not empty; refusing to delete it even with force=True (--force)")
        crashed_empty = False
        try:
            crashed_empty = read_run(out).get("status") == "crashed" and not _has_models(out)
        except ValueError:
            pass
        if crashed_empty:
            warnings.warn(f"out: {out} holds a run that crashed before saving any model; replacing it",
                          stacklevel=2)
        elif not force:
            raise FileExistsError(f"out: {out} exists and is not empty; pass force=True (--force) to "
                                  "replace it or resume=True (--resume) to continue it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def save_model(model: Any, path: Path) -> None:
    """Save ``model`` to ``path`` and its VecNormalize statistics beside it (``X_vecnormalize.pkl``)."""
    from agents.load import stats_path_for

    path = Path(path)

    def save_zip(tmp: Path) -> None:
        with open(tmp, "wb") as fh:  # a file object: SB3 would add ".zip" to a path's own suffix
            model.save(fh)

    atomic_write(path, save_zip)
    vn = model.get_vec_normalize_env()
    if vn is not None:
        atomic_write(stats_path_for(path), lambda tmp: vn.save(str(tmp)))


def checkpoints(out: Path) -> list[tuple[int, Path]]:
    """``(steps, path)`` of the checkpoints ``out/checkpoints/rl_model_<N>_steps.zip``, newest first."""
    from agents.load import CHECKPOINT_STEM

    found = []
    for p in (Path(out) / "checkpoints").glob("*.zip"):
        m = CHECKPOINT_STEM.match(p.stem)
        if m:
            found.append((int(m["steps"]), p))
    return sorted(found, reverse=True)


def readable_checkpoint(path: Path) -> str | None:
    """None if the checkpoint zip (and its statistics, if any) can be read, else the reason."""
    from agents.load import stats_path_for

    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
            if bad is not None:
                return f"member {bad} is corrupt"
            if "data" not in zf.namelist():
                return "no 'data' entry (not a stable-baselines3 model)"
    except (zipfile.BadZipFile, OSError) as exc:
        return f"{type(exc).__name__}: {exc}"
    stats = stats_path_for(path)
    if stats.is_file():
        try:
            with open(stats, "rb") as fh:
                pickle.load(fh)
        except Exception as exc:  # noqa: BLE001 - any unpickling failure means unusable statistics
            return f"its statistics {stats.name} are unreadable ({type(exc).__name__}: {exc})"
    return None


def latest_good_checkpoint(out: Path) -> Path | None:
    """The newest readable checkpoint of ``out`` (None if there is none).

    A truncated or corrupt newer checkpoint (a kill while it was being written, a full disk) is
    skipped with a warning naming it and the reason, and the previous good one is returned.
    """
    for steps, path in checkpoints(out):
        reason = readable_checkpoint(path)
        if reason is None:
            return path
        warnings.warn(f"resume: checkpoint {path} ({steps} steps) is unreadable ({reason}); falling back "
                      "to the previous one", stacklevel=2)
    return None
