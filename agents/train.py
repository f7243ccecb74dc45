"""``mjs-ism train`` (also ``python -m agents.train``): train PPO, SAC or TD3 on MJS-ISM-v0.

Seeds. The ``n_envs`` training envs are seeded ``seed, seed + 1, ...`` (``make_vec_env``), and
``seed + n_envs`` must stay below 1_000_000. Seeds from 1_000_000 up are the held-out *test* seeds
shared with ``mjs-ism compare``: the final evaluation written to ``--json`` runs the chosen model on
``1_000_000 .. 1_000_000 + final_eval_episodes - 1``. The periodic evaluation that picks the best
model uses *validation* seeds from 2_000_000 up (``--eval-seed``), so that choosing the best model
never looks at the test episodes.

Output folder (``--out``; an existing non-empty folder is only replaced with ``--force``)::

    run.json                      arguments, hyperparameters, versions, commit, results
    model.zip, model_vecnormalize.pkl            the last model and its observation statistics
    best_model.zip, best_model_vecnormalize.pkl  best on the validation seeds
    checkpoints/rl_model_<N>_steps.zip (+ rl_model_vecnormalize_<N>_steps.pkl)
    eval/evaluations.npz          the periodic evaluations (SB3 format)
    tb/                           TensorBoard logs

Ctrl-C or SIGTERM stops training and saves a checkpoint; ``--resume`` continues from the latest
checkpoint with the step count carried on (``--timesteps`` is the total, not the increment).
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ALGOS, load_hyperparams, make_action_noise, parse_env_kwargs
from agents.rollout import evaluate_cost

__all__ = ["EVAL_SEED", "TEST_SEED", "add_arguments", "evaluate_cost", "main", "run", "train"]

ENV_ID = "MJS-ISM-v0"
TEST_SEED = 1_000_000  # first held-out test seed (shared with benchmarks.compare)
EVAL_SEED = 2_000_000  # first validation seed (best-model selection)
RUN_FILE = "run.json"


# ---------------------------------------------------------------------------------------- arguments
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of the ``train`` subcommand (``--json`` and ``--force`` are added by the CLI)."""
    parser.add_argument("--algo", default="ppo", help=f"algorithm: one of {ALGOS} (default ppo)")
    parser.add_argument("--timesteps", type=int, default=None,
                        help="total env steps (default: n_timesteps of the hyperparameter file)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--n-envs", type=int, default=None,
                        help="parallel training envs (default: n_envs of the hyperparameter file)")
    parser.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY=VALUE",
                        help="gym.make keywords, values as Python literals, e.g. x0_range=5 "
                        "disturbance=\"'sinusoid'\"")
    parser.add_argument("--hyperparams", default=None, metavar="PATH",
                        help="rl-zoo3 YAML file or folder (default: agents/hyperparams)")
    parser.add_argument("--params", nargs="*", default=None, metavar="KEY=VALUE",
                        help="override hyperparameters, e.g. n_steps=64 'policy_kwargs=dict(net_arch=[8])'")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default runs/<algo>-seed<seed>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its latest checkpoint")
    parser.add_argument("--bc-warmstart", action="store_true",
                        help="PPO only: behaviour-clone the expert into the actor before training")
    parser.add_argument("--expert", default="ism", help="expert for --bc-warmstart (default ism)")
    parser.add_argument("--bc-episodes", type=int, default=16, help="expert episodes for cloning")
    parser.add_argument("--bc-epochs", type=int, default=30, help="cloning epochs")
    parser.add_argument("--bc-value-warmup", type=int, default=0, metavar="STEPS",
                        help="after cloning, env steps of PPO with the actor frozen so the critic "
                        "fits the clone first (counted in --timesteps; default 0)")
    parser.add_argument("--bc-log-std", default="auto",
                        help="PPO's log_std after cloning: 'auto' (largest whose stochastic cost stays "
                        "within 25%% of the clone's), 'keep' (the YAML's log_std_init) or a float")
    parser.add_argument("--eval-freq", type=int, default=20_000,
                        help="env steps between validation evaluations (0: none; default 20000)")
    parser.add_argument("--eval-episodes", type=int, default=5, help="validation episodes (default 5)")
    parser.add_argument("--eval-seed", type=int, default=EVAL_SEED,
                        help=f"first validation seed (default {EVAL_SEED})")
    parser.add_argument("--final-eval-episodes", type=int, default=20,
                        help=f"test episodes on seeds {TEST_SEED}.. after training (default 20; 0: none)")
    parser.add_argument("--checkpoint-freq", type=int, default=50_000,
                        help="env steps between checkpoints (default 50000)")
    parser.add_argument("--vec-env", choices=("dummy", "subproc", "batched"), default="dummy",
                        help="training VecEnv: DummyVecEnv, SubprocVecEnv, or the batched "
                        "agents.vec_env.MJSISMSB3VecEnv (default dummy)")
    parser.add_argument("--no-progress-bar", action="store_true", help="no console progress bar")
    parser.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (default 0)")


def _log_std_arg(text: str) -> float | None:
    if text == "auto":
        return None
    if text == "keep":
        return float("nan")
    try:
        return float(text)
    except ValueError as exc:
        raise ValueError(f"--bc-log-std: expected 'auto', 'keep' or a float, got {text!r}") from exc


def _check_int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected an int >= {low}, got {value!r}")
    if value < low:
        raise ValueError(f"{name}: expected an int >= {low}, got {value}")
    return int(value)


# ------------------------------------------------------------------------------------------ helpers
def versions() -> dict[str, str]:
    """Versions of the packages a result depends on, for run records and model cards."""
    import gymnasium
    import stable_baselines3
    import torch

    import mjs_env

    return {"python": platform.python_version(), "numpy": np.__version__,
            "gymnasium": gymnasium.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "mjs_env": mjs_env.__version__}


def git_commit() -> str | None:
    """The commit of the source tree (with ``-dirty`` if it has local changes), None outside git."""
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return sha + ("-dirty" if dirty else "")


def make_env_fn(env_kwargs: dict[str, Any]) -> Any:
    import gymnasium as gym

    import mjs_env  # noqa: F401  (registers the env)

    def make() -> Any:
        return gym.make(ENV_ID, **env_kwargs)

    return make


def make_train_env(n_envs: int, seed: int, env_kwargs: dict[str, Any], normalize: dict[str, Any] | None,
                   vec_env: str = "dummy", stats_path: Path | None = None) -> Any:
    """The training VecEnv (Monitor-wrapped, seeded ``seed..``), with ``VecNormalize`` if asked."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    if vec_env == "batched":  # one batched step for all copies (agents.vec_env)
        from stable_baselines3.common.vec_env import VecMonitor

        from agents.vec_env import MJSISMSB3VecEnv

        venv: Any = VecMonitor(MJSISMSB3VecEnv(num_envs=n_envs, **env_kwargs))
        venv.seed(seed)
    elif vec_env in ("dummy", "subproc"):
        cls = SubprocVecEnv if vec_env == "subproc" else DummyVecEnv
        venv = make_vec_env(make_env_fn(env_kwargs), n_envs=n_envs, seed=seed, vec_env_cls=cls)
    else:
        raise ValueError(f"--vec-env: expected 'dummy', 'subproc' or 'batched', got {vec_env!r}")
    if stats_path is not None:
        return VecNormalize.load(str(stats_path), venv)
    if normalize is not None:
        return VecNormalize(venv, **normalize)
    return venv


def make_eval_env(n_episodes: int, seed: int, env_kwargs: dict[str, Any], normalize: bool) -> Any:
    """One sub-env per episode, seeded ``seed, seed + 1, ...``; normalization frozen, rewards raw."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    venv = make_vec_env(make_env_fn(env_kwargs), n_envs=n_episodes, seed=seed)
    if normalize:
        venv = VecNormalize(venv, training=False, norm_reward=False)
    return venv


def _latest_checkpoint(out: Path) -> Path | None:
    from agents.load import _CKPT

    found = []
    for p in (out / "checkpoints").glob("*.zip"):
        m = _CKPT.match(p.stem)
        if m:
            found.append((int(m["steps"]), p))
    return max(found)[1] if found else None


def _continue_eval_log(callback: Any, path: Path) -> None:
    """On resume, carry the earlier evaluations and the best score over (SB3 starts both afresh)."""
    if not path.is_file():
        return
    with np.load(path) as data:
        callback.evaluations_timesteps = data["timesteps"].tolist()
        callback.evaluations_results = data["results"].tolist()
        callback.evaluations_length = data["ep_lengths"].tolist()
    if callback.evaluations_results:
        callback.best_mean_reward = float(np.max(np.mean(callback.evaluations_results, axis=1)))


def _prepare_out(out: Path, force: bool, resume: bool) -> None:
    if resume:
        if not (out / RUN_FILE).is_file():
            raise FileNotFoundError(f"--resume: {out} holds no training run ({RUN_FILE} missing)")
        return
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out: {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise FileExistsError(f"--out: {out} exists and is not empty; pass --force to replace it "
                                  "or --resume to continue it")
        if not (out / RUN_FILE).is_file():  # never wipe a folder that is not one of our runs
            raise FileExistsError(f"--out: {out} is not a training run folder ({RUN_FILE} missing); "
                                  "refusing to delete it even with --force")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def _write_run(out: Path, record: dict[str, Any]) -> None:
    from mjs_ism.cli import _jsonable

    tmp = out / (RUN_FILE + ".tmp")
    tmp.write_text(json.dumps(_jsonable(record), indent=2, default=str) + "\n")
    tmp.replace(out / RUN_FILE)


def _save(model: Any, path: Path) -> None:
    """Save ``model`` to ``path`` and its VecNormalize statistics beside it."""
    from agents.load import stats_path_for

    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(path))
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(str(stats_path_for(path)))


# -------------------------------------------------------------------------------------------- train
def train(algo: str = "ppo", timesteps: int | None = None, seed: int = 0, n_envs: int | None = None,
          env_kwargs: dict[str, Any] | None = None, hyperparams: str | Path | None = None,
          params: dict[str, Any] | None = None, out: str | Path | None = None, force: bool = False,
          resume: bool = False, bc_warmstart: bool = False, expert: Any = "ism", bc_episodes: int = 16,
          bc_epochs: int = 30, bc_value_warmup: int = 0, bc_log_std: float | None = None,
          eval_freq: int = 20_000, eval_episodes: int = 5,
          eval_seed: int = EVAL_SEED, final_eval_episodes: int = 20, checkpoint_freq: int = 50_000,
          vec_env: str = "dummy", progress_bar: bool = True, verbose: int = 0,
          command: str | None = None, callbacks: list[Any] | None = None) -> dict[str, Any]:
    """Train an agent and return the run summary (see :func:`add_arguments` for the parameters).

    ``callbacks`` are extra SB3 callbacks run after ours (checkpoints, validation).

    Returns
    -------
    dict
        ``algo, timesteps, seed, model_path, env_steps_per_s, eval_cost_mean`` (on the test seeds
        ``1_000_000..``; None when ``final_eval_episodes`` is 0), plus ``eval_costs``,
        ``final_model_cost_mean``, ``out``, ``interrupted``, ``wall_s``.
    """
    import torch
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    from agents.callbacks import SaveVecNormalizeCallback, SeededEvalCallback, sigterm_as_keyboard_interrupt
    from agents.load import load_policy

    torch.set_num_threads(1)
    if algo not in ALGOS:
        raise ValueError(f"--algo: expected one of {ALGOS}, got {algo!r}")
    if timesteps is not None:
        _check_int("--timesteps", timesteps, 1)
    _check_int("--seed", seed, 0)
    for name, value, low in (("--eval-freq", eval_freq, 0), ("--eval-episodes", eval_episodes, 1),
                             ("--final-eval-episodes", final_eval_episodes, 0),
                             ("--checkpoint-freq", checkpoint_freq, 1), ("--bc-episodes", bc_episodes, 1),
                             ("--bc-epochs", bc_epochs, 1), ("--eval-seed", eval_seed, 0),
                             ("--bc-value-warmup", bc_value_warmup, 0)):
        _check_int(name, value, low)
    if bc_warmstart and algo != "ppo":
        raise ValueError(f"--bc-warmstart: only implemented for ppo, got --algo {algo}")
    out = Path(out) if out is not None else Path("runs") / f"{algo}-seed{seed}"

    if resume:
        if not (out / RUN_FILE).is_file():
            raise FileNotFoundError(f"--resume: {out} holds no training run ({RUN_FILE} missing)")
        record = json.loads((out / RUN_FILE).read_text())
        if record["algo"] != algo:
            raise ValueError(f"--resume: {out} is a {record['algo']} run, got --algo {algo}")
        env_kwargs, seed = record["env_kwargs"], record["seed"]
        params, hyperparams = record["params"], record["hyperparams_file"]
        n_envs = record["n_envs"]
    hp = load_hyperparams(algo, hyperparams, ENV_ID, overrides=params)
    env_kwargs = dict(env_kwargs or {})
    n_envs = hp.n_envs if n_envs is None else _check_int("--n-envs", n_envs, 1)
    total = hp.n_timesteps if timesteps is None else timesteps
    if seed + n_envs > TEST_SEED:
        raise ValueError(f"--seed: training seeds {seed}..{seed + n_envs - 1} would reach the test seeds "
                         f"from {TEST_SEED}")
    # Validate env kwargs now, with a clear message, rather than deep inside make_vec_env.
    try:
        make_env_fn(env_kwargs)().close()
    except TypeError as exc:
        raise TypeError(f"--env-kwargs: {exc}") from exc

    _prepare_out(out, force, resume)
    cls: Any = {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]
    checkpoint = _latest_checkpoint(out) if resume else None
    if resume and checkpoint is None:
        raise FileNotFoundError(f"--resume: no checkpoint in {out / 'checkpoints'}")

    if checkpoint is not None:
        from agents.load import stats_path_for

        stats = stats_path_for(checkpoint)
        model0 = cls.load(str(checkpoint), device="cpu")
        done = int(model0.num_timesteps)
        # Fresh episodes after a resume: offset the seeds by the steps already taken.
        venv = make_train_env(n_envs, (seed + done) % (TEST_SEED - n_envs), env_kwargs, hp.normalize,
                              vec_env, stats if stats.is_file() else None)
        model = cls.load(str(checkpoint), env=venv, device="cpu", tensorboard_log=str(out / "tb"))
        record["resumed_from"] = record.get("resumed_from", []) + [str(checkpoint)]
    else:
        venv = make_train_env(n_envs, seed, env_kwargs, hp.normalize, vec_env)
        kwargs = dict(hp.algo_kwargs)
        if "action_noise" in kwargs:
            kwargs["action_noise"] = make_action_noise(kwargs["action_noise"], venv.action_space.shape[0])
        model = cls(hp.policy, venv, seed=seed, device="cpu", verbose=verbose,
                    tensorboard_log=str(out / "tb"), **kwargs)
        record = {"algo": algo, "seed": seed, "n_envs": n_envs, "env_id": ENV_ID, "env_kwargs": env_kwargs,
                  "hyperparams_file": str(hyperparams) if hyperparams is not None else None,
                  "params": params or {}, "hyperparams": hp.raw, "command": command,
                  "versions": versions(), "commit": git_commit(), "test_seed": TEST_SEED,
                  "eval_seed": eval_seed, "bc_warmstart": bc_warmstart}
    record["timesteps"] = total
    remaining = total - int(model.num_timesteps)
    if remaining <= 0:
        raise ValueError(f"--timesteps: the run is already at {model.num_timesteps} steps; ask for more "
                         f"than that (the total), got {total}")
    _write_run(out, record)

    warmed = False
    if bc_warmstart and checkpoint is None:
        from agents.bc import warm_start_ppo

        bc_info = warm_start_ppo(model, expert=expert, n_episodes=bc_episodes, epochs=bc_epochs,
                                 seed=seed, env_kwargs=env_kwargs, log_std=bc_log_std)
        record["bc"] = bc_info
        print(f"behaviour cloning from {expert!r}: loss {bc_info['loss_first']:.3g} -> "
              f"{bc_info['loss_last']:.3g}, log_std {bc_info['log_std']:.2f}")
        if bc_value_warmup > 0:
            # Fit the critic to the cloned actor before PPO may move the actor: with an untrained
            # critic the first advantages are noise, and the first updates would undo the clone.
            from agents.bc import _actor_parameters

            frozen = [*_actor_parameters(model.policy), model.policy.log_std]
            for param in frozen:
                param.requires_grad_(False)
            model.learn(min(bc_value_warmup, total - 1), reset_num_timesteps=True, progress_bar=False,
                        tb_log_name=algo)
            for param in frozen:
                param.requires_grad_(True)
            warmed = True
            remaining = total - int(model.num_timesteps)

    extra_callbacks = list(callbacks or [])
    callbacks = [CheckpointCallback(max(checkpoint_freq // n_envs, 1), str(out / "checkpoints"),
                                               name_prefix="rl_model", save_vecnormalize=True)]
    if eval_freq > 0:
        eval_env = make_eval_env(eval_episodes, eval_seed, env_kwargs, hp.normalize is not None)
        callbacks.append(SeededEvalCallback(
            eval_env, seed=eval_seed, n_eval_episodes=eval_episodes, eval_freq=max(eval_freq // n_envs, 1),
            best_model_save_path=str(out), log_path=str(out / "eval"), deterministic=True, verbose=0,
            callback_on_new_best=SaveVecNormalizeCallback(out / "best_model_vecnormalize.pkl")))
        if checkpoint is not None:
            _continue_eval_log(callbacks[-1], out / "eval" / "evaluations.npz")
    callbacks += extra_callbacks

    interrupted = False
    reset = checkpoint is None and not warmed
    t0, steps0 = time.perf_counter(), int(model.num_timesteps)
    try:
        with sigterm_as_keyboard_interrupt():
            model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=reset,
                        progress_bar=progress_bar, tb_log_name=algo)
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - t0
    sps = (int(model.num_timesteps) - steps0) / max(wall, 1e-9)
    # A checkpoint at the current step, so --resume picks up exactly here (also after Ctrl-C/kill).
    (out / "checkpoints").mkdir(exist_ok=True)
    _save(model, out / "checkpoints" / f"rl_model_{model.num_timesteps}_steps.zip")
    _save(model, out / "model.zip")
    venv.close()

    result: dict[str, Any] = {"algo": algo, "timesteps": int(model.num_timesteps), "seed": seed,
                              "model_path": None, "env_steps_per_s": sps, "eval_cost_mean": None,
                              "eval_costs": None, "final_model_cost_mean": None, "out": str(out),
                              "interrupted": interrupted, "wall_s": wall}
    chosen = out / ("best_model.zip" if (out / "best_model.zip").is_file() else "model.zip")
    result["model_path"] = str(chosen)
    if final_eval_episodes > 0 and not interrupted:
        costs = evaluate_cost(load_policy(chosen), final_eval_episodes, TEST_SEED, env_kwargs)
        result["eval_costs"], result["eval_cost_mean"] = costs, float(np.mean(costs))
        if chosen.name != "model.zip":
            last = evaluate_cost(load_policy(out / "model.zip"), final_eval_episodes, TEST_SEED, env_kwargs)
            result["final_model_cost_mean"] = float(np.mean(last))
        else:
            result["final_model_cost_mean"] = result["eval_cost_mean"]
    record["result"] = result
    _write_run(out, record)

    state = "interrupted, checkpoint saved" if interrupted else "done"
    print(f"{algo} {state}: {model.num_timesteps} steps in {wall:.0f} s ({sps:.0f} env steps/s); "
          f"model {chosen}")
    if result["eval_cost_mean"] is not None:
        print(f"test cost on seeds {TEST_SEED}..{TEST_SEED + final_eval_episodes - 1}: "
              f"mean {result['eval_cost_mean']:.4g} (last model {result['final_model_cost_mean']:.4g})")
    return result


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Entry point of ``mjs-ism train``."""
    return train(
        algo=args.algo, timesteps=args.timesteps, seed=args.seed, n_envs=args.n_envs,
        env_kwargs=parse_env_kwargs(args.env_kwargs), hyperparams=args.hyperparams,
        params=parse_env_kwargs(args.params) if args.params else None, out=args.out,
        force=getattr(args, "force", False), resume=args.resume, bc_warmstart=args.bc_warmstart,
        expert=args.expert, bc_episodes=args.bc_episodes, bc_epochs=args.bc_epochs,
        bc_value_warmup=args.bc_value_warmup, bc_log_std=_log_std_arg(args.bc_log_std),
        eval_freq=args.eval_freq, eval_episodes=args.eval_episodes, eval_seed=args.eval_seed,
        final_eval_episodes=args.final_eval_episodes, checkpoint_freq=args.checkpoint_freq,
        vec_env=args.vec_env, progress_bar=not args.no_progress_bar, verbose=args.verbose,
        command=" ".join(getattr(args, "argv", None) or sys.argv),
    )


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.train``: the same arguments as ``mjs-ism train``."""
    from mjs_ism.cli import write_json

    parser = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.splitlines()[0])
    add_arguments(parser)
    parser.add_argument("--json", metavar="PATH", default=None, help="also write the result to PATH")
    parser.add_argument("--force", action="store_true", help="replace existing outputs")
    args = parser.parse_args(argv)
    args.argv = ["python", "-m", "agents.train", *(sys.argv[1:] if argv is None else argv)]
    try:
        if args.json and Path(args.json).exists() and not args.force:
            raise FileExistsError(f"--json: {args.json} exists; pass --force to overwrite it")
        result = run(args)
        if args.json:
            print(f"wrote {write_json(args.json, result, force=args.force)}")
    except (ValueError, TypeError, FileExistsError, FileNotFoundError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
