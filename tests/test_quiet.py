"""``-q/--quiet`` on every subcommand: nothing on standard output but the ``--json -`` asked for (no
tables, no summaries, no "wrote ..."), no progress bars on standard error; errors still printed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mjs_ism.cli import COMMANDS, build_parser, main
from mjs_ism.commands._common import tool_parser

pytestmark = pytest.mark.filterwarnings("ignore")

TRAIN = ["--timesteps", "64", "--n-envs", "1", "--params", "n_steps=64", "batch_size=64", "n_epochs=1",
         "policy_kwargs=dict(net_arch=[8])", "--eval-freq", "0", "--final-eval-episodes", "0"]


def _runs(tmp: Path) -> dict[str, list[str]]:
    """A tiny run of each subcommand, keyed by name (every one of :data:`COMMANDS`)."""
    return {
        "compare": ["ism", "zero", "--seeds", "2", "--max-steps", "30", "--workers", "1", "--no-plots",
                    "--out", str(tmp / "cmp")],
        "bench": ["--task", "default", "--seeds", "1", "--max-steps", "20", "--workers", "1", "--no-plots",
                  "--hindsight-cache", "none", "ism", "--out", str(tmp / "bench")],
        "simulate": ["--max-steps", "30", "--out", str(tmp / "sim.png")],
        "throughput": ["--steps", "200", "--repeats", "1"],
        "synthesize": [],
        "paper": ["--duration", "0.2", "--out", str(tmp / "paper")],
        "train": [*TRAIN, "--out", str(tmp / "run")],
        "tune": ["--trials", "1", "--timesteps", "64", "--n-envs", "1", "--eval-freq", "64", "--eval-episodes",
                 "1", "--n-startup-trials", "1", "--out", str(tmp / "t.yml"), "--runs-dir", str(tmp / "trials"),
                 "--storage", f"sqlite:///{tmp / 't.db'}"],
        "sweep": ["--quick", "--dry-run"],
    }


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_subcommand_has_a_quiet_flag(command: str) -> None:
    import argparse

    parser = build_parser(only=command)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    quiet = [a for a in sub._actions if "--quiet" in a.option_strings]
    assert len(quiet) == 1 and quiet[0].option_strings == ["-q", "--quiet"] and quiet[0].default is False
    assert "--quiet" in sub.format_help()


def test_the_python_m_tools_have_it_too() -> None:
    from mjs_ism.commands import dagger, lqg_tuning

    for module in (dagger, lqg_tuning):
        assert tool_parser("python -m x", None, module.add_arguments).parse_args(
            [*(["--out", "x"] if module is dagger else []), "-q"]).quiet is True


@pytest.mark.parametrize("command", [pytest.param(c, marks=pytest.mark.slow) if c == "tune" else c
                                     for c in sorted(COMMANDS)])  # tune: an Optuna study, 7 s
def test_a_quiet_run_prints_only_the_json(command: str, tmp_path: Path, capfd: pytest.CaptureFixture[str]
                                          ) -> None:
    if command in ("train", "tune"):
        pytest.importorskip("stable_baselines3")
    args = _runs(tmp_path)[command]
    code = main([command, *args, "-q", "--json", "-"])
    cap = capfd.readouterr()
    assert code == 0, cap.err
    json.loads(cap.out)  # standard output holds the JSON and nothing else
    assert cap.out.count("\n") == len(cap.out.strip().splitlines())
    assert "it/s" not in cap.err and "%|" not in cap.err and "━" not in cap.err  # no progress bars
    # without --json: nothing at all on standard output
    if command in ("throughput", "synthesize", "sweep"):
        assert main([command, *args, "-q"]) == 0
        assert capfd.readouterr().out == ""


def test_quiet_keeps_the_errors(capfd: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "--seeds", "0", "-q"]) == 2
    cap = capfd.readouterr()
    assert cap.out == "" and "--seeds: expected an int >= 1" in cap.err


def test_quiet_writes_the_json_file_silently(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    js = tmp_path / "r.json"
    assert main(["synthesize", "-q", "--json", str(js)]) == 0
    assert capfd.readouterr().out == "" and json.loads(js.read_text())
