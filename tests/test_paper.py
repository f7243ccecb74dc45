"""``mjs-ism paper``: figures, summary.json, overwrite protection."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.printed import PRINTED_K, PRINTED_L
from benchmarks import paper
from mjs_ism.cli import main


def _args(out, **kw):
    return {"out": str(out), "seed": 0, "duration": 4.0, "disturbance": "piecewise", "force": False, **kw}


def test_paper_writes_figures_and_summary(tmp_path, capsys):
    out = tmp_path / "paper"
    summary = paper.run(**_args(out))
    for f in paper.FIGURES:
        assert (out / f).stat().st_size > 5000, f
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["env"]["seed"] == 0 and on_disk["transient_s"] == 2.0
    np.testing.assert_allclose(on_disk["designs"]["printed"]["L"], PRINTED_L)
    np.testing.assert_allclose(on_disk["designs"]["printed"]["K"], PRINTED_K)
    d = summary["designs"]
    # ERRATA 13: the printed gains are MS-stable with u1 = -K x_bar and unstable as printed.
    assert d["printed"]["ms_stability_u1_minus_K"]["continuous"]["stable"]
    assert not d["printed"]["ms_stability_u1_plus_K_as_printed"]["continuous"]["stable"]
    assert d["corrected"]["recheck_ok"] and d["corrected"]["ms_stability"]["continuous"]["stable"]
    assert all(v < 0 for v in d["corrected"]["controller_lmi"]["margins"].values())
    m = summary["metrics"]
    assert m["ism-printed-literal"]["diverged"] and m["ism-printed-literal"]["diverged_at_s"] < 4.0
    for name in ("ism", "ism-printed"):
        assert not m[name]["diverged"]
        assert 0 < m[name]["iae"] < 1e3 and m[name]["peak_abs_u"] <= 100.0 + 1e-9
        assert np.isfinite(m[name]["h_rms"]) and m[name]["s_crossings_per_s"] >= 0
    # The pure sign law chatters (ERRATA 15): s crosses zero far more often than with the boundary layer.
    assert m["ism-printed"]["s_crossings_per_s"] > 5 * max(m["ism"]["s_crossings_per_s"], 1.0)
    assert "Section 6 reproduction" in capsys.readouterr().out


def test_paper_refuses_to_overwrite(tmp_path):
    out = tmp_path / "p"
    out.mkdir()
    (out / "keep.txt").write_text("user data")
    with pytest.raises(FileExistsError, match="--force"):
        paper.run(**_args(out, duration=0.5))
    assert main(["paper", "--out", str(out), "--duration", "0.5"]) == 2
    assert (out / "keep.txt").read_text() == "user data"
    assert main(["paper", "--out", str(out), "--duration", "0.5", "--force"]) == 0
    assert (out / "summary.json").exists() and (out / "keep.txt").exists()


def test_paper_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="--duration"):
        paper.run(**_args(tmp_path / "a", duration=-1.0))
    with pytest.raises(ValueError, match=r"--duration: expected a float in \(0, 600\] s"):
        paper.run(**_args(tmp_path / "a", duration=1e9))  # bounded, not a run without end
    assert not (tmp_path / "a").exists()
    with pytest.raises(ValueError, match="--disturbance"):
        paper.run(**_args(tmp_path / "b", disturbance="wind"))
