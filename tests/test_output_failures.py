"""Failures after the work: a full disk while writing results exits 1 naming the file, keeps what was
computed (the files written before it, the result on ``--json``) and leaves no ``.tmp``; a name that
would become an unusable file name is refused with exit 2 before any episode runs."""

from __future__ import annotations

import errno
import json
from pathlib import Path
from typing import Any

import pytest

from mjs_env.outputs import OutputWriteError, atomic_write, check_file_name
from mjs_ism.cli import main

COMPARE = ["compare", "ism", "zero", "--seeds", "2", "--max-steps", "30", "--workers", "1",
           "--no-progress", "--no-plots"]


def _tmps(folder: Path) -> list[Path]:
    return sorted(folder.rglob("*.tmp"))


# ------------------------------------------------------------------------------------ the helper
def test_atomic_write_names_the_file_keeps_the_old_one_and_leaves_no_tmp(tmp_path: Path) -> None:
    target = tmp_path / "results.json"
    target.write_text("old")

    def half_then_full(tmp: Path) -> None:
        tmp.write_text("half")  # a partial file, then the disk fills up
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputWriteError, match=r"could not write .*results\.json: No space left") as info:
        atomic_write(target, half_then_full)
    assert info.value.path == target and info.value.errno == errno.ENOSPC
    assert target.read_text() == "old" and _tmps(tmp_path) == []


@pytest.mark.parametrize("bad", ["a/b", "..", "", "x\\y", "tab\there", "n" * 101])
def test_check_file_name_refuses_what_cannot_be_a_file_name(bad: str) -> None:
    with pytest.raises(ValueError, match="name: .*cannot be used in a file name"):
        check_file_name(bad, "name")
    assert check_file_name("my-plant_2.v1", "name") == "my-plant_2.v1"


# ----------------------------------------------------------------------------------- the commands
def test_compare_on_a_full_disk_exits_1_naming_the_file_and_keeps_the_results(
        tmp_path: Path, full_disk: Any, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cmp"
    full_disk("results.json")
    assert main([*COMPARE, "--out", str(out), "--json", "-"]) == 1
    cap = capsys.readouterr()
    assert f"could not write {out / 'results.json'}: No space left on device" in cap.err
    assert "Traceback" not in cap.err
    result = json.loads(cap.out)  # what was computed still reaches --json
    assert {r["policy"] for r in result["results"]} == {"ism", "zero"}
    assert (out / "summary.md").is_file() and (out / "episodes.csv").is_file()  # written before: kept
    assert not (out / "results.json").exists() and _tmps(tmp_path) == []


def test_bench_on_a_full_disk_exits_1_naming_the_file(
        tmp_path: Path, full_disk: Any, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench"
    full_disk("bench.json")
    assert main(["bench", "--task", "default", "--seeds", "1", "--max-steps", "20", "--workers", "1",
                 "--no-progress", "--no-plots", "--hindsight-cache", "none", "ism",
                 "--out", str(out), "--json", "-"]) == 1
    cap = capsys.readouterr()
    assert f"could not write {out / 'bench.json'}" in cap.err and "Traceback" not in cap.err
    assert json.loads(cap.out)["tasks"]  # the scores reach --json
    assert _tmps(tmp_path) == []


def test_a_failed_json_write_after_the_work_exits_1(
        tmp_path: Path, full_disk: Any, capsys: pytest.CaptureFixture[str]) -> None:
    full_disk("r.json")
    assert main([*COMPARE, "--out", str(tmp_path / "cmp"), "--json", str(tmp_path / "r.json")]) == 1
    assert f"could not write {tmp_path / 'r.json'}" in capsys.readouterr().err
    assert (tmp_path / "cmp" / "results.json").is_file() and _tmps(tmp_path) == []


def test_train_on_a_full_disk_exits_1_and_keeps_the_run_record(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stable_baselines3")
    import io

    from stable_baselines3.common.base_class import BaseAlgorithm

    real_save = BaseAlgorithm.save

    def save(self: Any, path: Any, *a: Any, **k: Any) -> None:
        if isinstance(path, io.IOBase) and Path(path.name).name == "model.zip.tmp":
            raise OSError(errno.ENOSPC, "No space left on device")
        real_save(self, path, *a, **k)

    monkeypatch.setattr(BaseAlgorithm, "save", save)
    out = tmp_path / "run"
    assert main(["train", "--timesteps", "64", "--n-envs", "1", "--params", "n_steps=64", "batch_size=64",
                 "n_epochs=1", "policy_kwargs=dict(net_arch=[8])", "--eval-freq", "0",
                 "--final-eval-episodes", "0", "--no-progress-bar", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"could not write {out / 'model.zip'}: No space left on device" in err
    assert list((out / "checkpoints").glob("rl_model_*_steps.zip"))  # the checkpoint saved before it
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "crashed" and "model.zip" in record["error"]
    assert _tmps(tmp_path) == []


# ------------------------------------------------------------------------------- names up front
def test_a_scenario_name_with_a_path_separator_is_refused_before_any_episode(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import benchmarks.compare.cli as compare_cli

    def no_episodes(*a: Any, **k: Any) -> None:
        raise AssertionError("an episode ran")

    monkeypatch.setattr(compare_cli, "compare", no_episodes)
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: plants/a\nenv:\n  max_episode_steps: 30\n")
    assert main([*COMPARE, "--scenario-file", str(scenario), "--out", str(tmp_path / "cmp")]) == 2
    err = capsys.readouterr().err
    assert "'plants/a'" in err and "file name" in err
    assert not (tmp_path / "cmp").exists()


def test_a_ship_name_or_study_name_with_a_separator_is_refused(tmp_path: Path) -> None:
    pytest.importorskip("optuna")
    from agents.ship import ship
    from agents.tune import TuneConfig

    with pytest.raises(ValueError, match="name: 'a/b'"):
        ship(tmp_path / "nowhere", "a/b", dest=tmp_path)
    with pytest.raises(ValueError, match="study_name: '../up'"):
        TuneConfig(algo="ppo", study_name="../up")
