"""Train one recipe on several training seeds; score each run's final model against jump-lq.

    python -m benchmarks.offpolicy_seeds --algo td3 --hyperparams agents/hyperparams/td3-log.yml \\
        --seeds 0 1 2 3 4 --out runs/offpolicy-td3-log

Each seed ``s`` is one :func:`agents.train.train` run into ``OUT/seed<s>`` (learning curve on the
validation seeds 2,000,000.., no test episodes during training), then every run's ``model.zip`` (the
last model, not ``best_model.zip``) and ``jump-lq`` are scored together by
:func:`benchmarks.compare.compare` on the ``default`` scenario and the test seeds 1,000,000..: the
ratio is mean cost over mean jump-lq cost on the same seeds, as ``mjs-ism compare`` reports it. The
table gives each seed's test ratio, its best and last validation ratios (to jump-lq on the same
validation seeds), the wall time and env steps/s of its training, and the median test ratio.
``train=False`` scores runs already in ``OUT`` (nothing is trained or overwritten).
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjs_env.outputs import save_png

__all__ = ["format_table", "plot_curves", "seed_study", "validation_ratios"]


def validation_ratios(run: Path, reference_cost: float) -> dict[str, Any]:
    """The run's learning curve (``eval/evaluations.npz``) as ratios to ``reference_cost``."""
    path = Path(run) / "eval" / "evaluations.npz"
    if not path.is_file():
        return {"steps": [], "ratios": []}
    with np.load(path) as data:
        costs = -np.mean(data["results"], axis=1)
        steps = [int(t) for t in data["timesteps"]]
    return {"steps": steps, "ratios": [float(c / reference_cost) for c in costs]}


def _mean_cost(spec: str, seeds: Sequence[int]) -> float:
    from benchmarks.compare import compare
    from benchmarks.policies import parse_policy_spec
    from benchmarks.scenarios import get_scenario

    policy = parse_policy_spec(spec)
    comp = compare([policy], [get_scenario("default")], list(seeds), policy.label, workers=1, progress=False)
    return float(comp.records[0].metrics["cost"].mean)


def seed_study(algo: str, hyperparams: str | Path, seeds: Sequence[int] = (0, 1000, 2000, 3000, 4000),
               out: str | Path = "runs/offpolicy", timesteps: int | None = None,
               params: dict[str, Any] | None = None, eval_freq: int = 20_000, eval_episodes: int = 5,
               test_episodes: int = 20, reference: str = "jump-lq", train: bool = True,
               force: bool = False) -> dict[str, Any]:
    """Train ``algo`` with ``hyperparams`` on each of ``seeds`` and score the final models.

    Parameters
    ----------
    algo : str
        One of :data:`agents.hyperparameters.ALGOS`.
    hyperparams : str or Path
        The rl-zoo3 YAML file (its ``reward_transform``, ``n_envs``, ``vec_env`` are used).
    seeds : sequence of int
        Training seeds, one run each.
    out : str or Path
        Folder of the runs (``OUT/seed<s>``).
    timesteps : int, optional
        Env steps per run (None: the file's ``n_timesteps``).
    params : dict, optional
        Entries replacing those of the file.
    eval_freq, eval_episodes : int
        The learning curve on the validation seeds (0: none).
    test_episodes : int
        Test episodes (seeds 1,000,000..) per final model.
    reference : str
        The baseline the ratios are to.
    train : bool
        False: score the runs already in ``out``.
    force : bool
        Replace existing run folders (:func:`agents.train.train`'s ``force``).

    Returns
    -------
    dict
        ``runs``: per seed ``seed, test_ratio, test_ratio_ci95, test_cost, wall_s, env_steps_per_s,
        timesteps, validation`` (steps, ratios); ``median_test_ratio``, ``reference``,
        ``reference_test_cost``, ``reference_validation_cost``.
    """
    from agents.runs import read_run
    from agents.train import train as train_run
    from benchmarks.compare import compare
    from benchmarks.policies import parse_policy_spec
    from benchmarks.scenarios import get_scenario
    from mjs_env.protocol import TEST_SEED0, VALIDATION_SEED0

    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds: expected distinct training seeds, got {seeds}")
    if test_episodes < 1:
        raise ValueError(f"test_episodes: expected an int >= 1, got {test_episodes}")
    out = Path(out)
    runs = {s: out / f"seed{s}" for s in seeds}
    if train:
        for s in seeds:
            train_run(algo=algo, hyperparams=hyperparams, seed=s, timesteps=timesteps, params=params,
                      out=runs[s], validation_freq=eval_freq, validation_episodes=eval_episodes,
                      test_episodes=0, progress_bar=False, force=force,
                      command=f"benchmarks.offpolicy_seeds seed {s}")
    specs = [parse_policy_spec(f"seed{s}={runs[s] / 'model.zip'}") for s in seeds]
    specs.append(parse_policy_spec(reference))
    test_seeds = list(range(TEST_SEED0, TEST_SEED0 + test_episodes))
    comp = compare(specs, [get_scenario("default")], test_seeds, reference, workers=1, progress=False)
    by_label = {r.policy: r for r in comp.records}
    ref_test = by_label[reference].metrics["cost"].mean
    ref_val = _mean_cost(reference, range(VALIDATION_SEED0, VALIDATION_SEED0 + eval_episodes))
    rows: list[dict[str, Any]] = []
    for s in seeds:
        r = by_label[f"seed{s}"]
        result = read_run(runs[s]).get("result") or {}
        rows.append({"seed": s, "test_ratio": r.ratio, "test_ratio_ci95": r.ratio_ci95,
                     "test_cost": r.metrics["cost"].mean if "cost" in r.metrics else None,
                     "status": r.status, "wall_s": result.get("wall_s"),
                     "env_steps_per_s": result.get("env_steps_per_s"), "timesteps": result.get("timesteps"),
                     "validation": validation_ratios(runs[s], ref_val)})
    ratios = [float(row["test_ratio"]) for row in rows if row["test_ratio"] is not None]
    return {"algo": algo, "hyperparams": str(hyperparams), "out": str(out), "runs": rows,
            "median_test_ratio": statistics.median(ratios) if ratios else None, "reference": reference,
            "reference_test_cost": ref_test, "reference_validation_cost": ref_val,
            "test_seeds": [test_seeds[0], test_seeds[-1]]}


def format_table(result: dict[str, Any]) -> str:
    """The per-seed table and the median, as text."""

    def num(x: Any, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    ref = result["reference"]
    lines = [f"{result['algo']} {result['hyperparams']}: final models (model.zip), test seeds "
             f"{result['test_seeds'][0]}..{result['test_seeds'][1]}, ratio to {ref} "
             f"(its test cost {result['reference_test_cost']:.4g})",
             f"{'seed':>6} {'test /' + ref:>14} {'95% CI':>16} {'best val':>9} {'last val':>9} "
             f"{'steps':>8} {'wall s':>7} {'steps/s':>8}"]
    for row in result["runs"]:
        val = row["validation"]["ratios"]
        ci = row["test_ratio_ci95"]
        lines.append(f"{row['seed']:>6} {num(row['test_ratio'], '.3f'):>14} "
                     f"{'-' if not ci else f'[{ci[0]:.2f}, {ci[1]:.2f}]':>16} "
                     f"{num(min(val) if val else None, '.2f'):>9} {num(val[-1] if val else None, '.2f'):>9} "
                     f"{num(row['timesteps'], 'd'):>8} {num(row['wall_s'], '.0f'):>7} "
                     f"{num(row['env_steps_per_s'], '.0f'):>8}")
    lines.append(f"median test ratio to {ref}: {num(result['median_test_ratio'], '.3f')}")
    return "\n".join(lines)


def plot_curves(studies: Sequence[dict[str, Any]], path: str | Path, force: bool = False) -> Path:
    """The validation learning curves of ``studies`` (results of :func:`seed_study`), one panel each
    (one line per seed, log ratio to the reference), written as a PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"plot: {path} exists; pass force=True (--force) to replace it")
    fig, axes = plt.subplots(1, len(studies), figsize=(4.5 * len(studies), 3.6), squeeze=False, sharey=True)
    for ax, study in zip(axes[0], studies, strict=True):
        for row in study["runs"]:
            val = row["validation"]
            ax.plot(np.array(val["steps"]) / 1000, val["ratios"], marker="o", ms=3,
                    label=f"seed {row['seed']} (test {row['test_ratio']:.2f}x)")
        ax.axhline(1.5, color="k", ls="--", lw=0.8)
        ax.set_yscale("log")
        ax.set_title(f"{study['algo']} {Path(study['hyperparams']).name}", fontsize=9)
        ax.set_xlabel("env steps (thousands)")
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel(f"validation cost / {studies[0]['reference']}")
    fig.tight_layout()
    save_png(fig, path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    from mjs_ism.commands.offpolicy_seeds import main

    raise SystemExit(main())
