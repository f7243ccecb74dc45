"""The one YAML reader: the caller's errors for a missing file and for bad YAML, the content otherwise."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from mjs_env.yamlio import read_yaml


class Missing(Exception):
    pass


class Invalid(Exception):
    pass


def _read(path: Path) -> object:
    return read_yaml(path, lambda f: Missing(str(f)), lambda f, exc: Invalid(f"{f}: {type(exc).__name__}"))


def test_content_is_safe_load_of_the_text(tmp_path: Path) -> None:
    f = tmp_path / "a.yaml"
    f.write_text("name: x\nvalues: [1, 2.5, null]\n")
    assert _read(f) == {"name": "x", "values": [1, 2.5, None]}
    f.write_text("")
    assert _read(f) is None


def test_a_missing_file_raises_the_callers_error(tmp_path: Path) -> None:
    with pytest.raises(Missing, match="nope.yaml"):
        _read(tmp_path / "nope.yaml")
    with pytest.raises(Missing):  # a folder is not a file
        _read(tmp_path)


def test_bad_yaml_raises_the_callers_error_from_the_yaml_one(tmp_path: Path) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text("a: [1, 2\n")
    with pytest.raises(Invalid, match="bad.yaml: ") as info:
        _read(f)
    assert isinstance(info.value.__cause__, yaml.YAMLError)


def test_no_python_objects(tmp_path: Path) -> None:
    f = tmp_path / "obj.yaml"
    f.write_text("!!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(Invalid):  # safe_load refuses the tag
        _read(f)
