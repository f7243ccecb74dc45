"""DAgger for the hidden-mode track: a frame-stacked student that does not see the mode, taught by
``jump-lq`` that does.

Plain behaviour cloning on ``mode-hidden`` episodes (``python -m agents.bc --env-kwargs
observe_mode=False --frame-stack 4``) fits the expert's actions closely on the expert's own states
and then drifts off them: a small error takes the student where it has no data, and several
validation episodes diverge (``docs/hidden-mode-agents.md``). DAgger (Ross, Gordon and Bagnell 2011)
labels the states the *student* visits with the expert's action and refits on all data so far.

The teacher is ``jump-lq`` run on the mode-observed env, a memoryless policy, so labelling a visited
state needs only that state: the episodes run in ``gym.make("MJS-ISM-v0", observe_mode=True,
**env_kwargs)`` and the student sees the observation with the one-hot mode entries removed, which is
exactly the observation of ``observe_mode=False`` (same seeds, same episodes: a test checks it). The
teacher's knowledge of the mode is used for labels only, at training time; the shipped student acts on
``mode-hidden`` observations alone.

:func:`run_dagger` with a :class:`DaggerConfig` writes a run folder that :func:`agents.load.load_policy`
and ``mjs-ism compare`` load (``model.zip``, ``model_vecnormalize.pkl``, ``run.json`` with
``frame_stack``); the iteration kept is the one with the lowest mean cost on the *validation* seeds.
``python -m agents.dagger --out DIR`` runs it.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.rollout import evaluate_cost, rollout
from mjs_env._checks import as_bool, as_int
from mjs_env.protocol import ENV_ID, TEST_SEED0, VALIDATION_SEED0, check_seed_block

__all__ = ["DaggerConfig", "HideMode", "run_dagger"]


class HideMode:
    """``policy`` called with a mode-observed env's observations, the mode entries removed first."""

    def __init__(self, policy: Any, keep: NDArray[np.int64]) -> None:
        self.policy, self.keep = policy, np.asarray(keep)

    def predict(self, observation: NDArray[Any], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], Any]:
        obs = np.asarray(observation)[..., self.keep]
        return self.policy.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


@dataclass
class DaggerConfig:
    """One DAgger run (``python -m agents.dagger``)."""

    out: str | Path
    """output folder (an existing run folder is replaced only with ``force``)"""
    teacher: str = "jump-lq"
    """mode-observing, memoryless ``baselines.registry`` policy that labels the states"""
    frame_stack: int = 4
    """observations stacked for the student"""
    episodes: int = 16
    """episodes per iteration (the first from the teacher, then from the student)"""
    iterations: int = 6
    """DAgger iterations after the initial cloning"""
    epochs: int = 30
    """cloning epochs per fit (on all data so far, from the current weights)"""
    seed: int = 0
    """first training seed; iteration i uses seeds ``seed + i * episodes ..``"""
    env_kwargs: dict[str, Any] | None = None
    """env keywords besides ``observe_mode`` (forced False for the student, True for the teacher)"""
    hyperparams: str | Path | None = None
    """PPO rl-zoo3 YAML giving the network and normalization (None: ours)"""
    params: dict[str, Any] | None = None
    """entries replacing those of the hyperparameter file"""
    validation_episodes: int = 10
    """validation episodes (seeds 2_000_000..) scored after each fit, to keep the best iteration"""
    final_eval_episodes: int = 20
    """test episodes on seeds 1_000_000.. for the kept model (0: none)"""
    force: bool = False
    """replace an existing run folder"""
    command: str | None = None
    """the command line, for the run record"""

    def __post_init__(self) -> None:
        from agents.envs import check_env_kwargs
        from agents.frame_stack import check_frame_stack

        if not isinstance(self.out, (str, Path)):
            raise TypeError(f"out: expected a path, got {self.out!r}")
        if not isinstance(self.teacher, str):
            raise TypeError(f"teacher: expected a baseline name, got {self.teacher!r}")
        self.frame_stack = check_frame_stack(self.frame_stack)
        for name, low in (("episodes", 1), ("iterations", 0), ("epochs", 1), ("seed", 0),
                          ("validation_episodes", 1), ("final_eval_episodes", 0)):
            setattr(self, name, as_int(name, getattr(self, name), low))
        check_seed_block(self.seed, self.episodes * (self.iterations + 1), "training", "seed")
        check_seed_block(VALIDATION_SEED0, self.validation_episodes, "validation", "validation_episodes")
        if self.final_eval_episodes:
            check_seed_block(TEST_SEED0, self.final_eval_episodes, "test", "final_eval_episodes")
        kwargs = dict(self.env_kwargs or {})
        if "observe_mode" in kwargs:
            raise ValueError("env_kwargs: observe_mode is set by DAgger (False for the student, True for "
                             "the teacher); leave it out")
        self.env_kwargs = check_env_kwargs(kwargs)
        if self.params is not None and not isinstance(self.params, dict):
            raise TypeError(f"params: expected a dict or None, got {self.params!r}")
        as_bool("force", self.force)


def _hidden_columns(config: Any) -> NDArray[np.int64]:
    mode = config.obs_slices()["mode"]
    return np.array([i for i in range(config.obs_dim) if not mode.start <= i < mode.stop], dtype=np.int64)


def run_dagger(config: DaggerConfig) -> dict[str, Any]:
    """Clone the teacher, then ``iterations`` rounds of DAgger; save the best-on-validation student.

    Returns
    -------
    dict
        ``kind ("dagger"), algo ("bc"), frame_stack, iterations`` (per iteration: samples, training
        loss, validation cost mean), ``best_iteration``, ``validation_cost_mean``, ``model_path``,
        ``eval_cost_mean`` / ``eval_costs`` on the test seeds (None when ``final_eval_episodes`` is 0),
        ``wall_s``.
    """
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    import mjs_env  # noqa: F401
    from agents.bc import _set_obs_stats, behaviour_clone
    from agents.config import load_hyperparams
    from agents.envs import make_train_env
    from agents.frame_stack import FrameStackPolicy, stack_episodes
    from agents.load import SB3Policy, load_policy
    from agents.runs import git_commit, prepare_out, save_model, versions, write_run
    from baselines.registry import make_baseline

    if not isinstance(config, DaggerConfig):
        raise TypeError(f"config: expected a DaggerConfig, got {type(config).__name__}")
    torch.set_num_threads(1)
    c, out, k = config, Path(config.out), config.frame_stack
    student_kwargs = {**(c.env_kwargs or {}), "observe_mode": False}
    teacher_kwargs = {**(c.env_kwargs or {}), "observe_mode": True}
    env = gym.make(ENV_ID, **teacher_kwargs)
    env_config = env.unwrapped.config  # type: ignore[attr-defined]
    env.close()
    teacher = make_baseline(c.teacher, env_config)
    keep = _hidden_columns(env_config)
    hp = load_hyperparams("ppo", c.hyperparams, overrides=c.params)
    prepare_out(out, c.force, resume=False)
    record: dict[str, Any] = {"algo": "bc", "kind": "dagger", "command": c.command, "seed": c.seed,
                              "env_id": ENV_ID, "env_kwargs": student_kwargs, "expert": c.teacher,
                              "teacher_env_kwargs": teacher_kwargs, "frame_stack": k, "hyperparams": hp.raw,
                              "params": c.params or {}, "versions": versions(), "commit": git_commit(),
                              "status": "running"}
    write_run(out, record)
    try:
        t0 = time.perf_counter()
        venv = make_train_env(1, c.seed, student_kwargs, hp.normalize or {"norm_obs": True}, frame_stack=k)
        model = PPO(hp.policy, venv, seed=c.seed, device="cpu", **hp.algo_kwargs)
        vec_normalize: Any = model.get_vec_normalize_env()  # make_train_env normalizes observations

        def student() -> Any:
            rms = vec_normalize.obs_rms
            inner = SB3Policy(model, rms.mean, rms.var, vec_normalize.clip_obs, vec_normalize.epsilon)
            return FrameStackPolicy(inner, k, len(keep))

        data = rollout(teacher, c.episodes, c.seed, teacher_kwargs)
        if teacher.predict(data.obs[:1])[1] is not None:
            raise ValueError(f"teacher: {c.teacher!r} keeps a state between steps; DAgger labels visited "
                             "states one by one and needs a memoryless teacher (jump-lq)")
        obs_all = [stack_episodes(data.obs[:, keep], data.episode, k)]
        act_all = [data.actions]
        # The normalization is fixed by the teacher's data (what the student should see near the
        # expert's states); later, wilder states are clipped like any VecNormalize input.
        _set_obs_stats(vec_normalize, obs_all[0])
        history: list[dict[str, Any]] = []
        best: tuple[float, int, Any] = (float("inf"), -1, None)
        for it in range(c.iterations + 1):
            if it > 0:
                visited = rollout(HideMode(student(), keep), c.episodes, c.seed + it * c.episodes,
                                  teacher_kwargs)
                labels, _ = teacher.predict(visited.obs)
                obs_all.append(stack_episodes(visited.obs[:, keep], visited.episode, k))
                act_all.append(np.asarray(labels, dtype=np.float32).reshape(len(visited.obs), -1))
            obs = np.concatenate(obs_all)
            losses = behaviour_clone(model.policy, vec_normalize.normalize_obs(obs), np.concatenate(act_all),
                                     epochs=c.epochs, seed=c.seed + it)
            val = float(np.mean(evaluate_cost(student(), c.validation_episodes, VALIDATION_SEED0,
                                              student_kwargs)))
            history.append({"iteration": it, "n_samples": int(obs.shape[0]), "loss_last": losses[-1],
                            "validation_cost_mean": val})
            print(f"dagger iteration {it}: {obs.shape[0]} samples, loss {losses[-1]:.3g}, "
                  f"validation cost {val:.4g}", flush=True)
            if val < best[0]:
                best = (val, it, copy.deepcopy(model.policy.state_dict()))
        model.policy.load_state_dict(best[2])
        save_model(model, out / "model.zip")
        venv.close()
        result: dict[str, Any] = {"kind": "dagger", "algo": "bc", "timesteps": 0, "seed": c.seed,
                                  "frame_stack": k, "teacher": c.teacher, "iterations": history,
                                  "best_iteration": best[1], "validation_cost_mean": best[0],
                                  "model_path": str(out / "model.zip"), "eval_cost_mean": None,
                                  "eval_costs": None, "env_steps_per_s": None}
        if c.final_eval_episodes > 0:
            costs = evaluate_cost(load_policy(out / "model.zip"), c.final_eval_episodes, TEST_SEED0,
                                  student_kwargs)
            result["eval_cost_mean"], result["eval_costs"] = float(np.mean(costs)), costs
        result["wall_s"] = time.perf_counter() - t0
    except BaseException as exc:
        record.update(status="crashed", error=f"{type(exc).__name__}: {exc}")
        write_run(out, record)
        raise
    record.update(status="done", result=result)
    write_run(out, record)
    return result


if __name__ == "__main__":
    from mjs_ism.commands.dagger import main

    raise SystemExit(main())
