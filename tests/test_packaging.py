"""The files a user needs beside the code: the license pyproject names, and how to cite."""

from __future__ import annotations

import re
from pathlib import Path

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
