"""Progress into a file or a pipe: plain lines (steps, elapsed, rate), not a bar that shows nothing
until the end; a terminal keeps its bar."""

from __future__ import annotations

import io
import re
from pathlib import Path

import pytest

from mjs_env.progress import ProgressLines, is_terminal


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_lines_every_tenth_and_every_interval_with_rate() -> None:
    out, clock = io.StringIO(), FakeClock()
    p = ProgressLines(1000, "training", "steps", every_fraction=0.25, every_s=60.0, stream=out, clock=clock)
    for _ in range(10):  # 100 steps in 10 s: no line yet (25 % is 250 steps)
        clock.t += 1.0
        p.update(10)
    assert out.getvalue() == ""
    clock.t = 15.0
    p.update(150)  # 250 steps at 15 s
    assert out.getvalue() == "training: 250/1000 steps (25%), 15 s elapsed, 16.7 steps/s\n"
    clock.t = 80.0  # 65 s later, 10 more steps: the time rule
    p.update(10)
    assert out.getvalue().splitlines()[-1] == "training: 260/1000 steps (26%), 80 s elapsed, 3.25 steps/s"
    p.set(1000)
    p.close()  # the last line was just printed: not twice
    assert [ln.split(":")[1].split("(")[0].strip() for ln in out.getvalue().splitlines()] == [
        "250/1000 steps", "260/1000 steps", "1000/1000 steps"]


def test_a_resumed_count_rates_only_the_new_steps() -> None:
    out, clock = io.StringIO(), FakeClock()
    p = ProgressLines(1000, "training", stream=out, clock=clock, start=500)
    clock.t = 10.0
    p.set(600)
    assert out.getvalue() == "training: 600/1000 steps (60%), 10 s elapsed, 10 steps/s\n"


def test_bad_arguments_are_named() -> None:
    with pytest.raises(ValueError, match="total"):
        ProgressLines(0, "x")
    with pytest.raises(ValueError, match="every_fraction"):
        ProgressLines(10, "x", every_fraction=0)


def test_is_terminal_of_a_file_is_false(tmp_path: Path) -> None:
    with open(tmp_path / "log", "w") as fh:
        assert is_terminal(fh) is False
    assert is_terminal(io.StringIO()) is False


def test_compare_into_a_log_prints_progress_lines(capsys: pytest.CaptureFixture[str]) -> None:
    from benchmarks.compare.runner import progress_bar

    bar = progress_bar(4, True, "episode batches")  # pytest's stderr is no terminal
    for _ in range(4):
        bar.update(1)
    bar.close()
    lines = capsys.readouterr().err.splitlines()
    assert lines and all(re.fullmatch(r"episode batches: \d/4 batches \(\d+%\), \d+ s elapsed, \S+ batches/s", ln)
                         for ln in lines)
    assert lines[-1].startswith("episode batches: 4/4 batches (100%)")


def test_train_into_a_log_prints_progress_lines(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stable_baselines3")
    from agents.train import train

    train(timesteps=256, out=tmp_path / "run", n_envs=1, validation_freq=0, test_episodes=0,
          params={"n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"},
          checkpoint_freq=10_000, progress_bar=True)
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("training: ")]
    assert len(lines) >= 4, err  # every 5 %: one line per 64-step rollout at least
    assert lines[-1].startswith("training: 256/256 steps (100%)") and "steps/s" in lines[-1]
    assert "\r" not in err  # no bar redrawn into the log


def test_no_progress_bar_means_no_lines(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stable_baselines3")
    from agents.train import train

    train(timesteps=64, out=tmp_path / "run", n_envs=1, validation_freq=0, test_episodes=0,
          params={"n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"},
          checkpoint_freq=10_000, progress_bar=False)
    assert "training: " not in capfd.readouterr().err
