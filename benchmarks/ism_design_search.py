"""Sensitivity of the ``ism`` design to its parameters, on VALIDATION seeds (never the test seeds).

``python -m benchmarks.ism_design_search [--episodes 20] [--json PATH]`` (about 1-2 min): for each
design parameter setting, synthesize (certified, re-checked, mean-square tested), run the ``ism`` policy
on the default scenario and on ``fast-switching``, validation seeds ``VALIDATION_SEED0 ..``, and print
cost, IAE, h RMS after 2 s and the mean-square abscissa. The shipped design (``design=
"guaranteed-cost"`` in :data:`baselines.ism_synthesis.DESIGNS`) is the lowest default-scenario
validation cost of the grid below (docs/synthesis.md section 3.1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines.errors import SynthesisError
from baselines.ism import ISMPolicy
from baselines.ism_synthesis import synthesize
from baselines.lmi.cost import GuaranteedCost
from benchmarks.compare import rollout_vector
from benchmarks.metrics import episode_metrics
from benchmarks.scenarios import SCENARIOS
from mjs_env.protocol import VALIDATION_SEED0

__all__ = ["GRID", "evaluate", "search"]

# (label, synthesize keywords, ISMPolicy keywords)
GRID: list[tuple[str, dict[str, Any], dict[str, Any]]] = [
    ("feasibility, decay 0.25 (ism-feasibility)", {"design": "feasibility-0.25"},
     {"unseen_jump_factor": None}),
    ("feasibility, decay 0.1", {"design": "feasibility-0.25", "decay": 0.1}, {"unseen_jump_factor": None}),
    ("feasibility, decay 0.05", {"design": "feasibility-0.25", "decay": 0.05}, {"unseen_jump_factor": None}),
    ("feasibility, decay 0.1, normalization 100",
     {"design": "feasibility-0.25", "decay": 0.1, "normalization": 100.0}, {"unseen_jump_factor": None}),
]
for _xi, _u in ((0.01, 1e-6), (0.1, 1e-5), (1.0, 1e-5), (1.0, 1e-4), (3.0, 1e-5), (3.0, 1e-4), (3.0, 1e-3),
                (10.0, 1e-4)):
    GRID.append((f"guaranteed cost, xi_weight {_xi:g}, u_weight {_u:g}",
                 {"cost": GuaranteedCost(xi_weight=_xi, u_weight=_u)}, {}))
GRID.append(("guaranteed cost, xi 3, u 1e-4, decay 0.1",
             {"cost": GuaranteedCost(xi_weight=3.0, u_weight=1e-4), "decay": 0.1}, {}))
for _od in (0.0, 0.5, 1.0, 4.0):
    GRID.append((f"guaranteed cost (shipped weights), observer decay {_od:g}", {"observer_decay": _od}, {}))
GRID.append(("shipped design without the residual test", {}, {"unseen_jump_factor": None}))


def evaluate(synthesis: dict[str, Any], policy_kw: dict[str, Any], episodes: int,
             scenarios: Sequence[str] = ("default", "fast-switching")) -> dict[str, Any]:
    """Synthesize, then mean cost, IAE and h RMS after 2 s per scenario on validation seeds."""
    cfg = SCENARIOS["default"].policy_config()
    try:
        design = synthesize(cfg.plant, dt=cfg.dt, **synthesis)
    except SynthesisError as exc:
        return {"status": f"synthesis failed: {exc.reason}", "solvers": list(exc.solvers_tried)}
    row: dict[str, Any] = {"status": design.status, "ms_abscissa": design.ms_stability.abscissa_or_radius,
                           "ms_sampled_radius": None if design.ms_sampled is None
                           else design.ms_sampled.abscissa_or_radius,
                           "max_abs_K": float(np.abs(design.K).max())}
    seeds = list(range(VALIDATION_SEED0, VALIDATION_SEED0 + episodes))
    for name in scenarios:
        sc = SCENARIOS[name]
        pol = ISMPolicy(sc.policy_config(), design.L, design.K, **policy_kw)
        m = [episode_metrics(t) for t in rollout_vector(pol, sc, seeds)]
        row[name] = {k: float(np.mean([x[k] for x in m]))
                     for k in ("cost", "iae", "h_rms_after_transient", "diverged")}
        row[name]["h_rms_after_transient_max"] = float(np.max([x["h_rms_after_transient"] for x in m]))
    return row


def search(episodes: int = 20) -> list[dict[str, Any]]:
    """Every row of :data:`GRID`, printed as it completes."""
    out = []
    print(f"validation seeds {VALIDATION_SEED0}..{VALIDATION_SEED0 + episodes - 1}; h RMS over t >= 2 s")
    print(f"{'design':62s} {'cost':>8s} {'IAE':>7s} {'h RMS':>6s} {'fs cost':>8s} {'fs h RMS (max)':>15s} "
          f"{'MS abscissa':>11s}")
    for label, syn, pol in GRID:
        row = evaluate(syn, pol, episodes)
        row["design"] = label
        out.append(row)
        if "default" not in row:
            print(f"{label:62s} {row['status']}")
            continue
        d, f = row["default"], row["fast-switching"]
        print(f"{label:62s} {d['cost']:8.4g} {d['iae']:7.4g} {d['h_rms_after_transient']:6.3f} "
              f"{f['cost']:8.4g} {f['h_rms_after_transient']:6.3f} ({f['h_rms_after_transient_max']:5.3f}) "
              f"{row['ms_abscissa']:11.4f}", flush=True)
    done = [r for r in out if "default" in r and math.isfinite(r["default"]["cost"])]
    best = min(r["default"]["cost"] for r in done)
    # The observer decay and the residual test move the cost only in the fourth digit: list the ties.
    ties = [r["design"] for r in done if r["default"]["cost"] <= best * 1.005]
    print(f"lowest default validation cost {best:.4g} (within 0.5 %): " + "; ".join(ties))
    return out


if __name__ == "__main__":
    from mjs_ism.commands.ism_design_search import main

    raise SystemExit(main())
