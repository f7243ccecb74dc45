"""The report of a sweep: ``report.md``, ``report.json`` and the figures, and the console headline.

The numbers are :func:`~benchmarks.sweep.summary.summarize`'s (statistics in its module and in
``docs/sweep.md``); the text and figures are :mod:`benchmarks.sweep.render`'s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from benchmarks.sweep import render
from benchmarks.sweep.config import SweepConfig
from benchmarks.sweep.summary import summarize
from mjs_env.jsonio import write_json
from mjs_env.outputs import atomic_write

__all__ = ["collect", "headline_text", "write_report"]


def collect(db: str | Path, config: SweepConfig) -> dict[str, Any]:
    """The sweep's ``report.json`` record: :func:`~benchmarks.sweep.summary.summarize` as a dict."""
    return summarize(db, config).to_dict()


def headline_text(db: str | Path, config: SweepConfig) -> str:
    """The headline table (training scenario) as plain text, for the console."""
    return render.console_headline(summarize(db, config))


def write_report(
    db: str | Path, config: SweepConfig, out: str | Path, config_path: str | None = None
) -> dict[str, str]:
    """Write ``report.md``, ``report.json`` and the figures into ``out``; return their paths by name."""
    out = Path(out)
    data = summarize(db, config, config_path or None)
    files: dict[str, str] = {}
    if render.plot_learning(data, out / "learning_curves.png"):
        files["learning_curves"] = str(out / "learning_curves.png")
    if render.plot_profiles(data, out / "performance_profile.png"):
        files["performance_profile"] = str(out / "performance_profile.png")
    if render.plot_generalization(data, out / "generalization.png"):
        files["generalization"] = str(out / "generalization.png")
    md = out / "report.md"
    text = render.markdown(data, files)
    atomic_write(md, lambda tmp: tmp.write_text(text))
    files["markdown"] = str(md)
    # the sweep's own file, rewritten each time
    js = write_json(out / "report.json", data.to_dict(), force=True)
    files["json"] = str(js)
    return files
