"""Named evaluation scenarios: the paper's task and stress tests, and measurements on scenarios.

The value type is :class:`mjs_env.scenario.Scenario` (env keywords, own plant, perturbation; its
scenario files are read by :func:`mjs_env.scenario.load_scenario_file`). This module names the
built-in ones (:data:`SCENARIOS`). The policies are always built from the *nominal* config of a
scenario (the env made without the plant perturbation), so a model-based policy keeps the model it was
designed for while the env runs the true, perturbed plant: that is what makes ``perturbed-plant`` a
robustness test. The same holds for the switching rates: ``fast-switching`` multiplies the env's
generator by 5 through ``rate_scale_range``, and the policies' config still carries the nominal ``Pi``.

The disturbance-dominant scenarios make the disturbances, not the mode switches, decide the cost
(DESIGN-NOTES 7): :func:`disturbance_share` measures that, paired, against the same scenario with the
disturbances off (:func:`without_disturbances`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjs_env.plant import MJSPlant, plant_key
from mjs_env.rollout import run_episodes
from mjs_env.scenario import (
    ENV_FILE_KEYS,
    FILE_KEYS,
    PLANT_FILE_KEYS,
    Scenario,
    ScenarioFileError,
    ScenarioFileTypeError,
    nominal_plant,
    perturbed_plant,
)
from mjs_env.scenario import load_scenario_file as _load_file

__all__ = [
    "ENV_FILE_KEYS",
    "FILE_KEYS",
    "PLANT_FILE_KEYS",
    "SCENARIOS",
    "Scenario",
    "ScenarioFileError",
    "ScenarioFileTypeError",
    "disturbance_share",
    "episode_cost",
    "get_scenario",
    "load_scenario_file",
    "nominal_plant",
    "perturbed_plant",
    "plant_key",
    "print_disturbance_shares",
    "resolve_scenarios",
    "without_disturbances",
]


# Disturbance-dominant settings (DESIGN-NOTES 7): the exosystem starts 10x farther out (h = V_i sigma
# up to ~30 in mode 1 instead of ~3) and the bounded d is 5x larger, while switching is (almost) absent.
# A rate factor of 1e-6 leaves the 10 s episode without a jump with probability exp(-2e-5 * 10)
# (1 - 2e-5); the env refuses a factor of 0, and the policies keep the nominal Pi either way.
DISTURBANCE_SIGMA0_SCALE = 10.0
DISTURBANCE_AMPLITUDE = 5.0
NO_SWITCHING_RATE_SCALE = 1e-6
SLOW_SWITCHING_RATE_SCALE = 0.1


@functools.lru_cache(maxsize=1)
def _large_exosystem_plant() -> MJSPlant:
    base = nominal_plant()
    return base.replace(sigma0=DISTURBANCE_SIGMA0_SCALE * base.sigma0)


def _disturbance_scenario(name: str, switching: str, rate_scale: float, note: str = "") -> Scenario:
    """The large exosystem, ``|d| <= DISTURBANCE_AMPLITUDE`` and the env's rates times ``rate_scale``."""
    return Scenario(name,
                    f"{switching} (rates x {rate_scale:g}), sigma(0) x {DISTURBANCE_SIGMA0_SCALE:g}, "
                    f"|d| <= {DISTURBANCE_AMPLITUDE:g}{note}",
                    {"disturbance_amplitude": DISTURBANCE_AMPLITUDE,
                     "rate_scale_range": (rate_scale, rate_scale)},
                    plant=_large_exosystem_plant())


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("default", "the paper's task: y_h = 30, piecewise-constant |d| <= 1, Pi as printed"),
    Scenario("fast-switching", "switching rates Pi x 5 in the env (policies keep the nominal Pi)",
             {"rate_scale_range": (5.0, 5.0)}),
    Scenario("large-disturbance", "bounded disturbance amplitude 3 instead of 1",
             {"disturbance_amplitude": 3.0}),
    Scenario("y_h-10", "reference y_h = 10", {"y_h": 10.0}),
    Scenario("y_h-50", "reference y_h = 50", {"y_h": 50.0}),
    Scenario("y_h-range", "reference drawn per episode from U(10, 50) (config keeps y_h = 30)",
             {"y_h_range": (10.0, 50.0)}),
    Scenario("random-x0", "x(0) = paper x(0) + U(-10, 10) per entry, initial mode from the stationary law",
             {"x0_range": 10.0, "random_mode0": True}),
    Scenario("perturbed-plant", "env's A_i, B_i scaled entrywise by 1 + 0.05 U(-1, 1) (seed 2021); "
             "policies keep the nominal model", perturbation=0.05, perturbation_seed=2021),
    Scenario("mode-hidden", "mode not observed (observe_mode=False)", {"observe_mode": False}),
    _disturbance_scenario("disturbance-dominant", "no switching", NO_SWITCHING_RATE_SCALE,
                          ": the disturbances decide the cost"),
    _disturbance_scenario("disturbance-switching", "slow switching", SLOW_SWITCHING_RATE_SCALE),
)}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name`` (ValueError listing the known names otherwise)."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}: expected one of {sorted(SCENARIOS)} or 'all'") from None


def resolve_scenarios(names: list[str] | None) -> list[Scenario]:
    """Scenarios named on the command line (``all`` expands; duplicates dropped; default: default)."""
    if not names:
        return [SCENARIOS["default"]]
    out: list[Scenario] = []
    for name in names:
        chosen = list(SCENARIOS.values()) if name == "all" else [get_scenario(name)]
        out.extend(s for s in chosen if s not in out)
    return out


# ------------------------------------------------------------------------------ scenario files
def load_scenario_file(path: str | Path) -> Scenario:
    """:func:`mjs_env.scenario.load_scenario_file` of ``path``, refusing a built-in scenario's name
    (and ``all``) as the file's ``name``."""
    return _load_file(path, reserved=(*SCENARIOS, "all"))


# --------------------------------------------------------------------- disturbance measurements
def without_disturbances(scenario: Scenario) -> Scenario:
    """The same scenario with both disturbances off: ``disturbance="none"`` and ``sigma(0) = 0``
    (``sigma0_range`` 0 too), so ``h = 0`` and ``d = 0``. Same modes, x(0) and reference per seed (the
    env draws them from streams that do not depend on the disturbance)."""
    base = scenario.nominal()
    kwargs = {**scenario.env_kwargs, "disturbance": "none", "sigma0_range": 0.0}
    return dataclasses.replace(scenario, name=f"{scenario.name}/no-disturbance",
                               description=f"{scenario.description}; disturbances off",
                               env_kwargs=kwargs, plant=base.replace(sigma0=np.zeros(base.n_exo)))


def episode_cost(policy: Any, scenario: Scenario, seed: int, max_steps: int | None = None) -> float:
    """Cost (``-return``) of one seeded episode of ``policy`` (an SB3-style predictor) in ``scenario``."""
    done = run_episodes(policy, [int(seed)], make_env=lambda: scenario.make_env(max_steps))
    return float(done.costs[0])


def disturbance_share(scenario: Scenario, seeds: Sequence[int], policy: str = "jump-lq",
                      max_steps: int | None = None) -> dict[str, Any]:
    """Paired disturbance-induced cost of a baseline: ``cost - cost with the disturbances off``.

    The policy is ``baselines.registry.make_baseline(policy, scenario.policy_config())``, one object
    for both runs of every seed (it is reset by ``episode_start``), so only the disturbances differ.

    Returns
    -------
    dict
        ``cost``, ``cost_quiet`` (per seed), ``fraction`` = ``(cost - cost_quiet) / cost`` per seed,
        and ``mean_fraction`` = ``(mean cost - mean cost_quiet) / mean cost``.
    """
    from baselines.registry import make_baseline

    built = make_baseline(policy, scenario.policy_config())
    quiet = without_disturbances(scenario)
    cost = np.array([episode_cost(built, scenario, s, max_steps) for s in seeds])
    cost_quiet = np.array([episode_cost(built, quiet, s, max_steps) for s in seeds])
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = (cost - cost_quiet) / cost
    mean = float(np.mean(cost)) if len(cost) else math.nan
    return {"policy": policy, "scenario": scenario.name, "seeds": [int(s) for s in seeds],
            "cost": cost.tolist(), "cost_quiet": cost_quiet.tolist(), "fraction": fraction.tolist(),
            "mean_fraction": (mean - float(np.mean(cost_quiet))) / mean if len(cost) else math.nan}


def print_disturbance_shares(scenario: str, policies: Sequence[str] = ("jump-lq", "ism-lq"), seeds: int = 20,
                             max_steps: int | None = None) -> dict[str, dict[str, Any]]:
    """:func:`disturbance_share` of each of ``policies`` in ``scenario`` (a name or a ``.yaml``
    scenario file) on the first ``seeds`` validation seeds, printed, with the paired difference of
    the first two policies' costs; the shares by policy."""
    from mjs_env.protocol import VALIDATION_SEED0

    sc = (load_scenario_file(scenario) if scenario.endswith((".yaml", ".yml"))
          else get_scenario(scenario))
    seed_list = list(range(VALIDATION_SEED0, VALIDATION_SEED0 + seeds))
    results = {}
    for name in policies:
        r = disturbance_share(sc, seed_list, name, max_steps)
        results[name] = r
        f = np.asarray(r["fraction"])
        print(f"{sc.name} {name}: cost {np.mean(r['cost']):.6g}, with disturbances off "
              f"{np.mean(r['cost_quiet']):.6g}, disturbance share {r['mean_fraction']:.4f} "
              f"(per seed min {np.min(f):.4f}, max {np.max(f):.4f}; {len(seed_list)} validation seeds)")
    names = list(results)
    if len(names) >= 2:
        a, b = np.asarray(results[names[1]]["cost"]), np.asarray(results[names[0]]["cost"])
        from benchmarks.metrics import paired_difference

        d = paired_difference(a, b)
        print(f"paired {names[1]} - {names[0]}: mean {d['mean']:.4g}, 95% CI [{d['ci95'][0]:.4g}, "
              f"{d['ci95'][1]:.4g}]; ratio of means {np.mean(a) / np.mean(b):.4f}")
    return results


if __name__ == "__main__":  # pragma: no cover
    from mjs_ism.commands.scenarios import main

    raise SystemExit(main())
