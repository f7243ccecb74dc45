"""The grid of a sweep: a validated config expanded into tasks with stable keys.

One training task per (agent run, training seed); one evaluation task per (policy, training seed for
agents, scenario, batch of evaluation seeds); the references once more on the validation episodes of
the learning curves. Keys are stable, so a rerun of the same config finds the tasks it has done.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from typing import Any

from benchmarks.sweep.agent_rows import AgentRun, train_keys
from benchmarks.sweep.config import VALIDATION, SweepConfig, baseline_label, file_digest
from mjs_env.protocol import VALIDATION_SEED0

__all__ = ["TaskSpec", "config_digest", "expand", "run_dir_name", "train_key"]


@dataclass(frozen=True)
class TaskSpec:
    """One unit of work: a training run or an evaluation batch (JSON-serializable).

    Attributes
    ----------
    key : str
        Unique, stable name: ``train/<label>/seed<s>`` or ``eval/<label>/<seed or ->/<scenario>/<batch>``
        (``b<i>``, or ``s<evaluation seed>`` for a suite task with a plant per seed).
    kind : str
        ``"train"`` or ``"eval"``.
    spec : dict
        What the worker needs (see :mod:`benchmarks.sweep.worker`). An evaluation on a scenario file
        also carries ``scenario_file`` (its absolute path, for the record) and ``scenario_value``, the
        scenario itself (:meth:`mjs_env.scenario.Scenario.to_dict`): the worker reads no file, and an
        edited file is a changed config. A suite task that is not a built-in scenario carries its
        ``scenario_value`` too (for a plant per seed, the seed's scenario, ``<task>@<seed>``), while
        ``scenario`` is the task's name, under which the results are stored.
    deps : tuple of str
        Keys of tasks that must be done first (the training run of an evaluated agent).
    """

    key: str
    kind: str
    spec: dict[str, Any]
    deps: tuple[str, ...] = ()

    def spec_json(self) -> str:
        return json.dumps(self.spec, sort_keys=True)


# ------------------------------------------------------------------------------------ expansion
def _training_envs(a: AgentRun, task: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """``(training env keywords, learning-curve env keywords or None for the same)`` of agent ``a``.

    ``observe_mode: false`` hides the mode in both; ``randomize`` randomizes the training episodes
    only, so that the learning curve, like every agent's, is scored on the training scenario's
    validation episodes (those of the references' lines and of the time to quality).
    """
    env = dict(task)
    if not a.observe_mode:
        env["observe_mode"] = False
    if not a.randomize:
        return env, None
    from benchmarks.ship import RANDOMIZED_ENV_KWARGS

    randomized = {k: list(v) if isinstance(v, tuple) else v for k, v in RANDOMIZED_ENV_KWARGS.items()}
    return {**env, **randomized}, env


def _train_spec(a: AgentRun) -> dict[str, Any]:
    """The spec entries of the agent's training keys: those of role ``spec`` and ``train``, and those of
    role ``extra`` that differ from their defaults (with the hyperparameter file's digest), so that the
    specs (and keys, and the digest of the grid) of the agents of an older config stay as they were;
    ``dagger_iterations`` for a DAgger start."""
    out: dict[str, Any] = {}
    for k in train_keys():
        value = a.train[k.key]
        if k.role != "extra" or value != k.default:
            out[k.key] = value
    if a.train["hyperparams"] is not None:
        out["hyperparams_digest"] = file_digest(a.train["hyperparams"])
    if a.start == "dagger":
        out["dagger_iterations"] = a.dagger_iterations
    return out


def train_key(label: str, seed: int) -> str:
    return f"train/{label}/seed{seed}"


def run_dir_name(label: str, seed: int) -> str:
    """Folder (under ``<output>/runs``) of one training run."""
    return f"{label}-seed{seed}"


def _chunks(config: SweepConfig, scenario: str, batches: list[list[int]]
            ) -> list[tuple[str, list[int], dict[str, Any]]]:
    """``(key suffix, seeds, extra spec entries)`` of the evaluation tasks of one scenario per policy run.

    Batches of ``batch_size`` seeds (suffix ``b<i>``), except for a suite task whose plant is drawn per
    seed: one task per seed (suffix ``s<seed>``) carrying that seed's scenario, so that its designs are
    made for its plant. A suite task that is not the built-in scenario of its name carries its scenario
    as a value, as a scenario file does.
    """
    suite = config.suite
    if suite is None:
        return [(f"b{b}", seeds, {}) for b, seeds in enumerate(batches)]
    if suite.task(scenario).per_seed:
        out = []
        for s in config.test_seeds:
            value = suite.scenario_value(scenario, s)
            out.append((f"s{s}", [s], {"scenario_value": None if value is None else value.to_dict()}))
        return out
    value = suite.scenario_value(scenario)
    extra = {} if value is None else {"scenario_value": value.to_dict()}
    return [(f"b{b}", seeds, extra) for b, seeds in enumerate(batches)]


def expand(config: SweepConfig) -> list[TaskSpec]:
    """The grid: one training task per (agent run, training seed), then one evaluation task per
    (policy, training seed for agents, scenario, batch of evaluation seeds), then the references on
    the validation episodes of the learning curves (if any agent has them).

    Evaluation tasks of an agent depend on its training task. Keys are stable, so a rerun of the
    same config finds the tasks it has already done. With ``evaluate.suite`` the scenarios are the
    suite's tasks (:func:`_chunks`: a plant per seed gives one task per seed), and the baselines a task
    leaves out get no task there.
    """
    from benchmarks.scenarios import SCENARIOS

    tasks: list[TaskSpec] = []
    train_env_kwargs = dict(SCENARIOS[config.train_scenario].env_kwargs)
    if config.train_max_episode_steps is not None:
        train_env_kwargs["max_episode_steps"] = config.train_max_episode_steps
    batches = [
        list(config.test_seeds[i : i + config.batch_size])
        for i in range(0, len(config.test_seeds), config.batch_size)
    ]
    for a in config.agents:
        env_kwargs, eval_env_kwargs = _training_envs(a, train_env_kwargs)
        for seed in config.train_seeds:
            spec = {
                "label": a.label,
                "start": a.start,
                "seed": seed,
                "env_kwargs": env_kwargs,
                "eval_episodes": config.validation_episodes,
                "run_dir": run_dir_name(a.label, seed),
                **_train_spec(a),
            }
            if eval_env_kwargs is not None:
                spec["eval_env_kwargs"] = eval_env_kwargs
            tasks.append(TaskSpec(train_key(a.label, seed), "train", spec))
    for sc in config.scenarios:
        common: dict[str, Any] = {"max_steps": config.test_max_episode_steps, "transient": config.transient}
        path, value = config.scenario_file(sc), config.file_scenario(sc)
        if path is not None and value is not None:
            common.update(scenario_file=path, scenario_value=value.to_dict())
        chunks = _chunks(config, sc, batches)
        for a in config.agents:
            for seed in config.train_seeds:
                for suffix, seeds, extra in chunks:
                    spec = {
                        "label": a.label,
                        "policy_kind": "agent",
                        "target": run_dir_name(a.label, seed),
                        "train_seed": seed,
                        "scenario": sc,
                        "seeds": seeds,
                        **common,
                        **extra,
                    }
                    tasks.append(
                        TaskSpec(
                            f"eval/{a.label}/seed{seed}/{sc}/{suffix}", "eval", spec,
                            (train_key(a.label, seed),),
                        )
                    )
        for spec_text in config.baselines:
            label = baseline_label(spec_text)
            if config.suite is not None and config.suite.skip_reason(label, sc) is not None:
                continue  # left out of this suite task (the summary says why)
            for suffix, seeds, extra in chunks:
                spec = {
                    "label": label,
                    "policy_kind": "baseline",
                    "target": spec_text,
                    "train_seed": None,
                    "scenario": sc,
                    "seeds": seeds,
                    **common,
                    **extra,
                }
                tasks.append(TaskSpec(f"eval/{label}/-/{sc}/{suffix}", "eval", spec))
    # The references on the validation seeds and episode length of the training runs' periodic
    # evaluations: the horizontal lines of the learning-curve figure, on the same episodes as the curves.
    if any(t.kind == "train" and t.spec["timesteps"] > 0 and t.spec["eval_freq"] > 0 for t in tasks):
        seeds = list(range(VALIDATION_SEED0, VALIDATION_SEED0 + config.validation_episodes))
        refs = dict.fromkeys(config.reference_for(r, VALIDATION) for r in config.references)
        for ref in refs:
            target = next(b for b in config.baselines if baseline_label(b) == ref)
            spec = {
                "label": ref,
                "policy_kind": "baseline",
                "target": target,
                "train_seed": None,
                "scenario": config.train_scenario,
                "results_scenario": VALIDATION,
                "seeds": seeds,
                "max_steps": config.train_max_episode_steps,
                "transient": config.transient,
            }
            tasks.append(TaskSpec(f"eval/{ref}/-/{VALIDATION}/b0", "eval", spec))
    return tasks


def config_digest(config: SweepConfig) -> str:
    """Short hash of the expanded grid (what the database records to recognise its config)."""
    text = json.dumps([asdict(t) for t in expand(config)], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
