"""mjs_env.provenance: the commit is ours only in our own checkout; hashes are the files' sha256."""

from __future__ import annotations

import hashlib
import shutil
import subprocess
from pathlib import Path

import pytest

from mjs_env.provenance import file_sha256, package_version, source_commit

GIT = shutil.which("git")
needs_git = pytest.mark.skipif(GIT is None, reason="git is not installed")


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), "-c", "user.email=t@t", "-c", "user.name=t", *args],
                          capture_output=True, text=True, check=True).stdout.strip()


def _repo(root: Path) -> Path:
    root.mkdir(parents=True)
    _git(root, "init", "-q")
    (root / "pyproject.toml").write_text("[project]\nname = 'x'\n")
    _git(root, "add", "pyproject.toml")
    _git(root, "commit", "-q", "-m", "first")
    return root


def test_file_sha256_is_the_sha256_of_the_bytes(tmp_path):
    f = tmp_path / "m.zip"
    f.write_bytes(b"abc")
    # FIPS 180-2's test vector for "abc"
    assert file_sha256(f) == "sha256:ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    big = tmp_path / "big.bin"
    big.write_bytes(bytes(range(256)) * 9000)  # more than one read block
    assert file_sha256(big) == "sha256:" + hashlib.sha256(big.read_bytes()).hexdigest()


@needs_git
def test_the_commit_of_a_checkout_and_its_dirty_flag(tmp_path):
    root = _repo(tmp_path / "proj")
    commit = source_commit(root)
    assert commit is not None and str(commit) == _git(root, "rev-parse", "HEAD") and len(commit) == 40
    assert not commit.dirty and commit.label == str(commit)
    (root / "pyproject.toml").write_text("[project]\nname = 'y'\n")
    dirty = source_commit(root)
    assert dirty is not None and dirty.dirty and dirty.label == f"{dirty}-dirty"


@needs_git
def test_an_install_inside_another_repository_records_no_commit(tmp_path):
    """A venv's site-packages inside the user's own repository: that repository's commit is not ours."""
    outer = _repo(tmp_path / "users-project")
    site = outer / ".venv" / "lib" / "site-packages"
    site.mkdir(parents=True)
    assert source_commit(site) is None
    (site / "pyproject.toml").write_text("")  # even with a pyproject, it is not the work tree's top
    assert source_commit(site) is None
    assert source_commit(tmp_path) is None  # no pyproject, no git


def test_this_package_records_its_own_version_and_commit():
    import importlib.metadata

    try:
        expected = importlib.metadata.version("mjs-ism")
    except importlib.metadata.PackageNotFoundError:
        expected = None
    assert package_version() == expected
    root = Path(__file__).resolve().parent.parent
    if GIT is not None and (root / ".git").exists():
        commit = source_commit()
        assert commit is not None and str(commit) == _git(root, "rev-parse", "HEAD")


def test_compare_records_which_model_file_it_scored_and_its_hash(tmp_path):
    from benchmarks.compare.report import policy_files

    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes(b"last")
    (run / "best_model.zip").write_bytes(b"best")
    (run / "best_model_vecnormalize.pkl").write_bytes(b"stats")
    files = policy_files("agent", str(run))["files"]
    assert files["model"] == {"path": str(run / "best_model.zip"), "sha256": file_sha256(run / "best_model.zip")}
    assert files["stats"]["sha256"] == "sha256:" + hashlib.sha256(b"stats").hexdigest()
    assert policy_files("expert", "jump-lq") == {}


def test_compare_warns_when_an_agent_is_scored_off_its_training_plant(tmp_path):
    """The shipped dagger-hidden was trained on the paper plant (its card's env_kwargs name no plant):
    on a plant with other dynamics its row carries a warning; on the paper plant, and for experts, none."""
    import numpy as np

    from benchmarks.policies import PolicySpec, off_training_plant
    from mjs_env.plant import paper_plant

    agent = PolicySpec("dagger-hidden", "agent", "dagger-hidden")
    assert off_training_plant(agent, paper_plant()) == ""
    assert off_training_plant(agent, paper_plant().replace(y_h=np.array([10.0]))) == ""  # a task, not a plant
    slow = paper_plant().replace(Pi=paper_plant().Pi / 4)
    note = off_training_plant(agent, slow)
    assert "trained on the paper plant" in note and "Pi" in note and "dagger-hidden.json" in note
    assert off_training_plant(PolicySpec("jump-lq", "baseline", "jump-lq"), slow) == ""
    # A run whose record names a plant object (recorded as text): nothing comparable, no warning.
    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes(b"")
    (run / "run.json").write_text('{"env_kwargs": {"plant": "MJSPlant(...)"}}')
    assert off_training_plant(PolicySpec("mine", "agent", str(run)), slow) == ""
    (run / "run.json").write_text('{"env_kwargs": {"observe_mode": false}}')
    assert "Pi" in off_training_plant(PolicySpec("mine", "agent", str(run)), slow)
