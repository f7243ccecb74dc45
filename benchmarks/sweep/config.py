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
from mjs_env._checks import as_bool, as_float
from mjs_env.jsonio import to_jsonable
from mjs_env.protocol import MAX_EPISODE_STEPS, TEST_SEED0, TEST_SEEDS, TRAIN_SEEDS
from mjs_env.scenario import Scenario
from mjs_env.yamlio import read_yaml

__all__ = ["AgentRun", "baseline_label", "check_params", "load_config", "parse_config", "STARTS",
           "SweepConfig", "VALIDATION", "YARDSTICK_REFERENCE"]

STARTS = ("scratch", "bc", "dagger")
# Keyword arguments of the SB3 constructor that the training code sets itself: not hyperparameters.
RESERVED_PARAMS = ("env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model")
# report.references entry that means, in each scenario, the scenario's causal yardstick (jump-lqg, or
# jump-lqg-hidden where the mode is hidden: benchmarks.yardsticks), as mjs-ism bench scores.
YARDSTICK_REFERENCE = "yardstick"


# ------------------------------------------------------------------------------------ dataclasses
@dataclass(frozen=True)
class AgentRun:
    """One row of ``train.agents``: an algorithm, how it starts, and its budget.

    Attributes
    ----------
    label : str
        Name in tables and folders (letters, digits, ``_ . + -``).
    algo : str
        ``ppo``, ``sac`` or ``td3`` (:data:`agents.hyperparameters.ALGOS`).
    start : str
        ``scratch`` (random initialization), ``bc`` (behaviour cloning from ``train.expert`` first;
        PPO only) or ``dagger`` (a DAgger student of the expert, :mod:`agents.dagger`, then PPO
        from it if ``timesteps`` > 0; ``observe_mode: false``).
    timesteps : int
        RL env steps after the start; 0 means imitation only (``start: bc`` or ``dagger``).
    params : dict
        Hyperparameter overrides, in the format of ``agents/hyperparams/<algo>.yml``.
    n_envs : int or None
        Parallel training envs (None: the hyperparameter file's).
    validation_freq : int or None
        Periodic-evaluation interval of this run, env steps, on the validation seeds (YAML
        ``eval_freq``; None: ``train.eval_freq``).
    expert : str or None
        Baseline this run's ``bc``/``dagger`` start imitates (None: ``train.expert``).
    hyperparams : str or None
        rl-zoo3 YAML of the run (absolute path; None: ``agents/hyperparams``); ``params`` go on top.
    randomize : bool
        Train on randomized episodes (:data:`benchmarks.ship.RANDOMIZED_ENV_KWARGS` on top of the
        training scenario); the learning curve stays on the training scenario itself.
    observe_mode : bool
        False: the run's envs hide the mode (training, learning curve); such an agent is evaluated
        on the scenarios that hide it (``mode-hidden``) and is n/a on the others.
    frame_stack : int
        Observations stacked for the policy (1: none).
    residual : str or None
        PPO only, ``start: scratch``: a baseline the agent learns a residual on (:mod:`agents.residual`).
    bc_episodes, bc_epochs : int or None
        Imitation data and epochs of this run (None: ``train.bc_episodes`` / ``train.bc_epochs``;
        for ``dagger``: episodes per iteration and epochs per fit).
    bc_value_warmup : int
        Env steps with the actor frozen while the critic fits the clone (``start: bc``) or the
        residual's expert (``residual``) before PPO.
    bc_log_std : float or None
        PPO's log_std after cloning (None: chosen on the cloning data, ``agents.bc.choose_log_std``).
    dagger_iterations : int
        DAgger rounds after the first cloning (``start: dagger``).
    freeze_obs_stats : bool
        ``start: dagger`` with PPO steps: PPO keeps the student's observation statistics
        (``agents.train.TrainConfig.freeze_obs_stats``).
    """

    label: str
    algo: str
    start: str
    timesteps: int
    params: dict[str, Any] = field(default_factory=dict)
    n_envs: int | None = None
    validation_freq: int | None = None
    expert: str | None = None
    hyperparams: str | None = None
    randomize: bool = False
    observe_mode: bool = True
    frame_stack: int = 1
    residual: str | None = None
    bc_episodes: int | None = None
    bc_epochs: int | None = None
    bc_value_warmup: int = 0
    bc_log_std: float | None = None
    dagger_iterations: int = 6
    freeze_obs_stats: bool = False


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


def check_params(algo: str, params: dict[str, Any], path: str, hyperparams: str | None = None) -> None:
    """Refuse hyperparameters that ``algo`` does not take, before any training starts.

    The overrides go through ``agents.hyperparameters.load_hyperparams`` (as in training), which splits off
    rl-zoo3's own keys and checks their values; what remains is passed to the SB3 constructor, so
    each remaining key must be one of its parameters. Needs torch and SB3 (imported here, lazily);
    without them no agent can train, and the check is left to the run.
    """
    if not params and hyperparams is None:
        return
    for key in RESERVED_PARAMS:
        if key in params:
            raise ValueError(f"{path}.{key}: set by the sweep (training seeds, envs, device), "
                             "not a hyperparameter; remove it")
    if "n_timesteps" in params:  # rl-zoo3's budget key would be silently overridden by timesteps
        raise ValueError(f"{path}.n_timesteps: the budget of a sweep's agent is its timesteps key, "
                         "not a hyperparameter; remove it")
    try:
        import stable_baselines3

        from agents.hyperparameters import load_hyperparams
    except ImportError:  # the RL extra is missing: no training can run, the check is moot
        return
    try:
        hp = load_hyperparams(algo, hyperparams, overrides=params)
    except (ValueError, TypeError) as exc:
        raise (TypeError if isinstance(exc, TypeError) else ValueError)(f"{path}: {exc}") from exc
    cls = getattr(stable_baselines3, algo.upper())
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self", "policy", *RESERVED_PARAMS}
    unknown = sorted(k for k in hp.algo_kwargs if k not in accepted and k in params)
    if unknown:
        raise ValueError(
            f"{path}: unknown hyperparameter(s) {unknown} for {algo} ({cls.__name__} takes "
            f"{sorted(accepted)}, plus rl-zoo3's n_timesteps, policy, n_envs, normalize, noise_type, "
            "noise_std)"
        )


_AGENT_KEYS = {"label", "algo", "start", "timesteps", "params", "n_envs", "eval_freq", "expert",
               "hyperparams", "randomize", "observe_mode", "frame_stack", "residual", "bc_episodes",
               "bc_epochs", "bc_value_warmup", "bc_log_std", "dagger_iterations", "freeze_obs_stats"}


def _hyperparams_path(value: Any, path: str, base: Path | None) -> str | None:
    """An agent's ``hyperparams`` file, relative to the config's folder, as an absolute path."""
    if value is None:
        return None
    p = Path(read_str(value, path))
    if not p.is_absolute():
        p = (base or Path.cwd()) / p
    if not p.is_file():
        raise FileNotFoundError(f"{path}: no file {str(p)!r} (paths are relative to the config file)")
    return str(p.resolve())


def _frame_stack(value: Any, path: str) -> int:
    """The stack size as training checks it (one validator: :func:`agents.frame_stack.check_frame_stack`)."""
    from agents.frame_stack import check_frame_stack  # numpy only: no torch at import

    return check_frame_stack(value, path)


def _check_start(run: AgentRun, d: Mapping[str, Any], path: str) -> None:
    """The combinations of start, algorithm, budget and agent keys that a run can carry out."""
    if run.start in ("bc", "dagger") and run.algo != "ppo":
        what = "bc warm start" if run.start == "bc" else "dagger start"
        raise ValueError(f"{path}.start: the {what} is implemented for ppo only, got algo {run.algo!r}")
    if run.timesteps == 0 and run.start == "scratch":
        raise ValueError(f"{path}.timesteps: 0 is only meaningful with start: bc or dagger (imitation "
                         "only); got start 'scratch'")
    if run.start == "dagger":
        if run.observe_mode:
            raise ValueError(f"{path}.observe_mode: DAgger trains a student that does not see the mode; "
                             "expected observe_mode: false")
    if run.expert is not None and run.start == "scratch":
        raise ValueError(f"{path}.expert: only meaningful with start: bc or dagger, got start 'scratch'")
    for key in ("bc_episodes", "bc_epochs"):
        if key in d and run.start == "scratch":
            raise ValueError(f"{path}.{key}: only meaningful with start: bc or dagger, got start 'scratch'")
    if "dagger_iterations" in d and run.start != "dagger":
        raise ValueError(f"{path}.dagger_iterations: only meaningful with start: dagger, got start "
                         f"{run.start!r}")
    imitated_then_ppo = run.start in ("bc", "dagger") and run.timesteps > 0
    if "bc_log_std" in d and not imitated_then_ppo:
        raise ValueError(f"{path}.bc_log_std: PPO's log_std after cloning; only meaningful with start: bc "
                         "or dagger and timesteps > 0")
    if run.bc_value_warmup and not (imitated_then_ppo or (run.timesteps > 0 and run.residual)):
        raise ValueError(f"{path}.bc_value_warmup: the critic's warm-up before PPO; only meaningful with "
                         "timesteps > 0 and start: bc or dagger, or a residual")
    if run.freeze_obs_stats and not (run.start == "dagger" and run.timesteps > 0):
        raise ValueError(f"{path}.freeze_obs_stats: keeps the DAgger student's statistics during PPO; "
                         "only meaningful with start: dagger and timesteps > 0")
    if run.bc_value_warmup >= max(run.timesteps, 1):
        raise ValueError(f"{path}.bc_value_warmup: expected fewer steps than timesteps "
                         f"({run.timesteps}), got {run.bc_value_warmup}")
    if run.residual is not None:
        if run.algo != "ppo" or run.start != "scratch":
            raise ValueError(f"{path}.residual: a residual agent is a PPO agent that starts from its "
                             f"expert itself; expected algo ppo and start scratch, got {run.algo!r} "
                             f"and {run.start!r}")
        if run.frame_stack != 1:
            raise ValueError(f"{path}.residual: not with frame stacking; expected frame_stack 1, got "
                             f"{run.frame_stack}")
    if run.start == "dagger" and run.randomize:
        raise ValueError(f"{path}.randomize: not implemented for a dagger start")


def _parse_agent(data: Any, path: str, algos: tuple[str, ...], base: Path | None = None) -> AgentRun:
    d = read_mapping(data, path)
    check_fields(d, _AGENT_KEYS, path)
    algo = read_str(d.get("algo"), f"{path}.algo").lower()
    if algo not in algos:
        raise ValueError(f"{path}.algo: unknown algorithm {algo!r}; expected one of {list(algos)}")
    start = read_str(d.get("start", "scratch"), f"{path}.start")
    if start not in STARTS:
        raise ValueError(f"{path}.start: expected one of {list(STARTS)}, got {start!r}")
    if "timesteps" not in d:
        raise ValueError(f"{path}.timesteps: missing (env steps of RL training, an int >= 0)")
    timesteps = read_int(d["timesteps"], f"{path}.timesteps", 0)
    default_label = f"{'bc+' if start == 'bc' and timesteps else ''}{algo}"
    label = read_label(d.get("label", default_label), f"{path}.label")
    log_std = d.get("bc_log_std")
    run = AgentRun(
        label, algo, start, timesteps,
        params=read_mapping(d.get("params"), f"{path}.params"),
        n_envs=read_int(d.get("n_envs"), f"{path}.n_envs", 1, allow_none=True),
        validation_freq=read_int(d.get("eval_freq"), f"{path}.eval_freq", 0, allow_none=True),
        expert=None if d.get("expert") is None else read_str(d["expert"], f"{path}.expert"),
        hyperparams=_hyperparams_path(d.get("hyperparams"), f"{path}.hyperparams", base),
        randomize=as_bool(f"{path}.randomize", d.get("randomize", False)),
        observe_mode=as_bool(f"{path}.observe_mode", d.get("observe_mode", True)),
        frame_stack=_frame_stack(d.get("frame_stack", 1), f"{path}.frame_stack"),
        residual=None if d.get("residual") is None else read_str(d["residual"], f"{path}.residual"),
        bc_episodes=read_int(d.get("bc_episodes"), f"{path}.bc_episodes", 1, allow_none=True),
        bc_epochs=read_int(d.get("bc_epochs"), f"{path}.bc_epochs", 1, allow_none=True),
        bc_value_warmup=read_int(d.get("bc_value_warmup", 0), f"{path}.bc_value_warmup", 0),
        bc_log_std=None if log_std is None else as_float(f"{path}.bc_log_std", log_std),
        dagger_iterations=read_int(d.get("dagger_iterations", 6), f"{path}.dagger_iterations", 0),
        freeze_obs_stats=as_bool(f"{path}.freeze_obs_stats", d.get("freeze_obs_stats", False)),
    )
    _check_start(run, d, path)
    check_params(algo, run.params, f"{path}.params", run.hyperparams)
    return run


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
    check_fields(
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
    agents = [_parse_agent(a, f"train.agents[{i}]", algos, base) for i, a in enumerate(agents_raw)]
    train_seeds = read_seeds(tr.get("seeds", [0]), "train.seeds")
    _check_below(train_seeds, "train.seeds", "seeds", TRAIN_SEEDS.stop, "the evaluation seeds start there")
    train_max = read_int(tr.get("max_episode_steps"), "train.max_episode_steps", 1, allow_none=True)
    validation_freq = read_int(tr.get("eval_freq", 10_000), "train.eval_freq", 0)
    validation_episodes = read_int(tr.get("eval_episodes", 5), "train.eval_episodes", 1)
    expert = read_str(tr.get("expert", "ism"), "train.expert")
    bc_episodes = read_int(tr.get("bc_episodes", 16), "train.bc_episodes", 1)
    bc_epochs = read_int(tr.get("bc_epochs", 30), "train.bc_epochs", 1)

    ev = read_mapping(top.get("evaluate"), "evaluate")
    check_fields(
        ev,
        {"baselines", "scenarios", "seeds", "max_episode_steps", "batch_size", "transient", "scenario_files",
         "suite", "run_skipped"},
        "evaluate",
    )
    baselines = read_str_list(ev.get("baselines", []), "evaluate.baselines")
    needs_expert = any(a.start in ("bc", "dagger") and a.expert is None for a in agents)
    checks = [(f"evaluate.baselines[{i}]", b) for i, b in enumerate(baselines)]
    checks += [("train.expert", expert)] if needs_expert else []
    checks += [(f"train.agents[{i}].expert", a.expert) for i, a in enumerate(agents) if a.expert is not None]
    checks += [(f"train.agents[{i}].residual", a.residual) for i, a in enumerate(agents)
               if a.residual is not None]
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
        validation_freq,
        validation_episodes,
        expert,
        bc_episodes,
        bc_epochs,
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
