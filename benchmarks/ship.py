"""``python -m benchmarks.ship``: make the shipped agents of ``agents/pretrained`` and their cards.

Two uses:

``python -m benchmarks.ship --build [--runs DIR] [--force]``
    Reproduces both shipped agents by one command (:func:`build`, recipe :class:`ShipRecipe`):

    1. ``bc-pretrained``: the behaviour clone of ``jump-lq`` on *randomized* episodes
       (:data:`RANDOMIZED_ENV_KWARGS`: y_h ~ U(5, 60), x(0) and sigma(0) spread, random initial mode,
       switching rates x U(0.5, 2)), ``python -m agents.bc`` with those ``--env-kwargs``;
    2. ``ppo-pretrained``: PPO started from the same clone (``mjs-ism train --bc-warmstart``) on the
       same randomized episodes, with a small learning rate, then the model chosen among the run's
       checkpoints and its best model on *validation* seeds ``2_000_000..`` of the scenarios
       :data:`SHIP_SCENARIOS` (``default``, ``y_h-10``, ``y_h-50``): the one whose worst ratio of
       mean cost to ``jump-lq`` over those scenarios is smallest (:func:`select_model`);
    3. both copied to ``agents/pretrained`` with their cards (:func:`ship_with_scores`).

    ``--env-kwargs KEY=VALUE ...`` trains on other episodes instead (``--env-kwargs`` alone: the
    paper's task only, no randomization).

``python -m benchmarks.ship RUN_DIR NAME``
    Copies a trained run's model into ``agents/pretrained`` as ``NAME`` with a card that has the
    per-scenario scores too (``python -m agents.ship RUN_DIR NAME`` writes the card without them).

The card (:func:`agents.ship.ship`) records how the model was made and its test-seed costs on the
task it was trained for; here it also gets ``scenarios``: the costs on the test seeds ``1_000_000 ..``
of each of :data:`SHIP_SCENARIOS` next to ``jump-lq``'s on the same seeds, as ``mjs-ism compare
agents/pretrained/NAME.zip jump-lq --reference jump-lq --scenario S`` scores them (its
``compare_command``).
"""

from __future__ import annotations

import dataclasses
import json
import shlex
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation import evaluate_cost
from agents.load import PRETRAINED_DIR, load_policy
from agents.runs import read_run
from agents.ship import ship, task_env_kwargs
from mjs_env._checks import as_int
from mjs_env.jsonio import write_json
from mjs_env.protocol import ENV_ID, TEST_SEED0, VALIDATION_SEED0, check_seed_block

__all__ = ["RANDOMIZED_ENV_KWARGS", "SHIP_SCENARIOS", "ShipRecipe", "build", "compare_command", "print_card",
           "scenario_scores", "select_model", "ship_with_scores"]

# The training episodes of the shipped agents. The test scenarios lie inside: y_h-10 and y_h-50 in
# the y_h range, default (x(0) and sigma(0) as printed, mode 1, nominal rates) at the centre of the
# others. x0_range 10 is the spread of the random-x0 scenario; sigma0_range 0.5 about half of
# sigma(0)'s larger entry (0.98); the rate factor spans slower and faster switching.
RANDOMIZED_ENV_KWARGS: dict[str, Any] = {"y_h_range": (5.0, 60.0), "x0_range": 10.0, "sigma0_range": 0.5,
                                         "random_mode0": True, "rate_scale_range": (0.5, 2.0)}
SHIP_SCENARIOS = ("default", "y_h-10", "y_h-50")


def _scenario_setup(name: str, task: dict[str, Any]) -> tuple[dict[str, Any], Any]:
    """``(env keywords, config the reference is designed for)`` of scenario ``name`` on top of ``task``."""
    import dataclasses as dc

    import gymnasium as gym

    import mjs_env
    from benchmarks.scenarios import get_scenario

    scenario = get_scenario(name)
    kwargs = {**task, **scenario.env_kwargs}
    plant = scenario.env_plant()
    if plant is not None:
        kwargs["plant"] = plant
    mjs_env.register_envs()
    env = gym.make(ENV_ID, disable_env_checker=True, **{**kwargs, "plant": scenario.nominal()})
    config = dc.replace(env.unwrapped.config)  # type: ignore[attr-defined]
    env.close()
    return kwargs, config


def scenario_scores(policy: Any, scenarios: Sequence[str], episodes: int, seed0: int,
                    reference: str = "jump-lq", task: dict[str, Any] | None = None,
                    cache: dict[tuple[str, int, int], list[float]] | None = None) -> dict[str, Any]:
    """Costs of ``policy`` and of the baseline ``reference`` on seeds ``seed0 ..`` of each scenario.

    Parameters
    ----------
    policy : object
        A predictor (``load_policy``'s result).
    scenarios : sequence of str
        Names of :data:`benchmarks.scenarios.SCENARIOS`, applied on top of ``task``.
    episodes, seed0 : int
        Paired seeds ``seed0 .. seed0 + episodes - 1`` (test or validation seeds).
    reference : str
        A ``baselines.registry`` name, built for each scenario's nominal config ('' for none).
    task : dict, optional
        Env keywords of the agent's task (:func:`task_env_kwargs`).
    cache : dict, optional
        Reference costs already computed, keyed ``(scenario, episodes, seed0)`` (filled here).

    Returns
    -------
    dict
        Per scenario: ``env_kwargs`` (those of the env, without a plant), ``costs``, ``cost_mean``,
        ``cost_median`` and, with a reference, ``reference``: ``name, costs, cost_mean,
        ratio_of_means, wins``.
    """
    from baselines.registry import make_baseline

    cache = {} if cache is None else cache
    out: dict[str, Any] = {}
    for name in scenarios:
        kwargs, config = _scenario_setup(name, dict(task or {}))
        costs = evaluate_cost(policy, episodes, seed0, kwargs)
        entry: dict[str, Any] = {"env_kwargs": {k: v for k, v in kwargs.items() if k != "plant"},
                                 "costs": costs, "cost_mean": float(np.mean(costs)),
                                 "cost_median": float(np.median(costs))}
        if reference:
            key = (name, episodes, seed0)
            if key not in cache:
                cache[key] = evaluate_cost(make_baseline(reference, config), episodes, seed0, kwargs)
            ref = cache[key]
            entry["reference"] = {"name": reference, "costs": ref, "cost_mean": float(np.mean(ref)),
                                  "ratio_of_means": float(np.mean(costs) / np.mean(ref)),
                                  "wins": int(np.sum(np.array(costs) < np.array(ref)))}
        out[name] = entry
    return out


def compare_command(name: str, scenarios: Sequence[str], episodes: int, reference: str) -> str:
    """The ``mjs-ism compare`` command that scores shipped model ``name`` as its card does."""
    parts = ["mjs-ism", "compare", f"agents/pretrained/{name}.zip"]
    if reference:
        parts += [reference, "--reference", reference]
    for s in scenarios:
        parts += ["--scenario", s]
    parts += ["--seeds", str(episodes)]
    return " ".join(parts)


def ship_with_scores(run_dir: str | Path, name: str, episodes: int = 20, reference: str = "jump-lq",
                     force: bool = False, dest: Path = PRETRAINED_DIR, model: str | Path | None = None,
                     scenarios: Sequence[str] = SHIP_SCENARIOS, extra: dict[str, Any] | None = None
                     ) -> dict[str, Any]:
    """:func:`agents.ship.ship`, then the shipped copy scored on ``scenarios`` (test seeds) into its card.

    The card gets ``scenarios`` (:func:`scenario_scores` on the test seeds ``1_000_000 .. +
    episodes - 1``) and ``compare_command``; ``extra`` entries are added last.
    """
    card = ship(run_dir, name, episodes, reference, force, dest, model)
    task = card.get("task_env_kwargs") or {}
    policy = load_policy(dest / f"{name}.zip")
    card["scenarios"] = scenario_scores(policy, scenarios, episodes, TEST_SEED0, reference, task)
    card["compare_command"] = compare_command(name, scenarios, episodes, reference)
    card.update(extra or {})
    write_json(dest / f"{name}.json", card, force=True, name="name")
    return card


def _candidates(run_dir: Path) -> list[Path]:
    """The models of a training run a selection may choose: every checkpoint and the best model."""
    from agents.runs import checkpoints

    found = [p for _, p in sorted(checkpoints(run_dir))]  # oldest first
    if (run_dir / "best_model.zip").is_file():
        found.append(run_dir / "best_model.zip")
    if not found and (run_dir / "model.zip").is_file():
        found.append(run_dir / "model.zip")
    return found


def select_model(run_dir: str | Path, scenarios: Sequence[str] = SHIP_SCENARIOS, episodes: int = 20,
                 seed0: int = VALIDATION_SEED0, reference: str = "jump-lq",
                 candidates: Sequence[str | Path] | None = None) -> dict[str, Any]:
    """Choose the model of ``run_dir`` with the smallest worst ratio to ``reference`` over ``scenarios``.

    Every candidate (default: the run's checkpoints and its ``best_model.zip``) is scored on the
    *validation* seeds ``seed0 .. seed0 + episodes - 1`` of each scenario, against the reference on
    the same seeds; its score is ``max`` over the scenarios of ``mean cost / reference mean cost``.
    Ties go to the earlier candidate (fewer training steps).

    Returns
    -------
    dict
        ``criterion`` (text), ``seeds`` ([first, last]), ``scenarios``, ``chosen`` (path),
        ``candidates``: per candidate ``model`` (path), ``ratios`` (per scenario) and ``score``.
    """
    run_dir = Path(run_dir)
    episodes = as_int("episodes", episodes, 1)
    check_seed_block(seed0, episodes, "validation", "seed0")
    models = [Path(c) for c in candidates] if candidates is not None else _candidates(run_dir)
    if not models:
        raise FileNotFoundError(f"select_model: no model in {run_dir} (checkpoints/, best_model.zip)")
    task = task_env_kwargs(read_run(run_dir).get("env_kwargs"))
    cache: dict[tuple[str, int, int], list[float]] = {}
    table = []
    for path in models:
        scores = scenario_scores(load_policy(path), scenarios, episodes, seed0, reference, task, cache)
        ratios = {s: scores[s]["reference"]["ratio_of_means"] for s in scenarios}
        table.append({"model": str(path), "ratios": ratios, "score": max(ratios.values())})
    best = min(range(len(table)), key=lambda i: (table[i]["score"], i))
    return {"criterion": f"smallest max over scenarios of mean cost / {reference} mean cost",
            "seeds": [seed0, seed0 + episodes - 1], "scenarios": list(scenarios),
            "chosen": table[best]["model"], "candidates": table}


# ---------------------------------------------------------------------------------------- the build
@dataclass
class ShipRecipe:
    """How ``python -m benchmarks.ship --build`` makes the shipped agents (defaults: the shipped ones)."""

    runs: str | Path = "runs/ship"
    """folder of the two training runs (``RUNS/bc``, ``RUNS/ppo``)"""
    env_kwargs: dict[str, Any] = field(default_factory=lambda: dict(RANDOMIZED_ENV_KWARGS))
    """keywords of the training episodes (default: :data:`RANDOMIZED_ENV_KWARGS`)"""
    seed: int = 0
    """training seed of both runs"""
    expert: str = "jump-lq"
    """the expert cloned (a ``baselines.registry`` name)"""
    bc_episodes: int = 128
    """expert episodes of the clone (training seeds ``seed ..``)"""
    bc_epochs: int = 50
    """cloning epochs"""
    timesteps: int = 300_000
    """PPO env steps after the clone (the critic's warm-up included)"""
    bc_value_warmup: int = 20_000
    """env steps with the actor frozen while the critic fits the clone"""
    bc_log_std: float | None = None
    """PPO's log_std after cloning (None: ``agents.bc.choose_log_std`` chooses, ``--bc-log-std auto``)"""
    ppo_params: dict[str, Any] = field(default_factory=lambda: {"learning_rate": 3e-5})
    """hyperparameters replacing those of ``agents/hyperparams/ppo.yml``"""
    n_envs: int | None = None
    """PPO's training envs (None: the YAML's 8)"""
    checkpoint_freq: int = 25_000
    """env steps between the checkpoints the selection chooses from"""
    eval_episodes: int = 20
    """validation episodes of the run's own periodic evaluation (its ``best_model.zip``)"""
    eval_freq: int = 20_000
    """env steps between those evaluations"""
    select_episodes: int = 20
    """validation episodes per scenario of :func:`select_model`"""
    test_episodes: int = 20
    """test episodes per scenario of the cards"""
    scenarios: tuple[str, ...] = SHIP_SCENARIOS
    """scenarios of the selection and of the cards"""
    names: tuple[str, str] = ("bc-pretrained", "ppo-pretrained")
    """shipped names of the clone and of the PPO agent"""

    def commands(self) -> dict[str, str]:
        """The stand-alone commands equivalent to the two training runs (for the cards)."""
        runs = Path(self.runs)
        env = [shlex.quote(f"{k}={v!r}") for k, v in self.env_kwargs.items()]
        env = ["--env-kwargs", *env] if env else []
        bc = ["python", "-m", "agents.bc", "--expert", self.expert, "--episodes", str(self.bc_episodes),
              "--epochs", str(self.bc_epochs), "--seed", str(self.seed), "--final-eval-episodes", "0",
              "--out", str(runs / "bc"), *env]
        log_std = "auto" if self.bc_log_std is None else repr(float(self.bc_log_std))
        ppo = ["mjs-ism", "train", "--algo", "ppo", "--seed", str(self.seed),
               "--timesteps", str(self.timesteps), "--bc-warmstart", "--expert", self.expert,
               "--bc-episodes", str(self.bc_episodes),
               "--bc-epochs", str(self.bc_epochs), "--bc-value-warmup", str(self.bc_value_warmup),
               "--bc-log-std", log_std, "--checkpoint-freq", str(self.checkpoint_freq),
               "--eval-freq", str(self.eval_freq), "--eval-episodes", str(self.eval_episodes),
               "--final-eval-episodes", "0", "--no-progress-bar", "--out", str(runs / "ppo")]
        if self.n_envs is not None:
            ppo += ["--n-envs", str(self.n_envs)]
        if self.ppo_params:
            ppo += ["--params", *(shlex.quote(f"{k}={v!r}") for k, v in self.ppo_params.items())]
        return {"bc": " ".join(bc), "ppo": " ".join(ppo + env)}


def build(recipe: ShipRecipe | None = None, force: bool = False, dest: Path = PRETRAINED_DIR,
          command: str | None = None) -> dict[str, Any]:
    """Train, select and ship both agents of ``recipe`` (see the module notes); the two cards.

    ``force`` replaces existing run folders in ``recipe.runs`` and the shipped files in ``dest``.
    """
    from agents.bc import BCConfig, run_bc
    from agents.train import TrainConfig, train

    r = recipe if recipe is not None else ShipRecipe()
    if not isinstance(r, ShipRecipe):
        raise TypeError(f"recipe: expected a ShipRecipe or None, got {type(r).__name__}")
    if not force:
        for name in r.names:
            if (dest / f"{name}.zip").exists():
                raise FileExistsError(f"{dest / (name + '.zip')} exists; pass --force to replace it")
    runs, cmds = Path(r.runs), r.commands()
    built_by = command or "python -m benchmarks.ship --build"
    run_bc(BCConfig(out=runs / "bc", expert=r.expert, episodes=r.bc_episodes, epochs=r.bc_epochs,
                    seed=r.seed, env_kwargs=dict(r.env_kwargs), test_episodes=0, force=force,
                    command=cmds["bc"]))
    train(TrainConfig(algo="ppo", timesteps=r.timesteps, seed=r.seed, n_envs=r.n_envs,
                      env_kwargs=dict(r.env_kwargs), params=dict(r.ppo_params), out=runs / "ppo", force=force,
                      bc_warmstart=True, expert=r.expert, bc_episodes=r.bc_episodes, bc_epochs=r.bc_epochs,
                      bc_value_warmup=r.bc_value_warmup, bc_log_std=r.bc_log_std, validation_freq=r.eval_freq,
                      validation_episodes=r.eval_episodes,
                      test_episodes=0, checkpoint_freq=r.checkpoint_freq, progress_bar=False,
                      command=cmds["ppo"]))
    selection = select_model(runs / "ppo", r.scenarios, r.select_episodes)
    # The clone's validation scores too, so the card says what PPO did to it.
    clone = select_model(runs / "bc", r.scenarios, r.select_episodes, candidates=[runs / "bc" / "model.zip"])
    selection["clone"] = clone["candidates"][0]
    recipe_json = {k: v for k, v in dataclasses.asdict(r).items() if k != "runs"}
    cards = {}
    bc_name, ppo_name = r.names
    cards[bc_name] = ship_with_scores(runs / "bc", bc_name, r.test_episodes, force=True, dest=dest,
                                      scenarios=r.scenarios,
                                      extra={"built_by": built_by, "recipe": recipe_json})
    cards[ppo_name] = ship_with_scores(runs / "ppo", ppo_name, r.test_episodes, force=True, dest=dest,
                                       model=selection["chosen"], scenarios=r.scenarios,
                                       extra={"built_by": built_by, "recipe": recipe_json,
                                              "selection": selection})
    return cards


def print_card(card: dict[str, Any]) -> None:
    """The card's test cost and its per-scenario scores against the reference, on the console."""
    ev = card["eval"]
    print(f"shipped {card['name']} ({card['source_model']}): test cost mean {ev['cost_mean']:.4g} on seeds "
          f"{ev['seeds']}; reference {json.dumps(ev.get('reference', {}).get('cost_mean'))}")
    for s, entry in (card.get("scenarios") or {}).items():
        ref = entry.get("reference") or {}
        nan = float("nan")
        print(f"  {s}: {entry['cost_mean']:.4g} vs {ref.get('name')} {ref.get('cost_mean', nan):.4g} "
              f"({ref.get('ratio_of_means', nan):.3f}x)")


if __name__ == "__main__":
    from mjs_ism.commands.benchmarks_ship import main

    raise SystemExit(main())
