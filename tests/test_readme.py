"""The README's two commands are the ones CI runs and a user copies."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _bash_blocks() -> list[str]:
    return re.findall(r"```bash\n(.*?)\n```", (ROOT / "README.md").read_text(), flags=re.S)


def test_readme_opens_with_main_job_and_test_command() -> None:
    blocks = _bash_blocks()
    assert len(blocks) >= 2
    main_job, tests = blocks[0].strip(), blocks[1].strip()
    assert main_job.endswith("mjs-ism compare")
    assert "pytest" in tests and "ruff check" in tests and "mypy" in tests


def test_ci_runs_exactly_the_readme_test_command() -> None:
    tests = _bash_blocks()[1].strip()
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert tests in ci_lines
