"""Every command the README shows runs, as a user types it, with a tiny budget appended.

The README's ``bash`` blocks after the first two (install + main job, install + tests: see
test_readme.py) are read line by line; each command runs from a fresh folder that holds what the
README tells the user to have there (``configs/``, the README's own ``my-plant.yaml``, the
``mypkg/policies.py`` of docs/compare.md, and the runs the README's training commands write). The
budget flags are appended after the user's own (argparse keeps the last value), so every default the
user relies on is exercised. A command the README shows and this file does not know fails the test:
a new README command needs its budget here.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()

# (prefix of the command, flags appended to it). Longest prefix wins.
BUDGETS: dict[str, list[str]] = {
    "mjs-ism compare": ["--seeds", "2", "--max-steps", "60", "--workers", "1", "--no-progress", "--no-plots"],
    "mjs-ism bench": ["--task", "default", "--task", "output-feedback", "--seeds", "1", "--max-steps", "30",
                      "--workers", "1", "--no-progress", "--no-plots", "--hindsight-cache", "none"],
    "mjs-ism train": ["--timesteps", "256", "--eval-freq", "128", "--eval-episodes", "1",
                      "--final-eval-episodes", "1", "--bc-episodes", "1", "--bc-epochs", "1"],
    # The fast recipe's own rollout is 256 envs x 32 steps: a few hundred steps on 4 copies instead.
    "mjs-ism train --hyperparams agents/hyperparams/ppo-fast.yml": [
        "--timesteps", "256", "--n-envs", "4", "--params", "n_steps=64", "batch_size=128", "--eval-freq", "128",
        "--eval-episodes", "1", "--final-eval-episodes", "1"],
    "mjs-ism sweep": ["--dry-run"],
    "mjs-ism tune": ["--trials", "2", "--timesteps", "256", "--n-envs", "1", "--eval-freq", "128",
                     "--eval-episodes", "1", "--n-startup-trials", "1"],
    "mjs-ism throughput": ["--steps", "500", "--repeats", "1"],
    "mjs-ism paper": ["--duration", "0.5"],
    "mjs-ism synthesize": [],
    "python -m benchmarks.speed.vector_throughput": ["--sizes", "4", "--steps", "40", "--repeats", "1"],
    "python -m benchmarks.speed.train_speed": ["--steps", "256"],
    "python -m benchmarks.speed.synthesis_scaling": ["--quick", "--budget", "1"],
    # one seed of a few hundred steps on 2 of the file's 32 envs (all of them its expert warm-up)
    "python -m benchmarks.offpolicy_seeds": ["--seeds", "0", "--timesteps", "256", "--params", "n_envs=2",
                                             "--eval-freq", "128", "--eval-episodes", "1", "--test-episodes", "1"],
}

MYPKG = '''import numpy as np

class Proportional:
    def __init__(self, config):
        self.sl, self.cfg = config.obs_slices(), config
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        e = np.atleast_2d(obs)[:, self.sl["e"]] * self.cfg.obs_scale
        return np.clip(-0.5 * e / self.cfg.u_max, -1, 1).astype(np.float32), state

def make(config):
    return Proportional(config)
'''


def _commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)\n```", README, flags=re.S)[2:]
    lines = []
    for block in blocks:
        for line in block.splitlines():
            line = line.split("  #")[0].split(" # ")[0].strip()
            if line:
                lines.append(line)
    return lines


def _budget(cmd: str) -> list[str]:
    match = max((p for p in BUDGETS if cmd == p or cmd.startswith(p + " ")), key=len, default=None)
    if match is None:
        raise AssertionError(f"README command {cmd!r} has no budget in tests/test_readme_commands.py")
    return BUDGETS[match]


def test_readme_shows_the_commands_we_run():
    cmds = _commands()
    assert any(c.startswith("mjs-ism compare") for c in cmds) and any(c.startswith("mjs-ism train") for c in cmds)
    for cmd in cmds:
        _budget(cmd)  # every command has a budget


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    home = tmp_path_factory.mktemp("user")
    # The checkout's layout: configs/ links to benchmarks/configs/ (the configs' paths are relative to it)
    shutil.copytree(ROOT / "benchmarks" / "configs", home / "benchmarks" / "configs")
    (home / "configs").symlink_to(Path("benchmarks") / "configs")
    shutil.copytree(ROOT / "agents" / "hyperparams", home / "agents" / "hyperparams")  # a checkout's
    yaml_blocks = re.findall(r"```yaml\n(.*?)\n```", README, flags=re.S)
    plant_file = next(b for b in yaml_blocks if "name: my-plant" in b)
    (home / "my-plant.yaml").write_text(plant_file + "\n")
    (home / "mypkg").mkdir()
    (home / "mypkg" / "__init__.py").write_text("")
    (home / "mypkg" / "policies.py").write_text(MYPKG)
    return home


def _run(cmd: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    argv = shlex.split(cmd) + _budget(cmd)
    if argv[0] == "mjs-ism":
        argv = [sys.executable, "-m", "mjs_ism", *argv[1:]]
    elif argv[0] == "python":
        argv = [sys.executable, *argv[1:]]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    env.pop("PYTHONWARNINGS", None)
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def _ordered(cmds: list[str]) -> list[str]:
    # What the user trains first is what they compare later (runs/ppo-seed0 comes from `mjs-ism train`).
    return sorted(cmds, key=lambda c: 0 if c.startswith("mjs-ism train") else 1)


@pytest.mark.slow  # each command is a fresh interpreter (torch, SB3) and a real run: minutes in all
@pytest.mark.parametrize("cmd", _ordered(_commands()))
def test_readme_command_runs(cmd: str, user_folder: Path) -> None:
    pytest.importorskip("stable_baselines3")
    if "runs/ppo-seed0" in cmd and not (user_folder / "runs" / "ppo-seed0").exists():
        done = _run("mjs-ism train", user_folder)
        assert done.returncode == 0, done.stderr[-2000:]
    proc = _run(cmd, user_folder)
    assert proc.returncode == 0, f"{cmd!r} exited {proc.returncode}:\n{proc.stdout[-1500:]}\n{proc.stderr[-3000:]}"
