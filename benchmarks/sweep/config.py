"""The configuration of a sweep: schema and validation (the grid of tasks: :mod:`benchmarks.sweep.grid`).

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
      transient: 2.0                  # s; must be shorter than an evaluation episode
      scenario_files: []              # scenario YAML files (paths relative to this file), evaluated
                                      # like the named scenarios
      suite: null                     # or "1": the tasks of MJS-Bench v1 are the scenarios
      run_skipped: []                 # with a suite: baselines run even where a task skips them
    report:
      references: [ism, jump-lq]
      n_boot: 2000
      level: 0.95
      seed: 0

Everything is checked by :func:`load_config` / :func:`parse_config` before any work starts: unknown
keys, algorithms, hyperparameters, scenarios and policies, negative or non-integer budgets (``3.0``
is not an int, as in ``agents.train``), seeds outside their protocol range and a transient that
does not fit in an evaluation episode are refused with a ValueError/TypeError that names the key
(``train.agents[1].timesteps``), what was expected and what was found.
"""

from __future__ import annotations

import hashlib
import inspect
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.sweep.agent_rows import (
    TRAIN_SECTION_DEFAULTS,
    AgentRun,
    parse_agent,
    read_train_key,
    train_keys,
)
from benchmarks.sweep.fields import (
    LABEL_CHARS,
    check_fields,
    read_float,
    read_int,
    read_label,
    read_mapping,
    read_seeds,
    read_str,
    read_str_list,
)
from benchmarks.sweep.scenario_sources import VALIDATION, SuiteEvaluation, load_scenario_files, parse_suite
from mjs_env.jsonio import to_jsonable
from mjs_env.protocol import MAX_EPISODE_STEPS, TEST_SEED0, TEST_SEEDS, TRAIN_SEEDS
from mjs_env.scenario import Scenario
from mjs_env.yamlio import read_yaml

__all__ = ["baseline_label", "load_config", "parse_config",
           "SweepConfig", "VALIDATION", "YARDSTICK_REFERENCE"]

# report.references entry that means, in each scenario, the scenario's causal yardstick (jump-lqg, or
# jump-lqg-hidden where the mode is hidden: benchmarks.yardsticks), as mjs-ism bench scores.
YARDSTICK_REFERENCE = "yardstick"


# ------------------------------------------------------------------------------------ dataclasses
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
    validation_freq, validation_episodes : int
        Periodic evaluation during training (learning curves): every ``validation_freq`` env steps, on
        ``validation_episodes`` fixed validation seeds (0 disables it; YAML ``train.eval_freq``,
        ``train.eval_episodes``).
    expert : str
        Baseline the ``bc`` start imitates.
    bc_episodes, bc_epochs : int
        Behaviour-cloning data and epochs.
    agents : tuple of AgentRun
        The agent runs.
    baselines : tuple of str
        Model-based policies evaluated (policy specs: baseline names or ``module:callable``).
    scenarios : tuple of str
        Evaluation scenarios: the named ones (:data:`benchmarks.scenarios.SCENARIOS`), then those of
        ``scenario_files``.
    test_seeds : tuple of int
        Held-out test seeds, shared by every policy and scenario (paired comparison; YAML
        ``evaluate.seeds``).
    test_max_episode_steps : int or None
        Test episode length (YAML ``evaluate.max_episode_steps``; None: the env's default).
    batch_size : int
        Evaluation seeds per task (run in lockstep, one predict call per step).
    transient : float
        Length of the initial transient, s: the split of cost and the "after transient" metrics.
    references : tuple of str
        Policies the ratios are taken against (baseline labels).
    n_boot, level, report_seed : int, float, int
        Bootstrap resamples, confidence level and the bootstrap's seed.
    scenario_files : tuple of (str, str)
        ``(scenario name, absolute path)`` of every ``evaluate.scenario_files`` entry.
    yardsticks : tuple of (str, str)
        ``(scenario, baseline label)``: the causal yardstick of each evaluated scenario and of the
        validation episodes (:data:`VALIDATION`), :func:`benchmarks.yardsticks.yardstick_for`'s rule;
        set when ``report.references`` names ``yardstick`` (:data:`YARDSTICK_REFERENCE`).
    file_scenarios : tuple of Scenario
        The :class:`~mjs_env.scenario.Scenario` read from each of those files, in the same order (the
        evaluation tasks carry it as a value: workers never read the files).
    suite : SuiteEvaluation or None
        ``evaluate.suite``: the MJS-Bench version whose tasks are :attr:`scenarios`, and the baselines
        its tasks leave out (:mod:`benchmarks.sweep.scenario_sources`); None without one.
    raw : dict
        The parsed YAML, for the record.
    """

    name: str
    output: Path
    train_scenario: str
    train_seeds: tuple[int, ...]
    train_max_episode_steps: int | None
    validation_freq: int
    validation_episodes: int
    expert: str
    bc_episodes: int
    bc_epochs: int
    agents: tuple[AgentRun, ...]
    baselines: tuple[str, ...]
    scenarios: tuple[str, ...]
    test_seeds: tuple[int, ...]
    test_max_episode_steps: int | None
    batch_size: int
    transient: float
    references: tuple[str, ...]
    n_boot: int
    level: float
    report_seed: int
    scenario_files: tuple[tuple[str, str], ...] = ()
    yardsticks: tuple[tuple[str, str], ...] = ()
    file_scenarios: tuple[Scenario, ...] = ()
    suite: SuiteEvaluation | None = None
    raw: dict[str, Any] = field(default_factory=dict, compare=False)

    def reference_for(self, ref: str, scenario: str) -> str:
        """The baseline label a reference means in ``scenario``: ``yardstick`` is that scenario's."""
        return dict(self.yardsticks)[scenario] if ref == YARDSTICK_REFERENCE else ref

    def policy_labels(self) -> list[str]:
        """Agent labels then baseline labels, the order of every table."""
        return [a.label for a in self.agents] + [baseline_label(b) for b in self.baselines]

    def scenario_file(self, name: str) -> str | None:
        """The file of scenario ``name`` (None for a named scenario)."""
        return dict(self.scenario_files).get(name)

    def file_scenario(self, name: str) -> Scenario | None:
        """The scenario read from the file of scenario ``name`` (None for a named scenario)."""
        return next((s for s in self.file_scenarios if s.name == name), None)


def baseline_label(spec: str) -> str:
    """The label of a baseline spec: ``LABEL=SPEC`` gives LABEL, otherwise the spec itself."""
    head, sep, _ = spec.partition("=")
    return head if sep and set(head) <= LABEL_CHARS else spec


def _known_algos() -> tuple[str, ...]:
    from agents.hyperparameters import ALGOS  # numpy and yaml only: no torch at import

    return tuple(ALGOS)


def _episode_seconds(env_kwargs: Mapping[str, Any], max_steps: int | None) -> tuple[int, float]:
    """``(steps, dt)`` of an evaluation episode: the time limit and the control interval."""
    from mjs_env import MJSISMEnv

    dt_default = inspect.signature(MJSISMEnv.__init__).parameters["dt"].default
    steps = max_steps if max_steps is not None else env_kwargs.get("max_episode_steps", MAX_EPISODE_STEPS)
    return int(steps), float(env_kwargs.get("dt", dt_default))


def parse_config(data: Any, base: Path | None = None) -> SweepConfig:
    """Validate a parsed YAML mapping and return the :class:`SweepConfig`.

    Parameters
    ----------
    data : mapping
        The YAML content.
    base : Path, optional
        The folder of the config file: relative ``evaluate.scenario_files`` are relative to it (None:
        the working directory). Relative ``output`` paths are relative to the working directory, as
        every other output folder of ``mjs-ism``.

    Raises
    ------
    ValueError, TypeError, FileNotFoundError
        Anything invalid, with the path of the key (``train.agents[1].algo``) and what was expected.
    """
    from benchmarks.policies import parse_policy_spec
    from benchmarks.scenarios import SCENARIOS

    top = read_mapping(data, "")
    check_fields(top, {"name", "output", "train", "evaluate", "report"}, "")
    name = read_label(top.get("name", "sweep"), "name")
    output = Path(read_str(top.get("output", f"runs/sweep-{name}"), "output"))

    tr = read_mapping(top.get("train"), "train")
    # The section's training keys are the agent rows' keys of role "train" (their defaults there).
    section_keys = [k for k in train_keys() if k.role == "train"]
    check_fields(tr, {"scenario", "seeds", "max_episode_steps", "eval_episodes", "agents",
                      *(k.key for k in section_keys)}, "train")
    section = {k.key: read_train_key(k, tr.get(k.key, TRAIN_SECTION_DEFAULTS.get(k.key, k.default)),
                                     f"train.{k.key}") for k in section_keys}
    train_scenario = read_str(tr.get("scenario", "default"), "train.scenario")
    if train_scenario not in SCENARIOS:
        raise ValueError(
            f"train.scenario: unknown scenario {train_scenario!r}; expected one of {sorted(SCENARIOS)}"
        )
    if SCENARIOS[train_scenario].plant is not None or SCENARIOS[train_scenario].perturbation:
        # Training runs store their env as JSON keywords: a scenario's own plant would be dropped.
        raise ValueError(f"train.scenario: {train_scenario!r} runs its own plant, which training runs "
                         "cannot carry; train on a scenario of the paper plant (e.g. 'default')")
    agents_raw = tr.get("agents", [])
    if not isinstance(agents_raw, (list, tuple)):
        raise TypeError(f"train.agents: expected a list of mappings, got {agents_raw!r}")
    algos = _known_algos()
    agents = [parse_agent(a, f"train.agents[{i}]", algos, section, base) for i, a in enumerate(agents_raw)]
    train_seeds = read_seeds(tr.get("seeds", [0]), "train.seeds")
    _check_below(train_seeds, "train.seeds", "seeds", TRAIN_SEEDS.stop, "the evaluation seeds start there")
    train_max = read_int(tr.get("max_episode_steps"), "train.max_episode_steps", 1, allow_none=True)
    validation_episodes = read_int(tr.get("eval_episodes", 5), "train.eval_episodes", 1)

    ev = read_mapping(top.get("evaluate"), "evaluate")
    check_fields(
        ev,
        {"baselines", "scenarios", "seeds", "max_episode_steps", "batch_size", "transient", "scenario_files",
         "suite", "run_skipped"},
        "evaluate",
    )
    baselines = read_str_list(ev.get("baselines", []), "evaluate.baselines")
    needs_expert = any(a.start in ("bc", "dagger") and "expert" not in a.given for a in agents)
    checks = [(f"evaluate.baselines[{i}]", b) for i, b in enumerate(baselines)]
    checks += [("train.expert", section["expert"])] if needs_expert else []
    checks += [(f"train.agents[{i}].expert", a.train["expert"]) for i, a in enumerate(agents)
               if "expert" in a.given]
    checks += [(f"train.agents[{i}].residual", a.train["residual"]) for i, a in enumerate(agents)
               if a.train["residual"] is not None]
    for where, spec in checks:
        try:
            parse_policy_spec(spec)
        except (ValueError, TypeError, FileNotFoundError) as exc:
            raise ValueError(f"{where}: unknown policy {spec!r}: {exc}") from exc
    suite = parse_suite(ev, [baseline_label(b) for b in baselines])
    files_given = bool(ev.get("scenario_files"))
    files: list[tuple[str, str, Scenario]] = []
    if suite is not None:  # the suite's tasks (parse_suite refuses files beside them)
        scenarios = list(suite.tasks)
    else:
        scenarios = read_str_list(ev.get("scenarios", [] if files_given else ["default"]),
                                  "evaluate.scenarios")
        for i, sc in enumerate(scenarios):
            if sc not in SCENARIOS:
                raise ValueError(
                    f"evaluate.scenarios[{i}]: unknown scenario {sc!r}; expected one of {sorted(SCENARIOS)}"
                )
        files = load_scenario_files(ev.get("scenario_files", []), base, [*SCENARIOS])
    if not scenarios and not files:
        raise ValueError("evaluate.scenarios: expected at least one scenario")
    default_seeds = {"first": TEST_SEED0, "count": 10} if suite is None else list(suite.suite().seeds)
    test_seeds = read_seeds(ev.get("seeds", default_seeds), "evaluate.seeds")
    if min(test_seeds) < TEST_SEED0:
        raise ValueError(
            f"evaluate.seeds: expected held-out seeds >= {TEST_SEED0} (agents train below it), "
            f"got {min(test_seeds)}"
        )
    # Past the test range lie the validation seeds that chose the agents' best checkpoints.
    _check_below(test_seeds, "evaluate.seeds", "test seeds", TEST_SEEDS.stop,
                 "the validation seeds start there")
    test_max = read_int(ev.get("max_episode_steps"), "evaluate.max_episode_steps", 1, allow_none=True)
    batch_size = read_int(ev.get("batch_size", 10), "evaluate.batch_size", 1)
    transient = read_float(ev.get("transient", 2.0), "evaluate.transient", 0.0)
    # The metrics after the transient need steps after it: an episode no longer than the transient
    # would give nan for every one of them, in every scenario where it happens.
    env_of = [(sc, (SCENARIOS[sc] if suite is None else suite.task(sc).scenario).env_kwargs)
              for sc in scenarios]
    env_of += [(n, s.env_kwargs) for n, _, s in files]
    for sc, env_kwargs in env_of:
        steps, dt = _episode_seconds(env_kwargs, test_max)
        if transient >= steps * dt:
            src = "evaluate.max_episode_steps" if test_max is not None else "the env's time limit"
            raise ValueError(
                f"evaluate.transient: expected less than an evaluation episode, {steps} steps ({src}) x "
                f"dt {dt:g} s = {steps * dt:g} s in scenario {sc!r}, got {transient:g} s; shorten the "
                "transient or lengthen evaluate.max_episode_steps"
            )

    labels = [a.label for a in agents] + [baseline_label(b) for b in baselines]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise ValueError(
            f"policy labels must be distinct across train.agents and evaluate.baselines; repeated: {dup}"
        )
    if not labels:
        raise ValueError("nothing to evaluate: train.agents and evaluate.baselines are both empty")

    rp = read_mapping(top.get("report"), "report")
    check_fields(rp, {"references", "n_boot", "level", "seed"}, "report")
    base_labels = [baseline_label(b) for b in baselines]
    default_refs = [b for b in ("ism", "jump-lq") if b in base_labels]
    references = read_str_list(
        rp.get("references", default_refs if suite is None else [YARDSTICK_REFERENCE, *default_refs]),
        "report.references",
    )
    if suite is not None and references[:1] != [YARDSTICK_REFERENCE]:
        # the suite's aggregate is the ratio to each task's yardstick, as mjs-ism bench scores it
        raise ValueError(f"report.references: with evaluate.suite the first reference scores the suite's "
                         f"aggregate and must be {YARDSTICK_REFERENCE!r}, got {references}")
    yardsticks: list[tuple[str, str]] = []
    if YARDSTICK_REFERENCE in references:
        yardsticks = _yardsticks(env_of, train_scenario)
        missing = sorted({y for _, y in yardsticks} - set(base_labels))
        if missing:
            raise ValueError(
                f"report.references[{references.index(YARDSTICK_REFERENCE)}]: 'yardstick' is each scenario's "
                f"causal yardstick; evaluate.baselines must include {missing} (got {base_labels})"
            )
    for i, ref in enumerate(references):
        if ref not in base_labels and ref != YARDSTICK_REFERENCE:
            raise ValueError(
                f"report.references[{i}]: {ref!r} is not an evaluated baseline; expected one of "
                f"{base_labels} (ratios are taken against a model-based policy)"
            )
    n_boot = read_int(rp.get("n_boot", 2000), "report.n_boot", 1)
    level = read_float(rp.get("level", 0.95), "report.level", 0.0, 1.0, open_low=True)
    report_seed = read_int(rp.get("seed", 0), "report.seed", 0)

    return SweepConfig(
        name,
        output,
        train_scenario,
        tuple(train_seeds),
        train_max,
        section["eval_freq"],
        validation_episodes,
        section["expert"],
        section["bc_episodes"],
        section["bc_epochs"],
        tuple(agents),
        tuple(baselines),
        tuple(scenarios) + tuple(n for n, _, _ in files),
        tuple(test_seeds),
        test_max,
        batch_size,
        transient,
        tuple(references),
        n_boot,
        level,
        report_seed,
        scenario_files=tuple((n, p) for n, p, _ in files),
        yardsticks=tuple(yardsticks),
        file_scenarios=tuple(s for _, _, s in files),
        suite=suite,
        raw=json.loads(json.dumps(to_jsonable(top), default=str)),
    )


def _yardsticks(env_of: list[tuple[str, dict[str, Any]]], train_scenario: str) -> list[tuple[str, str]]:
    """``(scenario, yardstick)`` per evaluated scenario and for the validation episodes (those of the
    training scenario), by what the policies may read (the rule of benchmarks.yardsticks)."""
    from benchmarks.scenarios import SCENARIOS
    from benchmarks.yardsticks import YARDSTICK, YARDSTICK_HIDDEN

    def pick(env_kwargs: dict[str, Any]) -> str:
        return YARDSTICK if env_kwargs.get("observe_mode", True) else YARDSTICK_HIDDEN

    out = [(sc, pick(kw)) for sc, kw in env_of]
    train = SCENARIOS[train_scenario].env_kwargs if train_scenario in SCENARIOS else {}
    return out + [(VALIDATION, pick(dict(train)))]


def _check_below(seeds: list[int], path: str, what: str, stop: int, why: str) -> None:
    """A ValueError unless every seed is below ``stop`` (``why``: what starts there)."""
    if max(seeds) >= stop:
        raise ValueError(f"{path}: expected {what} below {stop} ({why}), got {max(seeds)}")


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep YAML file (FileNotFoundError, ValueError, TypeError)."""
    p = Path(path)
    data = read_yaml(p, lambda f: FileNotFoundError(f"sweep config: no file {str(f)!r}"),
                     lambda f, exc: ValueError(f"sweep config {f}: not valid YAML: {exc}"))
    return parse_config(data, p.resolve().parent)


def file_digest(path: str | Path) -> str:
    """Short SHA-256 of a file's bytes (a scenario file's identity in the task specs)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
