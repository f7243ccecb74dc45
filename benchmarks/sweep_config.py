"""The configuration of a sweep: schema, validation and expansion into a grid of tasks.

A sweep config is a YAML file (see ``configs/sweep-default.yaml`` and ``docs/sweep.md``)::

    name: default
    output: runs/sweep-default        # the folder of the database, trained models and report
    train:
      scenario: default               # the task the agents train on
      seeds: [0, 1000, 2000]          # training seeds (spaced: PPO's n_envs envs use seed..seed+n_envs-1)
      max_episode_steps: null         # training episode length (null: the env's 1000)
      eval_freq: 10000                # periodic evaluation (learning curves), env steps
      eval_episodes: 5
      expert: ism                     # behaviour-cloning expert
      bc_episodes: 16
      bc_epochs: 30
      agents:
        - {label: ppo, algo: ppo, start: scratch, timesteps: 100000}
        - {label: bc, algo: ppo, start: bc, timesteps: 0}      # behaviour cloning only
        - {label: bc+ppo, algo: ppo, start: bc, timesteps: 100000}
        - {label: bc-lq, algo: ppo, start: bc, timesteps: 0, expert: jump-lq}   # another expert
        - {label: sac, algo: sac, start: scratch, timesteps: 20000, params: {learning_starts: 1000}}
    evaluate:
      baselines: [ism, ism-printed, jump-lq, lqr-per-mode, zero]
      scenarios: [default, fast-switching, large-disturbance]
      seeds: {first: 1000000, count: 10}   # or an explicit list
      max_episode_steps: null
      batch_size: 10                  # evaluation seeds per task
      transient: 2.0
    report:
      references: [ism, jump-lq]
      n_boot: 2000
      level: 0.95
      seed: 0

Everything is checked by :func:`load_config` / :func:`parse_config` before any work starts: unknown
keys, algorithms, scenarios and policies, and negative or non-integer budgets are refused with a
ValueError/TypeError that names the bad value and what was expected.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

__all__ = [
    "STARTS",
    "AgentRun",
    "SweepConfig",
    "TaskSpec",
    "expand",
    "load_config",
    "parse_config",
]

STARTS = ("scratch", "bc")
EVAL_SEED0 = 1_000_000  # agents train below it (the project's convention, see benchmarks.compare)
VALIDATION_SEED0 = 2_000_000  # first seed of the periodic evaluations in training (agents.train.EVAL_SEED)
VALIDATION = "validation"  # results-scenario name of the references' runs on the validation seeds
_LABEL_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.+-")


# ------------------------------------------------------------------------------------ dataclasses
@dataclass(frozen=True)
class AgentRun:
    """One row of ``train.agents``: an algorithm, how it starts, and its budget.

    Attributes
    ----------
    label : str
        Name in tables and folders (letters, digits, ``_ . + -``).
    algo : str
        ``ppo``, ``sac`` or ``td3`` (:data:`agents.config.ALGOS`).
    start : str
        ``scratch`` (random initialization) or ``bc`` (behaviour cloning from ``train.expert`` first;
        PPO only).
    timesteps : int
        RL env steps after the start; 0 means behaviour cloning only (``start: bc``).
    params : dict
        Hyperparameter overrides, in the format of ``agents/hyperparams/<algo>.yml``.
    n_envs : int or None
        Parallel training envs (None: the hyperparameter file's).
    eval_freq : int or None
        Periodic-evaluation interval of this run, env steps (None: ``train.eval_freq``).
    expert : str or None
        Baseline this run's ``bc`` start imitates (None: ``train.expert``).
    """

    label: str
    algo: str
    start: str
    timesteps: int
    params: dict[str, Any] = field(default_factory=dict)
    n_envs: int | None = None
    eval_freq: int | None = None
    expert: str | None = None


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep configuration (see the module docstring for the YAML form).

    Attributes
    ----------
    name : str
        Name of the sweep (report title).
    output : Path
        Folder of ``sweep.db``, ``runs/`` (trained models) and the report.
    train_scenario : str
        Scenario the agents train on.
    train_seeds : tuple of int
        Training seeds; every agent run is repeated for each.
    train_max_episode_steps : int or None
        Training episode length (None: the env's default).
    eval_freq, eval_episodes : int
        Periodic evaluation during training (learning curves): every ``eval_freq`` env steps, on
        ``eval_episodes`` fixed validation seeds (0 disables it).
    expert : str
        Baseline the ``bc`` start imitates.
    bc_episodes, bc_epochs : int
        Behaviour-cloning data and epochs.
    agents : tuple of AgentRun
        The agent runs.
    baselines : tuple of str
        Model-based policies evaluated (policy specs: baseline names or ``module:callable``).
    scenarios : tuple of str
        Evaluation scenarios (:data:`benchmarks.scenarios.SCENARIOS`).
    eval_seeds : tuple of int
        Held-out evaluation seeds, shared by every policy and scenario (paired comparison).
    eval_max_episode_steps : int or None
        Evaluation episode length (None: the env's default).
    batch_size : int
        Evaluation seeds per task (run in lockstep, one predict call per step).
    transient : float
        Length of the initial transient, s: the split of cost and the "after transient" metrics.
    references : tuple of str
        Policies the ratios are taken against (baseline labels).
    n_boot, level, report_seed : int, float, int
        Bootstrap resamples, confidence level and the bootstrap's seed.
    raw : dict
        The parsed YAML, for the record.
    """

    name: str
    output: Path
    train_scenario: str
    train_seeds: tuple[int, ...]
    train_max_episode_steps: int | None
    eval_freq: int
    eval_episodes: int
    expert: str
    bc_episodes: int
    bc_epochs: int
    agents: tuple[AgentRun, ...]
    baselines: tuple[str, ...]
    scenarios: tuple[str, ...]
    eval_seeds: tuple[int, ...]
    eval_max_episode_steps: int | None
    batch_size: int
    transient: float
    references: tuple[str, ...]
    n_boot: int
    level: float
    report_seed: int
    raw: dict[str, Any] = field(default_factory=dict, compare=False)

    def policy_labels(self) -> list[str]:
        """Agent labels then baseline labels, the order of every table."""
        return [a.label for a in self.agents] + [baseline_label(b) for b in self.baselines]


@dataclass(frozen=True)
class TaskSpec:
    """One unit of work: a training run or an evaluation batch (JSON-serializable).

    Attributes
    ----------
    key : str
        Unique, stable name: ``train/<label>/seed<s>`` or ``eval/<label>/<seed or ->/<scenario>/<batch>``.
    kind : str
        ``"train"`` or ``"eval"``.
    spec : dict
        What the worker needs (see :mod:`benchmarks.sweep`).
    deps : tuple of str
        Keys of tasks that must be done first (the training run of an evaluated agent).
    """

    key: str
    kind: str
    spec: dict[str, Any]
    deps: tuple[str, ...] = ()

    def spec_json(self) -> str:
        return json.dumps(self.spec, sort_keys=True)


# ------------------------------------------------------------------------------------ validation
def _where(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _mapping(value: Any, path: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{path or 'config'}: expected a mapping, got {type(value).__name__} {value!r}")
    return dict(value)


def _check_keys(data: Mapping[str, Any], allowed: set[str], path: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(
            f"{path or 'config'}: unknown key(s) {unknown}; expected keys among {sorted(allowed)}"
        )


def _int(value: Any, path: str, low: int | None = 0, allow_none: bool = False) -> Any:
    if value is None and allow_none:
        return None
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        kind = "an int or null" if allow_none else "an int"
        raise TypeError(f"{path}: expected {kind}, got {value!r}")
    if low is not None and value < low:
        raise ValueError(f"{path}: expected an int >= {low}, got {value}")
    return value


def _float(
    value: Any, path: str, low: float = 0.0, high: float | None = None, open_low: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{path}: expected a number, got {value!r}")
    v = float(value)
    bad = not math.isfinite(v) or v < low or (open_low and v == low) or (high is not None and v >= high)
    if bad:
        rng = f"{'>' if open_low else '>='} {low}" + (f" and < {high}" if high is not None else "")
        raise ValueError(f"{path}: expected a finite number {rng}, got {value!r}")
    return v


def _str(value: Any, path: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise TypeError(f"{path}: expected a non-empty string, got {value!r}")
    return value.strip()


def _label(value: Any, path: str) -> str:
    text = _str(value, path)
    if not set(text) <= _LABEL_CHARS:
        raise ValueError(f"{path}: expected letters, digits and '_.+-' only, got {text!r}")
    return text


def _str_list(value: Any, path: str) -> list[str]:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise TypeError(f"{path}: expected a list of strings, got {value!r}")
    out = [_str(v, f"{path}[{i}]") for i, v in enumerate(value)]
    dup = sorted({v for v in out if out.count(v) > 1})
    if dup:
        raise ValueError(f"{path}: duplicate entries {dup}")
    return out


def _seeds(value: Any, path: str) -> list[int]:
    if isinstance(value, Mapping):
        data = dict(value)
        _check_keys(data, {"first", "count"}, path)
        first = _int(data.get("first", EVAL_SEED0), f"{path}.first", 0)
        count = _int(data.get("count"), f"{path}.count", 1)
        return list(range(first, first + count))
    if isinstance(value, (list, tuple)):
        seeds = [_int(v, f"{path}[{i}]", 0) for i, v in enumerate(value)]
        if not seeds:
            raise ValueError(f"{path}: expected at least one seed")
        dup = sorted({s for s in seeds if seeds.count(s) > 1})
        if dup:
            raise ValueError(f"{path}: duplicate seeds {dup}")
        return seeds
    raise TypeError(f"{path}: expected a list of ints or {{first: int, count: int}}, got {value!r}")


def baseline_label(spec: str) -> str:
    """The label of a baseline spec: ``LABEL=SPEC`` gives LABEL, otherwise the spec itself."""
    head, sep, _ = spec.partition("=")
    return head if sep and set(head) <= _LABEL_CHARS else spec


def _known_algos() -> tuple[str, ...]:
    from agents.config import ALGOS  # numpy and yaml only: no torch at import

    return tuple(ALGOS)


def _parse_agent(data: Any, path: str, algos: tuple[str, ...]) -> AgentRun:
    d = _mapping(data, path)
    _check_keys(d, {"label", "algo", "start", "timesteps", "params", "n_envs", "eval_freq", "expert"}, path)
    algo = _str(d.get("algo"), f"{path}.algo").lower()
    if algo not in algos:
        raise ValueError(f"{path}.algo: unknown algorithm {algo!r}; expected one of {list(algos)}")
    start = _str(d.get("start", "scratch"), f"{path}.start")
    if start not in STARTS:
        raise ValueError(f"{path}.start: expected one of {list(STARTS)}, got {start!r}")
    if start == "bc" and algo != "ppo":
        raise ValueError(f"{path}.start: the bc warm start is implemented for ppo only, got algo {algo!r}")
    if "timesteps" not in d:
        raise ValueError(f"{path}.timesteps: missing (env steps of RL training, an int >= 0)")
    steps = d["timesteps"]
    if isinstance(steps, float) and steps.is_integer():
        steps = int(steps)
    timesteps = _int(steps, f"{path}.timesteps", 0)
    if timesteps == 0 and start != "bc":
        raise ValueError(
            f"{path}.timesteps: 0 is only meaningful with start: bc (behaviour cloning only); "
            f"got start {start!r}"
        )
    label = _label(d.get("label", f"{'bc+' if start == 'bc' and timesteps else ''}{algo}"), f"{path}.label")
    params = _mapping(d.get("params"), f"{path}.params")
    n_envs = _int(d.get("n_envs"), f"{path}.n_envs", 1, allow_none=True)
    eval_freq = _int(d.get("eval_freq"), f"{path}.eval_freq", 0, allow_none=True)
    expert = None if d.get("expert") is None else _str(d["expert"], f"{path}.expert")
    if expert is not None and start != "bc":
        raise ValueError(f"{path}.expert: only meaningful with start: bc, got start {start!r}")
    return AgentRun(label, algo, start, timesteps, params, n_envs, eval_freq, expert)


def parse_config(data: Any, base: Path | None = None) -> SweepConfig:
    """Validate a parsed YAML mapping and return the :class:`SweepConfig`.

    Parameters
    ----------
    data : mapping
        The YAML content.
    base : Path, optional
        Unused for now: relative ``output`` paths are relative to the working directory, as every
        other output folder of ``mjs-ism``.

    Raises
    ------
    ValueError, TypeError
        Anything invalid, with the path of the key (``train.agents[1].algo``) and what was expected.
    """
    from benchmarks.policies import parse_policy_spec
    from benchmarks.scenarios import SCENARIOS

    top = _mapping(data, "")
    _check_keys(top, {"name", "output", "train", "evaluate", "report"}, "")
    name = _label(top.get("name", "sweep"), "name")
    output = Path(_str(top.get("output", f"runs/sweep-{name}"), "output"))

    tr = _mapping(top.get("train"), "train")
    _check_keys(
        tr,
        {
            "scenario",
            "seeds",
            "max_episode_steps",
            "eval_freq",
            "eval_episodes",
            "expert",
            "bc_episodes",
            "bc_epochs",
            "agents",
        },
        "train",
    )
    train_scenario = _str(tr.get("scenario", "default"), "train.scenario")
    if train_scenario not in SCENARIOS:
        raise ValueError(
            f"train.scenario: unknown scenario {train_scenario!r}; expected one of {sorted(SCENARIOS)}"
        )
    agents_raw = tr.get("agents", [])
    if not isinstance(agents_raw, (list, tuple)):
        raise TypeError(f"train.agents: expected a list of mappings, got {agents_raw!r}")
    algos = _known_algos()
    agents = [_parse_agent(a, f"train.agents[{i}]", algos) for i, a in enumerate(agents_raw)]
    train_seeds = _seeds(tr.get("seeds", [0]), "train.seeds")
    if max(train_seeds) >= EVAL_SEED0:
        raise ValueError(
            f"train.seeds: expected seeds below {EVAL_SEED0} (the evaluation seeds start there), "
            f"got {max(train_seeds)}"
        )
    train_max = _int(tr.get("max_episode_steps"), "train.max_episode_steps", 1, allow_none=True)
    eval_freq = _int(tr.get("eval_freq", 10_000), "train.eval_freq", 0)
    eval_episodes = _int(tr.get("eval_episodes", 5), "train.eval_episodes", 1)
    expert = _str(tr.get("expert", "ism"), "train.expert")
    bc_episodes = _int(tr.get("bc_episodes", 16), "train.bc_episodes", 1)
    bc_epochs = _int(tr.get("bc_epochs", 30), "train.bc_epochs", 1)

    ev = _mapping(top.get("evaluate"), "evaluate")
    _check_keys(
        ev, {"baselines", "scenarios", "seeds", "max_episode_steps", "batch_size", "transient"}, "evaluate"
    )
    baselines = _str_list(ev.get("baselines", []), "evaluate.baselines")
    needs_expert = any(a.start == "bc" and a.expert is None for a in agents)
    checks = [(f"evaluate.baselines[{i}]", b) for i, b in enumerate(baselines)]
    checks += [("train.expert", expert)] if needs_expert else []
    checks += [(f"train.agents[{i}].expert", a.expert) for i, a in enumerate(agents) if a.expert is not None]
    for where, spec in checks:
        try:
            parse_policy_spec(spec)
        except (ValueError, TypeError, FileNotFoundError) as exc:
            raise ValueError(f"{where}: unknown policy {spec!r}: {exc}") from exc
    scenarios = _str_list(ev.get("scenarios", ["default"]), "evaluate.scenarios")
    for i, sc in enumerate(scenarios):
        if sc not in SCENARIOS:
            raise ValueError(
                f"evaluate.scenarios[{i}]: unknown scenario {sc!r}; expected one of {sorted(SCENARIOS)}"
            )
    if not scenarios:
        raise ValueError("evaluate.scenarios: expected at least one scenario")
    eval_seeds = _seeds(ev.get("seeds", {"first": EVAL_SEED0, "count": 10}), "evaluate.seeds")
    if min(eval_seeds) < EVAL_SEED0:
        raise ValueError(
            f"evaluate.seeds: expected held-out seeds >= {EVAL_SEED0} (agents train below it), "
            f"got {min(eval_seeds)}"
        )
    eval_max = _int(ev.get("max_episode_steps"), "evaluate.max_episode_steps", 1, allow_none=True)
    batch_size = _int(ev.get("batch_size", 10), "evaluate.batch_size", 1)
    transient = _float(ev.get("transient", 2.0), "evaluate.transient", 0.0)

    labels = [a.label for a in agents] + [baseline_label(b) for b in baselines]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise ValueError(
            f"policy labels must be distinct across train.agents and evaluate.baselines; repeated: {dup}"
        )
    if not labels:
        raise ValueError("nothing to evaluate: train.agents and evaluate.baselines are both empty")

    rp = _mapping(top.get("report"), "report")
    _check_keys(rp, {"references", "n_boot", "level", "seed"}, "report")
    base_labels = [baseline_label(b) for b in baselines]
    references = _str_list(
        rp.get("references", [b for b in ("ism", "jump-lq") if b in base_labels]), "report.references"
    )
    for i, ref in enumerate(references):
        if ref not in base_labels:
            raise ValueError(
                f"report.references[{i}]: {ref!r} is not an evaluated baseline; expected one of "
                f"{base_labels} (ratios are taken against a model-based policy)"
            )
    n_boot = _int(rp.get("n_boot", 2000), "report.n_boot", 1)
    level = _float(rp.get("level", 0.95), "report.level", 0.0, 1.0, open_low=True)
    report_seed = _int(rp.get("seed", 0), "report.seed", 0)

    return SweepConfig(
        name,
        output,
        train_scenario,
        tuple(train_seeds),
        train_max,
        eval_freq,
        eval_episodes,
        expert,
        bc_episodes,
        bc_epochs,
        tuple(agents),
        tuple(baselines),
        tuple(scenarios),
        tuple(eval_seeds),
        eval_max,
        batch_size,
        transient,
        tuple(references),
        n_boot,
        level,
        report_seed,
        raw=json.loads(json.dumps(top, default=str)),
    )


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep YAML file (FileNotFoundError, ValueError, TypeError)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"sweep config: no file {str(p)!r}")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"sweep config {p}: not valid YAML: {exc}") from exc
    return parse_config(data, p.parent)


# ------------------------------------------------------------------------------------ expansion
def train_key(label: str, seed: int) -> str:
    return f"train/{label}/seed{seed}"


def run_dir_name(label: str, seed: int) -> str:
    """Folder (under ``<output>/runs``) of one training run."""
    return f"{label}-seed{seed}"


def expand(config: SweepConfig) -> list[TaskSpec]:
    """The grid: one training task per (agent run, training seed), then one evaluation task per
    (policy, training seed for agents, scenario, batch of evaluation seeds).

    Evaluation tasks of an agent depend on its training task. Keys are stable, so a rerun of the
    same config finds the tasks it has already done.
    """
    from benchmarks.scenarios import SCENARIOS

    tasks: list[TaskSpec] = []
    train_env_kwargs = dict(SCENARIOS[config.train_scenario].env_kwargs)
    if config.train_max_episode_steps is not None:
        train_env_kwargs["max_episode_steps"] = config.train_max_episode_steps
    batches = [
        list(config.eval_seeds[i : i + config.batch_size])
        for i in range(0, len(config.eval_seeds), config.batch_size)
    ]
    for a in config.agents:
        for seed in config.train_seeds:
            spec = {
                "label": a.label,
                "algo": a.algo,
                "start": a.start,
                "timesteps": a.timesteps,
                "seed": seed,
                "params": a.params,
                "n_envs": a.n_envs,
                "env_kwargs": train_env_kwargs,
                "expert": config.expert if a.expert is None else a.expert,
                "bc_episodes": config.bc_episodes,
                "bc_epochs": config.bc_epochs,
                "eval_freq": config.eval_freq if a.eval_freq is None else a.eval_freq,
                "eval_episodes": config.eval_episodes,
                "run_dir": run_dir_name(a.label, seed),
            }
            tasks.append(TaskSpec(train_key(a.label, seed), "train", spec))
    common = {"max_steps": config.eval_max_episode_steps, "transient": config.transient}
    for sc in config.scenarios:
        for a in config.agents:
            for seed in config.train_seeds:
                for b, seeds in enumerate(batches):
                    spec = {
                        "label": a.label,
                        "policy_kind": "agent",
                        "target": run_dir_name(a.label, seed),
                        "train_seed": seed,
                        "scenario": sc,
                        "seeds": seeds,
                        **common,
                    }
                    tasks.append(
                        TaskSpec(
                            f"eval/{a.label}/seed{seed}/{sc}/b{b}", "eval", spec, (train_key(a.label, seed),)
                        )
                    )
        for spec_text in config.baselines:
            label = baseline_label(spec_text)
            for b, seeds in enumerate(batches):
                spec = {
                    "label": label,
                    "policy_kind": "baseline",
                    "target": spec_text,
                    "train_seed": None,
                    "scenario": sc,
                    "seeds": seeds,
                    **common,
                }
                tasks.append(TaskSpec(f"eval/{label}/-/{sc}/b{b}", "eval", spec))
    # The references on the validation seeds and episode length of the training runs' periodic
    # evaluations: the horizontal lines of the learning-curve figure, on the same episodes as the curves.
    if any(t.kind == "train" and t.spec["timesteps"] > 0 and t.spec["eval_freq"] > 0 for t in tasks):
        seeds = list(range(VALIDATION_SEED0, VALIDATION_SEED0 + config.eval_episodes))
        for ref in config.references:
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
