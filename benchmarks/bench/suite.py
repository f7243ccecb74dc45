"""MJS-Bench: the fixed, versioned task list.

A :class:`Suite` is a name, a version, a tuple of :class:`BenchTask` and the test seeds. The tasks of a
version never change: changing a task (its scenario, its seeds, its plant generator) means a new entry
in :data:`SUITES` under a new version, and the old versions stay runnable (``--suite-version``).

A task is a scenario of :mod:`benchmarks.scenarios` (env keywords, nominal plant, perturbation), or,
for a plant family, a scenario whose plant is drawn per episode seed (:attr:`BenchTask.plant_family`,
e.g. :func:`mjs_env.plant_family.family_plant`): the env runs that seed's plant and the experts are
designed for it. The yardstick of a task is not part of the suite: it is
:func:`benchmarks.yardsticks.yardstick_for` of the task's nominal config, so a stronger yardstick
changes the ratios, not the tasks.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from benchmarks.scenarios import Scenario, get_scenario, nominal_plant
from mjs_env import MJSPlant
from mjs_env.plant_family import family_plant
from mjs_env.protocol import TEST_SEED0

__all__ = ["SUITE_NAME", "SUITES", "BenchTask", "Suite", "get_suite", "latest_version"]

SUITE_NAME = "MJS-Bench"


@dataclass(frozen=True)
class BenchTask:
    """One task of the suite.

    Attributes
    ----------
    name : str
        The task's name (unique in its suite).
    description : str
        One line for the report.
    scenario : Scenario
        The scenario; for a plant family, the env keywords and perturbation its per-seed scenarios
        share (its plant is replaced per seed).
    plant_family : callable or None
        ``seed -> MJSPlant``: each episode seed its own plant (a module-level function, so tasks
        pickle); None for a fixed plant.
    default_skip : tuple of (str, str)
        Policies left out of the default run on this task, with the reason (reported as "skipped");
        naming the policy on the command line runs it.
    """

    name: str
    description: str
    scenario: Scenario
    plant_family: Callable[[int], MJSPlant] | None = None
    default_skip: tuple[tuple[str, str], ...] = ()

    @property
    def per_seed(self) -> bool:
        """Whether each seed has its own plant (so its own designs and scenario)."""
        return self.plant_family is not None

    def scenario_for(self, seed: int) -> Scenario:
        """The scenario that episode ``seed`` of this task runs (named ``task@seed`` for a family)."""
        if self.plant_family is None:
            return self.scenario
        return dataclasses.replace(self.scenario, name=f"{self.name}@{int(seed)}",
                                   plant=self.plant_family(int(seed)))


@dataclass(frozen=True)
class Suite:
    """A versioned task list with its test seeds."""

    name: str
    version: str
    tasks: tuple[BenchTask, ...]
    seeds: tuple[int, ...]

    def __post_init__(self) -> None:
        names = [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"suite {self.version}: expected distinct task names, got {names}")

    def task(self, name: str) -> BenchTask:
        """The task called ``name`` (ValueError listing the names otherwise)."""
        for t in self.tasks:
            if t.name == name:
                return t
        raise ValueError(f"unknown task {name!r} in {self.name} v{self.version}: expected one of "
                         f"{[t.name for t in self.tasks]}")


def _scenario_task(name: str, description: str | None = None) -> BenchTask:
    sc = get_scenario(name)
    return BenchTask(name, description or sc.description, sc)


def _equal_output_plant() -> MJSPlant:
    """The paper plant with both modes' output map equal to the paper's D_1: y does not jump at a
    switch, so a hidden mode must be read from the dynamics."""
    base = nominal_plant()
    return base.replace(D=np.stack([base.D[0], base.D[0]]))


# Mismatch levels (docs/bench.md: jump-lq on 20 validation seeds, unperturbed 0.202, 0.1 -> 0.268,
# 0.2 -> 0.380); the perturbation seed is that of the `perturbed-plant` scenario.
MISMATCH_SEED = 2021
MISMATCH_LEVELS = (0.1, 0.2)


def _v1_tasks() -> tuple[BenchTask, ...]:
    mismatch = tuple(
        BenchTask(f"mismatch-{f:g}", f"env's A_i, B_i scaled entrywise by 1 + {f:g} U(-1, 1) (seed "
                  f"{MISMATCH_SEED}); the experts design on the nominal model",
                  Scenario(f"mismatch-{f:g}", f"plant mismatch {f:g}", perturbation=f,
                           perturbation_seed=MISMATCH_SEED))
        for f in MISMATCH_LEVELS)
    return (
        _scenario_task("default"),
        _scenario_task("fast-switching"),
        _scenario_task("disturbance-dominant"),
        _scenario_task("disturbance-switching"),
        _scenario_task("random-x0"),
        _scenario_task("mode-hidden"),
        BenchTask("mode-hidden-equal-output", "mode hidden and D_1 = D_2 (= the paper's D_1): the output "
                  "does not reveal the mode, the dynamics must",
                  Scenario("mode-hidden-equal-output", "hidden mode, equal output maps",
                           {"observe_mode": False}, plant=_equal_output_plant())),
        *mismatch,
        BenchTask("output-feedback", "observation='output': the measured output and the error, not the "
                  "state (the yardstick needs a state estimator)",
                  Scenario("output-feedback", "partial observation", {"observation": "output"})),
        BenchTask("plant-family", "each episode seed its own random stabilizable plant of the paper's size "
                  "(mjs_env.plant_family); the experts are designed per plant",
                  Scenario("plant-family", "random plant per seed"), plant_family=family_plant,
                  default_skip=(("ism", "its guaranteed-cost LMI design takes minutes per plant (135 s "
                                 "measured on one); name it to run it"),)),
    )


SUITES: dict[str, Suite] = {
    "1": Suite(SUITE_NAME, "1", _v1_tasks(), tuple(range(TEST_SEED0, TEST_SEED0 + 20))),
}


def latest_version() -> str:
    """The newest suite version (the default of ``mjs-ism bench``)."""
    return max(SUITES, key=int)


def get_suite(version: str | None = None) -> Suite:
    """The suite of ``version`` (default: the latest); ValueError listing the versions otherwise."""
    v = latest_version() if version is None else str(version)
    if v not in SUITES:
        raise ValueError(f"suite version {version!r}: expected one of {sorted(SUITES, key=int)}")
    return SUITES[v]
