"""PPO training speed (env steps/s) on MJS-ISM-v0 next to Pendulum-v1, same hyperparameters, one run.

``python -m benchmarks.speed.train_speed --steps 20000`` trains PPO with ``agents/hyperparams/ppo.yml``
(network, n_steps, batch size, epochs, VecNormalize, n_envs) for ``--steps`` env steps on each env in
turn, in this process, and reports wall-clock env steps per second of ``model.learn`` (rollouts and
gradient updates together, no evaluation, no progress bar). Pendulum-v1 is the reference: a
Gymnasium classic-control env of the same size (1 action), so the ratio says how much our exact
jump simulator costs inside a real training loop. MJS-ISM-v0 is timed with ``DummyVecEnv`` (what
``agents.train`` uses by default) and with the batched ``agents.vec_env.MJSISMSB3VecEnv``.
"""

from __future__ import annotations

import time
from typing import Any

from mjs_env.protocol import ENV_ID

__all__ = ["measure", "report"]


def measure(env_id: str, steps: int, seed: int = 0, vec_env: str = "dummy", n_envs: int | None = None
            ) -> dict[str, Any]:
    """Time ``PPO.learn(steps)`` with our PPO hyperparameters on ``env_id``."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import mjs_env  # noqa: F401
    from agents.config import load_hyperparams
    from agents.envs import make_train_env

    torch.set_num_threads(1)
    hp = load_hyperparams("ppo")
    n = hp.n_envs if n_envs is None else n_envs
    if env_id == ENV_ID:
        venv = make_train_env(n, seed, {}, hp.normalize, vec_env)
    else:
        venv = make_vec_env(env_id, n_envs=n, seed=seed)
        if hp.normalize is not None:
            venv = VecNormalize(venv, **hp.normalize)
    model = PPO(hp.policy, venv, seed=seed, device="cpu", verbose=0, **hp.algo_kwargs)
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    venv.close()
    return {"env": env_id, "vec_env": vec_env, "n_envs": n, "steps": int(model.num_timesteps),
            "wall_s": wall, "env_steps_per_s": model.num_timesteps / wall}


def report(steps: int = 20_000, seed: int = 0) -> dict[str, Any]:
    """:func:`measure` on Pendulum-v1, then MJS-ISM-v0 with the dummy and the batched VecEnv, printed;
    the rows with their speed relative to Pendulum-v1, the versions and the commit."""
    if steps < 1:
        raise ValueError(f"--steps: expected an int >= 1, got {steps}")
    from agents.runs import git_commit, versions

    rows = [measure("Pendulum-v1", steps, seed),
            measure(ENV_ID, steps, seed, "dummy"),
            measure(ENV_ID, steps, seed, "batched")]
    ref = rows[0]["env_steps_per_s"]
    print(f"PPO training speed, {steps} env steps each, hyperparameters agents/hyperparams/ppo.yml")
    for r in rows:
        r["relative_to_pendulum"] = r["env_steps_per_s"] / ref
        print(f"  {r['env']:12s} {r['vec_env']:8s} n_envs={r['n_envs']}: {r['env_steps_per_s']:8.0f} "
              f"env steps/s ({r['relative_to_pendulum']:.2f}x Pendulum-v1)")
    return {"steps": steps, "results": rows, "versions": versions(), "commit": git_commit()}


if __name__ == "__main__":
    from mjs_ism.commands.train_speed import main

    raise SystemExit(main())
