"""Tables, files and figures of a comparison (and of a single simulated episode).

Files written into the output folder:

* ``summary.md``: the console table per scenario, then every metric's mean +- std and the paired
  differences against the reference.
* ``summary.csv``: one row per (policy, scenario), flat columns (an interval ``x_ci95`` becomes
  ``x_ci95_lo`` and ``x_ci95_hi``).
* ``episodes.csv``: one row per episode (policy, scenario, seed, how it ended, every metric).
* ``results.json``: ``{"results": [...], "meta": {...}, "episodes": [...]}``.
* ``trajectories-<scenario>.png``, ``boxplots-<scenario>.png``: figures.

:func:`output_files` names them; ``--force`` into an older output folder removes exactly those of the
previous run (and nothing else) before writing, so no stale figure stays beside new results.

Tables read the typed records of :mod:`benchmarks.compare.records`; the flat keys of the JSON and CSV
come from :meth:`~benchmarks.compare.records.PolicyResult.to_dict` alone.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.metadata
import math
import os
import platform
import sys
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.compare.records import Comparison, PolicyResult
from benchmarks.metrics import METRICS, Trace
from mjs_env.jsonio import read_json, write_json
from mjs_env.outputs import atomic_write
from mjs_env.provenance import file_sha256, package_version, source_commit

__all__ = [
    "FIXED_FILES",
    "GAP_COLUMNS",
    "TABLE2_COLUMNS",
    "TABLE_COLUMNS",
    "Column",
    "console_table",
    "console_width",
    "fmt",
    "gap_lines",
    "metadata",
    "output_files",
    "plot_boxplots",
    "plot_episode",
    "plot_trajectories",
    "remove_previous_outputs",
    "wrap",
    "table_columns",
    "write_outputs",
    "write_results_json",
]


@dataclass(frozen=True)
class Column:
    """One table column: its header, the value of a record, and optionally its 95% interval."""

    header: str
    value: Callable[[PolicyResult], Any]
    ci: Callable[[PolicyResult], Any] | None = None


def _num(header: str, name: str, ci: bool = False) -> Column:
    return Column(header, lambda r: r.mean(name), (lambda r: r.ci95(name)) if ci else None)


def _diff(header: str, name: str) -> Column:
    return Column(header, lambda r: r.diff_mean(name), lambda r: r.diff_ci95(name))


def _cost_columns() -> list[Column]:
    cols = [_num("cost t<Ttr", "cost_transient")]
    # Where each policy loses: the cost in the windows after mode jumps and the rest.
    if "cost_after_jumps" in METRICS:
        cols.append(_num("cost jumps", "cost_after_jumps"))
    if "cost_rest" in METRICS:
        cols.append(_num("cost rest", "cost_rest"))
    return cols


# Two tables per scenario, so that each fits a terminal: cost and tracking, then recovery, input and
# observer. table_columns() adds the --also-vs ratios and labels the observer window.
TABLE_COLUMNS: list[Column] = [
    Column("policy", lambda r: r.policy),
    Column("status", lambda r: r.status),
    Column("div", lambda r: r.diverged),
    _num("cost", "cost", ci=True),
    Column("cost/ref", lambda r: r.ratio, lambda r: r.ratio_ci95),
    _diff("dcost vs ref", "cost"),
    *_cost_columns(),
    _num("IAE", "iae"),
    _diff("dIAE vs ref", "iae"),
    _num("mean|e|>Ttr", "mean_abs_e_after_transient"),
    _num("max|e|>Ttr", "max_abs_e_after_transient"),
]
TABLE2_COLUMNS: list[Column] = [
    Column("policy", lambda r: r.policy),
    _num("recov s", "recovery_time"),
    _num("recov'd", "recovered_fraction"),
    _num("overshoot", "overshoot"),
    Column("peak|u|", lambda r: r.peak_abs_u),
    _num("energy", "control_energy"),
    _num("TV(u)", "tv_u"),
    _num("sat s", "time_at_limit"),
    _num("|y|<=y_h", "frac_y_within_y_h"),
    _num("h RMS t>=Ttr", "h_rms_after_transient"),
]


def fmt(x: Any) -> str:
    """Four significant digits; '-' for a missing value, 'nan' for NaN."""
    if x is None:
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        if math.isnan(x):
            return "nan"
        return f"{float(x):.4g}"
    return str(x)


def _ci(pair: Any) -> str:
    if not pair or pair[0] is None or any(isinstance(v, float) and math.isnan(v) for v in pair):
        return ""
    return f" [{fmt(pair[0])}, {fmt(pair[1])}]"


def _ratio_vs(other: str) -> Column:
    return Column(f"cost/{other}", lambda r: (r.ratio_vs or {}).get(other),
                  lambda r: (r.ratio_vs_ci95 or {}).get(other))


# The gap split's columns (compare(..., gap=True)): the design gap and the distance to hindsight.
GAP_COLUMNS: list[Column] = [
    Column("cost/yardstick", lambda r: r.gap.to_yardstick if r.gap else None,
           lambda r: r.gap.to_yardstick_ci95 if r.gap else None),
    Column("cost/hindsight", lambda r: r.gap.to_hindsight if r.gap else None,
           lambda r: r.gap.to_hindsight_ci95 if r.gap else None),
]


def table_columns(comp: Comparison, second: bool = False) -> list[Column]:
    """The columns of a scenario's first (or ``second``) table for this comparison.

    The first gets one ``cost/<policy>`` column per ``also_vs`` policy after ``cost/ref``, then the
    gap split's ``cost/yardstick`` and ``cost/hindsight`` where the comparison has one; the observer
    column of the second names its window (``h RMS t>=2s``).
    """
    if second:
        window = f"h RMS t>={comp.options.transient:g}s"
        return [dataclasses.replace(c, header=window) if c.header == "h RMS t>=Ttr" else c
                for c in TABLE2_COLUMNS]
    at = [c.header for c in TABLE_COLUMNS].index("cost/ref") + 1
    gap = GAP_COLUMNS if comp.gap_split is not None else []
    return [*TABLE_COLUMNS[:at], *(_ratio_vs(o) for o in comp.secondary), *gap, *TABLE_COLUMNS[at:]]


def table_rows(comp: Comparison, scenario: str, second: bool = False) -> list[list[str]]:
    """A table of one scenario as strings (header first); n/a and error rows only in the first."""
    columns = table_columns(comp, second)
    rows = [[c.header for c in columns]]
    for rec in comp.records:
        if rec.scenario == scenario and (not second or rec.ran):
            rows.append([fmt(c.value(rec)) + ("" if c.ci is None else _ci(c.ci(rec))) for c in columns])
    return rows


def _text_table(rows: list[list[str]], width: int | None = None) -> list[str]:
    """``rows`` as aligned text; wider than ``width``, as several tables of at most ``width``
    characters, each repeating the first column (the policy). A cell is never broken: a part holds at
    least one column besides the first, so a single cell wider than ``width`` overflows."""
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    parts: list[list[int]] = [[]]
    used = widths[0]
    for j in range(1, len(widths)):
        if width is not None and parts[-1] and used + 2 + widths[j] > width:
            parts.append([])
            used = widths[0]
        parts[-1].append(j)
        used += 2 + widths[j]
    out: list[str] = []
    for k, cols in enumerate(parts):
        if k:
            out.append("")
        cols = [0, *cols]
        for i, r in enumerate(rows):
            out.append("  ".join(r[j].ljust(widths[j]) for j in cols).rstrip())
            if i == 0:
                out.append("  ".join("-" * widths[j] for j in cols))
    return out


def console_width(stream: Any = None) -> int | None:
    """Columns of the terminal the console output goes to: ``$COLUMNS`` when set, else the size of
    ``stream`` (default ``sys.stdout``) when it is a terminal, else None (a file or a pipe: no limit)."""
    cols = os.environ.get("COLUMNS", "")
    if cols.isdigit() and int(cols) > 0:
        return int(cols)
    stream = sys.stdout if stream is None else stream
    try:
        return os.get_terminal_size(stream.fileno()).columns if stream.isatty() else None
    except (AttributeError, OSError, ValueError):
        return None


def wrap(text: str, width: int | None, indent: str = "") -> list[str]:
    """``text`` in lines of at most ``width`` characters (None: one line), continuation lines indented
    by two more spaces than ``indent``; words (paths included) are never broken."""
    if width is None:
        return [indent + text]
    return textwrap.wrap(text, width, initial_indent=indent, subsequent_indent=indent + "  ",
                         break_long_words=False, break_on_hyphens=False) or [""]


def _legend(comp: Comparison) -> str:
    return (f"{len(comp.seeds)} seeds {comp.seeds[0]}..{comp.seeds[-1]}, every policy on the same seeds; "
            f"T_tr = {comp.options.transient:g} s. Means over seeds [95% t-interval]; cost/ref = mean cost "
            f"/ mean cost of {comp.reference!r} on the same seeds [paired bootstrap 95%]; d... vs ref = "
            f"mean per-seed difference [paired 95% t-interval]. Metrics other than cost exclude diverged "
            f"episodes.")


def _caption(comp: Comparison, scenario: str) -> str:
    desc = next(s.description for s in comp.scenarios if s.name == scenario)
    return f"scenario {scenario}: {desc}"


def gap_lines(comp: Comparison, scenario: str) -> list[str]:
    """The gap split of one scenario in words (empty without a gap split)."""
    split = next((g for g in comp.gap_split or [] if g.scenario == scenario), None)
    if split is None:
        return []
    if split.information_gap is None:
        return [f"gap split: n/a ({split.note or 'the yardstick or hindsight did not run'})"]
    return [f"gap split: yardstick {split.yardstick!r} cost {fmt(split.yardstick_cost)}, {split.hindsight!r} "
            f"cost {fmt(split.hindsight_cost)}: information gap (yardstick/hindsight) "
            f"{fmt(split.information_gap)}{_ci(split.information_gap_ci95)}: what knowing the future is "
            "worth to the yardstick (an upper bound on its worth to the best causal policy)",
            "  a row's cost/yardstick is its design gap; cost/hindsight = design gap x information gap"]


def console_table(comp: Comparison, width: int | None = None) -> str:
    """Plain-text tables, one per scenario, with notes on policies that do not apply.

    ``width``: the most characters per line (see :func:`console_width`); a wider table is split into
    several (each repeating the policy column) and the text is wrapped. None: one line per row, as in
    ``summary.md`` (the files always have the full width)."""
    out = [*wrap(_legend(comp), width), ""]
    for sc in comp.scenarios:
        out += wrap(_caption(comp, sc.name), width)
        out += _text_table(table_rows(comp, sc.name), width)
        second = table_rows(comp, sc.name, second=True)
        if len(second) > 1:
            out.append("")
            out += _text_table(second, width)
        notes: list[str] = []
        for rec in comp.records:
            if rec.scenario != sc.name:
                continue
            if rec.status == "n/a":
                notes.append(f"{rec.policy}: not applicable: {rec.reason}")
            if rec.status == "error":
                notes.append(f"{rec.policy}: could not be built: {rec.reason}")
            if rec.diverged:
                more = "..." if rec.diverged > 10 else ""
                notes.append(f"{rec.policy}: diverged on {rec.diverged}/{rec.episodes} episodes (seeds "
                             f"{rec.diverged_seeds[:10]}{more}); its cost split is over the other "
                             f"{rec.episodes - rec.diverged} and does not add up to its cost")
            if rec.saturated:
                notes.append(f"{rec.policy}: saturated: {rec.reason}")
            if rec.warning:
                notes.append(f"{rec.policy}: warning: {rec.warning}")
        refs = {r.reference_note for r in comp.records if r.scenario == sc.name and r.reference_note}
        notes += [f"{n}; no ratios or paired differences" for n in sorted(refs)]
        for line in [*notes, *gap_lines(comp, sc.name)]:
            out += wrap(line.strip(), width, "  " + " " * (len(line) - len(line.lstrip())))
        out.append("")
    return "\n".join(out)


def _markdown(comp: Comparison, meta: dict[str, Any]) -> str:
    lines = ["# Policy comparison", "",
             f"Reference: `{comp.reference}`. Seeds: {len(comp.seeds)} ({comp.seeds[0]}..{comp.seeds[-1]}). "
             f"Run time: {comp.elapsed_s:.1f} s. Commit: `{meta.get('git_commit')}`. "
             "Metric definitions: docs/compare.md.", ""]
    for note in comp.notes:
        lines += [f"> {note}", ""]
    for sc in comp.scenarios:
        lines += [f"## Scenario `{sc.name}`", "", _caption(comp, sc.name) + ". " + _legend(comp), ""]
        for second in (False, True):
            rows = table_rows(comp, sc.name, second)
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in rows[0]) + " |")
            lines.append("|" + "---|" * len(rows[0]))
            lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows[1:]]
            lines.append("")
        entries = [r for r in comp.records if r.scenario == sc.name and r.ran]
        for r in comp.records:
            if r.scenario == sc.name and r.status in ("n/a", "error"):
                what = "not applicable" if r.status == "n/a" else "could not be built"
                lines.append(f"- `{r.policy}`: {what}: {r.reason}")
            if r.scenario == sc.name and r.saturated:
                lines.append(f"- `{r.policy}`: saturated: {r.reason}")
            if r.scenario == sc.name and r.warning:
                lines.append(f"- `{r.policy}`: warning: {r.warning}")
        lines += [f"- {line.strip()}" for line in gap_lines(comp, sc.name)]
        lines += ["", "All metrics, mean +- std over seeds (diverged episodes excluded except for cost):", ""]
        lines.append("| metric | unit | " + " | ".join(r.policy for r in entries) + " |")
        lines.append("|---|---|" + "---|" * len(entries))
        for name, (unit, _) in METRICS.items():
            cells = [f"{fmt(r.metrics[name].mean)} +- {fmt(r.metrics[name].std)}" for r in entries]
            lines.append(f"| {name} | {unit} | " + " | ".join(cells) + " |")
        lines.append("")
        paired = [r for r in entries if r.paired is not None]
        if paired:
            lines += [f"Paired per-seed differences against `{comp.reference}`, mean [95% t-interval]:", ""]
            lines.append("| metric | " + " | ".join(r.policy for r in paired) + " |")
            lines.append("|---|" + "---|" * len(paired))
            for name in paired[0].paired or {}:
                cells = [fmt(r.diff_mean(name)) + _ci(r.diff_ci95(name)) for r in paired]
                lines.append(f"| {name} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines)


def _flat(entry: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for k, v in entry.items():
        if k == "paired_vs_expert":  # its means and intervals are also flat keys (X_diff_vs_expert_*)
            continue
        if k == "diverged_seeds":
            row[k] = " ".join(str(x) for x in v)
        elif k == "cost_ratio_vs":  # one column per secondary reference
            row.update({f"cost_ratio_vs_{o}": r for o, r in v.items()})
        elif k == "cost_ratio_vs_ci95":
            for o, ci in v.items():
                row[f"cost_ratio_vs_{o}_ci95_lo"], row[f"cost_ratio_vs_{o}_ci95_hi"] = ci or (None, None)
        elif k.endswith("_ci95"):
            row[f"{k}_lo"], row[f"{k}_hi"] = (None, None) if v is None else v
        else:
            row[k] = v
    return row


def _write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    atomic_write(path, lambda tmp: _write_csv_to(tmp, rows, fields))


def _write_csv_to(path: Path, rows: Sequence[dict[str, Any]], fields: list[str]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else repr(float(r[k])) if isinstance(r.get(k), float)
                            else r.get(k)) for k in fields})


def policy_files(kind: str, target: str) -> dict[str, Any]:
    """``{"files": {"model": {"path", "sha256"}, "stats": ...}}`` for a trained agent: which zip was
    scored (a run folder's ``best_model.zip`` when it has one) and a hash of it; {} for other kinds."""
    if kind != "agent":
        return {}
    from agents.load import resolve_model_files

    try:
        model, stats = resolve_model_files(target)
    except (FileNotFoundError, ValueError):
        return {}
    files = {"model": {"path": str(model), "sha256": file_sha256(model)}}
    if stats is not None:
        files["stats"] = {"path": str(stats), "sha256": file_sha256(stats)}
    return {"files": files}


def metadata(comp: Comparison, argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Versions, seeds, scenarios, policies, options and the git commit of the run."""
    versions: dict[str, str | None] = {}
    for dist in ("mjs-ism", "numpy", "scipy", "gymnasium", "stable-baselines3", "torch", "cvxpy"):
        try:
            versions[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            versions[dist] = None
    commit = source_commit()
    return {
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": list(sys.argv if argv is None else argv),
        "versions": versions,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "package_version": package_version(),
        "git_commit": None if commit is None else str(commit),
        "git_dirty": None if commit is None else commit.dirty,
        "reference": comp.reference,
        "seeds": {"n": len(comp.seeds), "first": comp.seeds[0], "last": comp.seeds[-1], "list": comp.seeds},
        "scenarios": [s.to_dict() for s in comp.scenarios],
        "policies": [{"label": p.label, "kind": p.kind, "spec": p.target, **policy_files(p.kind, p.target)}
                     for p in comp.policies],
        "options": dataclasses.asdict(comp.options),
        "ci_method": "mean +- t_{0.975,n-1} s/sqrt(n) over seeds (Student t); paired differences per seed "
                     "with the same t-interval; cost ratio: paired percentile bootstrap, 2000 resamples, "
                     "seed 0",
        "elapsed_s": comp.elapsed_s,
        "gap_split": comp.gap_split is not None,
        "notes": list(comp.notes),
    }


def write_results_json(path: Path, comp: Comparison, meta: dict[str, Any]) -> Path:
    """``{"results", "meta", "episodes"}``, and ``"gap_split"`` when the comparison has one."""
    data: dict[str, Any] = {"results": comp.results, "meta": meta, "episodes": comp.episodes}
    if comp.gap_split is not None:
        data["gap_split"] = comp.gaps
    return write_json(path, data, force=True)


# The files every comparison writes; the figures are per scenario (output_files).
FIXED_FILES = ("summary.md", "summary.csv", "episodes.csv", "results.json")


def output_files(out: Path, scenarios: Sequence[str]) -> list[Path]:
    """Every file a comparison of ``scenarios`` may write into ``out`` (figures included)."""
    figs = [out / f"{kind}-{name}.png" for name in scenarios for kind in ("trajectories", "boxplots")]
    return [out / f for f in FIXED_FILES] + figs


def remove_previous_outputs(out: Path) -> list[Path]:
    """Remove the files the previous comparison wrote into ``out``; return them.

    The previous run is known by its ``results.json`` (its scenarios name its figures); a folder
    without one, or with a file this command does not write, keeps those files: only what
    :func:`output_files` names for that run is removed, never a file compare did not write.
    """
    try:
        meta = read_json(out / "results.json")["meta"]
        names = [str(s["name"]) for s in meta["scenarios"]]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    removed = []
    for p in output_files(out, names):
        if p.is_file():
            p.unlink()
            removed.append(p)
    return removed


def write_outputs(comp: Comparison, out: Path, meta: dict[str, Any], plots: bool = True,
                  plot_seed: int | None = None) -> list[Path]:
    """Write every file of the output folder (creating it); return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    files = [out / f for f in FIXED_FILES]
    text = _markdown(comp, meta) + "\n"
    atomic_write(files[0], lambda tmp: tmp.write_text(text))
    _write_csv(files[1], [_flat(e) for e in comp.results])
    _write_csv(files[2], comp.episodes)
    write_results_json(files[3], comp, meta)
    if plots:
        for sc in comp.scenarios:
            seed = comp.seeds[0] if plot_seed is None else plot_seed
            runs = {p.label: comp.traces[(p.label, sc.name)][seed] for p in comp.policies
                    if seed in comp.traces.get((p.label, sc.name), {})}
            if runs:
                files.append(plot_trajectories(runs, out / f"trajectories-{sc.name}.png",
                                               f"{sc.name}, seed {seed}"))
            files.append(plot_boxplots(comp, sc.name, out / f"boxplots-{sc.name}.png"))
    return files


# ------------------------------------------------------------------------------------- figures
def _figure(rows: int, cols: int = 1, size: tuple[float, float] = (9.0, 8.0),
            heights: Sequence[float] | None = None) -> tuple[Any, Any]:
    # Figure + Agg canvas directly: no pyplot state, no GUI backend, safe in worker processes.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=(cols == 1), squeeze=False,
                        gridspec_kw=None if heights is None else {"height_ratios": list(heights)})
    return fig, axes


def _output_axis(ax: Any, traces: Sequence[Trace]) -> None:
    """Label the output axis; clip it to y_h +- 3 max(|y_h|, |y_h - y(0)|) when some output leaves that.

    Keeps the tracking visible: a diverging or untracked output would set the scale otherwise.
    """
    first = traces[0]
    yh = float(np.max(np.abs(first.y_h[:, 0])))
    span = 3.0 * max(yh, float(np.max(np.abs(first.y_h[0] - first.y[0]))), 1.0)
    lo, hi = float(np.min(first.y_h[:, 0])) - span, float(np.max(first.y_h[:, 0])) + span
    data = np.concatenate([tr.y[:, 0] for tr in traces])
    data = data[np.isfinite(data)]
    if len(data) and (data.min() < lo or data.max() > hi):
        ax.set_ylim(max(lo, float(data.min())), min(hi, float(data.max())))
        ax.set_ylabel("output y (axis clipped)")
    else:
        ax.set_ylabel("output y")


def plot_trajectories(runs: dict[str, Trace], path: Path, title: str) -> Path:
    """Output vs reference, input and mode timeline of several policies on one seed."""
    fig, axes = _figure(3, heights=(3, 2, 1))
    ax_y, ax_u, ax_m = axes[:, 0]
    first = next(iter(runs.values()))
    ax_y.plot(first.t, first.y_h[:, 0], "k--", lw=1.2, label="y_h")
    for label, tr in runs.items():
        ax_y.plot(tr.t, tr.y[:, 0], lw=1.0, label=label + (" (diverged)" if tr.diverged else ""))
        ax_u.step(tr.t[1:], tr.u[1:, 0], where="pre", lw=0.8, label=label)
    _output_axis(ax_y, list(runs.values()))
    ax_y.legend(fontsize=7, ncol=2)
    ax_u.set_ylabel("input u (applied)")
    longest = max(runs.values(), key=lambda tr: len(tr.t))
    ax_m.step(longest.t, longest.mode + 1, where="post", color="k")
    ax_m.set_ylabel("mode")
    ax_m.set_yticks(sorted(set((longest.mode + 1).tolist())))
    ax_m.set_xlabel("t (s)")
    fig.suptitle(title)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    return path


def plot_boxplots(comp: Comparison, scenario: str, path: Path) -> Path:
    """Box plots over seeds of the main metrics, one box per policy."""
    names = ["cost", "iae", "mean_abs_e_after_transient", "max_abs_e_after_transient", "peak_abs_u",
             "tv_u"]
    fig, axes = _figure(2, 3, size=(12.0, 7.0))
    labels = [p.label for p in comp.policies]
    for ax, name in zip(axes.ravel(), names, strict=True):
        data, used = [], []
        for label in labels:
            vals = [e.value(name) for e in comp.episode_records
                    if e.policy == label and e.scenario == scenario
                    and (name == "cost" or not e.diverged) and np.isfinite(e.value(name))]
            if vals:
                data.append(vals)
                used.append(label)
        if data:
            ax.boxplot(data, tick_labels=used)
        note = "" if name == "cost" else ", diverged excluded"
        ax.set_title(f"{name} ({METRICS[name][0]}{note})", fontsize=9)
        ax.tick_params(axis="x", labelrotation=30, labelsize=7)
    fig.suptitle(f"{scenario}: {len(comp.seeds)} seeds")
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    return path


def plot_episode(trace: Trace, path: Path, title: str) -> Path:
    """One episode: y vs y_h, mode, input, and h vs h_hat where the policy estimates it."""
    fig, axes = _figure(4, size=(9.0, 9.0), heights=(3, 1, 2, 2))
    ax_y, ax_m, ax_u, ax_h = axes[:, 0]
    ax_y.plot(trace.t, trace.y_h[:, 0], "k--", lw=1.2, label="y_h")
    ax_y.plot(trace.t, trace.y[:, 0], lw=1.0, label="y")
    _output_axis(ax_y, [trace])
    ax_y.legend(fontsize=8)
    ax_m.step(trace.t, trace.mode + 1, where="post", color="k")
    ax_m.set_ylabel("mode")
    ax_m.set_yticks(sorted(set((trace.mode + 1).tolist())))
    ax_u.step(trace.t[1:], trace.u[1:, 0], where="pre", lw=0.8)
    ax_u.axhline(trace.u_max, color="grey", lw=0.5, ls=":")
    ax_u.axhline(-trace.u_max, color="grey", lw=0.5, ls=":")
    ax_u.set_ylabel("input u")
    if trace.h is not None:
        ax_h.plot(trace.t, trace.h[:, 0], lw=1.0, label="h")
    if trace.h_hat is not None:
        ax_h.plot(trace.t[: len(trace.h_hat)], trace.h_hat[:, 0], lw=1.0, ls="--", label="h_hat")
    ax_h.set_ylabel("disturbance h")
    ax_h.legend(fontsize=8)
    ax_h.set_xlabel("t (s)")
    fig.suptitle(title)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    return path
