"""Why ``jump-lqg`` uses the episode law: stationary laws over short and long episodes (validation seeds).

On ``fast-switching`` (rates x5), the stationary ``jump-lq`` designed for the nominal rates and for the
task's true rates, over the env's 10 s episodes and over longer ones, then ``jump-lqg``'s episode law
and its stationary law (``jump-lqg-stationary``) over 10 s; mean cost over the validation seeds and,
for the long episodes, the cost per 5 s window (the integral's slow drift)::

    python -m benchmarks.lqg_horizon_study --seeds 4
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from baselines.registry import make_baseline
from benchmarks.scenarios import episode_cost, get_scenario
from mjs_env.protocol import VALIDATION_SEED0
from mjs_env.rollout import run_episodes

__all__ = ["study", "window_costs"]


def window_costs(policy: Any, scenario: Any, seed: int, steps: int, window: int = 500) -> list[float]:
    """Cost of each ``window``-step window of one seeded episode of ``steps`` steps."""
    done = run_episodes(policy, [int(seed)], make_env=lambda: scenario.make_env(steps))
    costs = -done.rewards[0]
    return [float(costs[k:k + window].sum()) for k in range(0, len(costs), window)]


def study(seeds: int = 4, long_steps: int = 6000, scenario: str = "fast-switching") -> dict[str, Any]:
    """Print and return the study of the module docstring."""
    sc = get_scenario(scenario)
    cfg = sc.policy_config()
    seed_list = [VALIDATION_SEED0 + k for k in range(int(seeds))]
    task = cfg.plant.replace(Pi=cfg.plant.Pi * float(np.mean(cfg.rate_scale_range or (1.0, 1.0))))
    task_cfg = dataclasses.replace(cfg, plant=task, rate_scale_range=None)
    lq = {"nominal rates": make_baseline("jump-lq", cfg), "task's rates": make_baseline("jump-lq", task_cfg)}
    out: dict[str, Any] = {"scenario": scenario, "seeds": seed_list, "jump_lq": {}, "jump_lqg": {}}
    print(f"{scenario}, validation seeds {seed_list[0]}..{seed_list[-1]}: mean cost")
    for name, pol in lq.items():
        short = float(np.mean([episode_cost(pol, sc, s) for s in seed_list]))
        windows = np.mean([window_costs(pol, sc, s, long_steps) for s in seed_list], axis=0)
        out["jump_lq"][name] = {"10 s": short, f"{long_steps / 100:g} s": float(windows.sum()),
                                "per 5 s": windows.tolist()}
        print(f"  jump-lq for the {name:13s}  10 s: {short:.4g}   {long_steps / 100:g} s: "
              f"{windows.sum():.4g}   per 5 s: {' '.join(f'{w:.3g}' for w in windows)}", flush=True)
    for name in ("jump-lqg", "jump-lqg-stationary"):
        pol = make_baseline(name, cfg)
        c = float(np.mean([episode_cost(pol, sc, s) for s in seed_list]))
        out["jump_lqg"][name] = c
        print(f"  {name:30s}  10 s: {c:.4g}", flush=True)
    return out


if __name__ == "__main__":
    from mjs_ism.commands.lqg_horizon_study import main

    raise SystemExit(main())
