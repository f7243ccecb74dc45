"""Synthesis time: the Section 6 problem, then a grid of modes x state size on random jump systems.

Times are wall-clock seconds of :func:`baselines.lmi.controller.synthesize_controller` (coupled LMI (30),
Clarabel) and :func:`baselines.lmi.observer_gains.synthesize_observer` (LMI (8)), problem construction and the
numpy re-check included, on random jump systems that are mean-square stabilizable by construction
(:func:`random_stabilizable_plant`). The Section 6 figure is the full
:func:`baselines.ism_synthesis.synthesize` (observer + controller), median of several repeats, after
one warm-up (imports).

Run ``python -m benchmarks.speed.synthesis_scaling`` (a few minutes) or with ``--quick`` (seconds).
"""

from __future__ import annotations

import os

# One BLAS thread: the timings are then reproducible and not at the mercy of other processes (oversubscribed
# OpenBLAS threads made a 324x324 eigenvalue problem 25x slower on a shared 2-core machine).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from baselines.errors import SynthesisError  # noqa: E402
from baselines.ism_synthesis import synthesize  # noqa: E402
from baselines.lmi.controller import synthesize_controller  # noqa: E402
from baselines.lmi.observer_gains import synthesize_observer  # noqa: E402
from mjs_env import MJSPlant, paper_plant  # noqa: E402

__all__ = ["random_stabilizable_plant", "report", "time_grid", "time_paper"]

FULL_MODES = (2, 4, 8, 16)
FULL_STATES = (4, 8, 16, 32)
QUICK_MODES = (2, 4)
QUICK_STATES = (4, 8)


def random_stabilizable_plant(N: int, n: int, seed: int) -> MJSPlant:
    """Random ``N``-mode jump system of state size ``n``, mean-square stabilizable by construction.

    ``p = n`` inputs with ``B_i`` near ``I`` and one output matrix ``D`` shared by the modes, so that
    ``u`` can impose ``x' = -alpha x - b D^T xi`` in every mode, which has the common Lyapunov matrix
    ``[[I, eps D^T], [eps D, b]]`` for small ``eps`` whatever the rates (docs/synthesis.md). Dense
    generator (every mode reaches every other): the worst case for the coupled LMI.
    """
    rng = np.random.default_rng(seed)
    q = 2
    A = rng.normal(size=(N, n, n))
    B = np.eye(n) + 0.3 * rng.normal(size=(N, n, n))
    D = np.broadcast_to(rng.normal(size=(1, n)) + 0.5, (N, 1, n))
    C = rng.normal(size=(N, n, 1))
    R = rng.uniform(0.1, 3.0, size=(N, N))
    np.fill_diagonal(R, 0.0)
    Pi = R - np.diag(R.sum(axis=1))
    W = np.broadcast_to(np.array([[0.0, 5.0], [-5.0, -0.1]]), (N, q, q))
    V = np.broadcast_to(np.array([[1.0, 0.0]]), (N, 1, q))
    return MJSPlant(A=A, B=B, C=C, C_d=0.3 * rng.normal(size=(N, n, 1)), D=D, D_d=D.copy(),
                    E_d=np.full((N, 1, 1), 0.1), W=W, V=V, Pi=Pi, x0=np.ones(n), sigma0=np.ones(q),
                    y_h=np.ones(1))


def time_paper(repeats: int = 5) -> dict[str, Any]:
    """Median wall time of the default Section 6 synthesis (observer + coupled controller, the
    ``guaranteed-cost`` design of the ``ism`` baseline)."""
    synthesize(paper_plant())  # warm-up: imports, cvxpy's caches
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        design = synthesize(paper_plant())
        times.append(time.perf_counter() - t0)
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "repeats": repeats, "status": design.status, "design": design.design, "K": design.K.tolist()}


def time_grid(modes: tuple[int, ...], states: tuple[int, ...], budget_s: float = 60.0,
              seed: int = 0) -> list[dict[str, Any]]:
    """One timed synthesis per (N, n) cell; a cell is skipped once a smaller one exceeded ``budget_s``."""
    rows: list[dict[str, Any]] = []
    too_slow: list[tuple[int, int]] = []
    for N in modes:
        for n in states:
            if any(N >= a and n >= b for a, b in too_slow):
                rows.append({"modes": N, "states": n, "skipped": True})
                continue
            plant = random_stabilizable_plant(N, n, seed + 1000 * N + n)
            row: dict[str, Any] = {"modes": N, "states": n, "skipped": False}
            t0 = time.perf_counter()
            try:
                c = synthesize_controller(plant, decay=0.1, fallback=False)
                row["controller_s"] = time.perf_counter() - t0
                row["controller_ok"] = c.recheck_ok and c.params["ms_abscissa"] < 0
            except SynthesisError as exc:
                row["controller_s"] = time.perf_counter() - t0
                row["controller_ok"] = False
                row["error"] = str(exc)[:200]
            t0 = time.perf_counter()
            try:
                synthesize_observer(plant)
                row["observer_ok"] = True
            except SynthesisError:
                row["observer_ok"] = False
            row["observer_s"] = time.perf_counter() - t0
            row["lmi_size"] = N * (2 * (n + 1) + 3 + (N - 1) * (n + 1))
            rows.append(row)
            print(f"  N={N:2d} n={n:2d}: controller {row['controller_s']:8.3f} s "
                  f"({'ok' if row['controller_ok'] else 'FAILED'}), observer {row['observer_s']:.3f} s",
                  flush=True)
            if row["controller_s"] > budget_s:
                too_slow.append((N, n))
    return rows


def report(quick: bool = False, budget: float = 60.0) -> dict[str, Any]:
    """The Section 6 timing and the grid (``quick``: the small one; cells skipped past ``budget`` s),
    printed as a table; the result ``python -m benchmarks.speed.synthesis_scaling --json`` writes."""
    paper = time_paper()
    print(f"Section 6 synthesis (observer + coupled controller, construction included): "
          f"median {paper['median_s']:.3f} s over {paper['repeats']} (min {paper['min_s']:.3f}, "
          f"max {paper['max_s']:.3f}); floor 1 s: {'met' if paper['median_s'] < 1.0 else 'MISSED'}")
    modes, states = (QUICK_MODES, QUICK_STATES) if quick else (FULL_MODES, FULL_STATES)
    print("grid (coupled LMI (30) with decay 0.1, and LMI (8); Clarabel):")
    rows = time_grid(modes, states, budget)
    print("\n| modes \\ states | " + " | ".join(str(n) for n in states) + " |")
    print("|---|" + "---|" * len(states))
    for N in modes:
        cells = []
        for n in states:
            r = next(r for r in rows if r["modes"] == N and r["states"] == n)
            cells.append("skipped" if r["skipped"] else f"{r['controller_s']:.2f}")
        print(f"| {N} | " + " | ".join(cells) + " |")
    return {"paper": paper, "grid": rows, "python": sys.version.split()[0], "machine": platform.machine()}


if __name__ == "__main__":
    from mjs_ism.commands.synthesis_scaling import main

    raise SystemExit(main())
