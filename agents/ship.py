"""``python -m agents.ship RUN_DIR NAME``: copy a trained run's model into ``agents/pretrained`` with a card.

The card ``NAME.json`` records how the model was made (the training command, the env keywords of its
training episodes, seed, versions and commit, all read from the run's ``run.json``) and what it
scores: the episode costs on the held-out test seeds ``1_000_000 .. 1_000_000 + episodes - 1`` of the
task the agent was trained for without its randomization (:func:`task_env_kwargs`; for the shipped
agents, the paper's task), recomputed here from the copied files, next to the reference's
(``jump-lq``) costs on the same seeds (paired), so the card can be checked by rerunning
:func:`agents.evaluation.evaluate_cost` on ``load_policy(NAME)``.

The shipped agents themselves are made by ``python -m benchmarks.ship --build`` (training on randomized
episodes, the model chosen on validation seeds of the test scenarios, cards with per-scenario scores):
scenarios live in the benchmarks layer, above this one (docs/architecture.md).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation import evaluate_cost
from agents.load import PRETRAINED_DIR, load_policy, resolve_model_files, stats_path_for
from agents.runs import read_run
from mjs_env.jsonio import to_jsonable, write_json
from mjs_env.outputs import check_file_name
from mjs_env.protocol import ENV_ID, TEST_SEED0

__all__ = ["RANDOMIZATION_KEYS", "ship", "task_env_kwargs"]

# The env keywords that randomize episodes (an agent's task is its env_kwargs without them).
RANDOMIZATION_KEYS = ("y_h_range", "x0_range", "sigma0_range", "random_mode0", "rate_scale_range")


def task_env_kwargs(env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """The task an agent was trained for: its training ``env_kwargs`` without the randomization keys."""
    return {k: v for k, v in (env_kwargs or {}).items() if k not in RANDOMIZATION_KEYS}


def ship(run_dir: str | Path, name: str, episodes: int = 20, reference: str = "jump-lq",
         force: bool = False, dest: Path = PRETRAINED_DIR, model: str | Path | None = None,
         extra: dict[str, Any] | None = None, task: dict[str, Any] | None = None) -> dict[str, Any]:
    """Copy a model of ``run_dir`` to ``dest/NAME.zip`` (+ statistics) and write its card.

    Parameters
    ----------
    run_dir : path
        A run folder (``run.json``).
    name : str
        The shipped name.
    episodes : int
        Test seeds ``1_000_000 .. 1_000_000 + episodes - 1`` of the card's scores.
    reference : str
        Baseline scored on the same seeds ('' for none).
    force : bool
        Replace an existing ``dest/NAME.zip``.
    dest : Path
        The folder of shipped models.
    model : path, optional
        The model zip to ship (default: the run's chosen model, ``best_model.zip`` else ``model.zip``).
    extra : dict, optional
        Entries added to (or replacing those of) the card, e.g. the model selection or per-scenario
        scores (``benchmarks.ship``).
    task : dict, optional
        ``gym.make`` keywords of the card's evaluation, for a run whose record cannot rebuild its task
        (its env keywords held a ``plant`` object, recorded as a string: a scenario's agent,
        ``benchmarks.disturbance_agents``). Default: :func:`task_env_kwargs` of the run's env keywords.
        The card records them JSON-safe (a plant as its ``str``).
    """
    check_file_name(name, "name")  # dest/NAME.zip and NAME.json
    run_dir = Path(run_dir)
    record = read_run(run_dir)
    model_path, stats = resolve_model_files(run_dir if model is None else model)
    target = dest / f"{name}.zip"
    if target.exists() and not force:
        raise FileExistsError(f"{target} exists; pass --force to replace it")
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model_path, target)
    if stats is not None:
        shutil.copyfile(stats, stats_path_for(target))
    env_kwargs = record.get("env_kwargs") or {}
    task = task_env_kwargs(env_kwargs) if task is None else dict(task)
    task_json = json.loads(json.dumps(to_jsonable(task), default=str))
    frame_stack = int(record.get("frame_stack", 1))  # the card carries it (agents.load.frame_stack_of)
    costs = evaluate_cost(load_policy(target, frame_stack=frame_stack), episodes, TEST_SEED0, task)
    card: dict[str, Any] = {
        "name": name, "algo": record.get("algo"), "env_id": ENV_ID, "env_kwargs": env_kwargs,
        "randomized": any(k in env_kwargs for k in RANDOMIZATION_KEYS), "task_env_kwargs": task_json,
        "command": record.get("command"), "seed": record.get("seed"),
        "timesteps": (record.get("result") or {}).get("timesteps"), "source_model": model_path.name,
        "hyperparams": record.get("hyperparams"), "frame_stack": frame_stack,
        "bc": _short_bc(record.get("bc") or (record.get("result") or {}).get("bc")),
        "dagger": _short_dagger(record),
        "versions": record.get("versions"), "commit": record.get("commit"),
        "eval": {"seeds": [TEST_SEED0, TEST_SEED0 + episodes - 1], "env_kwargs": task_json, "costs": costs,
                 "cost_mean": float(np.mean(costs)), "cost_median": float(np.median(costs))},
    }
    if reference:
        try:
            from agents.bc import make_expert

            ref = evaluate_cost(make_expert(reference, task), episodes, TEST_SEED0, task)
            card["eval"]["reference"] = {"name": reference, "costs": ref, "cost_mean": float(np.mean(ref)),
                                         "ratio_of_means": float(np.mean(costs) / np.mean(ref)),
                                         "wins": int(np.sum(np.array(costs) < np.array(ref)))}
        except (ValueError, ImportError) as exc:
            card["eval"]["reference"] = {"name": reference, "error": str(exc)}
    card.update(extra or {})
    write_json(dest / f"{name}.json", card, force=True, name="name")
    return card


def _short_dagger(record: dict[str, Any]) -> Any:
    """The DAgger summary of an ``agents.dagger`` run (None for other runs)."""
    result = record.get("result") or {}
    if record.get("kind") != "dagger":
        return None
    return {"teacher": result.get("teacher"), "best_iteration": result.get("best_iteration"),
            "validation_cost_mean": result.get("validation_cost_mean"),
            "iterations": result.get("iterations")}


def _short_bc(bc: Any) -> Any:
    if not isinstance(bc, dict):
        return bc
    return {k: v for k, v in bc.items() if k != "losses"}


if __name__ == "__main__":
    from mjs_ism.commands.ship import main

    raise SystemExit(main())
