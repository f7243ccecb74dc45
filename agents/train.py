"""``mjs-ism train`` (also ``python -m agents.train``): train PPO, SAC or TD3 on MJS-ISM-v0.

The command's arguments are parsed in :mod:`mjs_ism.commands.train`, which calls :func:`train`.

Call it as ``train(TrainConfig(timesteps=..., ...))`` (or ``train(timesteps=..., ...)``): every
field of :class:`TrainConfig` is one keyword, checked in one place (``TrainConfig.__post_init__``).

Seeds (:mod:`mjs_env.protocol`). The ``n_envs`` training envs are seeded ``seed, seed + 1, ...``,
all inside the training range ``[0, 1_000_000)``; a resumed run draws fresh episodes with
``training_seed`` (wrapped into that range). The final evaluation written to ``--json`` (its keys
``eval_*``) runs the chosen model on the *test* seeds ``1_000_000 .. 1_000_000 + test_episodes - 1``
shared with ``mjs-ism compare``. The periodic evaluation that picks the best model uses *validation*
seeds from 2_000_000 up (``validation_seed``), so that choosing the best model never looks at the
test episodes.

Output folder (``out``; an existing non-empty folder is only replaced with ``force``, except a run
that crashed before saving any model, see :mod:`agents.runs`)::

    run.json                      arguments, hyperparameters, versions, commit, status, results
    model.zip, model_vecnormalize.pkl            the last model and its observation statistics
    best_model.zip, best_model_vecnormalize.pkl  best on the validation seeds
    checkpoints/rl_model_<N>_steps.zip (+ rl_model_vecnormalize_<N>_steps.pkl)
    eval/evaluations.npz          the periodic evaluations (SB3 format)
    tb/                           TensorBoard logs

Ctrl-C or SIGTERM stops training and saves a checkpoint (exit 130 or 143, :mod:`agents.interrupt`);
``resume`` continues from the latest readable checkpoint (a truncated newer one is skipped with a
warning) with the step count carried on (``timesteps`` is the total, not the increment), and with
every setting of the run's record restored: a field given with another value than the recorded one
is refused (:mod:`agents.resume`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.envs import VEC_ENVS, check_env_kwargs, make_train_env
from agents.evaluation import evaluate_cost
from agents.frame_stack import MAX_FRAME_STACK, check_frame_stack
from agents.frozen_stats import frozen as _frozen
from agents.hyperparameters import ALGOS, load_hyperparams, make_action_noise
from agents.interrupt import exit_code, save_warm_start_stop, signal_of
from agents.resume import config_record, invocation, restore_config
from agents.runs import (
    git_commit,
    latest_good_checkpoint,
    prepare_out,
    read_run,
    save_model,
    versions,
    write_run,
)
from agents.start import (
    START_KEYWORDS,
    Clone,
    FromModel,
    Residual,
    Scratch,
    Start,
    start_of,
    start_to_dict,
)
from mjs_env._checks import as_bool, as_float, as_int, one_of
from mjs_env.progress import is_terminal
from mjs_env.protocol import (
    ENV_ID,
    TEST_SEED0,
    TRAIN_SEEDS,
    VALIDATION_SEED0,
    check_seed_block,
    training_seed,
)

__all__ = ["build_model", "exit_code", "resolve_plan", "train", "TrainConfig", "TrainPlan"]



# ------------------------------------------------------------------------------------------- config
def _flag(help: str, flag: str | None = None, low: int | None = None, sweep: str | None = None,
          **argparse: Any) -> dict[str, Any]:
    """A field's metadata as ``mjs-ism train``'s option (:mod:`mjs_ism.config_flags`): its help text, its
    spelling where it is not the field's name, and ``add_argument`` keywords beyond those the field's
    type and default give; ``low``: an int field's lower bound (checked in ``__post_init__`` and by the
    sweep); ``sweep``: the field's role as a key of a sweep's agent rows
    (:mod:`benchmarks.sweep.agent_rows`: ``"spec"``, ``"train"`` or ``"extra"``)."""
    out: dict[str, Any] = {"help": help}
    if flag is not None:
        out["flag"] = flag
    if low is not None:
        out["low"] = low
    if sweep is not None:
        out["sweep"] = sweep
    if argparse:
        out["argparse"] = argparse
    return out


def _not_a_flag(reason: str) -> dict[str, Any]:
    return {"not_a_flag": reason}


@dataclass
class TrainConfig:
    """One training run; every field is a keyword of :func:`train` (checked in ``__post_init__``).

    The fields are ``mjs-ism train``'s options in this order (their metadata: the help text), or say
    why they are none (``not_a_flag``)."""

    algo: str = field(default="ppo", metadata=_flag(f"algorithm: one of {ALGOS} (default ppo)", sweep="spec"))
    """algorithm: one of ``ALGOS`` (ppo, sac, td3, tqc)"""
    timesteps: int | None = field(default=None, metadata=_flag(
        "total env steps (default: n_timesteps of the hyperparameter file)", low=1, sweep="spec"))
    """total env steps, summed over the envs (None: ``n_timesteps`` of the hyperparameter file)"""
    seed: int = field(default=0, metadata=_flag("training seed (default 0)", low=0))
    """seed of the algorithm and of the first training env (env i gets seed + i; training seeds only)"""
    n_envs: int | None = field(default=None, metadata=_flag(
        "parallel training envs (default: n_envs of the hyperparameter file)", low=1, sweep="spec"))
    """parallel training envs (None: ``n_envs`` of the hyperparameter file)"""
    env_kwargs: dict[str, Any] | None = field(default=None, metadata=_flag(
        "gym.make keywords, values as Python literals, e.g. x0_range=5 disturbance=\"'sinusoid'\"",
        nargs="*", metavar="KEY=VALUE"))
    """``gym.make("MJS-ISM-v0", **env_kwargs)`` keywords (bool keywords take bools only)"""
    eval_env_kwargs: dict[str, Any] | None = field(default=None, metadata=_flag(
        "keywords of the periodic and final evaluations' env (default: those of --env-kwargs; given alone: "
        "the default env), e.g. train on y_h_range='(5, 60)', evaluate on the task",
        nargs="*", metavar="KEY=VALUE"))
    """keywords of the periodic evaluation's env (None: ``env_kwargs``); e.g. train on randomized
    episodes, score the learning curve on the task itself"""
    scenario: dict[str, Any] | None = field(default=None, metadata=_not_a_flag(
        "the record of --scenario NAME or --scenario-file PATH, which the command turns into it"))
    """the scenario ``env_kwargs`` come from, for the run record (``name``, ``file``, ``plant_key``,
    ``dynamics_key`` of its nominal plant: ``benchmarks.policies``, ``content_key`` and ``value``, the
    scenario itself: :meth:`mjs_env.scenario.Scenario.to_dict`); set by ``mjs-ism train --scenario``
    or ``--scenario-file``"""
    reward_transform: str | None = field(default=None, metadata=_flag(
        "training reward: 'none' (the env's) or 'log1p:K', -log(1 + K step_cost), e.g. log1p:1e4 for SAC/TD3 "
        "(agents.reward_transform; default: the hyperparameter file's reward_transform, else none); scores "
        "stay the env's cost", metavar="SPEC"))
    """the training reward (:mod:`agents.reward_transform`): ``"none"`` the env's, ``"log1p:K"``
    ``-log(1 + K step_cost)``, None the hyperparameter file's ``reward_transform`` (else none);
    validation, test scores and episode returns stay the env's own cost"""
    hyperparams: str | Path | None = field(default=None, metadata=_flag(
        "rl-zoo3 YAML file or folder (default: agents/hyperparams)", sweep="extra", metavar="PATH"))
    """rl-zoo3 YAML file, or folder holding ``<algo>.yml`` (None: ``agents/hyperparams``)"""
    params: dict[str, Any] | None = field(default=None, metadata=_flag(
        "override hyperparameters, e.g. n_steps=64 'policy_kwargs=dict(net_arch=[8])'", sweep="spec",
        nargs="*", metavar="KEY=VALUE"))
    """entries replacing those of the hyperparameter file (same format), e.g. ``{"n_steps": 64}``"""
    out: str | Path | None = field(default=None, metadata=_flag(
        "output folder (default runs/<algo>-seed<seed>): run.json, models, checkpoints, TensorBoard logs in "
        "DIR/tb (tensorboard --logdir DIR)", metavar="DIR"))
    """output folder (None: ``runs/<algo>-seed<seed>``)"""
    force: bool = field(default=False, metadata=_not_a_flag("the CLI's --force, beside --json"))
    """replace an existing run folder in ``out`` (never a folder without ``run.json``)"""
    resume: bool = field(default=False, metadata=_flag(
        "continue the run in --out from its latest checkpoint"))
    """continue the run in ``out`` from its latest readable checkpoint"""
    bc_warmstart: bool = field(default=False, metadata=_flag(
        "PPO only: behaviour-clone the expert into the actor before training"))
    """PPO only: behaviour-clone ``expert`` into the actor before training"""
    expert: Any = field(default="ism", metadata=_flag("expert for --bc-warmstart (default ism)",
                                                      sweep="train"))
    """expert to clone: a ``baselines.registry`` name or an object with ``predict``"""
    bc_episodes: int = field(default=16, metadata=_flag("expert episodes for cloning", low=1, sweep="train"))
    """expert episodes for cloning (training seeds ``seed ..``)"""
    bc_epochs: int = field(default=30, metadata=_flag("cloning epochs", low=1, sweep="train"))
    """cloning epochs"""
    bc_value_warmup: int = field(default=0, metadata=_flag(
        "after cloning (or a --residual agent's zero start), env steps of PPO with the actor frozen so the "
        "critic fits first (counted in --timesteps; default 0)", low=0, sweep="extra", metavar="STEPS"))
    """after cloning (or the residual's zero start), env steps of PPO with the actor frozen so the critic
    fits first (part of timesteps)"""
    residual: str | None = field(default=None, metadata=_flag(
        "PPO only: learn a residual on this expert's action (e.g. jump-lq), the residual's mean started at 0 "
        "(agents.residual; docs/residual.md)", sweep="extra", metavar="BASELINE"))
    """PPO only: a baseline name (e.g. ``"jump-lq"``); the agent learns a residual on that expert's action
    (:mod:`agents.residual`), its mean started at exactly 0"""
    residual_plant: Any = field(default=None, metadata=_not_a_flag(
        "the nominal plant of --scenario/--scenario-file, which the command passes with --residual"))
    """with ``residual``: the :class:`mjs_env.MJSPlant` the expert is designed for (None: the training
    env's plant); the nominal model of a scenario whose env runs a perturbed plant, so the expert keeps
    the model a deployed one would have (``mjs-ism train --scenario`` sets it)"""
    bc_log_std: float | None = field(default=None, metadata=_flag(
        "PPO's log_std after cloning: 'auto' (largest whose stochastic cost stays within 25%% of the "
        "clone's), 'keep' (the YAML's log_std_init) or a float", sweep="extra", type=str, default="auto"))
    """PPO's log_std after cloning: None chooses it (``agents.bc.choose_log_std``), NaN keeps the YAML's"""
    validation_freq: int = field(default=20_000, metadata=_flag(
        "env steps between validation evaluations (0: none; default 20000)", flag="--eval-freq", low=0,
        sweep="train"))
    """env steps between validation evaluations (0: none)"""
    validation_episodes: int = field(default=5, metadata=_flag("validation episodes (default 5)",
                                                                      flag="--eval-episodes", low=1))
    """validation episodes per evaluation"""
    validation_seed: int = field(default=VALIDATION_SEED0, metadata=_flag(
        f"first validation seed (default {VALIDATION_SEED0})", flag="--eval-seed", low=0))
    """first validation seed (the block must lie in the validation range)"""
    test_episodes: int = field(default=20, metadata=_flag(
        f"test episodes on seeds {TEST_SEED0}.. after training (default 20; 0: none)",
        flag="--final-eval-episodes", low=0))
    """test episodes on seeds 1_000_000.. after training (0: none)"""
    checkpoint_freq: int = field(default=50_000, metadata=_flag(
        "env steps between checkpoints (default 50000)", low=1))
    """env steps between checkpoints"""
    torch_threads: int | None = field(default=None, metadata=_flag(
        "torch threads of the run (default: the hyperparameter file's torch_threads, else 1)", low=1))
    """torch's intra-op threads; None: the file's ``torch_threads`` (``ppo-fast.yml``: 2), else 1 (SB3's
    small networks train faster on one); ``ppo-fast.yml``'s weights came out the same bit for bit on 1
    and 2 (seed 0, docs/agents.md, "Fast PPO")"""
    vec_env: str | None = field(default=None, metadata=_flag(
        "training VecEnv: DummyVecEnv, SubprocVecEnv, or the batched agents.vec_env.MJSISMSB3VecEnv "
        "(default: the hyperparameter file's vec_env, else dummy)", choices=VEC_ENVS))
    """training VecEnv: dummy (DummyVecEnv), subproc (SubprocVecEnv) or batched (MJSISMSB3VecEnv); None:
    the hyperparameter file's ``vec_env`` (``ppo-fast.yml``: batched), else dummy"""
    frame_stack: int = field(default=1, metadata=_flag(
        f"stack the last K observations for the agent (1..{MAX_FRAME_STACK}; zeros before an episode's "
        "start; default 1: none), e.g. for observe_mode=False", sweep="extra", metavar="K"))
    """observations stacked for the agent (``VecFrameStack``, :mod:`agents.frame_stack`; 1: none)"""
    init_model: str | Path | None = field(default=None, metadata=_flag(
        "PPO only: start from this saved PPO-format model (run folder, .zip or shipped name): its weights "
        "and VecNormalize statistics; --bc-log-std FLOAT sets its log_std, then --bc-value-warmup (not "
        "with --bc-warmstart, --residual, --resume)", metavar="PATH"))
    """PPO only: start from this saved PPO-format model (a run folder, a ``.zip`` or a shipped name, as
    :func:`agents.load.load_policy` finds it): its policy weights and its ``VecNormalize`` statistics;
    ``bc_log_std`` a float sets its log_std (None or NaN keep the model's), then ``bc_value_warmup``"""
    freeze_obs_stats: bool = field(default=False, metadata=_flag(
        "with --init-model: keep its VecNormalize observation statistics fixed", sweep="extra"))
    """with ``init_model``: keep its observation statistics fixed (the reward's still adapt); a started
    actor is tuned to those statistics, and PPO's own visits would otherwise move them"""
    progress_bar: bool = field(default=True, metadata=_flag("no console progress bar"))
    """SB3's console progress bar (needs rich and tqdm, in the ``rl`` extra) when standard error is a
    terminal; into a file or a pipe, a plain line every 5 % or 30 s instead (steps, elapsed, rate)"""
    verbose: int = field(default=0, metadata=_flag("SB3 verbosity (default 0)", low=0))
    """SB3 verbosity"""
    command: str | None = field(default=None, metadata=_not_a_flag("the command line itself, recorded"))
    """the command line, for the run record"""
    callbacks: list[Any] | None = field(default=None, repr=False, metadata=_not_a_flag(
        "SB3 callback objects, from Python only"))
    """extra SB3 callbacks, run after ours (checkpoints, validation)"""
    start: Start = field(init=False, repr=False, compare=False, default_factory=Scratch,
                         metadata=_not_a_flag("derived from the start options (--bc-warmstart, ...)"))
    """how the run starts, derived from the start keywords above (``bc_warmstart``, ``residual``,
    ``init_model``, ``freeze_obs_stats``, ``resume``, ``expert``, ``bc_*``) by :func:`agents.start.start_of`,
    which refuses the combinations no run can carry out"""

    def __post_init__(self) -> None:
        one_of("algo", self.algo, ALGOS)
        if self.reward_transform is not None:
            from agents.reward_transform import RewardTransform

            self.reward_transform = str(RewardTransform.parse(self.reward_transform))
        if self.scenario is not None and not isinstance(self.scenario, dict):
            raise TypeError(f"scenario: expected a dict (name, file, plant_key) or None, "
                            f"got {self.scenario!r}")
        # Ints are stored as Python ints (a numpy int is accepted, then converted); bounds: metadata "low".
        for f in dataclasses.fields(self):
            if "low" in f.metadata and getattr(self, f.name) is not None:
                setattr(self, f.name, as_int(f.name, getattr(self, f.name), f.metadata["low"]))
        self.env_kwargs = check_env_kwargs(self.env_kwargs)
        if self.eval_env_kwargs is not None:
            self.eval_env_kwargs = check_env_kwargs(self.eval_env_kwargs)
        if self.hyperparams is not None and not isinstance(self.hyperparams, (str, Path)):
            raise TypeError(f"hyperparams: expected a path or None, got {self.hyperparams!r}")
        if self.params is not None and not isinstance(self.params, dict):
            raise TypeError(f"params: expected a dict or None, got {self.params!r}")
        if self.out is not None and not isinstance(self.out, (str, Path)):
            raise TypeError(f"out: expected a path or None, got {self.out!r}")
        for name in ("force", "resume", "bc_warmstart", "progress_bar", "freeze_obs_stats"):
            as_bool(name, getattr(self, name))
        check_seed_block(self.validation_seed, self.validation_episodes, "validation", "validation_seed")
        if self.test_episodes:
            check_seed_block(TEST_SEED0, self.test_episodes, "test", "test_episodes")
        keep = isinstance(self.bc_log_std, float) and math.isnan(self.bc_log_std)  # NaN: keep the YAML's
        if self.bc_log_std is not None and not keep:
            self.bc_log_std = as_float("bc_log_std", self.bc_log_std)
        if self.vec_env is not None:
            one_of("vec_env", self.vec_env, VEC_ENVS)
        self.frame_stack = check_frame_stack(self.frame_stack)
        if self.command is not None and not isinstance(self.command, str):
            raise TypeError(f"command: expected a str or None, got {self.command!r}")
        if self.callbacks is not None and not isinstance(self.callbacks, (list, tuple)):
            raise TypeError(f"callbacks: expected a list of SB3 callbacks or None, got {self.callbacks!r}")
        self.start = start_of(**{name: getattr(self, name) for name in START_KEYWORDS})
        if self.residual_plant is not None:
            if self.residual is None:
                raise ValueError("residual_plant: the plant of a residual's expert; expected residual set "
                                 "with it")
            from mjs_env import MJSPlant

            if not isinstance(self.residual_plant, MJSPlant):
                raise TypeError(f"residual_plant: expected an MJSPlant or None, got "
                                f"{type(self.residual_plant).__name__} (a resumed run needs it passed "
                                "again: the record holds its text only)")


# -------------------------------------------------------------------------------------------- steps
@dataclass
class TrainPlan:
    """What a run needs once the config is resolved against the hyperparameters and a resumed record."""

    config: TrainConfig
    out: Path
    hp: Any
    n_envs: int
    total: int
    env_kwargs: dict[str, Any]
    eval_env_kwargs: dict[str, Any]
    seed: int
    record: dict[str, Any] | None  # the record of the run being resumed
    frame_stack: int = 1
    residual: str | None = None  # the residual's expert (baseline name), None for a plain agent
    vec_env: str = "dummy"  # the config's, else the hyperparameter file's, else dummy
    reward_transform: str | None = None  # the config's, else the hyperparameter file's
    stopped_by: str | None = None  # "SIGINT" or "SIGTERM" once training was interrupted
    torch_threads: int = 1  # the config's, else the hyperparameter file's, else 1


def resolve_plan(config: TrainConfig) -> TrainPlan:
    """Read the hyperparameters (and, on resume, the run's record); check everything before any work."""
    out = Path(config.out) if config.out is not None else Path("runs") / f"{config.algo}-seed{config.seed}"
    record = None
    if config.resume:
        record = read_run(out)
        needed = ("env_kwargs", "seed", "params", "hyperparams_file", "n_envs")
        missing = [k for k in needed if k not in record]
        if missing:
            raise ValueError(f"resume: the run in {out} has no {missing} in its record (status "
                             f"{record.get('status')!r}: {record.get('error', 'no error recorded')}); "
                             "start it again without resume")
        config = restore_config(config, record, out)  # every recorded field (agents.resume)
    env_kwargs = dict(config.env_kwargs or {})
    eval_env_kwargs = dict(env_kwargs if config.eval_env_kwargs is None else config.eval_env_kwargs)
    hp = load_hyperparams(config.algo, config.hyperparams, ENV_ID, overrides=config.params)
    n_envs = hp.n_envs if config.n_envs is None else as_int("n_envs", config.n_envs, 1)
    total = hp.n_timesteps if config.timesteps is None else config.timesteps
    check_seed_block(config.seed, n_envs, "training", "seed")
    vec_env = config.vec_env or hp.vec_env or "dummy"
    if config.residual is not None and vec_env == "batched":  # the file's choice (the config's: checked)
        raise ValueError(f"residual: needs one gym env per copy; the hyperparameter file "
                         f"{config.hyperparams} asks for vec_env 'batched': pass vec_env 'dummy' or "
                         "'subproc'")
    transform = config.reward_transform if config.reward_transform is not None else hp.reward_transform
    threads = config.torch_threads or hp.torch_threads or 1
    return TrainPlan(config, out, hp, n_envs, total, env_kwargs, eval_env_kwargs, config.seed, record,
                     config.frame_stack, config.residual, vec_env, transform, torch_threads=threads)


def _new_record(plan: TrainPlan) -> dict[str, Any]:
    c = plan.config
    return {"algo": c.algo, "seed": plan.seed, "n_envs": plan.n_envs, "env_id": ENV_ID,
            "env_kwargs": plan.env_kwargs, "eval_env_kwargs": plan.eval_env_kwargs,
            "hyperparams_file": str(c.hyperparams) if c.hyperparams is not None else None,
            "params": c.params or {}, "hyperparams": plan.hp.raw, "command": c.command,
            "versions": versions(), "commit": git_commit(), "test_seed": TEST_SEED0,
            "eval_seed": c.validation_seed, "bc_warmstart": c.bc_warmstart, "vec_env": plan.vec_env,
            "frame_stack": plan.frame_stack, "residual": plan.residual,
            "reward_transform": plan.reward_transform or "none", "expert_warmup": plan.hp.expert_warmup,
            "torch_threads": plan.torch_threads,
            "init_model": None if c.init_model is None else str(c.init_model),
            "start": start_to_dict(c.start), "config": config_record(c, plan.n_envs), "invocations": []}


def _init_source(plan: TrainPlan) -> tuple[Any, Path, Path | None]:
    """``(model, zip, statistics or None)`` of ``init_model``, checked against the run's frame stack and
    normalization."""
    from stable_baselines3 import PPO

    from agents.load import frame_stack_of, resolve_model_files

    c = plan.config
    model_path, stats = resolve_model_files(c.init_model)  # type: ignore[arg-type]  # set when called
    k, said = frame_stack_of(model_path)
    if k != plan.frame_stack:
        raise ValueError(f"init_model: {model_path} was trained with frame_stack {k} (per "
                         f"{said or 'no record: default'}), the run has frame_stack {plan.frame_stack}")
    if (stats is None) != (plan.hp.normalize is None):
        raise ValueError(f"init_model: {model_path} has {'no' if stats is None else 'its'} VecNormalize "
                         f"statistics, the run's hyperparameters normalize "
                         f"{'nothing' if plan.hp.normalize is None else 'observations'}")
    return PPO.load(str(model_path), device="cpu"), model_path, stats


def _check_spaces(source: Any, model_path: Path, venv: Any) -> None:
    for name in ("observation_space", "action_space"):
        ours, theirs = getattr(venv, name), getattr(source, name)
        if ours.shape != theirs.shape:
            raise ValueError(f"init_model: {model_path} has {name} of shape {theirs.shape}, the training "
                             f"env {ours.shape}")


def _load_init(model: Any, source: Any, model_path: Path, log_std: float | None) -> None:
    """Copy the policy weights of ``source`` into ``model`` (same network), then set log_std."""
    import torch

    try:
        model.policy.load_state_dict(source.policy.state_dict())
    except RuntimeError as exc:  # another network (net_arch) than the run's hyperparameters
        raise ValueError(f"init_model: {model_path}'s network differs from the run's policy_kwargs: "
                         f"{exc}") from exc
    if log_std is not None and math.isfinite(log_std):
        with torch.no_grad():
            model.policy.log_std.fill_(log_std)


def build_model(plan: TrainPlan) -> tuple[Any, Any, Path | None, dict[str, Any]]:
    """``(model, training env, checkpoint resumed from or None, run record)``."""
    from agents.load import algorithm_class, load_model, stats_path_for

    c, out = plan.config, plan.out
    cls: Any = algorithm_class(c.algo)
    if plan.record is None:
        venv = make_train_env(plan.n_envs, plan.seed, plan.env_kwargs, plan.hp.normalize, plan.vec_env,
                              frame_stack=plan.frame_stack, residual=plan.residual,
                              reward_transform=plan.reward_transform, residual_plant=c.residual_plant)
        source, init, init_stats = (_init_source(plan) if isinstance(c.start, FromModel)
                                    else (None, None, None))
        if init is not None:
            _check_spaces(source, init, venv)
        if init_stats is not None:  # the source's statistics on the same env, trained on as a fresh run's
            from stable_baselines3.common.vec_env import VecNormalize

            venv = VecNormalize.load(str(init_stats), venv.venv)
            venv.training = True
            if c.freeze_obs_stats:
                venv.obs_rms = _frozen(venv.obs_rms)
        kwargs = dict(plan.hp.algo_kwargs)
        if "action_noise" in kwargs:
            kwargs["action_noise"] = make_action_noise(kwargs["action_noise"], venv.action_space.shape[0])
        model = cls(plan.hp.policy, venv, seed=plan.seed, device="cpu", verbose=c.verbose,
                    tensorboard_log=str(out / "tb"), **kwargs)
        if plan.residual is not None:
            from agents.residual import zero_residual_actor

            zero_residual_actor(model)  # step 0 is the expert itself
        if init is not None:
            _load_init(model, source, init, c.bc_log_std)
        return model, venv, None, _new_record(plan)
    checkpoint = latest_good_checkpoint(out)
    if checkpoint is None:
        raise FileNotFoundError(f"resume: no readable checkpoint in {out / 'checkpoints'}")
    stats = stats_path_for(checkpoint)
    done = int(load_model(cls, checkpoint, device="cpu").num_timesteps)
    # Fresh episodes after a resume: offset the seeds by the steps already taken, inside the
    # training range (a block of n_envs seeds that cannot reach the test seeds).
    first = training_seed((plan.seed + done) % (len(TRAIN_SEEDS) - plan.n_envs + 1))
    venv = make_train_env(plan.n_envs, first, plan.env_kwargs, plan.hp.normalize, plan.vec_env,
                          stats if stats.is_file() else None, frame_stack=plan.frame_stack,
                          residual=plan.residual, reward_transform=plan.reward_transform,
                          residual_plant=c.residual_plant)
    model = load_model(cls, checkpoint, env=venv, device="cpu", tensorboard_log=str(out / "tb"))
    if c.freeze_obs_stats and model.get_vec_normalize_env() is not None:  # fixed as the run started
        model.get_vec_normalize_env().obs_rms = _frozen(model.get_vec_normalize_env().obs_rms)
    record = dict(plan.record)
    record["config"] = {**record.get("config", {}), **config_record(c, plan.n_envs)}
    record["resumed_from"] = record.get("resumed_from", []) + [str(checkpoint)]
    return model, venv, checkpoint, record


def _warm_start(plan: TrainPlan, model: Any, record: dict[str, Any]) -> bool:
    """Behaviour cloning into PPO's actor (and the critic's warm-up); True if PPO steps were taken."""
    from agents.bc import warm_start_ppo

    c = plan.config
    bc_info = warm_start_ppo(model, expert=c.expert, n_episodes=c.bc_episodes, epochs=c.bc_epochs,
                             seed=plan.seed, env_kwargs=plan.env_kwargs, log_std=c.bc_log_std,
                             frame_stack=plan.frame_stack)
    record["bc"] = bc_info
    print(f"behaviour cloning from {c.expert!r}: loss {bc_info['loss_first']:.3g} -> "
          f"{bc_info['loss_last']:.3g}, log_std {bc_info['log_std']:.2f}")
    return _value_warmup(plan, model)


def _value_warmup(plan: TrainPlan, model: Any) -> bool:
    """``bc_value_warmup`` PPO steps with the actor frozen; True if any were taken."""
    from agents.bc import actor_parameters

    c = plan.config
    if c.bc_value_warmup <= 0:
        return False
    # Fit the critic to the starting actor (the clone, or the expert under a zero residual) before
    # PPO may move the actor: with an untrained critic the first advantages are noise, and the first
    # updates would undo the start.
    frozen = [*actor_parameters(model.policy), model.policy.log_std]
    for param in frozen:
        param.requires_grad_(False)
    model.learn(min(c.bc_value_warmup, plan.total - 1), reset_num_timesteps=True, progress_bar=False,
                tb_log_name=c.algo)
    for param in frozen:
        param.requires_grad_(True)
    return True


def _continue_eval_log(callback: Any, path: Path, upto: int) -> None:
    """On resume, carry the earlier evaluations (up to step ``upto``) and the best score over."""
    if not path.is_file():
        return
    with np.load(path) as data:
        keep = data["timesteps"] <= upto  # evaluations past a skipped (unreadable) checkpoint are dropped
        callback.evaluations_timesteps = data["timesteps"][keep].tolist()
        callback.evaluations_results = data["results"][keep].tolist()
        callback.evaluations_length = data["ep_lengths"][keep].tolist()
    if callback.evaluations_results:
        callback.best_mean_reward = float(np.max(np.mean(callback.evaluations_results, axis=1)))


def _callbacks(plan: TrainPlan, model: Any, resumed: bool) -> list[Any]:
    from stable_baselines3.common.callbacks import CheckpointCallback

    from agents.callbacks import SaveVecNormalizeCallback, ValidationCallback
    from agents.load import current_policy

    c, out, n = plan.config, plan.out, plan.n_envs
    callbacks: list[Any] = [CheckpointCallback(max(c.checkpoint_freq // n, 1), str(out / "checkpoints"),
                                               name_prefix="rl_model", save_vecnormalize=True)]
    if plan.hp.expert_warmup is not None:  # the nominal model's expert acts for the first steps
        from agents.expert_warmup import ExpertWarmup
        from agents.residual import expert_config, make_expert_for

        name, steps, noise = plan.hp.expert_warmup
        expert = make_expert_for(name, expert_config(plan.env_kwargs, c.residual_plant))
        callbacks.insert(0, ExpertWarmup(expert, steps, noise, seed=plan.seed))
    if c.validation_freq > 0:
        expert = None  # a residual's expert, as the training envs' wrapper builds it
        if plan.residual is not None:
            from agents.residual import expert_config, make_expert_for

            expert = make_expert_for(plan.residual, expert_config(plan.eval_env_kwargs, c.residual_plant))
        k = plan.frame_stack

        def policy_of(model: Any) -> Any:
            return current_policy(model, k, expert)

        seeds = range(c.validation_seed, c.validation_seed + c.validation_episodes)
        callbacks.append(ValidationCallback(
            policy_of, seeds, plan.eval_env_kwargs, eval_freq=max(c.validation_freq // n, 1),
            best_model_save_path=out, log_path=out / "eval",
            callback_on_new_best=SaveVecNormalizeCallback(out / "best_model_vecnormalize.pkl")))
        if resumed:
            _continue_eval_log(callbacks[-1], out / "eval" / "evaluations.npz", int(model.num_timesteps))
    return callbacks + list(c.callbacks or [])


def _learn(plan: TrainPlan, model: Any, callbacks: list[Any], reset: bool) -> tuple[bool, float, float]:
    """``(interrupted, wall seconds, env steps/s)``; Ctrl-C and SIGTERM stop it cleanly."""
    from stable_baselines3.common.callbacks import CallbackList

    from agents.callbacks import sigterm_as_keyboard_interrupt

    c = plan.config
    remaining = plan.total - int(model.num_timesteps)
    interrupted = False
    bar = c.progress_bar
    if bar and not is_terminal():  # a log file or a pipe: plain lines instead of a bar
        from agents.callbacks import ProgressLinesCallback

        callbacks, bar = [*callbacks, ProgressLinesCallback(plan.total)], False
    t0, steps0 = time.perf_counter(), int(model.num_timesteps)
    try:
        with sigterm_as_keyboard_interrupt():
            model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=reset,
                        progress_bar=bar, tb_log_name=c.algo)
    except KeyboardInterrupt as exc:
        interrupted, plan.stopped_by = True, signal_of(exc)
    wall = time.perf_counter() - t0
    return interrupted, wall, (int(model.num_timesteps) - steps0) / max(wall, 1e-9)


def _test_scores(plan: TrainPlan, result: dict[str, Any]) -> None:
    """Test-seed costs of the chosen model (and of the last one) into ``result``."""
    from agents.load import load_policy

    n, out = plan.config.test_episodes, plan.out
    chosen = Path(result["model_path"])
    config = None  # a residual's expert: designed for the run's residual_plant, else the run's env
    if plan.config.residual_plant is not None:
        from agents.residual import expert_config

        config = expert_config(plan.eval_env_kwargs, plan.config.residual_plant)
    costs = evaluate_cost(load_policy(chosen, config), n, TEST_SEED0, plan.eval_env_kwargs)
    result["eval_costs"], result["eval_cost_mean"] = costs, float(np.mean(costs))
    if chosen.name != "model.zip":
        last = evaluate_cost(load_policy(out / "model.zip", config), n, TEST_SEED0, plan.eval_env_kwargs)
        result["final_model_cost_mean"] = float(np.mean(last))
    else:
        result["final_model_cost_mean"] = result["eval_cost_mean"]


def _save_and_score(plan: TrainPlan, model: Any, venv: Any, interrupted: bool, wall: float, sps: float
                    ) -> dict[str, Any]:
    """Save the last model (and a checkpoint at its step), pick the chosen one, score it; the result."""
    out = plan.out
    # A checkpoint at the current step, so resume picks up exactly here (also after Ctrl-C/kill).
    save_model(model, out / "checkpoints" / f"rl_model_{model.num_timesteps}_steps.zip")
    save_model(model, out / "model.zip")
    venv.close()
    chosen = out / ("best_model.zip" if (out / "best_model.zip").is_file() else "model.zip")
    result: dict[str, Any] = {"algo": plan.config.algo, "timesteps": int(model.num_timesteps),
                              "seed": plan.seed, "model_path": str(chosen), "env_steps_per_s": sps,
                              "eval_cost_mean": None, "eval_costs": None, "final_model_cost_mean": None,
                              "out": str(out), "interrupted": interrupted, "wall_s": wall,
                              "signal": plan.stopped_by}
    if plan.config.test_episodes > 0 and not interrupted:
        _test_scores(plan, result)
    return result


def _print_summary(config: TrainConfig, result: dict[str, Any]) -> None:
    state = "interrupted, checkpoint saved" if result["interrupted"] else "done"
    print(f"{config.algo} {state}: {result['timesteps']} steps in {result['wall_s']:.0f} s "
          f"({result['env_steps_per_s']:.0f} env steps/s); model {result['model_path']}")
    if result["eval_cost_mean"] is not None:
        print(f"test cost on seeds {TEST_SEED0}..{TEST_SEED0 + config.test_episodes - 1}: "
              f"mean {result['eval_cost_mean']:.4g} (last model {result['final_model_cost_mean']:.4g})")


# -------------------------------------------------------------------------------------------- train
def train(config: TrainConfig | None = None, **kwargs: Any) -> dict[str, Any]:
    """Train an agent and return the run summary.

    Parameters
    ----------
    config : TrainConfig, optional
        The run. Keywords (the field names of :class:`TrainConfig`) build one, or replace fields of
        ``config``.

    Returns
    -------
    dict
        ``algo, timesteps, seed, model_path, env_steps_per_s, eval_cost_mean`` (on the test seeds
        ``1_000_000..``; None when ``test_episodes`` is 0), plus ``eval_costs``,
        ``final_model_cost_mean``, ``out``, ``interrupted``, ``wall_s``.
    """
    import torch

    if config is None:
        config = TrainConfig(**kwargs)
    elif not isinstance(config, TrainConfig):
        raise TypeError(f"config: expected a TrainConfig or None, got {type(config).__name__}")
    elif kwargs:
        config = dataclasses.replace(config, **kwargs)
    plan = resolve_plan(config)
    torch.set_num_threads(plan.torch_threads)
    config = plan.config  # on resume, with the recorded fields restored
    prepare_out(plan.out, config.force, config.resume)
    record: dict[str, Any] = plan.record or {}
    started = False
    try:
        model, venv, checkpoint, record = build_model(plan)
        record["timesteps"] = plan.total
        record["invocations"] = [*record.get("invocations", []), invocation(config, git_commit())]
        if plan.total - int(model.num_timesteps) <= 0:
            raise ValueError(f"timesteps: the run is already at {model.num_timesteps} steps; ask for more "
                             f"than that (the total), got {plan.total}")
        record["status"] = "running"
        write_run(plan.out, record)
        started = True
        from agents.callbacks import sigterm_as_keyboard_interrupt

        t0 = time.perf_counter()
        try:  # Ctrl-C or SIGTERM here: the model saved as it stands (agents.interrupt)
            with sigterm_as_keyboard_interrupt():
                start = config.start
                warmed = checkpoint is None and (_warm_start(plan, model, record) if isinstance(start, Clone)
                                                 else isinstance(start, (Residual, FromModel))
                                                 and _value_warmup(plan, model))
        except KeyboardInterrupt as exc:
            return save_warm_start_stop(plan, model, venv, record, exc, time.perf_counter() - t0)
        callbacks = _callbacks(plan, model, resumed=checkpoint is not None)
        interrupted, wall, sps = _learn(plan, model, callbacks, reset=checkpoint is None and not warmed)
        result = _save_and_score(plan, model, venv, interrupted, wall, sps)
    except BaseException as exc:
        if started or not config.resume:
            # The record says the run crashed; a rerun into a folder that holds no model yet is allowed
            # (agents.runs.prepare_out). A resume refused before it started leaves its record alone.
            record.setdefault("algo", config.algo)
            record.update(status="crashed", error=f"{type(exc).__name__}: {exc}")
            with contextlib.suppress(OSError):  # a full disk: the first error is the one to report
                write_run(plan.out, record)
        raise
    record["result"] = result
    record["status"] = "interrupted" if interrupted else "done"
    record.pop("error", None)
    write_run(plan.out, record)
    _print_summary(config, result)
    return result


if __name__ == "__main__":
    from mjs_ism.commands.train import main

    raise SystemExit(main())
