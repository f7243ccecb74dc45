"""The shared protocol: seed ranges disjoint, training code never draws a test or validation seed,
one JSON rule for inf/nan, and the shared input checks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mjs_env import _checks, jsonio, protocol


def test_seed_ranges_disjoint_and_ordered():
    ranges = sorted(protocol.SEED_RANGES.values(), key=lambda r: r.start)
    for a, b in zip(ranges, ranges[1:], strict=False):
        assert a.stop <= b.start, (a, b)
    assert protocol.TEST_SEED0 == 1_000_000 and protocol.VALIDATION_SEED0 == 2_000_000
    assert protocol.seed_range_of(0) == "training"
    assert protocol.seed_range_of(999_999) == "training"
    assert protocol.seed_range_of(1_000_000) == "test"
    assert protocol.seed_range_of(2_000_000) == "validation"
    assert protocol.seed_range_of(3_000_000) is None
    assert protocol.seed_range_of(-1) is None


@given(st.integers(min_value=0, max_value=10**12))
def test_training_seed_never_leaves_training_range(k):
    assert protocol.seed_range_of(protocol.training_seed(k)) == "training"


def test_check_seed_block():
    assert protocol.check_seed_block(1_000_000, 20, "test") == range(1_000_000, 1_000_020)
    with pytest.raises(ValueError, match=r"seed0: seeds 0\.\.19 must lie in the test range.*training"):
        protocol.check_seed_block(0, 20, "test", name="seed0")
    with pytest.raises(ValueError, match="reach into the test/training range"):
        protocol.check_seed_block(999_990, 20, "training")
    with pytest.raises(TypeError, match="seed: expected an int"):
        protocol.check_seed_block(1.5, 2, "test")  # type: ignore[arg-type]


def test_json_rule_one_for_all():
    data = {"a": math.inf, "b": -math.inf, "c": math.nan, "d": np.float32(1.5), "e": np.arange(2)}
    text = jsonio.dumps(data)
    assert json.loads(text) == {"a": "inf", "b": "-inf", "c": None, "d": 1.5, "e": [0, 1]}
    back = jsonio.from_jsonable(json.loads(text))
    assert back["a"] == math.inf and back["b"] == -math.inf and back["c"] is None


def test_write_json_refuses_existing(tmp_path):
    p = jsonio.write_json(tmp_path / "x.json", {"v": 1})
    with pytest.raises(FileExistsError, match="x.json exists"):
        jsonio.write_json(p, {"v": 2})
    jsonio.write_json(p, {"v": math.inf}, force=True)
    assert jsonio.read_json(p) == {"v": math.inf}


@pytest.mark.parametrize("value", ["False", "no", 0, 1, None, "True"])
def test_as_bool_refuses_non_bools(value):
    with pytest.raises(TypeError, match="observe_mode: expected a bool"):
        _checks.as_bool("observe_mode", value)


def test_numeric_checks_name_the_parameter():
    assert _checks.positive("dt", 0.01) == 0.01
    with pytest.raises(TypeError, match=r"dt: expected a finite float > 0, got '0.01'"):
        _checks.positive("dt", "0.01")
    with pytest.raises(TypeError, match="y_h: expected"):
        _checks.as_float("y_h", True)
    with pytest.raises(ValueError, match=r"dt: expected a finite float > 0, got -1"):
        _checks.positive("dt", -1)
    with pytest.raises(TypeError, match=r"n_envs: expected an int >= 1, got 3.0"):
        _checks.as_int("n_envs", 3.0, low=1)
    with pytest.raises(ValueError, match=r"A: expected shape \(2, \*\), got \(3, 3\)"):
        _checks.as_matrix("A", np.eye(3), (2, None))
    with pytest.raises(ValueError, match=r"options: unknown key\(s\) \['bogus'\]"):
        _checks.check_keys("options", ["y_h", "bogus"], ["y_h"])
