"""PPO training speed (env steps/s) on MJS-ISM-v0 next to Pendulum-v1, same hyperparameters, one run.

``python -m benchmarks.speed.train_speed --steps 20000`` trains PPO with ``agents/hyperparams/ppo.yml``
(network, n_steps, batch size, epochs, VecNormalize, n_envs) for ``--steps`` env steps on each env in
turn, in this process, and reports wall-clock env steps per second of ``model.learn`` (rollouts and
gradient updates together, no evaluation, no progress bar). Pendulum-v1 is the reference: a
Gymnasium classic-control env of the same size (1 action), so the ratio says how much our exact
jump simulator costs inside a real training loop. MJS-ISM-v0 is timed with ``DummyVecEnv`` (what
``agents.train`` uses by default) and with the batched ``agents.vec_env.MJSISMSB3VecEnv``.

The same run then times the learner of each recipe in :data:`RECIPES` (:func:`recipe_speeds`): the
old one (``ppo.yml``, 8 envs on ``DummyVecEnv``, 10 epochs of minibatches of 256) and the fast ones
(``ppo-fast-64.yml``, then ``ppo-fast.yml``: the batched env their files ask for, minibatches of
1,024; the second on 256 envs and 2 torch threads), each for ``--steps`` env steps (rounded up to
whole rollouts of ``n_envs x n_steps``; the fast recipes' are 8,192 steps, so give ``--steps`` 100000
or more for a stable figure), each with its file's ``torch_threads`` (else 1).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from mjs_env.protocol import ENV_ID

__all__ = ["RECIPES", "measure", "recipe_speeds", "report"]

RECIPES = ("ppo.yml", "ppo-fast-64.yml", "ppo-fast.yml")
"""the recipes :func:`recipe_speeds` times by default: files in ``agents/hyperparams``"""


def measure(env_id: str, steps: int, seed: int = 0, vec_env: str | None = "dummy", n_envs: int | None = None,
            hyperparams: str | Path | None = None) -> dict[str, Any]:
    """Time ``PPO.learn(steps)`` with our PPO hyperparameters on ``env_id``.

    ``hyperparams``: an rl-zoo3 YAML file (default ``agents/hyperparams/ppo.yml``); ``vec_env`` None
    takes the file's ``vec_env`` (else dummy), as ``agents.train`` does.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecNormalize

    import mjs_env  # noqa: F401
    from agents.envs import make_train_env
    from agents.hyperparameters import load_hyperparams

    hp = load_hyperparams("ppo", hyperparams)
    threads = hp.torch_threads or 1  # the file's torch_threads, else 1, as agents.train
    torch.set_num_threads(threads)
    n = hp.n_envs if n_envs is None else n_envs
    vec_env = vec_env or hp.vec_env or "dummy"
    if env_id == ENV_ID:
        venv = make_train_env(n, seed, {}, hp.normalize, vec_env)
    else:
        venv = make_vec_env(env_id, n_envs=n, seed=seed)
        if hp.normalize is not None:
            venv = VecNormalize(venv, **hp.normalize)
    model = PPO(hp.policy, venv, seed=seed, device="cpu", verbose=0, **hp.algo_kwargs)
    model.set_logger(Logger(None, []))  # no output (SB3's default logger makes a folder in the temp dir)
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    venv.close()
    return {"env": env_id, "vec_env": vec_env, "n_envs": n, "steps": int(model.num_timesteps),
            "wall_s": wall, "env_steps_per_s": model.num_timesteps / wall, "torch_threads": threads,
            "hyperparams": Path(hyperparams).name if hyperparams is not None else "ppo.yml"}


def recipe_speeds(steps: int, seed: int = 0, recipes: tuple[str | Path, ...] = RECIPES
                  ) -> list[dict[str, Any]]:
    """The learner's env steps/s of each recipe on MJS-ISM-v0, one after the other in this process.

    Each entry of ``recipes`` is a file name in ``agents/hyperparams`` or a path; each recipe runs on
    the VecEnv its file asks for (``vec_env``, else dummy) with its own ``n_envs``. Rows as
    :func:`measure`'s, plus ``relative_to_first`` (steps/s over the first recipe's).
    """
    from agents.hyperparameters import DEFAULT_HYPERPARAMS_DIR

    rows = []
    for recipe in recipes:
        path = Path(recipe)
        if not path.is_file():
            path = DEFAULT_HYPERPARAMS_DIR / path
        rows.append(measure(ENV_ID, steps, seed, vec_env=None, hyperparams=path))
    for r in rows:
        r["relative_to_first"] = r["env_steps_per_s"] / rows[0]["env_steps_per_s"]
    return rows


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
    recipes = recipe_speeds(steps, seed)
    print(f"PPO learner on {ENV_ID}, old and new recipe (agents/hyperparams), >= {steps} env steps each")
    for r in recipes:
        print(f"  {r['hyperparams']:14s} {r['vec_env']:8s} n_envs={r['n_envs']:<4d}: {r['steps']:8d} steps "
              f"in {r['wall_s']:6.1f} s, {r['env_steps_per_s']:8.0f} env steps/s "
              f"({r['relative_to_first']:.1f}x)")
    return {"steps": steps, "results": rows, "recipes": recipes, "versions": versions(),
            "commit": git_commit()}


if __name__ == "__main__":
    from mjs_ism.commands.train_speed import main

    raise SystemExit(main())
