"""``mjs-ism paper``: reproduce Section 6 of Shen, Zhang and Yi (2021) on the benchmark env.

One seeded episode of ``MJS-ISM-v0`` (the env the benchmark scores, so the figures show exactly what is
simulated) with each design:

* ``ism-printed``: the paper's printed L_i, K_i and design as printed, with the stable sign
  ``u1 = -K x_bar`` (ERRATA 13);
* ``ism``: the corrected design, ``design="guaranteed-cost"`` (K from the guaranteed-cost criterion in
  the coupled LMI (30), observer decay 2, the errata; see docs/controller.md and docs/synthesis.md).
  Panel titles and ``summary.json`` (``designs.corrected.design``) name the design shown;
* ``ism-printed-literal`` (``u1 = +K x_bar`` exactly as printed) is run too, to record when it diverges.

Writes ``fig1_switching.png`` .. ``fig6_surface.png`` (the paper's Figures 1-6: switching signal,
states, h and its estimate, output vs y_h, input, sliding variable; one panel per design) and
``summary.json``: the synthesized gains next to the printed ones, LMI status and re-check margins,
mean-square-stability verdicts (continuous and sampled at the env's dt) and tracking metrics (IAE,
mean |e| for t >= 2 s, peak |u|, RMS of h - h_hat, crossings of s = 0 per second).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import mjs_env
from baselines.registry import ism_design, make_baseline
from mjs_env.jsonio import write_json
from mjs_env.outputs import atomic_write
from mjs_env.rollout import END_TERMINATED, StepView, run_episodes

__all__ = ["MAX_DURATION_S", "TRANSIENT_S", "run", "run_episode"]

# The longest reproduction we run: 60,000 steps per episode at 10 ms, a few seconds and a few MB each.
MAX_DURATION_S = 600.0

FloatArray = NDArray[np.float64]
TRANSIENT_S = 2.0  # "after the transient" means t >= 2 s (DESIGN-NOTES 5)
DESIGNS = ("ism-printed", "ism")
FIGURES = {
    "fig1_switching.png": "Figure 1: switching signal",
    "fig2_states.png": "Figure 2: trajectories of the system states",
    "fig3_disturbance.png": "Figure 3: disturbance h and its estimate",
    "fig4_output.png": "Figure 4: output y and reference y_h",
    "fig5_input.png": "Figure 5: control input",
    "fig6_surface.png": "Figure 6: integral sliding variable",
}


def run_episode(name: str, seed: int, steps: int, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """One episode of baseline ``name`` on ``MJS-ISM-v0``; returns the sampled traces.

    Arrays have one row per sample ``t_k = k dt``, ``k = 0..K`` (``K`` = steps taken); ``h_hat`` and ``s``
    are the policy's values at each observation, ``u`` the input applied after it (last row repeated).
    """
    env = gym.make("MJS-ISM-v0", max_episode_steps=steps, **env_kwargs)
    unwrapped: Any = env.unwrapped
    policy: Any = make_baseline(name, unwrapped.config)
    h_hat: list[float] = []
    s: list[float] = []

    def keep(step: StepView) -> None:  # the policy's estimate and sliding variable at each observation
        h_hat.append(float(step.policy.last_h_hat[0, 0]))
        s.append(float(step.policy.last_s[0, 0]))

    try:
        done = run_episodes(policy, [seed], envs=[env], observe=keep,
                            record_info=("t", "mode", "x_bar", "y", "y_h", "e", "h", "u"))
    finally:
        env.close()
    H = done.history[0]

    def last_repeated(v: list[float]) -> FloatArray:
        return np.array([*v, v[-1] if v else 0.0])

    out: dict[str, Any] = {"t": H["t"], "mode": H["mode"], "x": H["x_bar"][:, :-1],
                           "y": H["y"][:, 0], "y_h": H["y_h"][:, 0], "h": H["h"][:, 0],
                           "h_hat": last_repeated(h_hat), "s": last_repeated(s),
                           "u": last_repeated(H["u"][1:, 0].tolist()), "e": H["e"][:, 0]}
    out["rewards"] = done.rewards[0]
    out["diverged_at"] = float(H["t"][-1]) if done.ends[0] == END_TERMINATED else None
    out["policy"] = policy
    return out


def episode_summary(tr: dict[str, Any], dt: float) -> dict[str, Any]:
    """Tracking metrics of one episode (definitions in docs/controller.md)."""
    t, e = tr["t"], np.abs(tr["e"])
    after = t >= TRANSIENT_S - 1e-9
    iae = float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(t))) if len(t) > 1 else 0.0
    dh = tr["h"] - tr["h_hat"]
    s = tr["s"]
    crossings = int(np.sum(np.signbit(s[1:]) != np.signbit(s[:-1])))
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    return {
        "cost": float(-np.sum(tr["rewards"])),
        "diverged": tr["diverged_at"] is not None,
        "diverged_at_s": tr["diverged_at"],
        "iae": iae,
        "mean_abs_e_after_transient": float(np.mean(e[after])) if np.any(after) else math.nan,
        "peak_abs_u": float(np.max(np.abs(tr["u"]))),
        "h_rms": float(np.sqrt(np.mean(dh**2))),
        "h_rms_after_transient": float(np.sqrt(np.mean(dh[after] ** 2))) if np.any(after) else math.nan,
        "s_crossings_per_s": crossings / duration if duration > 0 else math.nan,
        "n_jumps": int(np.sum(np.diff(tr["mode"]) != 0)),
    }


def _design_summary(config: Any) -> dict[str, Any]:
    from baselines.printed import PRINTED_K, PRINTED_L
    from baselines.stability import (
        closed_loop_continuous,
        closed_loop_sampled,
        jump_probabilities,
        ms_stability_continuous,
        ms_stability_sampled,
    )

    plant, dt = config.plant, config.dt
    design = ism_design(config)  # the very gains the `ism` episode uses (cached per plant)
    P = jump_probabilities(plant.Pi, dt)

    def verdicts(K: FloatArray) -> dict[str, Any]:
        return {"continuous": ms_stability_continuous(closed_loop_continuous(plant, K), plant.Pi).to_dict(),
                f"sampled_dt_{dt:g}": ms_stability_sampled(closed_loop_sampled(plant, dt, K), P).to_dict()}

    return {
        "printed": {"L": PRINTED_L.tolist(), "K": PRINTED_K.tolist(),
                    "ms_stability_u1_minus_K": verdicts(-PRINTED_K),
                    "ms_stability_u1_plus_K_as_printed": verdicts(np.asarray(PRINTED_K))},
        "corrected": {"design": design.design, "L": design.L.tolist(), "K": design.K.tolist(),
                      "convention": "u1 = +K x_bar",
                      "status": design.status, "recheck_ok": design.recheck_ok,
                      "observer_lmi": _lmi_summary(design.observer),
                      "controller_lmi": _lmi_summary(design.controller),
                      "ms_stability": verdicts(design.K)},
    }


def _lmi_summary(res: Any) -> dict[str, Any]:
    d = res.to_dict()
    d.pop("gains", None)
    d["margins"] = {k: float(v) for k, v in res.margins.items()}
    return d


def _plot(traces: dict[str, dict[str, Any]], out: Path, labels: dict[str, str] | None = None) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(traces)
    written = []

    def save(fig: Any, fname: str) -> None:
        fig.suptitle(FIGURES[fname])
        fig.tight_layout()
        atomic_write(out / fname, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
        plt.close(fig)
        written.append(fname)

    first = traces[names[0]]
    fig, ax = plt.subplots(figsize=(7, 2.6))
    ax.step(first["t"], first["mode"] + 1, where="post")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("mode r_t")
    ax.set_yticks(range(1, int(first["mode"].max()) + 2))
    save(fig, "fig1_switching.png")

    def panels(fname: str, draw: Any, ylabel: str) -> None:
        fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.6 * len(names)), sharex=True, squeeze=False)
        for ax, name in zip(axes[:, 0], names, strict=True):
            tr = traces[name]
            draw(ax, tr)
            title = (labels or {}).get(name, name)
            title += f" (diverged at {tr['diverged_at']:.2f} s)" if tr["diverged_at"] else ""
            ax.set_title(title, fontsize=9)
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("t (s)")
        save(fig, fname)

    def states(ax: Any, tr: dict[str, Any]) -> None:
        for j in range(tr["x"].shape[1]):
            ax.plot(tr["t"], tr["x"][:, j], label=f"x{j + 1}", lw=1)
        ax.legend(fontsize=7, ncol=4)

    def dist(ax: Any, tr: dict[str, Any]) -> None:
        ax.plot(tr["t"], tr["h"], label="h", lw=1)
        ax.plot(tr["t"], tr["h_hat"], "--", label="h_hat", lw=1)
        ax.legend(fontsize=7)

    def output(ax: Any, tr: dict[str, Any]) -> None:
        ax.plot(tr["t"], tr["y"], label="y", lw=1)
        ax.plot(tr["t"], tr["y_h"], "k--", label="y_h", lw=1)
        ax.legend(fontsize=7)

    def inp(ax: Any, tr: dict[str, Any]) -> None:
        ax.step(tr["t"], tr["u"], where="post", lw=1)

    def surf(ax: Any, tr: dict[str, Any]) -> None:
        ax.plot(tr["t"], tr["s"], lw=1)
        ax.axhline(0.0, color="k", lw=0.5)

    panels("fig2_states.png", states, "x")
    panels("fig3_disturbance.png", dist, "h")
    panels("fig4_output.png", output, "y")
    panels("fig5_input.png", inp, "u")
    panels("fig6_surface.png", surf, "s")
    return written


def _check_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise FileExistsError(f"--out: {out} exists and is not empty; pass --force to overwrite its files")


def run(out: str | Path, seed: int = 0, duration: float = 10.0, disturbance: str = "piecewise",
        force: bool = False) -> dict[str, Any]:
    """Run the reproduction into the folder ``out`` (new or empty, or any with ``force``): episodes
    of ``duration`` s with ``seed`` and the env's ``disturbance``; returns the summary (also written
    to ``out/summary.json``)."""
    given_duration, out = duration, Path(out)
    seed = int(seed)
    duration = float(duration)
    if not (math.isfinite(duration) and 0 < duration <= MAX_DURATION_S):
        raise ValueError(f"--duration: expected a float in (0, {MAX_DURATION_S:g}] s (each of the three "
                         f"episodes is simulated, kept in memory and plotted), got {given_duration!r}")
    if not isinstance(disturbance, str) or disturbance not in mjs_env.DISTURBANCES:
        raise ValueError(f"--disturbance: expected one of {sorted(mjs_env.DISTURBANCES)}, "
                         f"got {disturbance!r}")
    _check_out(out, force)
    t0 = time.perf_counter()
    # One plant object for every env: the designs are solved once (the registry caches per plant).
    env_kwargs: dict[str, Any] = {"disturbance": disturbance, "plant": mjs_env.paper_plant()}
    probe: Any = gym.make("MJS-ISM-v0", **env_kwargs).unwrapped
    cfg = probe.config
    steps = max(1, round(duration / cfg.dt))
    designs = _design_summary(cfg)
    traces = {name: run_episode(name, seed, steps, env_kwargs) for name in DESIGNS}
    literal = run_episode("ism-printed-literal", seed, steps, env_kwargs)
    if not np.array_equal(traces[DESIGNS[0]]["mode"][:2], traces[DESIGNS[1]]["mode"][:2]):
        raise RuntimeError("the two designs saw different mode paths for one seed (pairing broken)")
    out.mkdir(parents=True, exist_ok=True)
    labels = {"ism-printed": "ism-printed (printed gains, u1 = -K x_bar)",
              "ism": f"ism (design {designs['corrected']['design']!r})"}
    figures = _plot(traces, out, labels)
    metrics = {name: episode_summary(tr, cfg.dt) for name, tr in traces.items()}
    metrics["ism-printed-literal"] = episode_summary(literal, cfg.dt)
    summary: dict[str, Any] = {
        "paper": "Shen, Zhang, Yi, Electronics 10(9):1075, 2021, Section 6",
        "env": {"id": mjs_env.ENV_ID, "seed": seed, "duration_s": steps * cfg.dt, "dt": cfg.dt,
                "u_max": cfg.u_max, "disturbance": disturbance, "plant": "paper_plant()"},
        "transient_s": TRANSIENT_S,
        "designs": designs,
        "metrics": metrics,
        "policy_parameters": {name: _policy_params(tr["policy"]) for name, tr in traces.items()},
        "figures": {f: FIGURES[f] for f in figures},
        "wall_time_s": time.perf_counter() - t0,
    }
    write_json(out / "summary.json", summary, force=True, name="summary.json")
    _print(summary, out)
    return summary


def _policy_params(p: Any) -> dict[str, Any]:
    keys = ("alpha", "epsilon", "d_bound", "switching", "boundary_width", "surface", "sigma_hat0",
            "unseen_jump_factor")
    d = {k: getattr(p, k) for k in keys if hasattr(p, k)}
    d["reinit_at_jumps"] = bool(p.observer.reinit_at_jumps)
    return d


def _print(summary: dict[str, Any], out: Path) -> None:
    print(f"Section 6 reproduction, seed {summary['env']['seed']}, {summary['env']['duration_s']:g} s, "
          f"disturbance={summary['env']['disturbance']}: figures and summary.json in {out}")
    cor = summary["designs"]["corrected"]
    print(f"  corrected gains (ism, design {cor['design']!r}): {cor['status']} "
          f"(LMI re-check {'ok' if cor['recheck_ok'] else 'FAILED'})")
    head = f"  {'design':22s} {'cost':>8s} {'IAE':>8s} {'mean|e| t>=2s':>14s} {'peak|u|':>8s} " \
           f"{'rms(h-h^) t>=2s':>16s} {'s=0 /s':>7s}"
    print(head)
    for name, m in summary["metrics"].items():
        if m["diverged"]:
            print(f"  {name:22s} diverged at t = {m['diverged_at_s']:.2f} s")
            continue
        print(f"  {name:22s} {m['cost']:8.2f} {m['iae']:8.2f} {m['mean_abs_e_after_transient']:14.3f} "
              f"{m['peak_abs_u']:8.2f} {m['h_rms_after_transient']:16.3f} {m['s_crossings_per_s']:7.1f}")
