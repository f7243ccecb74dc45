"""``mjs-ism tune``: Optuna hyperparameter search for PPO (SAC, TD3) on MJS-ISM-v0.

Call it as ``tune(TuneConfig(trials=..., timesteps=..., ...))``; every field of :class:`TuneConfig`
is one keyword, checked in ``TuneConfig.__post_init__``.

A trial is a normal training run (:func:`agents.train.train`, its folder ``runs_dir/trial-<n>``)
with the sampled hyperparameters passed as ``params`` overrides of the base YAML. While it trains, a
callback scores the current policy on the *validation* seeds ``validation_seed .. validation_seed +
validation_episodes - 1`` (from 2_000_000, :mod:`mjs_env.protocol`) every ``validation_freq`` env steps and
reports the mean episode cost to Optuna, whose pruner may stop the trial there. The trial's value
is the mean validation cost of its *final* model (``model.zip``, not the best checkpoint), so the
search optimizes what a from-scratch run delivers. Test seeds are never looked at. Trial ``n``
trains on the block of training seeds from ``training_seed(seed + 1000 n)``.

The study lives in Optuna's RDB storage (default ``sqlite:///runs/tune-<algo>.db``): a killed
study started again with the same storage and study name loads its finished trials
(``load_if_exists``) and runs only the trials still missing; ``trials`` is the total of complete and
pruned trials wanted. Ctrl-C or SIGTERM stops the running trial (it is recorded as failed and run
again on resume) and then the study.

This is our own thin loop, not rl-zoo3's ``-optimize``: rl-zoo3 is not a dependency and its
pinned versions do not all match ours; the YAML it writes (:func:`write_hyperparams`) is in
rl-zoo3's format, read by ``mjs-ism train --hyperparams`` and by ``rl_zoo3 train -conf``.
"""

from __future__ import annotations

import datetime
import math
import signal
import time
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import TrialState
from stable_baselines3.common.callbacks import BaseCallback

from agents.callbacks import Terminated, sigterm_as_keyboard_interrupt
from agents.envs import check_env_kwargs
from agents.evaluation import evaluate_cost
from agents.hyperparameters import ALGOS, PRUNERS, load_hyperparams
from agents.interrupt import exit_code as train_exit_code
from agents.interrupt import signal_of
from agents.load import current_policy
from mjs_env import jsonio
from mjs_env._checks import as_bool, as_int, one_of, positive
from mjs_env.outputs import atomic_write, check_file_name
from mjs_env.protocol import ENV_ID, TRAIN_SEEDS, VALIDATION_SEED0, check_seed_block, training_seed
from mjs_env.provenance import file_sha256

__all__ = ["check_storage", "check_study_config", "claim_runs_folder", "exit_code", "PRUNERS",
           "sample_params", "STUDY_FILE", "tune", "TuneConfig", "validation_cost", "ValidationReporter",
           "write_hyperparams"]

# Spacing of the training seeds of successive trials (larger than any n_envs we use).
_TRIAL_SEED_STRIDE = 1000


# ------------------------------------------------------------------------------------------- config
@dataclass
class TuneConfig:
    """One study; every field is a keyword of :func:`tune` (checked in ``__post_init__``)."""

    algo: str = "ppo"
    """algorithm: one of ``ALGOS`` (ppo, sac, td3, tqc)"""
    trials: int = 20
    """complete + pruned trials the study should hold (a resumed study runs only the missing ones)"""
    timesteps: int = 100_000
    """env steps per trial (summed over the training envs)"""
    seed: int = 0
    """seed of the TPE sampler, and first training seed (trial n: ``training_seed(seed + 1000 n)``)"""
    storage: str | None = None
    """Optuna RDB URL (None: ``sqlite:///runs/tune-<algo>.db``)"""
    study_name: str | None = None
    """study name in the storage (None: ``tune-<algo>``)"""
    out: str | Path | None = None
    """the best hyperparameters as an rl-zoo3 YAML file (None: ``runs/tune-<algo>.yml``)"""
    force: bool = False
    """replace an existing ``out`` file"""
    hyperparams: str | Path | None = None
    """base rl-zoo3 YAML (file or folder) whose entries the sampled ones replace (None: agents/hyperparams)"""
    n_envs: int | None = None
    """parallel training envs of every trial (None: ``n_envs`` of the base YAML)"""
    env_kwargs: dict[str, Any] | None = None
    """``gym.make("MJS-ISM-v0", **env_kwargs)`` keywords, for training and validation"""
    validation_freq: int = 25_000
    """env steps between the validation scores reported to the pruner"""
    validation_episodes: int = 10
    """validation episodes per score (seeds ``validation_seed ..``)"""
    validation_seed: int = VALIDATION_SEED0
    """first validation seed (the block must lie in the validation range)"""
    pruner: str = "median"
    """``"median"`` (Optuna's MedianPruner) or ``"none"``"""
    n_startup_trials: int = 5
    """trials completed before the pruner may prune (MedianPruner's ``n_startup_trials``)"""
    n_warmup_steps: int | None = None
    """env steps within a trial before it may be pruned (None: ``timesteps // 3``)"""
    timeout: float | None = None
    """wall seconds after which no new trial starts (None: no limit; the running trial finishes)"""
    runs_dir: str | Path | None = None
    """folder of the trials' run folders (None: ``runs/tune-<algo>``)"""
    command: str | None = None
    """the command line, for the YAML's header"""

    def __post_init__(self) -> None:
        one_of("algo", self.algo, ALGOS)
        self.trials = as_int("trials", self.trials, 1)
        self.timesteps = as_int("timesteps", self.timesteps, 1)
        self.seed = as_int("seed", self.seed, 0)
        check_seed_block(self.seed, 1, "training", "seed")
        for name in ("storage", "study_name", "command"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, str):
                raise TypeError(f"{name}: expected a str or None, got {value!r}")
        if self.storage is not None and not self.storage:
            raise ValueError("storage: expected an Optuna storage URL such as 'sqlite:///runs/tune.db', "
                             "got ''")
        if self.study_name is not None and self.runs_dir is None:  # it names the trials' folder
            check_file_name(self.study_name, "study_name")
        for name in ("out", "hyperparams", "runs_dir"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, (str, Path)):
                raise TypeError(f"{name}: expected a path or None, got {value!r}")
        as_bool("force", self.force)
        if self.n_envs is not None:
            self.n_envs = as_int("n_envs", self.n_envs, 1)
        self.env_kwargs = check_env_kwargs(self.env_kwargs)
        self.validation_freq = as_int("validation_freq", self.validation_freq, 1)
        self.validation_episodes = as_int("validation_episodes", self.validation_episodes, 1)
        self.validation_seed = as_int("validation_seed", self.validation_seed, 0)
        check_seed_block(self.validation_seed, self.validation_episodes, "validation", "validation_seed")
        one_of("pruner", self.pruner, PRUNERS)
        self.n_startup_trials = as_int("n_startup_trials", self.n_startup_trials, 0)
        if self.n_warmup_steps is None:
            self.n_warmup_steps = self.timesteps // 3
        self.n_warmup_steps = as_int("n_warmup_steps", self.n_warmup_steps, 0)
        if self.timeout is not None:
            self.timeout = positive("timeout", self.timeout, "s")

    @property
    def storage_url(self) -> str:
        return self.storage if self.storage is not None else f"sqlite:///runs/tune-{self.algo}.db"

    @property
    def name(self) -> str:
        return self.study_name if self.study_name is not None else f"tune-{self.algo}"

    @property
    def out_path(self) -> Path:
        return Path(self.out) if self.out is not None else Path("runs") / f"tune-{self.algo}.yml"

    @property
    def runs_path(self) -> Path:
        """The trials' folder: ``runs_dir``, or ``runs/<study name>`` (one folder per study)."""
        return Path(self.runs_dir) if self.runs_dir is not None else Path("runs") / self.name

    def comparable(self) -> dict[str, Any]:
        """What makes two calls' trials comparable (stored in the study, :func:`check_study_config`):
        the algorithm, the budget, the env, the base hyperparameters (file and content) and the
        validation protocol."""
        hp = None if self.hyperparams is None else Path(self.hyperparams)
        return {"algo": self.algo, "timesteps": self.timesteps, "n_envs": self.n_envs,
                "env_kwargs": {k: repr(v) for k, v in sorted((self.env_kwargs or {}).items())},
                "hyperparams": None if hp is None else str(hp),
                "hyperparams_sha256": file_sha256(hp) if hp is not None and hp.is_file() else None,
                # the study's stored keys, as every study has them:
                "eval_freq": self.validation_freq, "eval_episodes": self.validation_episodes,
                "eval_seed": self.validation_seed}


# ------------------------------------------------------------------------------------- search space
def _net(width: int, depth: int = 2) -> list[int]:
    return [width] * depth


def sample_params(trial: Any, algo: str, base: dict[str, Any]) -> dict[str, Any]:
    """Hyperparameters for one trial, as rl-zoo3 YAML entries (the ``params`` of a training run).

    Parameters
    ----------
    trial : optuna.Trial
        Asked for every value (``suggest_*``), so the study records the sampled space.
    algo : str
        One of :data:`agents.hyperparameters.ALGOS`.
    base : dict
        The base YAML entry (its ``normalize`` is kept, with its ``gamma`` set to the sampled one).

    Returns
    -------
    dict
        Entries in the YAML's own format (``policy_kwargs`` and ``normalize`` as strings).
    """
    params: dict[str, Any]
    if algo == "ppo":
        gamma = trial.suggest_categorical("gamma", [0.98, 0.99, 0.995, 0.999])
        width = trial.suggest_categorical("net_width", [32, 64, 128])
        log_std = trial.suggest_float("log_std_init", -3.0, 0.0)
        lr = trial.suggest_float("learning_rate", 5e-5, 3e-3, log=True)
        schedule = trial.suggest_categorical("lr_schedule", ["constant", "linear"])
        params = {
            "n_steps": trial.suggest_categorical("n_steps", [128, 256, 512, 1024]),
            "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256, 512]),
            "gamma": gamma,
            "gae_lambda": trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98, 0.99]),
            "n_epochs": trial.suggest_categorical("n_epochs", [5, 10, 20]),
            "learning_rate": f"lin_{lr!r}" if schedule == "linear" else lr,
            "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
            "ent_coef": trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
            "vf_coef": trial.suggest_float("vf_coef", 0.25, 1.0),
            "max_grad_norm": trial.suggest_categorical("max_grad_norm", [0.3, 0.5, 1.0, 2.0]),
            "policy_kwargs": f"dict(net_arch=dict(pi={_net(width)}, vf={_net(width)}), "
                             f"log_std_init={log_std!r})",
        }
    else:  # sac, td3, tqc: off-policy
        gamma = trial.suggest_categorical("gamma", [0.98, 0.99, 0.995])
        width = trial.suggest_categorical("net_width", [64, 128, 256])
        params = {
            "gamma": gamma,
            "learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True),
            "batch_size": trial.suggest_categorical("batch_size", [128, 256, 512]),
            "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
            "train_freq": trial.suggest_categorical("train_freq", [1, 4, 8]),
            "learning_starts": trial.suggest_categorical("learning_starts", [1000, 5000, 10000]),
        }
        params["gradient_steps"] = params["train_freq"]
        if algo in ("sac", "tqc"):  # TQC: SAC's actor and entropy, a quantile critic
            log_std = trial.suggest_float("log_std_init", -4.0, -1.0)
            params["policy_kwargs"] = f"dict(net_arch={_net(width)}, log_std_init={log_std!r})"
        else:
            params["noise_type"] = "normal"
            params["noise_std"] = trial.suggest_float("noise_std", 0.02, 0.3, log=True)
            params["policy_kwargs"] = f"dict(net_arch={_net(width)})"
    normalize = base.get("normalize")
    if isinstance(normalize, str) and "gamma" in normalize:
        # The return that VecNormalize scales rewards by is discounted with the agent's gamma.
        from agents.hyperparameters import parse_normalize

        kwargs = parse_normalize(normalize) or {}
        kwargs["gamma"] = gamma
        params["normalize"] = repr(kwargs)
    return params


# --------------------------------------------------------------------------------------- the trials
class ValidationReporter(BaseCallback):
    """SB3 callback: every ``validation_freq`` env steps, the current policy's mean cost on the validation
    seeds goes to the Optuna trial; when its pruner says so, training stops and ``pruned`` is True.

    Parameters
    ----------
    trial : optuna.Trial
        Receives ``report(cost, step)``; ``should_prune()`` decides.
    validation_freq : int
        Env steps (summed over the training envs) between reports.
    n_episodes, seed : int
        Validation episodes on seeds ``seed .. seed + n_episodes - 1`` (inside the validation range).
    env_kwargs : dict
        The env's keywords.
    """

    def __init__(self, trial: Any, validation_freq: int, n_episodes: int, seed: int,
                 env_kwargs: dict[str, Any]) -> None:
        super().__init__(verbose=0)
        check_seed_block(seed, n_episodes, "validation", "seed")
        self.trial, self.validation_freq, self.n_episodes = trial, validation_freq, n_episodes
        self.seed, self.env_kwargs = seed, env_kwargs
        self.next_eval = validation_freq
        self.pruned = False
        self.reports: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        if self.num_timesteps < self.next_eval:
            return True
        # Reported at the milestone (a multiple of validation_freq), not at num_timesteps (a multiple of
        # n_envs past it), so that the pruner compares trials at the same steps whatever their n_envs.
        step = self.num_timesteps - self.num_timesteps % self.validation_freq
        self.next_eval = step + self.validation_freq
        cost = validation_cost(current_policy(self.model), self.n_episodes, self.seed, self.env_kwargs)
        self.reports.append((step, cost))
        self.trial.report(cost, step)
        if self.trial.should_prune():
            self.pruned = True
            return False  # SB3 stops learn(); train() saves the run as usual
        return True


def validation_cost(policy: Any, n_episodes: int, seed: int, env_kwargs: dict[str, Any]) -> float:
    """Mean episode cost on the validation seeds ``seed ..``; +inf for a policy that diverged."""
    check_seed_block(seed, n_episodes, "validation", "seed")
    cost = float(np.mean(evaluate_cost(policy, n_episodes, seed, env_kwargs)))
    return cost if math.isfinite(cost) else math.inf


def _trial_seed(config: TuneConfig, number: int, n_envs: int) -> int:
    return training_seed((config.seed + _TRIAL_SEED_STRIDE * number) % (len(TRAIN_SEEDS) - n_envs + 1))


def _objective(config: TuneConfig, base: dict[str, Any], n_envs: int) -> Any:
    from agents.load import load_policy
    from agents.train import TrainConfig, train

    def objective(trial: optuna.Trial) -> float:
        params = sample_params(trial, config.algo, base)
        seed = _trial_seed(config, trial.number, n_envs)
        reporter = ValidationReporter(trial, config.validation_freq, config.validation_episodes,
                                      config.validation_seed, dict(config.env_kwargs or {}))
        out = config.runs_path / f"trial-{trial.number}"
        trial.set_user_attr("params", params)
        trial.set_user_attr("seed", seed)
        trial.set_user_attr("run", str(out))
        result = train(TrainConfig(
            algo=config.algo, timesteps=config.timesteps, seed=seed, n_envs=n_envs,
            env_kwargs=config.env_kwargs, hyperparams=config.hyperparams, params=params, out=out, force=True,
            validation_freq=0, test_episodes=0, checkpoint_freq=max(config.timesteps, 1), progress_bar=False,
            command=config.command, callbacks=[reporter]))
        trial.set_user_attr("wall_s", result["wall_s"])
        if result["interrupted"]:  # Optuna records the trial as failed and re-raises
            if result.get("signal") == "SIGTERM":
                raise Terminated(signal.SIGTERM)
            raise KeyboardInterrupt(f"trial {trial.number} interrupted")
        if reporter.pruned:
            raise optuna.TrialPruned(f"pruned at step {reporter.reports[-1][0]}")
        return validation_cost(load_policy(out / "model.zip"), config.validation_episodes,
                                config.validation_seed, dict(config.env_kwargs or {}))

    return objective


# ------------------------------------------------------------------------------------------- output
def _finished(study: Any) -> tuple[int, int, int]:
    """``(complete, pruned, failed)`` trial counts."""
    states = [t.state for t in study.get_trials(deepcopy=False)]
    return (states.count(TrialState.COMPLETE), states.count(TrialState.PRUNED),
            states.count(TrialState.FAIL))


def write_hyperparams(path: Path, base: dict[str, Any], params: dict[str, Any], header: list[str],
                      force: bool = False) -> Path:
    """Write ``base`` updated with ``params`` as an rl-zoo3 YAML file (``{ENV_ID: {...}}``).

    Parameters
    ----------
    path : Path
        The file; an existing one is replaced only with ``force``.
    base, params : dict
        The base YAML entry and the entries replacing its own.
    header : list of str
        Comment lines written above the entry (without the ``#``).
    force : bool
        Replace an existing file.
    """
    import yaml

    path = Path(path)
    if path.is_dir():
        raise FileExistsError(f"out: {path} is a folder")
    if path.exists() and not force:
        raise FileExistsError(f"out: {path} exists; pass force=True to overwrite it")
    entry = dict(base)
    entry.update(params)
    if "n_timesteps" in entry:
        entry["n_timesteps"] = float(entry["n_timesteps"])
    body = yaml.safe_dump({ENV_ID: entry}, sort_keys=False, default_flow_style=False, width=200)
    text = "".join(f"# {line}\n" if line else "#\n" for line in header) + body
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def _header(config: TuneConfig, study: Any, best: Any, wall: float) -> list[str]:
    complete, pruned, failed = _finished(study)
    first = config.validation_seed
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return [
        f"{config.algo.upper()} on {ENV_ID}, tuned by `mjs-ism tune` (Optuna TPE, agents/tune.py); "
        "rl-zoo3 format:",
        f"  mjs-ism train --algo {config.algo} --hyperparams THIS_FILE   or   rl_zoo3 train --algo "
        f"{config.algo} --env {ENV_ID} --gym-packages mjs_env -conf THIS_FILE",
        f"study {config.name!r}: {complete} trials complete, {pruned} pruned, {failed} failed "
        f"({config.pruner} pruner), {config.timesteps} env steps per trial, sampler seed {config.seed}",
        f"best: trial {best.number}, mean cost {best.value:.6g} of its final model on the "
        f"{config.validation_episodes} validation seeds {first}..{first + config.validation_episodes - 1}",
        f"wall time of this call {wall:.0f} s; written {date}",
        f"command: {config.command or '(library call)'}",
        "n_timesteps is the per-trial budget the values were tuned at; train longer with --timesteps.",
    ]


# --------------------------------------------------------------------------------------------- tune
def check_storage(url: str) -> None:
    """Refuse an Optuna storage URL that cannot work, before any trial runs.

    Raises ValueError for text that is no database URL, a backend whose driver is not installed, and
    an SQLite file whose folder does not exist.
    """
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError, NoSuchModuleError

    hint = "expected an Optuna RDB URL such as 'sqlite:///runs/tune.db'"
    try:
        parsed = make_url(url)
    except ArgumentError as exc:
        raise ValueError(f"storage: {url!r} is not a database URL; {hint}") from exc
    if parsed.get_backend_name() == "sqlite":
        db = parsed.database
        if not db or db == ":memory:":
            raise ValueError(f"storage: {url!r} names no file (an in-memory study cannot be resumed); {hint}")
        if not Path(db).parent.is_dir():
            raise ValueError(f"storage: the folder {str(Path(db).parent)!r} of {url!r} does not exist; "
                             "create it first")
        return
    try:
        dialect = parsed.get_dialect()
        getattr(dialect, "import_dbapi", getattr(dialect, "dbapi", lambda: None))()
    except (NoSuchModuleError, ImportError) as exc:
        raise ValueError(f"storage: {url!r}: the {parsed.drivername!r} backend is not available "
                         f"({type(exc).__name__}: {exc}); {hint}") from exc


STUDY_FILE = "study.json"
"""The file in a study's trials folder that names its study (so another study cannot overwrite it)."""


def check_study_config(study: Any, config: TuneConfig, url: str) -> None:
    """Store ``config.comparable()`` in a new study; refuse to resume one that was run with another.

    Raises
    ------
    ValueError
        Naming each setting that differs, with the stored and the asked value.
    """
    asked = jsonio.to_jsonable(config.comparable())
    stored = study.user_attrs.get("config")
    if stored is None:
        if study.get_trials(deepcopy=False):
            return  # a study from before the configuration was stored: nothing to compare with
        study.set_user_attr("config", asked)
        return
    diffs = [f"{k}: {stored.get(k)!r} in the study, {asked[k]!r} now"
             for k in asked if stored.get(k) != asked[k]]
    if diffs:
        raise ValueError(f"study {config.name!r} in {url} was run with other settings, so its trials "
                         f"would not compare with new ones ({'; '.join(diffs)}); resume it with its own "
                         "settings, or choose another study name or storage")


def claim_runs_folder(path: Path, url: str, name: str, own_runs: Collection[str] = ()) -> None:
    """Write :data:`STUDY_FILE` in the trials folder ``path``, or refuse a folder of another study.

    ``own_runs``: the run folders the study's trials recorded (``user_attrs["run"]``); trial folders
    among them are the study's own (a study begun before the folders were claimed)."""
    marker = path / STUDY_FILE
    mine = {"storage": url, "study_name": name}
    if marker.is_file():
        try:
            theirs = jsonio.read_json(marker)
        except ValueError:
            theirs = None
        if theirs != mine:
            raise FileExistsError(f"runs_dir: {path} holds the trials of another study ({marker}: {theirs}); "
                                  "choose another runs_dir or study name")
        return
    if path.is_dir() and any(str(p) not in own_runs for p in path.glob("trial-*")):
        raise FileExistsError(f"runs_dir: {path} holds trial folders of an unknown study (no {STUDY_FILE}); "
                              "choose another runs_dir or study name, or remove it")
    path.mkdir(parents=True, exist_ok=True)
    jsonio.write_json(marker, mine, force=True, name="runs_dir")


def _create_study(url: str, config: TuneConfig, pruner: Any) -> Any:
    """``optuna.create_study(..., load_if_exists=True)``, tried again while another driver is creating
    the same new SQLite file's tables (SQLAlchemy then reports a race, not an error of ours)."""
    import sqlalchemy.exc

    for attempt in range(6):
        try:
            return optuna.create_study(storage=url, study_name=config.name, direction="minimize",
                                       sampler=optuna.samplers.TPESampler(seed=config.seed), pruner=pruner,
                                       load_if_exists=True)
        except (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.DuplicatedStudyError):
            if attempt == 5:
                raise
            time.sleep(0.2 * (attempt + 1))
    raise AssertionError("unreachable")  # pragma: no cover


def tune(config: TuneConfig | None = None, **kwargs: Any) -> dict[str, Any]:
    """Run (or resume) a study and write the best hyperparameters.

    Parameters
    ----------
    config : TuneConfig, optional
        The study; keywords (the field names of :class:`TuneConfig`) build one.

    Returns
    -------
    dict
        ``algo, study_name, storage, out, interrupted, trials_complete, trials_pruned, trials_failed,
        trials_run`` (by this call), ``best_trial, best_value`` (mean validation cost),
        ``best_params`` (the YAML entries), ``best_seed``, ``timesteps``, ``eval_seeds`` (first, last),
        ``wall_s``. An interrupted study (Ctrl-C, SIGTERM) returns ``interrupted`` True, the
        counts and ``out`` None, and writes no file.
    """
    if config is None:
        config = TuneConfig(**kwargs)
    elif not isinstance(config, TuneConfig):
        raise TypeError(f"config: expected a TuneConfig or None, got {type(config).__name__}")
    out = config.out_path
    if out.exists() and not config.force:  # refused before any work
        raise FileExistsError(f"out: {out} exists; pass force=True to overwrite it")
    if config.storage is not None:
        check_storage(config.storage)
    hp = load_hyperparams(config.algo, config.hyperparams, ENV_ID)
    base = dict(hp.raw)
    base["n_timesteps"] = config.timesteps
    if config.n_envs is not None:
        base["n_envs"] = config.n_envs
    url = config.storage_url
    if config.storage is None:  # the default's folder (runs/) is ours to create
        Path(url[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
    pruner: optuna.pruners.BasePruner = (
        optuna.pruners.MedianPruner(n_startup_trials=config.n_startup_trials,
                                    n_warmup_steps=int(config.n_warmup_steps or 0))
        if config.pruner == "median" else optuna.pruners.NopPruner())
    study = _create_study(url, config, pruner)
    check_study_config(study, config, url)
    complete, pruned, _ = _finished(study)
    missing = config.trials - complete - pruned
    t0 = time.perf_counter()
    if missing > 0:
        print(f"study {config.name!r} in {url}: {complete} complete, {pruned} pruned; running {missing} "
              f"trial(s) of {config.timesteps} steps")
        own = {str(t.user_attrs.get("run")) for t in study.get_trials(deepcopy=False)}
        claim_runs_folder(config.runs_path, url, config.name, own)
        # Two drivers on one study stop at `trials` in all (each alone would run `missing` more).
        enough = optuna.study.MaxTrialsCallback(config.trials,
                                                states=(TrialState.COMPLETE, TrialState.PRUNED))
        try:
            # A trial whose policy blows up (NaN in the network) fails, and the study goes on. SIGTERM
            # anywhere in a trial (its final validation included) fails that trial, never leaves it RUNNING.
            with sigterm_as_keyboard_interrupt():
                study.optimize(_objective(config, base, int(base["n_envs"])), n_trials=missing,
                               timeout=config.timeout, catch=(ValueError,), callbacks=[enough])
        except KeyboardInterrupt as exc:
            # Optuna recorded the running trial as failed; the finished ones are in the storage.
            complete, pruned, failed = _finished(study)
            print(f"interrupted: {complete} complete and {pruned} pruned trials kept in {url}; the same "
                  f"command resumes the study (nothing written to {out})")
            return {"algo": config.algo, "study_name": config.name, "storage": url, "out": None,
                    "interrupted": True, "signal": signal_of(exc), "trials_complete": complete,
                    "trials_pruned": pruned, "trials_failed": failed, "wall_s": time.perf_counter() - t0}
    wall = time.perf_counter() - t0
    complete, pruned, failed = _finished(study)
    if complete == 0:
        raise RuntimeError(f"study {config.name!r}: no trial completed ({pruned} pruned, {failed} failed)")
    best = study.best_trial
    params = dict(best.user_attrs["params"])
    write_hyperparams(out, base, params, _header(config, study, best, wall), force=config.force)
    print(f"best trial {best.number}: mean validation cost {best.value:.6g}; wrote {out}")
    return {"algo": config.algo, "study_name": config.name, "storage": url, "out": str(out),
            "interrupted": False, "trials_complete": complete, "trials_pruned": pruned,
            "trials_failed": failed, "trials_run": max(missing, 0), "best_trial": best.number,
            "best_value": best.value, "best_params": params, "best_seed": best.user_attrs.get("seed"),
            "timesteps": config.timesteps,
            "eval_seeds": [config.validation_seed, config.validation_seed + config.validation_episodes - 1],
            "wall_s": wall}


def exit_code(result: dict[str, Any]) -> int:
    """Exit status of ``mjs-ism tune``: 130 (Ctrl-C) or 143 (SIGTERM) when the study was interrupted."""
    return train_exit_code(result)


