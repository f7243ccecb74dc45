"""Agents that learn what the observer knows: DAgger from ``jump-lqg`` on the disturbance scenarios.

On ``disturbance-dominant`` and ``disturbance-switching`` the observation holds the state but not the
disturbance states ``w = [sigma; d]``; ``jump-lqg`` estimates them with a Kalman filter driven by the
observations and the input it applied, and acts linearly on the estimate. A frame-stacked student
(the last ``k`` observations) can read the disturbance from consecutive observations, so it is taught
by DAgger (:func:`agents.dagger.run_dagger` with ``hide_mode=False``): ``jump-lqg`` runs alongside the
student on the student's own trajectory, its filter told the student's applied input, and labels every
step; it reads the observation and that input only, never ``info``.

The student is linear (``pi=[]``, :data:`LINEAR_STUDENT`) and fitted by least squares
(``fit="lstsq"``), because the teacher is a linear law on a linear filter. The stack size ``k`` and
the DAgger iteration are chosen on the *validation* seeds ``2_000_000..`` (:func:`run_study`); the
test seeds are used once, for the chosen student (``mjs-ism compare``, and the card written by
:func:`ship_student`). See docs/disturbance-agents.md.

``python -m benchmarks.disturbance_agents`` runs :func:`build` with :data:`DEFAULT_RECIPES` (both
scenarios) and ships the chosen ``disturbance-dominant`` student as :data:`SHIPPED_NAME`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.load import PRETRAINED_DIR
from mjs_env._checks import as_int

__all__ = ["DEFAULT_RECIPES", "LINEAR_STUDENT", "SCENARIOS", "SHIPPED_NAME", "DisturbanceRecipe", "build",
           "dagger_config", "run_study", "scenario_env_kwargs", "ship_student"]

SCENARIOS = ("disturbance-dominant", "disturbance-switching")
SHIPPED_NAME = "dagger-lqg-dd"
# PPO-format network with a linear actor (no hidden layer); the critic is only used by a later PPO.
LINEAR_STUDENT: dict[str, Any] = {
    "policy_kwargs": "dict(net_arch=dict(pi=[], vf=[64, 64]), log_std_init=-1.0)"}


def scenario_env_kwargs(name: str) -> dict[str, Any]:
    """``gym.make`` keywords of scenario ``name``: its env keywords and its plant (an object)."""
    from benchmarks.scenarios import get_scenario

    scenario = get_scenario(name)
    if scenario.perturbation:
        raise ValueError(f"scenario {name!r} perturbs the env's plant; the teacher would be designed for "
                         "the perturbed one here")
    kwargs = dict(scenario.env_kwargs)
    if scenario.plant is not None:
        kwargs["plant"] = scenario.plant
    return kwargs


@dataclass
class DisturbanceRecipe:
    """One study: DAgger from ``teacher`` on ``scenario`` for each stack size in ``frame_stacks``."""

    scenario: str = "disturbance-dominant"
    """a scenario of :data:`benchmarks.scenarios.SCENARIOS` (mode observed, unperturbed plant)"""
    frame_stacks: tuple[int, ...] = (2, 4, 8)
    """stack sizes tried; the one with the lowest validation cost is chosen"""
    teacher: str = "jump-lqg-stationary"
    """the stationary law (the shipped agent's teacher, then named ``jump-lqg``): a time-invariant
    linear teacher, which a linear frame-stacked student can match; the episode law's gains change
    with the step, which the frames do not show"""
    episodes: int = 8
    """episodes per DAgger iteration"""
    iterations: int = 3
    """DAgger iterations after the initial clone"""
    fit: str = "lstsq"
    """``agents.dagger.DaggerConfig.fit``"""
    epochs: int = 30
    """epochs per fit with ``fit="adam"``"""
    params: dict[str, Any] = field(default_factory=lambda: dict(LINEAR_STUDENT))
    """PPO hyperparameters replaced (the student's network)"""
    ridge: float = 1e-9
    """``agents.dagger.DaggerConfig.ridge``"""
    mode_gated: bool = False
    """per-mode linear student (``agents.dagger.DaggerConfig.mode_gated``; for switching scenarios)"""
    seed: int = 0
    validation_episodes: int = 20
    runs: str | Path = "runs/disturbance"
    """folder of the runs: ``RUNS/SCENARIO/k{K}``"""

    def __post_init__(self) -> None:
        from agents.frame_stack import check_frame_stack

        if not self.frame_stacks:
            raise ValueError("frame_stacks: expected at least one stack size")
        self.frame_stacks = tuple(check_frame_stack(k) for k in self.frame_stacks)
        for name in ("episodes", "iterations", "epochs", "seed", "validation_episodes"):
            setattr(self, name, as_int(name, getattr(self, name), 0 if name in ("iterations", "seed") else 1))

    def run_dir(self, k: int) -> Path:
        return Path(self.runs) / self.scenario / f"k{k}"

    def command(self, k: int) -> str:
        """The Python call equivalent to the run of stack size ``k`` (for the run record)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "frame_stacks"}
        args = ", ".join(f"{n}={v!r}" for n, v in fields.items())
        return (f'python -c "from benchmarks.disturbance_agents import *; '
                f'run_study(DisturbanceRecipe({args}, frame_stacks=({k},)))"')


# The studies of docs/disturbance-agents.md: a linear student on disturbance-dominant; a per-mode linear
# one, and more DAgger iterations, where the mode switches (a single linear map diverges there).
DEFAULT_RECIPES = (DisturbanceRecipe(scenario="disturbance-dominant"),
                   DisturbanceRecipe(scenario="disturbance-switching", frame_stacks=(2, 4), iterations=8,
                                     mode_gated=True))


def dagger_config(recipe: DisturbanceRecipe, k: int, force: bool = False) -> Any:
    """The :class:`agents.dagger.DaggerConfig` of ``recipe``'s run with stack size ``k``."""
    from agents.dagger import DaggerConfig

    r = recipe
    return DaggerConfig(out=r.run_dir(k), expert=r.teacher, frame_stack=k, episodes=r.episodes,
                        iterations=r.iterations, epochs=r.epochs, fit=r.fit, ridge=r.ridge,
                        mode_gated=r.mode_gated, seed=r.seed,
                        env_kwargs=scenario_env_kwargs(r.scenario), hide_mode=False, task=r.scenario,
                        params=dict(r.params), validation_episodes=r.validation_episodes,
                        test_episodes=0, force=force, command=r.command(k))


def run_study(recipe: DisturbanceRecipe | None = None, force: bool = False) -> dict[str, Any]:
    """Run DAgger for every stack size of ``recipe``; choose the one with the lowest validation cost.

    Returns
    -------
    dict
        ``scenario``, ``runs`` (per k: ``run_dir``, ``best_iteration``, ``validation_cost_mean``,
        ``iterations``, ``wall_s``), ``chosen_k`` and ``chosen_run``.
    """
    from agents.dagger import run_dagger

    r = recipe if recipe is not None else DisturbanceRecipe()
    runs: dict[int, dict[str, Any]] = {}
    for k in r.frame_stacks:
        res = run_dagger(dagger_config(r, k, force))
        runs[k] = {"run_dir": str(r.run_dir(k)), "best_iteration": res["best_iteration"],
                   "validation_cost_mean": res["validation_cost_mean"], "iterations": res["iterations"],
                   "wall_s": res["wall_s"]}
    chosen = min(runs, key=lambda k: (runs[k]["validation_cost_mean"], k))
    return {"scenario": r.scenario, "runs": runs, "chosen_k": chosen, "chosen_run": runs[chosen]["run_dir"]}


def ship_student(run_dir: str | Path, name: str, scenario: str, episodes: int = 20, force: bool = False,
                 dest: Path = PRETRAINED_DIR, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Ship a DAgger run of :func:`run_study` as ``dest/NAME.zip`` with its card.

    The card (:func:`agents.ship.ship`) scores the shipped copy on the test seeds of ``scenario``
    against ``jump-lqg`` (``eval``), and under ``scenarios`` against ``ism-lq`` on each of
    :data:`SCENARIOS` (:func:`benchmarks.ship.scenario_scores`), with the ``mjs-ism compare`` command
    that scores it the same way.
    """
    from agents.load import load_policy
    from agents.ship import ship
    from benchmarks.ship import scenario_scores
    from mjs_env.jsonio import write_json
    from mjs_env.protocol import TEST_SEED0

    card = ship(run_dir, name, episodes, reference="jump-lqg", force=force, dest=dest,
                task=scenario_env_kwargs(scenario))
    policy = load_policy(dest / f"{name}.zip")
    card["task"] = scenario
    card["scenarios"] = scenario_scores(policy, SCENARIOS, episodes, TEST_SEED0, "ism-lq")
    card["compare_command"] = (f"mjs-ism compare {name} jump-lqg ism-lq jump-lq --reference ism-lq "
                               + " ".join(f"--scenario {s}" for s in SCENARIOS) + f" --seeds {episodes}")
    card.update(extra or {})
    write_json(dest / f"{name}.json", card, force=True, name="name")
    return card


def build(recipes: list[DisturbanceRecipe] | None = None, force: bool = False, ship_name: str = SHIPPED_NAME,
          dest: Path = PRETRAINED_DIR) -> dict[str, Any]:
    """Run the study on each recipe (default: both :data:`SCENARIOS`) and ship the first recipe's
    chosen student as ``ship_name``. Returns the studies and the card."""
    chosen = recipes if recipes is not None else list(DEFAULT_RECIPES)
    studies = [run_study(r, force) for r in chosen]
    first = studies[0]
    card = ship_student(first["chosen_run"], ship_name, chosen[0].scenario, force=force, dest=dest,
                        extra={"built_by": "python -m benchmarks.disturbance_agents",
                               "selection": {"criterion": "lowest mean cost on validation seeds "
                                             "2000000.. over frame stacks and DAgger iterations",
                                             "chosen_k": first["chosen_k"],
                                             "validation": {str(k): v["validation_cost_mean"]
                                                            for k, v in first["runs"].items()}},
                               "recipe": {k: v for k, v in dataclasses.asdict(chosen[0]).items()
                                          if k != "runs"}})
    return {"studies": studies, "card": card}


if __name__ == "__main__":
    from mjs_ism.commands.disturbance_agents import main

    raise SystemExit(main())
