"""The suite's console tables and its performance-profile figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks.bench.scoring import BenchResult
from benchmarks.bench.stats import normalized_scores, performance_profile, profile_taus
from mjs_env.outputs import atomic_write

__all__ = ["console_tables", "draw_profiles", "profile_figure", "profile_scores"]


def _g(v: float | None, digits: int = 4) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.{digits}g}"


def console_tables(result: BenchResult) -> str:
    """Per task: yardstick, hindsight and each row; then the aggregate per policy."""
    s = result.suite
    lines = [f"{s.name} v{s.version}: {len(result.tasks)} tasks x {len(result.tasks[0].seeds)} seeds"
             if result.tasks else f"{s.name} v{s.version}: no tasks"]
    for t in result.tasks:
        lines.append("")
        lines.append(f"[{t.task}] {t.status}; yardstick {t.yardstick} {_g(t.yardstick_cost)}, hindsight "
                     f"{_g(t.hindsight_cost)}, yardstick/hindsight {_g(t.yardstick_over_hindsight)}")
        for r in t.rows:
            tag = " (yardstick)" if r.is_yardstick else ""
            why = f"  {r.reason[:90]}" if r.status != "ok" else ""
            lines.append(f"  {r.policy:<18} {r.status:<8} cost {_g(r.cost_mean):>10}  "
                         f"ratio {_g(r.ratio_to_yardstick):>8}{tag}{why}")
    lines.append("")
    lines.append(f"{'policy':<18} {'tasks':>5} {'IQM':>8} {'95% CI':>19} {'median':>8} {'95% CI':>19} "
                 f"{'P(<yard)':>8}")
    for a in result.aggregate:
        lines.append(f"{a.policy:<18} {len(a.tasks):>5} {_g(a.iqm):>8} "
                     f"[{_g(a.iqm_ci[0]):>8}, {_g(a.iqm_ci[1]):>8}] {_g(a.median):>8} "
                     f"[{_g(a.median_ci[0]):>8}, {_g(a.median_ci[1]):>8}] {_g(a.prob_improvement, 3):>8}")
    return "\n".join(lines)


def profile_scores(result: BenchResult) -> dict[str, list[np.ndarray]]:
    """Policy -> per-task per-seed ratios to the yardstick, over the tasks where both ran."""
    out: dict[str, list[np.ndarray]] = {}
    for t in result.tasks:
        yard = t.row(t.yardstick)
        if t.status != "ok" or yard is None:
            continue
        for r in t.rows:
            if r.status == "ok":
                out.setdefault(r.policy, []).append(normalized_scores(r.costs, yard.costs))
    return out


def draw_profiles(curves: list[tuple[str, np.ndarray, np.ndarray, str]], title: str, xlabel: str,
                  path: str | Path, figsize: tuple[float, float] = (7, 4.5)) -> Path:
    """Draw performance profiles as steps on a log tau axis and save them to ``path`` (PNG).

    ``curves``: ``(label, taus, fraction of runs with ratio <= tau, line style)`` per policy.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize)
    cmap = plt.get_cmap("tab10" if len(curves) <= 10 else "tab20")  # tab20: no colour twice up to 20
    for i, (label, taus, fractions, style) in enumerate(curves):
        ax.step(taus, fractions, where="post", ls=style, lw=1.2, color=cmap(i % 20), label=label)
    ax.axvline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"fraction of runs with ratio $\leq \tau$")
    ax.set_ylim(0, 1.02)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: never hides a curve
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)
    return out


def profile_figure(result: BenchResult, path: str | Path, n_tau: int = 200) -> Path:
    """Performance profiles: fraction of runs with cost / yardstick cost <= tau, tau on a log axis."""
    scores = profile_scores(result)
    taus = profile_taus([v for per_task in scores.values() for v in per_task] or [np.ones(1)], n_tau)
    curves = [(f"{policy} ({len(per_task)} tasks)", taus, performance_profile(per_task, taus), "-")
              for policy, per_task in scores.items()]
    return draw_profiles(curves, f"{result.suite.name} v{result.suite.version}: performance profiles",
                         r"$\tau$ (cost / yardstick cost, per seed)", path, figsize=(9, 4.5))
