"""The files a user needs beside the code: the license pyproject names, and how to cite."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent


def test_license_matches_pyproject():
    # (no tomllib: the suite runs on Python 3.10 too)
    assert re.search(r'^license = \{ text = "MIT" \}$', (ROOT / "pyproject.toml").read_text(), re.M)
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text


def test_citation_cites_the_project_and_the_paper():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["license"] == "MIT"
    version = re.search(r'^version = "([^"]+)"$', (ROOT / "pyproject.toml").read_text(), re.M).group(1)
    assert cff["version"] == version
    paper = cff["references"][0]
    assert paper["doi"] == "10.3390/electronics10091075"
    assert [a["family-names"] for a in paper["authors"]] == ["Shen", "Zhang", "Yi"]


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_the_wheel_ships_the_configs(tmp_path):
    """``mjs-ism sweep --quick`` and the scenario files work from a non-editable install."""
    import shutil
    import subprocess
    import sys
    import zipfile

    if subprocess.run([sys.executable, "-m", "pip", "--version"], capture_output=True).returncode != 0:
        pytest.skip("no pip in this interpreter")
    # A copy of what the wheel is built from, so that the build leaves no build/ or egg-info here.
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for pkg in ("mjs_env", "baselines", "agents", "benchmarks", "mjs_ism"):
        shutil.copytree(ROOT / pkg, src / pkg, ignore=skip)
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                          "--no-cache-dir", "-q", "-w", str(tmp_path / "dist"), str(src)],
                         capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    (wheel,) = (tmp_path / "dist").glob("mjs_ism-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    configs = {p.relative_to(ROOT / "benchmarks").as_posix()
               for p in (ROOT / "benchmarks" / "configs").rglob("*.yaml")}
    assert {"configs/sweep-quick.yaml", "configs/sweep-default.yaml", "configs/scenarios/my-plant.yaml",
            "configs/scenarios/three-modes.yaml"} <= configs
    assert {f"benchmarks/{c}" for c in configs} <= names
    # the paths the sweep looks them up by are these
    from benchmarks.sweep.cli import DEFAULT_CONFIG, QUICK_CONFIG

    for path in (QUICK_CONFIG, DEFAULT_CONFIG):
        assert f"benchmarks/configs/{path.name}" in names and path.is_file()
    # the files the shipped configs name (relative to benchmarks/configs/) are in the wheel too
    import posixpath

    for c in configs:
        for agent in (yaml.safe_load((ROOT / "benchmarks" / c).read_text()).get("train") or {}).get("agents", []):
            if agent.get("hyperparams"):
                assert posixpath.normpath(f"benchmarks/configs/{agent['hyperparams']}") in names
    # the repository's configs/ (README, docs) is the same folder
    assert (ROOT / "configs").resolve() == (ROOT / "benchmarks" / "configs").resolve()
    # A non-editable install of that wheel, run from another folder: the quick sweep finds its config
    # in the installed package, and the package is the installed one (not this checkout).
    site, elsewhere = tmp_path / "site", tmp_path / "elsewhere"
    elsewhere.mkdir()
    res = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-cache-dir", "-q",
                          "--target", str(site), str(wheel)], capture_output=True, text=True, timeout=300,
                         check=False)
    assert res.returncode == 0, res.stderr
    env = {**os.environ, "PYTHONPATH": str(site)}
    run = subprocess.run([sys.executable, "-c", "import benchmarks.sweep.cli as c, mjs_ism; "
                          "print(mjs_ism.__file__); print(c.QUICK_CONFIG)"], cwd=elsewhere, env=env,
                         capture_output=True, text=True, timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    module_file, quick = run.stdout.split()
    assert Path(module_file).is_relative_to(site) and Path(quick).is_relative_to(site)
    dry = subprocess.run([sys.executable, "-m", "mjs_ism", "sweep", "--quick", "--dry-run"], cwd=elsewhere,
                         env=env, capture_output=True, text=True, timeout=300, check=False)
    assert dry.returncode == 0, dry.stderr
    assert "tasks:" in dry.stdout and "training runs" in dry.stdout
