"""Named evaluation scenarios: the paper's task and stress tests.

A scenario is a set of ``gym.make("MJS-ISM-v0", ...)`` keywords plus, for the robustness test, a
perturbed plant. The policies are always built from the *nominal* :class:`~mjs_env.EnvConfig` of the
scenario (the env made without the plant perturbation), so a model-based policy keeps the model it
was designed for while the env runs the true, perturbed plant: that is what makes it a robustness test.
The same holds for the switching rates: ``fast-switching`` multiplies the env's generator by 5 through
``rate_scale_range``, and the policies' config still carries the nominal ``Pi``.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import mjs_env
from mjs_env import ENV_ID, EnvConfig, MJSPlant, paper_plant

__all__ = ["SCENARIOS", "Scenario", "get_scenario", "nominal_plant", "perturbed_plant", "resolve_scenarios"]


@functools.lru_cache(maxsize=1)
def nominal_plant() -> MJSPlant:
    """The paper plant, one object per process: designs cached per plant object are then shared by
    every scenario that keeps the nominal model."""
    return paper_plant()


def perturbed_plant(plant: MJSPlant, fraction: float, seed: int) -> MJSPlant:
    """``A_i`` and ``B_i`` with every entry scaled by ``1 + fraction * U(-1, 1)``, drawn from ``seed``.

    Multiplicative, so the structural zeros of the model stay zero. Deterministic per ``seed``.
    """
    if not (np.isfinite(fraction) and 0 <= fraction < 1):
        raise ValueError(f"fraction: expected a float in [0, 1), got {fraction!r}")
    rng = np.random.default_rng(seed)
    A = plant.A * (1.0 + fraction * rng.uniform(-1.0, 1.0, plant.A.shape))
    B = plant.B * (1.0 + fraction * rng.uniform(-1.0, 1.0, plant.B.shape))
    return plant.replace(A=A, B=B)


@dataclass(frozen=True)
class Scenario:
    """One evaluation setting.

    Attributes
    ----------
    name : str
        Identifier used by ``--scenario``.
    description : str
        One line for tables and docs.
    env_kwargs : dict
        Keywords for ``gym.make("MJS-ISM-v0", ...)``.
    perturbation : float
        Relative size of the seeded perturbation of ``A``, ``B`` in the env's plant (0: none).
    perturbation_seed : int
        Seed of that perturbation (fixed per scenario, so every run perturbs the same way).
    """

    name: str
    description: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    perturbation: float = 0.0
    perturbation_seed: int = 0

    def env_plant(self) -> MJSPlant | None:
        """The plant the env runs (None: the env's default, the paper plant)."""
        if self.perturbation == 0.0:
            return None
        return perturbed_plant(nominal_plant(), self.perturbation, self.perturbation_seed)

    def make_env(self, max_steps: int | None = None) -> gym.Env[Any, Any]:
        """The env of this scenario (perturbed plant included), with ``max_steps`` as time limit."""
        kwargs = dict(self.env_kwargs)
        plant = self.env_plant()
        if plant is not None:
            kwargs["plant"] = plant
        if max_steps is not None:
            kwargs["max_episode_steps"] = int(max_steps)
        mjs_env.register_envs()
        return gym.make(ENV_ID, disable_env_checker=True, **kwargs)

    def policy_config(self) -> EnvConfig:
        """The nominal config a policy is built from: the scenario's env without the perturbation."""
        mjs_env.register_envs()
        env = gym.make(ENV_ID, disable_env_checker=True, **{"plant": nominal_plant(), **self.env_kwargs})
        config: EnvConfig = env.unwrapped.config  # type: ignore[attr-defined]
        env.close()
        return dataclasses.replace(config)

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "env_kwargs": dict(self.env_kwargs),
                "perturbation": self.perturbation, "perturbation_seed": self.perturbation_seed}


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
