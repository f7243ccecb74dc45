"""Choose the free parameters of ``jump-lqg`` on the validation seeds (never the test seeds).

One parameter at a time around :data:`baselines.lqg.LQG_DEFAULTS` (and the policy's ``at_jump`` and
``sigma_prior``), each candidate scored on every scenario by its mean cost over the validation seeds,
relative to ``jump-lq`` on the same seeds; the score of a candidate is the geometric mean of those
ratios over the scenarios. Prints one row per candidate::

    python -m benchmarks.lqg_tuning --seeds 10
    python -m benchmarks.lqg_tuning --seeds 10 --base q_x=0.1 --param q_sigma --param r_meas
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines.registry import make_baseline
from benchmarks.scenarios import episode_cost, get_scenario
from mjs_env.protocol import VALIDATION_SEEDS

__all__ = ["CANDIDATES", "SCENARIOS", "parse_base", "score", "table"]

SCENARIOS = ("default", "fast-switching", "perturbed-plant", "disturbance-dominant", "disturbance-switching")
CANDIDATES: dict[str, tuple[Any, ...]] = {
    "horizon": (1000, "infinite"),
    "r_scale": (1.0, 3.0, 10.0),
    "rates": ("auto", "task", "nominal"),
    "xi_weight": (1e-6, 1e-4, 1e-2),
    "q_x": ("auto", 1e-3, 1e-2, 0.3, 1.0),
    "q_sigma": (1e-4, 1e-3, 1e-2, 1e-1),
    "q_d": ("auto", 0.1, 1.0),
    "r_meas": (1e-6, 1e-5, 1e-4, 1e-3),
    "at_jump": ("predict", "update"),
    "sigma_prior": ("nominal", "zero"),
}
_POLICY_KEYS = ("at_jump", "sigma_prior")


def score(options: dict[str, Any], scenarios: Sequence[str], seeds: Sequence[int],
          baseline: dict[str, float]) -> dict[str, float]:
    """Cost ratio to ``baseline`` (mean cost per scenario) of ``jump-lqg`` with ``options``."""
    design = {k: v for k, v in options.items() if k not in _POLICY_KEYS}
    policy = {k: v for k, v in options.items() if k in _POLICY_KEYS}
    out: dict[str, float] = {}
    for name in scenarios:
        sc = get_scenario(name)
        pol = make_baseline("jump-lqg", sc.policy_config(), design=design, **policy)
        out[name] = float(np.mean([episode_cost(pol, sc, s) for s in seeds])) / baseline[name]
    out["geomean"] = math.exp(float(np.mean([math.log(out[n]) for n in scenarios])))
    return out


def parse_base(items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` options the candidates vary around, ``KEY`` one of :data:`CANDIDATES` (floats,
    except the names and ``auto``)."""
    base: dict[str, Any] = {}
    for item in items:
        key, _, value = item.partition("=")
        if key not in CANDIDATES or not value:
            raise ValueError(f"--base: expected KEY=VALUE with KEY one of {sorted(CANDIDATES)}, got {item!r}")
        if key in ("rates", *_POLICY_KEYS) or value in ("auto", "infinite"):
            base[key] = value
        else:
            base[key] = int(value) if key == "horizon" else float(value)
    return base


def table(seeds: int = 10, scenarios: Sequence[str] | None = None, base: dict[str, Any] | None = None,
          params: Sequence[str] | None = None) -> None:
    """Print one row per candidate of :data:`CANDIDATES` (only ``params``' when given): its cost ratio
    to ``jump-lq`` per scenario (default :data:`SCENARIOS`) on the first ``seeds`` validation seeds,
    and their geometric mean; ``base``: the options the candidates vary around."""
    scenarios = list(scenarios or SCENARIOS)
    base = dict(base or {})
    seed_list = [VALIDATION_SEEDS.start + k for k in range(seeds)]
    baseline = {}
    for name in scenarios:
        sc = get_scenario(name)
        pol = make_baseline("jump-lq", sc.policy_config())
        baseline[name] = float(np.mean([episode_cost(pol, sc, s) for s in seed_list]))
    print("parameter      value     " + "  ".join(f"{n[:12]:>12}" for n in scenarios) + "       geomean")
    for key, values in CANDIDATES.items():
        if params and key not in params:
            continue
        for value in values:
            r = score({**base, key: value}, scenarios, seed_list, baseline)
            print(f"{key:<14} {value!s:<9} " + "  ".join(f"{r[n]:12.4g}" for n in scenarios)
                  + f"  {r['geomean']:12.4g}", flush=True)


if __name__ == "__main__":
    from mjs_ism.commands.lqg_tuning import main

    raise SystemExit(main())
