"""The training tasks of a sweep: one run of ``agents`` per (agent, training seed), on a worker.

These functions call the agents package (``agents.train.train``, ``agents.bc.clone_into_ppo``);
they are kept together here so that a change of the agents API touches one module of the sweep.
:func:`train_task` runs in a private temporary folder and returns the files to keep as bytes (the
driver writes them, :mod:`benchmarks.sweep.run`).
"""

from __future__ import annotations

import contextlib
import shutil
import socket
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["KEPT_FILES", "MODEL_FILES", "NO_CHECKPOINTS", "train_task"]

# Files of a training run that the sweep keeps (checkpoints and TensorBoard logs stay in the worker).
KEPT_FILES = ("model.zip", "model_vecnormalize.pkl", "eval/evaluations.npz", "run.json")
# run.json too: the loader reads a frame-stacked or residual agent's kind from it (agents.load).
MODEL_FILES = ("model.zip", "model_vecnormalize.pkl", "run.json")
NO_CHECKPOINTS = 10**12  # checkpoint frequency that never triggers (train() saves the final one anyway)


def _learning_curve(npz_path: Path) -> list[tuple[int, float, float, int]]:
    """``(timesteps, mean cost, std cost, episodes)`` from SB3's ``evaluations.npz`` (returns -> costs)."""
    import numpy as np

    if not npz_path.is_file():
        return []
    with np.load(npz_path) as data:
        steps, returns = data["timesteps"], data["results"]
    costs = -np.asarray(returns, dtype=np.float64).reshape(len(steps), -1)
    return [(int(t), float(c.mean()), float(c.std()), int(c.size)) for t, c in zip(steps, costs, strict=True)]


def _hyperparams(spec: dict[str, Any]) -> str | None:
    """The run's hyperparameter file, checked against the digest the grid recorded."""
    path = spec.get("hyperparams")
    if path is None:
        return None
    from benchmarks.sweep.config import file_digest

    if not Path(path).is_file() or file_digest(path) != spec["hyperparams_digest"]:
        raise RuntimeError(f"hyperparameter file {path} is missing or changed after the sweep was "
                           "configured; restore it or rerun the sweep (it refuses the changed config)")
    return str(path)


def _run_keywords(spec: dict[str, Any]) -> dict[str, Any]:
    """The keywords that the DAgger, BC and training configs take alike from a task's spec."""
    return {"seed": spec["seed"], "hyperparams": _hyperparams(spec), "params": spec["params"] or None,
            "frame_stack": spec.get("frame_stack", 1),
            "command": f"mjs-ism sweep ({spec['label']}, seed {spec['seed']})"}


def _dagger_only(spec: dict[str, Any], out: Path) -> dict[str, Any]:
    """A DAgger student (``start: dagger``, :func:`agents.dagger.run_dagger`), saved like a final model.

    Its learning curve is one point at step 0: the kept student's cost on the run's validation
    episodes (DAgger keeps the best of its iterations on those seeds, so this point is optimistic;
    the sweep's scores are on the test seeds).
    """
    import numpy as np

    from agents.dagger import DaggerConfig, run_dagger
    from agents.evaluation import evaluate_cost
    from agents.load import load_policy
    from mjs_env.protocol import VALIDATION_SEED0

    env_kwargs = {k: v for k, v in spec["env_kwargs"].items() if k != "observe_mode"}
    result = run_dagger(DaggerConfig(
        out=out, expert=spec["expert"],
        episodes=spec["bc_episodes"], iterations=spec["dagger_iterations"], epochs=spec["bc_epochs"],
        env_kwargs=env_kwargs, validation_episodes=spec["eval_episodes"], test_episodes=0,
        **_run_keywords(spec),
    ))
    costs = evaluate_cost(load_policy(out / "model.zip"), spec["eval_episodes"], VALIDATION_SEED0,
                          spec["env_kwargs"])
    (out / "eval").mkdir(exist_ok=True)
    np.savez(out / "eval" / "evaluations.npz", timesteps=np.array([0]), results=-np.array([costs]),
             ep_lengths=np.zeros((1, len(costs)), dtype=np.int64))
    return {k: result[k] for k in ("algo", "timesteps", "seed", "wall_s", "env_steps_per_s")}


def _bc_only(spec: dict[str, Any], out: Path) -> dict[str, Any]:
    """Behaviour cloning alone (``start: bc, timesteps: 0``), saved like a PPO run's final model.

    The one BC pipeline, :func:`agents.bc.run_bc` (also ``python -m agents.bc``): a PPO model of the
    configured network, its actor cloned from the expert, the VecNormalize statistics of the expert
    data. The step-0 point of its learning curve is the cost on the training run's validation seeds
    (those of the periodic evaluation).
    """
    from agents.bc import BCConfig, run_bc

    result = run_bc(BCConfig(
        out=out,
        expert=spec["expert"],
        episodes=spec["bc_episodes"],
        epochs=spec["bc_epochs"],
        env_kwargs=dict(spec["env_kwargs"]),
        validation_env_kwargs=spec.get("eval_env_kwargs"),
        validation_episodes=spec["eval_episodes"],
        test_episodes=0,
        **_run_keywords(spec),
    ))
    return {k: result[k] for k in ("algo", "timesteps", "seed", "wall_s", "env_steps_per_s", "bc")}


def _train(spec: dict[str, Any], out: Path) -> dict[str, Any]:
    """One training run into ``out`` (imitation alone when ``timesteps`` is 0; PPO from a DAgger
    student, trained first into a sibling folder, for ``start: dagger`` with PPO steps)."""
    from agents.start import Dagger, FromModel, train_fields
    from benchmarks.sweep.starts import spec_start

    start = spec_start(spec)
    if isinstance(start, Dagger):
        if spec["timesteps"] == 0:
            return _dagger_only(spec, out)
        _dagger_only(spec, out.parent / "dagger")
        start = FromModel(str(out.parent / "dagger" / "model.zip"), start.freeze_obs_stats,
                          start.value_warmup, start.log_std)
    elif spec["timesteps"] == 0:
        return _bc_only(spec, out)
    from agents.train import TrainConfig, train

    summary = train(TrainConfig(
        algo=spec["algo"],
        timesteps=spec["timesteps"],
        n_envs=spec["n_envs"],
        env_kwargs=dict(spec["env_kwargs"]),
        eval_env_kwargs=spec.get("eval_env_kwargs"),
        out=out,
        **train_fields(start),
        **_run_keywords(spec),
        validation_freq=spec["eval_freq"],
        validation_episodes=spec["eval_episodes"],
        test_episodes=0,
        checkpoint_freq=NO_CHECKPOINTS,
        progress_bar=False,
        verbose=0,
        torch_threads=1,  # the workers share the cores: one thread each, whatever the file says
    ))
    if summary.get("interrupted"):
        raise RuntimeError("training was interrupted (SIGTERM/Ctrl-C in the worker)")
    return dict(summary)


def train_task(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one training task in a private temporary folder; return its kept files as bytes."""
    tmp = Path(tempfile.mkdtemp(prefix="mjs-sweep-train-"))
    out = tmp / "run"
    log = tmp / "train.log"  # outside the run folder: agents.train wants that one empty or absent
    try:
        # The run's own prints and warnings go to its train.log, not into the sweep's progress lines.
        with open(log, "w") as fh, contextlib.redirect_stdout(fh), contextlib.redirect_stderr(fh):
            try:
                summary = _train(spec, out)
            except Exception as exc:
                fh.flush()
                tail = "".join(log.read_text().splitlines(keepends=True)[-20:])
                raise RuntimeError(f"training failed: {exc!r}; end of its log:\n{tail}") from exc
        files = {rel: (out / rel).read_bytes() for rel in KEPT_FILES if (out / rel).is_file()}
        files["train.log"] = log.read_bytes()
        if "model.zip" not in files:
            raise RuntimeError(
                f"training wrote no model.zip (files: {sorted(p.name for p in out.rglob('*'))})"
            )
        curve = _learning_curve(out / "eval" / "evaluations.npz")
        keep = ("algo", "timesteps", "seed", "wall_s", "env_steps_per_s", "bc")
        return {
            "summary": {k: summary.get(k) for k in keep if k in summary},
            "curve": curve,
            "files": files,
            "host": socket.gethostname(),
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


