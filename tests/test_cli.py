"""The command line: dispatch, --json output and its overwrite guard."""

from __future__ import annotations

import json
import os
import subprocess
import sys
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


def test_version_is_the_installed_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    import importlib.metadata

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"mjs-ism {importlib.metadata.version('mjs-ism')}"


def test_compare_json_to_stdout_is_valid_json_alone(tmp_path: Path) -> None:
    """A real process: what a worker or a C library writes to file descriptor 1 must not reach stdout."""
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), str(root / "tests")])}
    res = subprocess.run(
        [sys.executable, "-m", "mjs_ism", "compare", "zero=test_compare:make_zero",
         "gain=test_compare:make_gain", "--reference", "zero", "--seeds", "2", "--max-steps", "30",
         "--workers", "2", "--batch-size", "1", "--no-progress", "--no-plots", "--out", str(tmp_path / "c"),
         "--json", "-"], env=env, capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert {r["policy"] for r in data["results"]} == {"zero", "gain"}
    assert "elapsed:" in res.stderr and "zero" in res.stderr  # the console table went to stderr
    assert not (tmp_path / "-").exists()


def test_bench_json_to_stdout(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["bench", "jump-lq", "--task", "default", "--seeds", "2", "--max-steps", "20",
                 "--workers", "1", "--n-boot", "20", "--no-progress", "--out", str(tmp_path / "out"),
                 "--hindsight-cache", str(tmp_path / "h.json"), "--json", "-"])
    assert code == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["tasks"][0]["task"] == "default"
    assert "jump-lq" in captured.err  # the tables, on stderr
    assert "wrote" not in captured.out


def _python_m_mjs_ism(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run([sys.executable, "-m", "mjs_ism", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120, check=False)


def test_a_users_package_of_our_name_is_refused_not_imported(tmp_path: Path) -> None:
    """``python -m mjs_ism`` puts the current folder first on sys.path: its agents/ would shadow ours."""
    (tmp_path / "agents").mkdir()
    (tmp_path / "agents" / "__init__.py").write_text("raise SystemExit('the user agents package ran')\n")
    res = _python_m_mjs_ism(tmp_path, "--help")
    assert res.returncode == 2, res.stdout + res.stderr
    assert f"{tmp_path / 'agents'} shadows mjs-ism's own package 'agents'" in res.stderr
    assert "rename it, or run mjs-ism from another folder" in res.stderr
    assert "the user agents package ran" not in res.stderr and "usage" not in res.stdout
    # a module file of the name too
    (tmp_path / "agents" / "__init__.py").unlink()
    (tmp_path / "baselines.py").write_text("")
    res = _python_m_mjs_ism(tmp_path, "--help")
    assert res.returncode == 2 and "baselines.py shadows mjs-ism's own package 'baselines'" in res.stderr


def test_a_plain_folder_of_our_name_is_no_shadow(tmp_path: Path) -> None:
    """A folder without __init__.py (data, runs) is a namespace portion that never wins over ours."""
    (tmp_path / "agents" / "hyperparams").mkdir(parents=True)
    res = _python_m_mjs_ism(tmp_path, "--help")
    assert res.returncode == 0 and "compare" in res.stdout, res.stderr


# ------------------------------------------------- issue 19: parsers in mjs_ism/commands, typed calls
def _defaults(target: object) -> dict[str, object]:
    import dataclasses
    import inspect

    if dataclasses.is_dataclass(target):
        return {f.name: f.default for f in dataclasses.fields(target)
                if f.default is not dataclasses.MISSING}
    return {k: p.default for k, p in inspect.signature(target).parameters.items()  # type: ignore[arg-type]
            if p.default is not inspect.Parameter.empty}


@pytest.mark.parametrize(("argv", "target"), [
    (["compare"], "benchmarks.compare.cli:CompareRequest"),
    (["bench"], "benchmarks.bench.cli:BenchRequest"),
    (["sweep"], "benchmarks.sweep.cli:SweepRequest"),
    (["simulate"], "benchmarks.simulate:run"),
    (["throughput"], "benchmarks.speed.throughput:run"),
    (["synthesize"], "baselines.synthesize_cmd:run"),
    (["paper", "--out", "x"], "benchmarks.paper:run"),
])
def test_the_library_defaults_are_the_flag_defaults(argv: list[str], target: str) -> None:
    """A call from Python gets what the command line gets: the config's (or function's) defaults are
    the parsed defaults of the flags named like them."""
    import importlib

    from mjs_ism.cli import build_parser

    module, _, name = target.partition(":")
    args = build_parser(only=argv[0]).parse_args(argv)
    defaults = _defaults(getattr(importlib.import_module(module), name))
    shared = {k: v for k, v in defaults.items() if hasattr(args, k) and k not in ("out", "json")}
    assert len(shared) >= 3
    for key, default in shared.items():
        parsed = getattr(args, key)
        if isinstance(parsed, list) or isinstance(default, tuple):
            parsed, default = list(parsed or ()), list(default or ())  # type: ignore[call-overload]
        assert parsed == default, key


def test_python_m_tools_call_their_command_module() -> None:
    """Each library module run with ``python -m`` hands its command line to ``mjs_ism.commands``."""
    import ast
    import importlib

    root = Path(__file__).resolve().parents[1]
    found = {}
    for path in sorted([*root.glob("agents/*.py"), *root.glob("benchmarks/**/*.py")]):
        if path.name == "__main__.py":  # those call mjs_ism.cli.main
            continue
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
                imports = [n for n in ast.walk(node) if isinstance(n, ast.ImportFrom)]
                assert imports and (imports[0].module or "").startswith("mjs_ism.commands."), path
                found[path.name] = imports[0].module
    assert len(found) >= 12, found
    for module in found.values():
        assert callable(importlib.import_module(module).main), module


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_subcommands_help_imports_no_rl_stack(command: str) -> None:
    """``mjs-ism tune --help`` took 10 s importing Optuna, SB3 and torch at module level."""
    code = ("import sys, contextlib, io\nfrom mjs_ism.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            f"    try:\n        main([{command!r}, '--help'])\n    except SystemExit:\n        pass\n"
            "heavy = sorted(m for m in ('optuna', 'torch', 'stable_baselines3') if m in sys.modules)\n"
            "print(heavy, len(out.getvalue()))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    heavy, size = res.stdout.rsplit("]", 1)
    assert heavy + "]" == "[]", res.stdout
    assert int(size) > 500  # the help was printed


def test_train_help_mentions_tensorboard(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    assert "TensorBoard" in capsys.readouterr().out
