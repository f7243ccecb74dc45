"""The command line: dispatch, --json output and its overwrite guard."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mjs_ism.cli import COMMANDS, main


def test_help_lists_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


def test_throughput_json_and_overwrite_guard(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "tp.json"
    assert main(["throughput", "--steps", "300", "--repeats", "1", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert {"mjs_steps_per_s", "pendulum_steps_per_s", "ratio"} <= set(data)
    assert data["ratio"] == pytest.approx(data["mjs_steps_per_s"] / data["pendulum_steps_per_s"],
                                          rel=1e-9)
    # An existing file is kept unless --force.
    assert main(["throughput", "--steps", "300", "--repeats", "1", "--json", str(path)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert main(["throughput", "--steps", "300", "--repeats", "1", "--json", str(path), "--force"]) == 0


def test_bad_argument_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["throughput", "--steps", "0"]) == 2
    assert "--steps and --repeats must be >= 1, got 0" in capsys.readouterr().err


def test_existing_json_is_refused_before_the_command_runs(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    js = tmp_path / "r.json"
    js.write_text("{}")
    png = tmp_path / "ep.png"
    argv = ["simulate", "--policy", "zero", "--max-steps", "5", "--out", str(png), "--json", str(js)]
    assert main(argv) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert not png.exists() and js.read_text() == "{}"  # nothing ran, nothing was overwritten


def test_json_rule_is_the_shared_one(tmp_path: Path) -> None:
    import math

    from mjs_ism.cli import write_json

    p = write_json(tmp_path / "x.json", {"nan": math.nan, "inf": math.inf, "neg": -math.inf})
    assert json.loads(p.read_text()) == {"nan": None, "inf": "inf", "neg": "-inf"}


def test_python_m_mjs_env_is_the_cli() -> None:
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "mjs_env", "--help"], capture_output=True, text=True,
                         timeout=60, check=False)
    assert res.returncode == 0 and "compare" in res.stdout
