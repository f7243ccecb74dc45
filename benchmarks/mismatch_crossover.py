"""The mismatch crossover: agents trained on the perturbed plant against experts designed on the nominal one.

The suite's ``mismatch-0.1`` and ``mismatch-0.2`` tasks (:mod:`benchmarks.bench.suite`) run the env on
the paper plant with ``A_i``, ``B_i`` scaled entrywise by ``1 + f U(-1, 1)`` (perturbation seed
:data:`benchmarks.bench.suite.MISMATCH_SEED`), while the experts keep the nominal model. This study
repeats them at several levels ``f`` and, per level:

* scores the nominal experts ``jump-lqg`` (the yardstick), ``jump-lq`` and ``ism-lq``, and, for
  information, ``jump-lq`` and ``jump-lqg`` *designed on the true perturbed plant* (``*-true``: a
  model no deployed policy has; they show what knowing the plant is worth to these designs);
* trains a residual PPO agent over the nominal ``jump-lq`` (:mod:`agents.residual`, recipe F of
  docs/residual.md) on the perturbed plant: the expert keeps the nominal model
  (``TrainConfig.residual_plant``), the residual learns from the true plant's rewards;
* chooses the agent's checkpoint on the *validation* seeds (lowest mean cost over the run's
  checkpoints and final model) and scores the final model and the chosen checkpoint on the 20 *test*
  seeds;
* reports each policy's cost over the yardstick's on the same seeds with the paired bootstrap 95 %
  interval of :func:`benchmarks.compare.aggregation.paired_cost_ratio` (compare's).

:func:`run_crossover` does it all (training only where a run folder is missing; a finished run is
reused, never replaced without ``force``); :func:`format_table` prints the table,
:func:`plot_crossover` the figure. ``python -m benchmarks.mismatch_crossover`` runs it; see
docs/mismatch.md.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mjs_env._checks import as_int
from mjs_env.outputs import save_png

__all__ = ["DEFAULT_LEVELS", "EXPERTS", "TRUE_DESIGNS", "ResidualRecipe", "format_table", "level_scenario",
           "plot_crossover", "run_crossover", "seed_costs", "train_residual"]

DEFAULT_LEVELS = (0.05, 0.1, 0.2, 0.3)
"""perturbation levels of the study (the suite's 0.1 and 0.2 among them)"""
YARDSTICK = "jump-lqg"
EXPERTS = ("jump-lqg", "jump-lq", "ism-lq")
"""experts designed on the nominal model (the yardstick first)"""
TRUE_DESIGNS = ("jump-lq", "jump-lqg")
"""experts also designed on the true perturbed plant, for information (rows ``NAME-true``)"""
# Recipe F of docs/residual.md: one full-batch Adam step per rollout, a small lr, a zero-started residual.
RECIPE_F: dict[str, Any] = {
    "learning_rate": 3e-5, "n_epochs": 1, "batch_size": 4096, "gae_lambda": 0.9,
    "policy_kwargs": "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)"}


@dataclass
class ResidualRecipe:
    """How each level's residual agent is trained (defaults: recipe F of docs/residual.md)."""

    expert: str = "jump-lq"
    """the residual's expert, designed on the nominal model"""
    timesteps: int = 150_000
    """PPO steps, the critic's warm-up included (docs/mismatch.md: 60k left the expert unchanged)"""
    seed: int = 0
    params: dict[str, Any] = field(default_factory=lambda: dict(RECIPE_F))
    """PPO hyperparameters replaced (agents/hyperparams/ppo.yml otherwise)"""
    n_envs: int | None = None
    """env copies (None: the hyperparameter file's, 8)"""
    value_warmup: int = 20_000
    """critic-only steps before PPO moves the actor"""
    eval_freq: int = 10_000
    eval_episodes: int = 10
    checkpoint_freq: int = 20_000

    def __post_init__(self) -> None:
        for name, low in (("timesteps", 1), ("seed", 0), ("value_warmup", 0), ("eval_freq", 0),
                          ("eval_episodes", 1), ("checkpoint_freq", 1)):
            setattr(self, name, as_int(name, getattr(self, name), low))


def level_scenario(level: float) -> Any:
    """The scenario of perturbation ``level``: the suite's task where it has one (``mismatch-0.1``,
    ``mismatch-0.2``), else the same construction at ``level``."""
    from benchmarks.bench.suite import MISMATCH_SEED, get_suite
    from benchmarks.scenarios import Scenario

    f = float(level)
    if not (np.isfinite(f) and 0 < f < 1):
        raise ValueError(f"level: expected a perturbation in (0, 1), got {level!r}")
    name = f"mismatch-{f:g}"
    suite = get_suite()
    if name in [t.name for t in suite.tasks]:
        return suite.task(name).scenario
    return Scenario(name, f"plant mismatch {f:g}", perturbation=f, perturbation_seed=MISMATCH_SEED)


def _run_dir(runs: Path, level: float, recipe: ResidualRecipe) -> Path:
    lr = recipe.params.get("learning_rate")
    tag = "" if lr is None else f"-lr{float(lr):g}"
    return (runs / f"mismatch-{float(level):g}"
            / f"residual-{recipe.expert}{tag}-t{recipe.timesteps}-s{recipe.seed}")


def train_residual(level: float, recipe: ResidualRecipe, runs: str | Path, force: bool = False
                   ) -> tuple[Path, dict[str, Any]]:
    """The residual run of ``level`` (trained unless a finished one is there); ``(folder, info)``.

    Raises
    ------
    FileExistsError
        The folder holds an unfinished or other run and ``force`` is not set (nothing is replaced).
    """
    from agents.runs import RUN_FILE, read_run
    from agents.train import TrainConfig, train

    sc = level_scenario(level)
    out = _run_dir(Path(runs), level, recipe)
    if (out / RUN_FILE).is_file() and not force:
        record = read_run(out)
        asked = {"residual": recipe.expert, "timesteps": recipe.timesteps, "seed": recipe.seed}
        had = {k: (record.get("config") or {}).get(k) for k in asked}
        if record.get("status") != "done" or had != asked:
            raise FileExistsError(f"{out} holds a run with status {record.get('status')!r} and {had}, not a "
                                  f"finished one with {asked}: pass force to replace it")
        return out, {"trained": False, "wall_s": (record.get("result") or {}).get("wall_s")}
    t0 = time.perf_counter()
    train(TrainConfig(algo="ppo", residual=recipe.expert, residual_plant=sc.nominal(),
                      env_kwargs=sc.env_keywords(), timesteps=recipe.timesteps, seed=recipe.seed,
                      n_envs=recipe.n_envs, out=out, force=force, bc_value_warmup=recipe.value_warmup,
                      validation_freq=recipe.eval_freq, validation_episodes=recipe.eval_episodes,
                      test_episodes=0,
                      checkpoint_freq=recipe.checkpoint_freq, progress_bar=False, params=dict(recipe.params),
                      scenario={"name": sc.name, "file": None, "perturbation": sc.perturbation,
                                "perturbation_seed": sc.perturbation_seed},
                      command=f"benchmarks.mismatch_crossover.train_residual({level!r}, {recipe!r})"))
    return out, {"trained": True, "wall_s": time.perf_counter() - t0}


def _candidates(run: Path) -> list[Path]:
    """The run's checkpoints and final model, in training order."""
    def steps(p: Path) -> int:
        return int(p.stem.split("_")[-2])

    ckpts = sorted(run.glob("checkpoints/rl_model_*_steps.zip"), key=steps)
    return [*ckpts, run / "model.zip"]


def seed_costs(policy: Any, sc: Any, seeds: list[int]) -> dict[int, float]:
    from agents.evaluation import evaluate_cost

    costs = evaluate_cost(policy, len(seeds), seeds[0], sc.env_keywords())
    return dict(zip(seeds, (float(c) for c in costs), strict=True))


def _true_config(sc: Any) -> Any:
    from agents.residual import expert_config

    return expert_config(sc.env_keywords())


def run_crossover(levels: tuple[float, ...] = DEFAULT_LEVELS, recipe: ResidualRecipe | None = None,
                  runs: str | Path = "runs/mismatch", test_episodes: int = 20, validation_episodes: int = 20,
                  force: bool = False, train_agents: bool = True) -> dict[str, Any]:
    """The study (module notes): per level, the experts' and the agents' test costs and their paired
    ratios to the yardstick.

    Parameters
    ----------
    levels : tuple of float
        Perturbation levels in (0, 1).
    recipe : ResidualRecipe, optional
        The residual agents' training (default: recipe F).
    runs : path
        Folder of the run folders, ``RUNS/mismatch-F/residual-EXPERT-sSEED``.
    test_episodes, validation_episodes : int
        Test seeds ``1_000_000..`` scored; validation seeds ``2_000_000..`` for the checkpoint choice.
    force : bool
        Retrain existing runs.
    train_agents : bool
        False: experts only (no training, no agent rows).

    Returns
    -------
    dict
        ``levels`` (per level: ``level``, ``scenario``, ``yardstick``, ``yardstick_cost``, ``rows`` with
        ``policy``, ``kind``, ``cost_mean``, ``ratio``, ``ratio_ci``, ``costs`` per seed; ``agent`` with
        the run folder, its validation costs per candidate and the chosen one, training wall time),
        ``recipe``, ``test_seeds``, ``validation_seeds``, ``elapsed_s``.
    """
    from agents.load import load_policy
    from baselines.registry import make_baseline
    from benchmarks.compare.aggregation import paired_cost_ratio
    from mjs_env.protocol import TEST_SEED0, VALIDATION_SEED0, check_seed_block

    if not levels:
        raise ValueError("levels: expected at least one perturbation level")
    r = recipe if recipe is not None else ResidualRecipe()
    test = list(check_seed_block(TEST_SEED0, as_int("test_episodes", test_episodes, 2), "test",
                                 "test_episodes"))
    val = list(check_seed_block(VALIDATION_SEED0, as_int("validation_episodes", validation_episodes, 1),
                                "validation", "validation_episodes"))
    t0 = time.perf_counter()
    out: list[dict[str, Any]] = []
    for level in levels:
        sc = level_scenario(level)
        nominal, true = sc.policy_config(), _true_config(sc)
        rows: list[dict[str, Any]] = []
        for name in EXPERTS:
            rows.append({"policy": name, "kind": "expert (nominal model)",
                         "costs": seed_costs(make_baseline(name, nominal), sc, test)})
        for name in TRUE_DESIGNS:
            rows.append({"policy": f"{name}-true", "kind": "expert (true plant, for information)",
                         "costs": seed_costs(make_baseline(name, true), sc, test)})
        agent: dict[str, Any] | None = None
        if train_agents:
            run, info = train_residual(level, r, runs, force)
            cands = _candidates(run)
            validation = {str(p.relative_to(run)): float(np.mean(list(seed_costs(load_policy(p, nominal), sc,
                                                                               val).values())))
                          for p in cands}
            chosen = min(cands, key=lambda p: validation[str(p.relative_to(run))])
            agent = {"run": str(run), **info, "validation_cost": validation,
                     "chosen": str(chosen.relative_to(run)),
                     "validation_yardstick_cost": float(np.mean(list(seed_costs(
                         make_baseline(YARDSTICK, nominal), sc, val).values())))}
            label = f"residual-{r.expert}"
            rows.append({"policy": f"{label} (final)", "kind": "agent (trained on the perturbed plant)",
                         "model": str(run / "model.zip"),
                         "costs": seed_costs(load_policy(run / "model.zip", nominal), sc, test)})
            rows.append({"policy": f"{label} (val-chosen)", "kind": "agent (trained on the perturbed plant)",
                         "model": str(chosen), "costs": seed_costs(load_policy(chosen, nominal), sc, test)})
        ref = rows[0]["costs"]
        expert = next(row["costs"] for row in rows if row["policy"] == r.expert)
        for row in rows:
            ratio, ci = paired_cost_ratio(row["costs"], ref)
            row.update(cost_mean=float(np.mean(list(row["costs"].values()))), ratio=ratio, ratio_ci=ci)
            if row["kind"].startswith("agent"):  # what the residual itself adds to its expert
                row["ratio_to_expert"], row["ratio_to_expert_ci"] = paired_cost_ratio(row["costs"], expert)
        for row in rows:
            row["costs"] = {str(s): c for s, c in row["costs"].items()}
        out.append({"level": float(level), "scenario": sc.name, "yardstick": YARDSTICK,
                    "yardstick_cost": rows[0]["cost_mean"], "rows": rows, "agent": agent})
        print(format_table([out[-1]]), flush=True)
    return {"levels": out, "recipe": dataclasses.asdict(r), "test_seeds": [test[0], test[-1]],
            "validation_seeds": [val[0], val[-1]], "elapsed_s": time.perf_counter() - t0}


def _fmt(x: float | None) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.4g}"


def format_table(levels: list[dict[str, Any]]) -> str:
    """Markdown table: level, yardstick cost, each policy's ratio to the yardstick [paired 95 %]."""
    names = [row["policy"] for row in levels[0]["rows"]] if levels else []
    head = "| level | yardstick cost | " + " | ".join(f"`{n}` / {YARDSTICK}" for n in names) + " |"
    lines = [head, "|" + "---|" * (len(names) + 2)]
    for lv in levels:
        by = {row["policy"]: row for row in lv["rows"]}
        cells = []
        for n in names:
            row = by.get(n)
            if row is None:
                cells.append("n/a")
                continue
            ci = row["ratio_ci"] or [None, None]
            cells.append(f"{_fmt(row['ratio'])} [{_fmt(ci[0])}, {_fmt(ci[1])}]")
        lines.append(f"| {lv['level']:g} | {_fmt(lv['yardstick_cost'])} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_crossover(result: dict[str, Any], path: str | Path) -> Path:
    """Cost / yardstick against the perturbation level, each policy with its paired 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = result["levels"]
    x = np.array([lv["level"] for lv in levels])
    names = [row["policy"] for row in levels[0]["rows"]]
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for k, name in enumerate(names):
        rows = [next((r for r in lv["rows"] if r["policy"] == name), None) for lv in levels]
        y = np.array([np.nan if r is None or r["ratio"] is None else r["ratio"] for r in rows])
        lo = np.array([np.nan if r is None or not r["ratio_ci"] else r["ratio_ci"][0] for r in rows])
        hi = np.array([np.nan if r is None or not r["ratio_ci"] else r["ratio_ci"][1] for r in rows])
        style = "--" if name.endswith("-true") else "-"
        shift = (k - (len(names) - 1) / 2) * 0.002  # the intervals side by side
        ax.errorbar(x + shift, y, yerr=[y - lo, hi - y], fmt="o" + style, capsize=3, label=name)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("perturbation level f (A_i, B_i x (1 + f U(-1, 1)), seed 2021)")
    ax.set_ylabel(f"cost / {YARDSTICK} (paired 95 %)")
    ax.set_yscale("log")
    ax.set_title("Mismatch crossover, 20 test seeds")
    ax.legend(fontsize=8)
    fig.tight_layout()
    p = save_png(fig, path, dpi=120)
    plt.close(fig)
    return p


if __name__ == "__main__":
    from mjs_ism.commands.mismatch_crossover import main

    raise SystemExit(main())
