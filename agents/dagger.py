"""DAgger: a frame-stacked student taught by a model-based expert that knows what one observation
does not show (the mode on ``mode-hidden``; the disturbance states on the disturbance tasks).

Plain behaviour cloning on ``mode-hidden`` episodes (``python -m agents.bc --env-kwargs
observe_mode=False --frame-stack 4``) fits the expert's actions closely on the expert's own states
and then drifts off them: a small error takes the student where it has no data, and several
validation episodes diverge (``docs/hidden-mode-agents.md``). DAgger (Ross, Gordon and Bagnell 2011)
labels the states the *student* visits with the expert's action and refits on all data so far.

Hidden mode (``hide_mode=True``, the default): the expert is ``jump-lq`` run on the mode-observed
env, a memoryless policy, so labelling a visited state needs only that state: the episodes run in
``gym.make("MJS-ISM-v0", observe_mode=True, **env_kwargs)`` and the student sees the observation with
the one-hot mode entries removed, which is exactly the observation of ``observe_mode=False`` (same
seeds, same episodes: a test checks it). The expert's knowledge of the mode is used for labels only,
at training time; the shipped student acts on ``mode-hidden`` observations alone.

Hidden disturbance (``hide_mode=False``): student and expert see the same observation, the env's
own (``env_kwargs`` as given, e.g. a scenario's plant); what the student lacks is the expert's
*memory*. An expert with a state between steps (``jump-lqg``: a Kalman filter on the disturbance
states, driven by the observations and the input applied) labels a student's episode by running
alongside it on the same observations, step by step, its filter told the input the *student* applied
(:meth:`baselines.policy.ModelPolicy.with_applied`): the expert's causal estimate along the
student's own trajectory, from the observation and the applied input only, never ``info``
(:class:`ExpertAlongside`). A memoryless expert labels each visited state afterwards.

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

from agents.evaluation import evaluate_cost, rollout
from agents.runs import StudentRunFields
from mjs_env._checks import as_bool, as_int, nonneg, one_of
from mjs_env.protocol import ENV_ID, TEST_SEED0, VALIDATION_SEED0, check_seed_block

__all__ = ["DaggerConfig", "ExpertAlongside", "fit_linear_actor", "FITS", "HideMode", "run_dagger",
           "student_columns"]

FITS = ("adam", "lstsq")


class HideMode:
    """``policy`` called with a mode-observed env's observations, the mode entries removed first."""

    def __init__(self, policy: Any, keep: NDArray[np.int64]) -> None:
        self.policy, self.keep = policy, np.asarray(keep)

    def predict(self, observation: NDArray[Any], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], Any]:
        obs = np.asarray(observation)[..., self.keep]
        return self.policy.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


class ExpertAlongside:
    """The student acting, the expert labelling each step on the student's own trajectory.

    ``predict`` returns the student's action (on the observation's ``keep`` columns) and logs the
    expert's action for the same full observation; the expert's state is then told the student's
    action (:meth:`baselines.policy.ModelPolicy.with_applied`), so its filter runs on what the env
    applied. The carried state is the pair ``(student state, expert state)``; ``episode_start``
    resets both. :meth:`labels` aligns the log with a :class:`agents.evaluation.Rollouts` of it.
    """

    stateful = True

    def __init__(self, student: Any, expert: Any, keep: NDArray[np.int64]) -> None:
        self.student, self.expert, self.keep = student, expert, np.asarray(keep)
        self.log: list[NDArray[np.float32]] = []

    def predict(self, observation: NDArray[Any], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], Any]:
        obs = np.asarray(observation)
        s_state, t_state = (None, None) if state is None else state
        label, t_state = self.expert.predict(obs, state=t_state, episode_start=episode_start)
        action, s_state = self.student.predict(obs[..., self.keep], state=s_state,
                                               episode_start=episode_start, deterministic=deterministic)
        action = np.asarray(action, dtype=np.float32)
        t_state = self.expert.with_applied(t_state, action) if t_state is not None else None
        self.log.append(np.asarray(label, dtype=np.float32).reshape(len(obs), -1).copy())
        return action, (s_state, t_state)

    def labels(self, data: Any) -> NDArray[np.float32]:
        """The expert's actions for the rows of ``data`` (a rollout of this object, episode after
        episode; episode ``e`` ran from the first call, so its row ``t`` is call ``t``'s row ``e``)."""
        out = []
        for e in np.unique(data.episode):
            length = int(np.sum(data.episode == e))
            out.append(np.stack([self.log[t][e] for t in range(length)]))
        return np.concatenate(out).astype(np.float32)


def fit_linear_actor(policy: Any, obs: NDArray[Any], actions: NDArray[Any], ridge: float = 1e-9) -> float:
    """Set a *linear* actor's mean action (no hidden layer: ``net_arch`` with ``pi=[]``) to the least-
    squares fit of ``actions`` (clipped to [-1, 1]) on ``obs`` (as the network sees them), exactly.

    A linear expert (``jump-lqg``: a linear law on a linear filter's state) is matched best by a
    linear student, and its fit is one least-squares problem, not an optimisation Adam may leave
    half done on ill-conditioned inputs. ``ridge`` (relative to the mean squared input) only keeps
    constant columns (the zero padding, an unvarying mode) from making the normal equations
    singular. Returns the training MSE.
    """
    import torch as th

    layers = [m for m in policy.mlp_extractor.policy_net.modules() if isinstance(m, th.nn.Linear)]
    if layers:
        raise ValueError("fit='lstsq' needs a linear actor: policy_kwargs net_arch with pi=[] "
                         f"(this one has {len(layers)} hidden layer(s))")
    with th.no_grad():  # the features the actor's linear map sees (the observation, or gated ones)
        X = policy.extract_features(th.as_tensor(np.asarray(obs, dtype=np.float32)),
                                    policy.pi_features_extractor).double().numpy()
    Y = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
    Xb = np.concatenate([X, np.ones((X.shape[0], 1))], axis=1)
    G = Xb.T @ Xb
    G[np.diag_indices_from(G)] += ridge * max(float(np.trace(G)) / G.shape[0], 1e-300)
    coef = np.linalg.solve(G, Xb.T @ Y)  # (d + 1, p)
    net = policy.action_net
    with th.no_grad():
        net.weight.copy_(th.as_tensor(coef[:-1].T, dtype=net.weight.dtype))
        net.bias.copy_(th.as_tensor(coef[-1], dtype=net.bias.dtype))
        pred = net(th.as_tensor(X, dtype=net.weight.dtype)).double().numpy()
    return float(np.mean((pred - Y) ** 2))


@dataclass
class DaggerConfig(StudentRunFields):
    """One DAgger run (``python -m agents.dagger``).

    Besides the fields below, those of :class:`agents.runs.StudentRunFields` (keyword-only): ``out``,
    ``hyperparams``, ``params``, ``test_episodes`` (test episodes for the kept model), ``force``,
    ``command``.
    """

    expert: str = "jump-lq"
    """mode-observing ``baselines.registry`` policy that labels the states (memoryless, such as
    ``jump-lq``, or with a filter, such as ``jump-lqg``, run alongside the student)"""
    frame_stack: int = 4
    """observations stacked for the student"""
    episodes: int = 16
    """episodes per iteration (the first from the expert, then from the student)"""
    iterations: int = 6
    """DAgger iterations after the initial cloning"""
    epochs: int = 30
    """cloning epochs per fit (on all data so far, from the current weights)"""
    fit: str = "adam"
    """how each fit is made: ``"adam"`` (behaviour cloning, ``epochs`` of minibatch Adam) or
    ``"lstsq"`` (a linear actor, ``pi=[]`` in ``params``' net_arch, solved exactly:
    :func:`fit_linear_actor`)"""
    ridge: float = 1e-9
    """``fit="lstsq"``: ridge weight, relative to the mean squared feature (:func:`fit_linear_actor`)"""
    seed: int = 0
    """first training seed; iteration i uses seeds ``seed + i * episodes ..``"""
    env_kwargs: dict[str, Any] | None = None
    """env keywords; with ``hide_mode`` besides ``observe_mode`` (forced False for the student, True
    for the expert); they may hold a ``plant`` object (a scenario's, recorded as its ``str``)"""
    hide_mode: bool = True
    """the student sees the observation without the mode (the hidden-mode track); False: the env's
    own observation, the same as the expert's (the disturbance tasks)"""
    mode_gated: bool = False
    """the actor sees :class:`agents.features.ModeGatedFeatures` (per-mode copies of the stacked
    observation, gated by the newest frame's mode): with a linear actor, a per-mode linear student
    (``jump-lqg``'s gains are the mode's); needs the mode in the student's observation"""
    task: str | None = None
    """name of the task the env keywords make (a scenario's name), for the run record"""
    validation_episodes: int = 10
    """validation episodes (seeds 2_000_000..) scored after each fit, to keep the best iteration"""

    def __post_init__(self) -> None:
        from agents.envs import check_env_kwargs
        from agents.frame_stack import check_frame_stack

        self.check_run_fields()
        if not isinstance(self.expert, str):
            raise TypeError(f"expert: expected a baseline name, got {self.expert!r}")
        self.frame_stack = check_frame_stack(self.frame_stack)
        for name, low in (("episodes", 1), ("iterations", 0), ("epochs", 1), ("seed", 0),
                          ("validation_episodes", 1)):
            setattr(self, name, as_int(name, getattr(self, name), low))
        check_seed_block(self.seed, self.episodes * (self.iterations + 1), "training", "seed")
        check_seed_block(VALIDATION_SEED0, self.validation_episodes, "validation", "validation_episodes")
        as_bool("hide_mode", self.hide_mode)
        as_bool("mode_gated", self.mode_gated)
        if self.mode_gated and self.hide_mode:
            raise ValueError("mode_gated: the student must see the mode (hide_mode=False)")
        one_of("fit", self.fit, FITS)
        self.ridge = nonneg("ridge", self.ridge)
        if self.task is not None and not isinstance(self.task, str):
            raise TypeError(f"task: expected a name or None, got {self.task!r}")
        kwargs = dict(self.env_kwargs or {})
        if self.hide_mode and "observe_mode" in kwargs:
            raise ValueError("env_kwargs: observe_mode is set by DAgger (False for the student, True for "
                             "the expert); leave it out")
        self.env_kwargs = check_env_kwargs(kwargs)


def student_columns(config: Any, hide_mode: bool = True) -> NDArray[np.int64]:
    """The observation columns the student sees: all but the mode's (``hide_mode``), or all."""
    if not hide_mode:
        return np.arange(config.obs_dim, dtype=np.int64)
    mode = config.obs_slices()["mode"]
    return np.array([i for i in range(config.obs_dim) if not mode.start <= i < mode.stop], dtype=np.int64)


def run_dagger(config: DaggerConfig) -> dict[str, Any]:
    """Clone the expert, then ``iterations`` rounds of DAgger; save the best-on-validation student.

    Returns
    -------
    dict
        ``kind ("dagger"), algo ("bc"), frame_stack, iterations`` (per iteration: samples, training
        loss, validation cost mean), ``best_iteration``, ``validation_cost_mean``, ``model_path``,
        ``eval_cost_mean`` / ``eval_costs`` on the test seeds (None when ``test_episodes`` is 0),
        ``wall_s``.
    """
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    import mjs_env  # noqa: F401
    from agents.bc import behaviour_clone, set_obs_stats
    from agents.envs import make_train_env
    from agents.frame_stack import FrameStackPolicy, stack_episodes
    from agents.hyperparameters import load_hyperparams
    from agents.load import SB3Policy, load_policy
    from agents.runs import git_commit, prepare_out, save_model, versions, write_run
    from baselines.registry import make_baseline

    if not isinstance(config, DaggerConfig):
        raise TypeError(f"config: expected a DaggerConfig, got {type(config).__name__}")
    torch.set_num_threads(1)
    c, out, k = config, Path(config.out), config.frame_stack
    if c.hide_mode:
        student_kwargs = {**(c.env_kwargs or {}), "observe_mode": False}
        expert_kwargs = {**(c.env_kwargs or {}), "observe_mode": True}
    else:
        student_kwargs = expert_kwargs = dict(c.env_kwargs or {})
    env = gym.make(ENV_ID, **expert_kwargs)
    env_config = env.unwrapped.config  # type: ignore[attr-defined]
    env.close()
    expert = make_baseline(c.expert, env_config)
    keep = student_columns(env_config, c.hide_mode)
    hp = load_hyperparams("ppo", c.hyperparams, overrides=c.params)
    prepare_out(out, c.force, resume=False)
    record: dict[str, Any] = {"algo": "bc", "kind": "dagger", "command": c.command, "seed": c.seed,
                              "env_id": ENV_ID, "env_kwargs": student_kwargs, "expert": c.expert,
                              "teacher_env_kwargs": expert_kwargs, "hide_mode": c.hide_mode, "task": c.task,
                              "fit": c.fit, "ridge": c.ridge, "mode_gated": c.mode_gated, "frame_stack": k,
                              "hyperparams": hp.raw,
                              "params": c.params or {}, "versions": versions(), "commit": git_commit(),
                              "status": "running"}
    write_run(out, record)
    try:
        t0 = time.perf_counter()
        venv = make_train_env(1, c.seed, student_kwargs, hp.normalize or {"norm_obs": True}, frame_stack=k)
        algo_kwargs = dict(hp.algo_kwargs)
        if c.mode_gated:
            from agents.features import ModeGatedFeatures

            newest = (k - 1) * len(keep) + env_config.obs_slices()["mode"].start
            algo_kwargs["policy_kwargs"] = {**(algo_kwargs.get("policy_kwargs") or {}),
                                            "features_extractor_class": ModeGatedFeatures,
                                            "features_extractor_kwargs": {
                                                "mode_start": newest, "n_modes": env_config.plant.n_modes}}
        model = PPO(hp.policy, venv, seed=c.seed, device="cpu", **algo_kwargs)
        vec_normalize: Any = model.get_vec_normalize_env()  # make_train_env normalizes observations

        def student() -> Any:
            rms = vec_normalize.obs_rms
            inner = SB3Policy(model, rms.mean, rms.var, vec_normalize.clip_obs, vec_normalize.epsilon)
            return FrameStackPolicy(inner, k, len(keep))

        data = rollout(expert, c.episodes, c.seed, expert_kwargs)
        stateful = expert.predict(data.obs[:1])[1] is not None
        if stateful and not hasattr(expert, "with_applied"):
            raise ValueError(f"expert: {c.expert!r} keeps a state between steps but cannot be told the "
                             "input applied (with_applied); DAgger cannot run it alongside the student")
        obs_all = [stack_episodes(data.obs[:, keep], data.episode, k)]
        act_all = [data.actions]
        # The normalization is fixed by the expert's data (what the student should see near the
        # expert's states); later, wilder states are clipped like any VecNormalize input.
        set_obs_stats(vec_normalize, obs_all[0])
        history: list[dict[str, Any]] = []
        best: tuple[float, int, Any] = (float("inf"), -1, None)
        for it in range(c.iterations + 1):
            if it > 0:
                seed = c.seed + it * c.episodes
                if stateful:  # the expert's filter runs on the student's trajectory (module notes)
                    alongside = ExpertAlongside(student(), expert, keep)
                    visited = rollout(alongside, c.episodes, seed, expert_kwargs)
                    labels = alongside.labels(visited)
                else:
                    visited = rollout(HideMode(student(), keep), c.episodes, seed, expert_kwargs)
                    labels, _ = expert.predict(visited.obs)
                obs_all.append(stack_episodes(visited.obs[:, keep], visited.episode, k))
                act_all.append(np.asarray(labels, dtype=np.float32).reshape(len(visited.obs), -1))
            obs = np.concatenate(obs_all)
            seen, targets = vec_normalize.normalize_obs(obs), np.concatenate(act_all)
            if c.fit == "lstsq":
                losses = [fit_linear_actor(model.policy, seen, targets, c.ridge)]
            else:
                losses = behaviour_clone(model.policy, seen, targets, epochs=c.epochs, seed=c.seed + it)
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
                                  "frame_stack": k, "teacher": c.expert, "task": c.task, "fit": c.fit,
                                  "iterations": history,
                                  "best_iteration": best[1], "validation_cost_mean": best[0],
                                  "model_path": str(out / "model.zip"), "eval_cost_mean": None,
                                  "eval_costs": None, "env_steps_per_s": None}
        if c.test_episodes > 0:
            costs = evaluate_cost(load_policy(out / "model.zip"), c.test_episodes, TEST_SEED0,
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
