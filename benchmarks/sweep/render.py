"""The sweep report rendered: markdown (``report.md``), console tables and the figures.

Every function reads one :class:`~benchmarks.sweep.summary.SweepSummary` and computes nothing the
summary does not hold.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.sweep.summary import HEADLINE, NEVER, SweepSummary
from mjs_env.outputs import atomic_write

__all__ = ["console_headline", "markdown", "plot_generalization", "plot_learning"]


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{digits}g}"


def _fmt_stat(s: dict[str, Any] | None, digits: int = 4) -> str:
    if s is None or s.get("n", 0) == 0:
        return "n/a"
    if s["n"] == 1:
        return _fmt(s["median"], digits)
    return f"{_fmt(s['median'], digits)} [{_fmt(s['q25'], digits)}, {_fmt(s['q75'], digits)}]"


def _headline_rows(data: SweepSummary, scenario: str) -> tuple[list[str], list[list[str]]]:
    head = ["policy", "runs"] + [title for _, title in HEADLINE] + [f"cost / {r}" for r in data.references]
    body = []
    for p in data.policies:
        e = data.table[f"{p}|{scenario}"]
        if e["status"] == "n/a":
            body.append([p, "0"] + ["n/a"] * (len(head) - 2))
            continue
        row = [p, str(e["n_runs"])] + [_fmt_stat(e[m], 3 if m == "diverged" else 4) for m, _ in HEADLINE]
        # 4 digits: the floors of the frontier sit at 1.0x, where 3 would print 0.9997 as 1
        row += [_fmt_stat(e[f"ratio_to_{r}"], 4) for r in data.references]
        body.append(row)
    return head, body


def _fmt_ttq(v: Any, digits: int) -> str:
    if v is None:
        return "n/a"
    if v == NEVER:
        return NEVER
    return f"{v:.{digits}f}"


def _ttq_rows(data: SweepSummary) -> tuple[list[str], list[list[str]]]:
    """The time-to-quality table: per agent, runs that reached quality, median steps and wall time."""
    head = ["agent", "runs reaching it", "env steps (median)", "wall s (median, pro rata)",
            "env steps per run"]
    body = []
    for lab, e in data.time_to_quality["agents"].items():
        per_run = ", ".join(_fmt_ttq(r["steps"], 0) for r in e["per_run"].values()) or "n/a"
        body.append([lab, f"{e['n_reached']} of {e['n_runs']}", _fmt_ttq(e["steps"], 0),
                     _fmt_ttq(e["wall_s"], 1), per_run])
    return head, body


def _ttq_title(data: SweepSummary) -> str:
    q = data.time_to_quality
    return f"validation cost <= {q['factor']:g} x {q['reference']}"


def _level(data: SweepSummary) -> int:
    """The aggregate intervals' confidence level, in percent."""
    return int(round(100 * next(iter(data.aggregate.values()))["iqm"]["level"]))


def _aggregate_rows(data: SweepSummary) -> tuple[list[str], list[list[str]]]:
    """The aggregate table: per policy, the scenarios (tasks) and runs it pools, IQM, median, P(better)."""
    level = _level(data)
    what = "tasks" if data.suite is not None else "scenarios"
    head = ["policy", what, "runs", "IQM", f"IQM {level}% CI", "median", f"median {level}% CI", "P(better)"]
    body = []
    for p in data.policies:
        a = data.aggregate[p]
        ci = a["iqm"]["ci"]
        mci = a["median"]["ci"]
        body.append(
            [
                p,
                str(len(a["scenarios"])),
                str(sum(a["iqm"]["n_runs"])),
                _fmt(a["iqm"]["estimate"], 3),
                f"[{_fmt(ci[0], 3)}, {_fmt(ci[1], 3)}]",
                _fmt(a["median"]["estimate"], 3),
                f"[{_fmt(mci[0], 3)}, {_fmt(mci[1], 3)}]",
                _fmt(a.get("prob_improvement", math.nan), 2),
            ]
        )
    return head, body


def _suite_title(data: SweepSummary) -> str:
    suite = data.suite or {}
    n, total = len(suite.get("tasks", [])), len(suite.get("all_tasks", []))
    of = f"{n} tasks" if n == total else f"{n} of its {total} tasks"
    return f"{suite.get('name')} v{suite.get('version')} ({of}): cost / yardstick"


def _suite_section(data: SweepSummary) -> list[str]:
    """The headline of a sweep on a suite: the suite's aggregate and what it leaves out."""
    suite = data.suite or {}
    level = _level(data)
    per_seed = suite.get("per_seed_tasks", [])
    out = [
        f"## Headline: {_suite_title(data)}",
        "",
        "The suite's aggregate, as `mjs-ism bench` scores it (docs/bench.md): per task, each episode's "
        "cost over the task's causal yardstick's (`jump-lqg`, `jump-lqg-hidden` where the mode is "
        "hidden) on the same evaluation seed; a run is one episode (of one training seed, for an agent). "
        "IQM of the runs pooled over the tasks, median over the tasks of each task's mean ratio, "
        f"{level}% stratified-bootstrap intervals (runs resampled within each task; for an agent of several "
        "training seeds, its training seeds resampled first, one draw for every task, then each task's "
        "episodes), P(better): the chance "
        "that a run costs less than the yardstick on the task, averaged over the tasks. Lower is better; "
        f"1 = the yardstick. Tasks with a plant per seed: {', '.join(per_seed) or 'none'} (each seed its "
        "own plant and designs).",
        "",
        _markdown_table(*_aggregate_rows(data)),
    ]
    skipped = [f"`{p}` on `{t}` ({why})" for t, by in suite.get("skipped", {}).items()
               for p, why in by.items()]
    if skipped:
        out += ["", "Left out as the suite's default run leaves them out (`evaluate.run_skipped` runs them): "
                + "; ".join(skipped) + "."]
    return out


def _suite_tasks_section(data: SweepSummary) -> list[str]:
    """Per task: the yardstick, the hindsight bound and the room between them, as bench prints it."""
    head = ["task", "yardstick", "yardstick cost", "hindsight cost", "yardstick / hindsight"]
    body = [[f"`{task}`", f"`{t['yardstick']}`", _fmt(t["yardstick_cost"]), _fmt(t["hindsight_cost"]),
             _fmt(t["yardstick_over_hindsight"], 3)] for task, t in data.suite_tasks.items()]
    return ["## The tasks: yardstick and hindsight bound", "",
            "Mean cost over the evaluation seeds of each task's causal yardstick and of `hindsight` (the "
            "clairvoyant bound: the optimal inputs of the episode with its modes and disturbance known in "
            "advance; n/a where the sweep does not run it). Their ratio bounds how far below the "
            "yardstick any policy can go on the task: the room for learning, of which a causal policy "
            "can reach only part.", "",
            _markdown_table(head, body)]


def _markdown_table(head: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines)


def _plain_table(head: list[str], body: list[list[str]]) -> str:
    widths = [max(len(x) for x in col) for col in zip(head, *body, strict=True)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join(
        [fmt.format(*head), fmt.format(*("-" * w for w in widths))] + [fmt.format(*r) for r in body]
    )


def console_headline(data: SweepSummary) -> str:
    """The headline table (training scenario) as plain text, for the console."""
    sc = data.train_scenario if data.train_scenario in data.scenarios else data.scenarios[0]
    head, body = _headline_rows(data, sc)
    text = (
        f"scenario {sc!r}: median [IQR] over training seeds of the mean over {len(data.eval_seeds)} "
        f"evaluation seeds\n" + _plain_table(head, body)
    )
    if data.suite is not None and data.aggregate:
        text += f"\n\n{_suite_title(data)}, per episode (IQM, median over tasks, P(better)):\n"
        text += _plain_table(*_aggregate_rows(data))
    q = data.time_to_quality
    if q["status"] == "ok" and q["agents"]:
        title = f"\ntime to quality ({_ttq_title(data)}; wall time pro rata):\n"
        text += title + _plain_table(*_ttq_rows(data))
    return text


def markdown(data: SweepSummary, files: dict[str, str]) -> str:
    """``report.md``: every table of the summary, and the figures named in ``files``."""
    sc0 = data.train_scenario if data.train_scenario in data.scenarios else data.scenarios[0]
    t = data.timing
    n_eval = len(data.eval_seeds)
    out = [f"# Sweep `{data.name}`: RL agents against the model-based experts", ""]
    out.append(
        f"Command: `mjs-ism sweep {data.config_path or 'CONFIG.yaml'}`. Wall time "
        f"{t['wall_s']:.0f} s over {t['invocations']} invocation(s) (backend {', '.join(t['backends'])}, "
        f"workers {', '.join(map(str, t['workers']))}); task time {t['task_s']:.0f} s; commit(s) "
        f"{', '.join(c[:12] for c in t['commits']) or 'unknown'}; written "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}."
    )
    counts = data.tasks["counts"]
    out.append(
        f"Tasks: {data.tasks['total']} ({', '.join(f'{k} {v}' for k, v in sorted(counts.items()))}). "
        f"Training seeds {data.train_seeds}; {n_eval} evaluation seeds "
        f"{data.eval_seeds[0]}..{data.eval_seeds[-1]} shared by every policy; agents trained on "
        f"`{data.train_scenario}`; T_tr = {data.transient} s."
    )
    if data.incomplete:
        out.append(f"Incomplete (left out of the tables): {', '.join(data.incomplete)}.")
    if data.suite is not None and data.aggregate:
        out += [""] + _suite_section(data)
        if "performance_profile" in files:
            out += ["", f"![performance profiles]({Path(files['performance_profile']).name})", "",
                    "*Performance profiles: per policy, the fraction of runs (episodes) whose cost / the "
                    "task's yardstick's is at most tau, averaged over the tasks it ran (bench's "
                    "`performance_profile.png`); a curve to the left of another is better.*"]
        out += [""] + _suite_tasks_section(data)
    out += [
        "",
        f"## Headline: scenario `{sc0}`" if data.suite is None else f"## Scenario `{sc0}`",
        "",
        "Median [interquartile range] over training seeds of each run's mean over the evaluation seeds; "
        "baselines are single runs. Final models, never the best on evaluation seeds. Cost = -return "
        "(divergence penalty included); the transient part is the cost of t <= T_tr.",
        "",
    ]
    out.append(_markdown_table(*_headline_rows(data, sc0)))
    for sc, h in data.hidden_mode.items():
        if not h["rows"]:
            continue
        out += [
            "",
            f"## Hidden mode: scenario `{sc}`",
            "",
            "The mode is not observed. The yardsticks: `jump-lq-hidden` (jump-lq driven by a causal "
            "estimate of the mode, docs/hidden-mode.md) and jump-lq given the mode, on the same episodes "
            f"(scenario `{h['twin']}`, which differs only by observing the mode). Policies that need the "
            "mode are n/a here and left out. Median [IQR] over training seeds.",
            "",
        ]
        head = ["policy", "runs", "episode cost"] + [f"cost / {r}" for r in h["references"]]
        body = [[p, str(e["n_runs"]), _fmt_stat(e["cost"], 4)] + [_fmt_stat(e[r], 4) for r in h["references"]]
                for p, e in h["rows"].items()]
        out.append(_markdown_table(head, body))
    if data.aggregate and data.suite is None:
        ref = data.references[0]
        level = _level(data)
        out += [
            "",
            f"## Aggregate over scenarios: cost / {ref}",
            "",
            f"Cost ratios to `{ref}`, as rliable aggregates them: IQM of the per-run ratios pooled over "
            "the scenarios, and median over the scenarios of each scenario's mean ratio; "
            f"{level}% stratified-bootstrap intervals (training seeds resampled within each scenario); "
            "P(better): rliable's probability of improvement, the chance that a run costs less than the "
            "reference, averaged over the scenarios. Lower is better; 1 = as good as the reference"
            + (" (`yardstick`: each scenario's causal yardstick, `jump-lqg` or `jump-lqg-hidden`, as "
               "`mjs-ism bench` scores)." if ref == "yardstick" else "."),
            "",
        ]
        out.append(_markdown_table(*_aggregate_rows(data)))
    if len(data.scenarios) > 1 and data.references:
        ref = data.references[0]
        out += [
            "",
            f"## Generalization: cost / {ref} per scenario",
            "",
            f"Agents trained on `{data.train_scenario}` (some on randomized episodes around it, see "
            "\"Training runs\"); median [IQR] over training seeds.",
            "",
        ]
        head = ["policy"] + data.scenarios
        body = []
        for p in data.policies:
            row = [p]
            for sc in data.scenarios:
                e = data.table[f"{p}|{sc}"]
                row.append(e["status"] if e["status"] in ("n/a", "skipped")
                           else _fmt_stat(e[f"ratio_to_{ref}"], 3))
            body.append(row)
        out.append(_markdown_table(head, body))
        out += ["", "Episode cost per scenario (median over training seeds):", ""]
        body = []
        for p in data.policies:
            row = [p]
            for sc in data.scenarios:
                e = data.table[f"{p}|{sc}"]
                row.append(e["status"] if e["status"] in ("n/a", "skipped") else _fmt(e["cost"]["median"]))
            body.append(row)
        out.append(_markdown_table(head, body))
        if "generalization" in files:
            out += ["", f"![generalization]({Path(files['generalization']).name})"]
    if data.learning_curves:
        out += [
            "",
            "## Learning curves",
            "",
            "Mean cost of the periodic evaluations during training (fixed validation seeds from 2,000,000, "
            "not the test seeds), median and interquartile band over training seeds; the horizontal "
            "lines are the references on the same validation episodes.",
            "",
        ]
        if "learning_curves" in files:
            out.append(f"![learning curves]({Path(files['learning_curves']).name})")
    q = data.time_to_quality
    out += ["", "## Time to quality", ""]
    if q["status"] != "ok":
        out.append(f"n/a: {q['reason']}.")
    else:
        out += [
            f"Per training run, the first periodic evaluation (validation seeds, the learning curve) whose "
            f"mean cost is <= {q['factor']:g} x `{q['reference']}`'s on the same episodes "
            f"({q['reference_cost']:.4g}, so <= {q['threshold']:.4g}): its env steps, and the wall time "
            "*pro rata*, the training task's wall time x steps / the run's total RL steps (the curve has "
            "no clock; behaviour cloning alone: the whole task, if its one point qualifies). Median over "
            "training seeds, a run that never got there counted as never (the median is \"never\" when "
            "more than half did not). The step resolution is the evaluation interval; for a run started from "
            "a clone, pro rata spreads the cloning (a few seconds: the clone-alone rows) over its steps.",
            "",
            _markdown_table(*_ttq_rows(data)),
        ]
    out += ["", "## Training runs", ""]
    head = [
        "agent",
        "algo",
        "start",
        "training",
        "RL steps",
        "runs done",
        "failed",
        "wall s (median)",
        "env steps/s (median)",
    ]
    body = [
        [
            lab,
            tr["algo"],
            tr["start"],
            tr.get("variant", ""),
            str(tr["timesteps"]),
            str(tr["runs_done"]),
            str(tr["runs_failed"]),
            _fmt(tr["wall_s"]["median"], 3),
            _fmt(tr["env_steps_per_s"]["median"], 3),
        ]
        for lab, tr in data.training.items()
    ]
    out.append(_markdown_table(head, body))
    if data.tasks["failed"]:
        out += ["", "## Failed tasks", ""] + [
            f"- `{f['key']}`: {' '.join(f['error'])}" for f in data.tasks["failed"]
        ]
    out += ["", "Statistics: see docs/sweep.md. Raw per-episode results: `sweep.db` (table `results`).", ""]
    return "\n".join(out)


def plot_learning(data: SweepSummary, path: Path) -> bool:
    """The learning curves with the references' levels, saved to ``path``; False when there are none."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = {p: c for p, c in data.learning_curves.items() if len(c["timesteps"]) > 1}
    points = {p: c for p, c in data.learning_curves.items() if len(c["timesteps"]) == 1}
    if not curves and not points:
        return False
    fig, ax = plt.subplots(figsize=(9, 4.2))
    for p, c in curves.items():
        t = np.asarray(c["timesteps"])
        (line,) = ax.plot(t, c["median"], label=f"{p} (median of {c['n_seeds']})")
        ax.fill_between(t, c["q25"], c["q75"], color=line.get_color(), alpha=0.2)
    for p, c in points.items():  # no RL steps (behaviour cloning alone): a marker at 0 and a level
        (mark,) = ax.plot([0], c["median"][:1], marker="s", ls="none",
                          label=f"{p} (no RL steps, median of {c['n_seeds']})")
        ax.axhline(c["median"][0], ls=":", color=mark.get_color(), lw=1)
    sc = data.train_scenario
    for (ref, cost), style in zip(data.learning_references.items(), ("--", "-."), strict=False):
        if math.isfinite(cost):
            ax.axhline(cost, color="k", ls=style, lw=1, label=f"{ref} (same episodes)")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode cost")
    ax.set_yscale("log")
    ax.set_title(f"learning curves on '{sc}' (band: interquartile range over seeds)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: never hides a curve
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)
    return True


def plot_profiles(data: SweepSummary, path: Path) -> bool:
    """The suite's performance profiles (:attr:`SweepSummary.suite_profiles`), saved to ``path``; False
    without a suite. Agents solid, baselines dashed."""
    from benchmarks.bench.suite_report import draw_profiles

    prof = data.suite_profiles
    if not prof or not prof["policies"]:
        return False
    taus = np.asarray(prof["tau"])
    curves = [(f"{p} ({len(c['tasks'])} tasks)", taus, np.asarray(c["fraction"]),
               "-" if p in data.agents else "--") for p, c in prof["policies"].items()]
    draw_profiles(curves, f"{_suite_title(data)}: performance profiles (agents solid, baselines dashed)",
                  r"$\tau$ (cost / yardstick cost, per episode)", path, figsize=(9, 4.8))
    return True


def plot_generalization(data: SweepSummary, path: Path) -> bool:
    """Cost / first reference per policy and scenario, saved to ``path``; False with fewer than two
    scenarios or no reference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not data.references or len(data.scenarios) < 2:
        return False
    ref = data.references[0]
    scen = data.scenarios
    fig, ax = plt.subplots(figsize=(max(7, 1.1 * len(scen) + 3.5), 4.2))
    n = len(data.policies)
    for i, p in enumerate(data.policies):
        x, y, lo, hi = [], [], [], []
        for j, sc in enumerate(scen):
            s = data.table[f"{p}|{sc}"][f"ratio_to_{ref}"]
            if s["n"] and math.isfinite(s["median"]):
                x.append(j + (i - (n - 1) / 2) * 0.8 / max(n, 1))
                y.append(s["median"])
                lo.append(s["median"] - s["q25"])
                hi.append(s["q75"] - s["median"])
        if x:  # tab20 beyond 10 policies: the default cycle would repeat colours
            color = plt.get_cmap("tab10" if n <= 10 else "tab20")(i % 20)
            ax.errorbar(x, y, yerr=[lo, hi], fmt="o", ms=4, capsize=2, label=p, color=color)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(range(len(scen)), scen, rotation=25, ha="right")
    ax.set_yscale("log")
    ax.set_ylabel(f"cost / {ref} (median, IQR over seeds)")
    ax.set_title(f"generalization: trained on '{data.train_scenario}'")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: never hides a point
    ax.grid(alpha=0.3, which="both", axis="y")
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)
    return True
