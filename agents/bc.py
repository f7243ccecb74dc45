"""Behaviour cloning from a model-based expert, alone or as PPO's warm start.

The expert (by default the corrected ISM controller ``ism`` of :mod:`baselines.registry`) is
stateful: its disturbance observer integrates over the episode. The student is the usual memoryless
MLP on the observation: it can copy the expert only where the observation determines the expert's
action, and the measured gap is reported (``docs/agents.md``).

Cloning fits the mean action of an SB3 ``ActorCriticPolicy`` (``mlp_extractor.policy_net`` then
``action_net``) to the expert's actions, clipped to [-1, 1] because the env clips anyway, with a mean
squared error on observations normalized by the expert data's own mean and variance. Those statistics
become the ``VecNormalize`` statistics of the saved model, so the student sees exactly what PPO's
network will see after the warm start.

One pipeline, :func:`run_bc` with a :class:`BCConfig`, serves ``python -m agents.bc --out DIR`` and
the sweep's behaviour-cloning-only runs: it saves the cloned policy as a PPO model zip (actor cloned,
critic untrained) with its ``VecNormalize`` statistics, loadable with :func:`agents.load.load_policy`,
a run record ``run.json``, optionally a step-0 point ``eval/evaluations.npz`` on the validation
seeds (the learning-curve format of training runs) and a final evaluation on the test seeds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.evaluation import Rollouts, evaluate_cost, rollout
from agents.runs import StudentRunFields
from mjs_env._checks import as_int
from mjs_env.protocol import ENV_ID, TEST_SEED0, VALIDATION_SEED0, check_seed_block

__all__ = ["BCConfig", "actor_parameters", "behaviour_clone", "choose_log_std", "clone_into_ppo",
           "make_expert", "run_bc", "set_obs_stats", "warm_start_ppo"]


def make_expert(expert: Any, env_kwargs: dict[str, Any] | None = None) -> Any:
    """A policy object: ``expert`` itself if it has ``predict``, else ``baselines.registry.make_baseline``."""
    if hasattr(expert, "predict"):
        return expert
    if not isinstance(expert, str):
        raise TypeError(f"expert: expected a baseline name or a policy with predict(), got {expert!r}")
    import gymnasium as gym

    import mjs_env  # noqa: F401

    try:
        from baselines.registry import make_baseline
    except ImportError as exc:
        raise ValueError(f"expert: baselines.registry is not available ({exc})") from exc
    env = gym.make(ENV_ID, **(env_kwargs or {}))
    config = env.unwrapped.config  # type: ignore[attr-defined]
    env.close()
    return make_baseline(expert, config)


def actor_parameters(policy: Any) -> list[Any]:
    """Parameters of the mean-action path (features extractor shared or not, then policy net, action net)."""
    params = list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())
    params += list(policy.pi_features_extractor.parameters())
    return params


def _mean_action(policy: Any, obs: Any) -> Any:
    features = policy.extract_features(obs, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def behaviour_clone(policy: Any, obs: NDArray[Any], actions: NDArray[Any], epochs: int = 30,
                    batch_size: int = 256, learning_rate: float = 1e-3, seed: int = 0,
                    weights: NDArray[Any] | None = None) -> list[float]:
    """Fit the mean action of ``policy`` (an SB3 ``ActorCriticPolicy``) to ``actions`` by weighted MSE.

    Parameters
    ----------
    policy : ActorCriticPolicy
        Trained in place (only the actor's parameters; the critic and ``log_std`` are untouched).
    obs : ndarray (T, obs_dim)
        Observations *as the network sees them* (already normalized).
    actions : ndarray (T, p)
        Target actions, clipped to [-1, 1] here.
    epochs, batch_size, learning_rate : int, int, float
        Adam over shuffled minibatches; the learning rate decays linearly to 0 over the epochs.
    seed : int
        Seed of the minibatch shuffling.
    weights : ndarray (T,), optional
        Per-sample weights (default uniform).

    Returns
    -------
    list of float
        Mean training loss of each epoch (the first entry is the loss before any update).
    """
    import torch as th

    for name, value in (("epochs", epochs), ("batch_size", batch_size)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name}: expected an int >= 1, got {value!r}")
    obs = np.asarray(obs, dtype=np.float32)
    actions = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
    if obs.ndim != 2 or actions.ndim != 2 or obs.shape[0] != actions.shape[0]:
        raise ValueError(f"obs, actions: expected (T, obs_dim) and (T, p), got {obs.shape} and "
                         f"{actions.shape}")
    T = obs.shape[0]
    w = np.ones(T, np.float32) if weights is None else np.asarray(weights, dtype=np.float32)
    if w.shape != (T,):
        raise ValueError(f"weights: expected ({T},), got {w.shape}")
    w = w / w.mean()
    device = policy.device
    O, A, W = (th.as_tensor(v, device=device) for v in (obs, actions, w))
    params = actor_parameters(policy)
    opt = th.optim.Adam(params, lr=learning_rate)
    sched = th.optim.lr_scheduler.LambdaLR(opt, lambda k: 1.0 - k / epochs)
    gen = th.Generator().manual_seed(int(seed))
    policy.set_training_mode(True)

    def full_loss() -> float:
        with th.no_grad():
            return float((W[:, None] * (_mean_action(policy, O) - A) ** 2).mean())

    losses = [full_loss()]
    for _ in range(epochs):
        perm = th.randperm(T, generator=gen)
        total = 0.0
        for i in range(0, T, batch_size):
            idx = perm[i : i + batch_size]
            loss = (W[idx, None] * (_mean_action(policy, O[idx]) - A[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        sched.step()
        losses.append(total / T)
    policy.set_training_mode(False)
    return losses


def set_obs_stats(vec_normalize: Any, obs: NDArray[Any]) -> None:
    """Make ``vec_normalize``'s observation statistics those of ``obs`` (count = number of samples)."""
    rms = vec_normalize.obs_rms
    rms.mean = obs.mean(axis=0).astype(np.float64)
    rms.var = obs.var(axis=0).astype(np.float64)
    rms.count = float(obs.shape[0])


def choose_log_std(policy: Any, normalize: Any, data: Rollouts, seed: int, env_kwargs: dict[str, Any] | None,
                   candidates: tuple[float, ...] = (-1.0, -1.5, -2.0, -2.5, -3.0, -4.0),
                   tolerance: float = 0.25, n_episodes: int = 4, frame_stack: int = 1) -> float:
    """The largest exploration ``log_std`` whose stochastic cost stays within ``tolerance`` of the mean.

    PPO explores with ``N(mean, exp(log_std)^2)``. After cloning, too large a ``log_std`` hides what
    the clone learned (the first rollouts are noise-dominated and PPO's early updates undo the
    clone); too small a one stops exploration. We pick the largest candidate whose stochastic
    episode cost is at most ``(1 + tolerance)`` times the deterministic one (on ``n_episodes``
    training-side seeds), and the smallest candidate if none qualifies. ``frame_stack``: the
    policy's observations are stacks of that many (:mod:`agents.frame_stack`).
    """
    import torch as th

    from agents.frame_stack import FrameStackPolicy
    from agents.load import SB3Policy

    class _Wrapped:
        def __init__(self, model: Any) -> None:
            self.policy = model
            self.observation_space = model.observation_space
            self.action_space = model.action_space

        def predict(self, obs: Any, deterministic: bool = True) -> Any:
            return self.policy.predict(obs, deterministic=deterministic)

    rms = normalize.obs_rms
    student: Any = SB3Policy(_Wrapped(policy), rms.mean, rms.var, normalize.clip_obs, normalize.epsilon)
    if frame_stack > 1:
        student = FrameStackPolicy(student, frame_stack, student.obs_dim // frame_stack)
    base = float(np.mean(evaluate_cost(student, n_episodes, seed, env_kwargs)))
    chosen = candidates[-1]
    with th.no_grad():
        saved = policy.log_std.detach().clone()
        for c in candidates:
            policy.log_std.fill_(c)
            cost = float(np.mean(rollout(student, n_episodes, seed, env_kwargs, record=False,
                                         deterministic=False).costs))
            if cost <= (1.0 + tolerance) * base:
                chosen = c
                break
        policy.log_std.copy_(saved)
    return float(chosen)


def clone_into_ppo(model: Any, expert: Any = "ism", n_episodes: int = 16, epochs: int = 30, seed: int = 0,
                   env_kwargs: dict[str, Any] | None = None, set_log_std: bool = True,
                   frame_stack: int = 1) -> dict[str, Any]:
    """Behaviour-clone ``expert`` into ``model`` (a PPO with ``VecNormalize``) in place.

    Expert rollouts on seeds ``seed .. seed + n_episodes - 1`` (training-side seeds, below the test
    seeds); the VecNormalize observation statistics are set to those of the expert data; the actor
    is fitted; ``log_std`` is set by :func:`choose_log_std` if ``set_log_std``. With ``frame_stack``
    k > 1 the model sees stacks of k observations (its env is wrapped in ``VecFrameStack``): the
    expert's episodes are stacked by :func:`agents.frame_stack.stack_episodes` (same pad rule).

    Returns
    -------
    dict
        ``expert, n_samples, expert_cost_mean, loss_first, loss_last, losses, log_std``.
    """
    import torch as th

    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is None or not vec_normalize.norm_obs:
        raise ValueError("behaviour cloning: the PPO model must train on a VecNormalize(norm_obs=True) env")
    from agents.frame_stack import check_frame_stack, stack_episodes

    frame_stack = check_frame_stack(frame_stack)
    policy_expert = make_expert(expert, env_kwargs)
    data = rollout(policy_expert, n_episodes, seed, env_kwargs)
    obs = stack_episodes(data.obs, data.episode, frame_stack) if frame_stack > 1 else data.obs
    if obs.shape[1] != int(np.prod(model.observation_space.shape)):
        raise ValueError(f"frame_stack: {frame_stack} stacked observations have {obs.shape[1]} entries, the "
                         f"model takes {model.observation_space.shape}")
    set_obs_stats(vec_normalize, obs)
    obs_n = vec_normalize.normalize_obs(obs)
    losses = behaviour_clone(model.policy, obs_n, data.actions, epochs=epochs, seed=seed)
    info: dict[str, Any] = {"expert": expert if isinstance(expert, str) else type(expert).__name__,
                            "n_samples": int(data.obs.shape[0]),
                            "expert_cost_mean": float(np.mean(data.costs)),
                            "loss_first": losses[0], "loss_last": losses[-1], "losses": losses}
    if set_log_std:
        log_std = choose_log_std(model.policy, vec_normalize, data, seed, env_kwargs, frame_stack=frame_stack)
        with th.no_grad():
            model.policy.log_std.fill_(log_std)
    info["log_std"] = float(model.policy.log_std.detach().mean())
    return info


def warm_start_ppo(model: Any, expert: Any = "ism", n_episodes: int = 16, epochs: int = 30, seed: int = 0,
                   env_kwargs: dict[str, Any] | None = None, log_std: float | None = None,
                   frame_stack: int = 1) -> dict[str, Any]:
    """:func:`clone_into_ppo` for ``agents.train --bc-warmstart``.

    ``log_std`` None: chosen by :func:`choose_log_std`; a float: set to that value; NaN: kept as the
    hyperparameters' ``log_std_init``.
    """
    import torch as th

    info = clone_into_ppo(model, expert, n_episodes, epochs, seed, env_kwargs, set_log_std=log_std is None,
                          frame_stack=frame_stack)
    if log_std is not None and np.isfinite(log_std):
        with th.no_grad():
            model.policy.log_std.fill_(float(log_std))
        info["log_std"] = float(log_std)
    return info


# ----------------------------------------------------------------------------------------- pipeline
@dataclass
class BCConfig(StudentRunFields):
    """One behaviour-cloning run (``python -m agents.bc``, the sweep's ``start: bc, timesteps: 0``).

    Besides the fields below, those of :class:`agents.runs.StudentRunFields` (keyword-only): ``out``,
    ``hyperparams``, ``params``, ``test_episodes`` (test episodes after cloning), ``force``, ``command``.
    """

    expert: Any = "ism"
    """expert to clone: a ``baselines.registry`` name or an object with ``predict``"""
    episodes: int = 16
    """expert episodes, on the training seeds ``seed .. seed + episodes - 1``"""
    epochs: int = 30
    """cloning epochs"""
    seed: int = 0
    """seed of the expert episodes, the network's initialization and the minibatch order"""
    env_kwargs: dict[str, Any] | None = None
    """``gym.make("MJS-ISM-v0", **env_kwargs)`` keywords"""
    validation_episodes: int = 0
    """if > 0: the student's costs on validation seeds 2_000_000.. as step 0 of ``eval/evaluations.npz``"""
    frame_stack: int = 1
    """observations stacked for the student (:mod:`agents.frame_stack`; 1: none)"""
    validation_env_kwargs: dict[str, Any] | None = None
    """keywords of the validation and test episodes' env (None: ``env_kwargs``)"""

    def __post_init__(self) -> None:
        from agents.envs import check_env_kwargs
        from agents.frame_stack import check_frame_stack

        self.check_run_fields()
        self.frame_stack = check_frame_stack(self.frame_stack)
        if not isinstance(self.expert, str) and not hasattr(self.expert, "predict"):
            raise TypeError(f"expert: expected a baseline name or a policy with predict(), "
                            f"got {self.expert!r}")
        self.episodes = as_int("episodes", self.episodes, 1)
        self.epochs = as_int("epochs", self.epochs, 1)
        self.seed = as_int("seed", self.seed, 0)
        check_seed_block(self.seed, self.episodes, "training", "seed")
        self.env_kwargs = check_env_kwargs(self.env_kwargs)
        if self.validation_env_kwargs is not None:
            self.validation_env_kwargs = check_env_kwargs(self.validation_env_kwargs)
        self.validation_episodes = as_int("validation_episodes", self.validation_episodes, 0)
        if self.validation_episodes:
            check_seed_block(VALIDATION_SEED0, self.validation_episodes, "validation", "validation_episodes")


def run_bc(config: BCConfig) -> dict[str, Any]:
    """Clone the expert into a PPO model and save it as a run folder; return the summary.

    Returns
    -------
    dict
        ``kind ("behaviour-cloning"), algo ("bc"), timesteps (0), seed, wall_s`` (cloning and saving),
        ``env_steps_per_s`` (None), ``bc`` (:func:`clone_into_ppo`'s info without the per-epoch
        losses, which are in the run record), ``model_path``, ``validation_costs`` (or None),
        ``eval_cost_mean`` / ``eval_costs`` on the test seeds (None when ``test_episodes`` is 0).
    """
    import torch
    from stable_baselines3 import PPO

    from agents.envs import make_train_env
    from agents.hyperparameters import load_hyperparams
    from agents.load import load_policy
    from agents.runs import git_commit, prepare_out, save_model, versions, write_run

    if not isinstance(config, BCConfig):
        raise TypeError(f"config: expected a BCConfig, got {type(config).__name__}")
    torch.set_num_threads(1)
    c, out = config, Path(config.out)
    env_kwargs = dict(c.env_kwargs or {})
    score_kwargs = env_kwargs if c.validation_env_kwargs is None else dict(c.validation_env_kwargs)
    hp = load_hyperparams("ppo", c.hyperparams, overrides=c.params)
    prepare_out(out, c.force, resume=False)
    expert_name = c.expert if isinstance(c.expert, str) else type(c.expert).__name__
    record: dict[str, Any] = {"algo": "bc", "command": c.command, "seed": c.seed, "env_id": ENV_ID,
                              "env_kwargs": env_kwargs, "validation_env_kwargs": score_kwargs,
                              "expert": expert_name, "hyperparams": hp.raw,
                              "params": c.params or {}, "versions": versions(), "commit": git_commit(),
                              "frame_stack": c.frame_stack, "status": "running"}
    write_run(out, record)
    try:
        t0 = time.perf_counter()
        venv = make_train_env(1, c.seed, env_kwargs, hp.normalize or {"norm_obs": True},
                              frame_stack=c.frame_stack)
        model = PPO(hp.policy, venv, seed=c.seed, device="cpu", **hp.algo_kwargs)
        info = clone_into_ppo(model, c.expert, c.episodes, c.epochs, c.seed, env_kwargs, set_log_std=False,
                              frame_stack=c.frame_stack)
        save_model(model, out / "model.zip")
        venv.close()
        wall = time.perf_counter() - t0
        result: dict[str, Any] = {"kind": "behaviour-cloning", "algo": "bc", "timesteps": 0, "seed": c.seed,
                                  "wall_s": wall, "env_steps_per_s": None,
                                  "bc": {k: v for k, v in info.items() if k != "losses"},
                                  "model_path": str(out / "model.zip"), "validation_costs": None,
                                  "eval_cost_mean": None, "eval_costs": None}
        if c.validation_episodes > 0 or c.test_episodes > 0:
            student = load_policy(out / "model.zip")
        if c.validation_episodes > 0:
            costs = evaluate_cost(student, c.validation_episodes, VALIDATION_SEED0, score_kwargs)
            (out / "eval").mkdir(exist_ok=True)
            np.savez(out / "eval" / "evaluations.npz", timesteps=np.array([0]), results=-np.array([costs]),
                     ep_lengths=np.zeros((1, len(costs)), dtype=np.int64))
            result["validation_costs"] = costs
        if c.test_episodes > 0:
            costs = evaluate_cost(student, c.test_episodes, TEST_SEED0, score_kwargs)
            result["eval_cost_mean"], result["eval_costs"] = float(np.mean(costs)), costs
    except BaseException as exc:
        record.update(status="crashed", error=f"{type(exc).__name__}: {exc}")
        write_run(out, record)
        raise
    record.update(status="done", bc=info, result=result)
    write_run(out, record)
    return result


# ------------------------------------------------------------------------------------------- script
if __name__ == "__main__":
    from mjs_ism.commands.bc import main

    raise SystemExit(main())
