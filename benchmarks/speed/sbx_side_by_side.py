"""SB3 against SBX (Stable-Baselines-Jax) on the fast PPO recipe: speed and what it learns, one process.

``python -m benchmarks.speed.sbx_side_by_side --steps 1000000 --seed 0`` trains PPO with the values of
``agents/hyperparams/ppo-fast.yml`` twice, on the same batched env stack (``agents.envs.make_train_env``:
256 copies, ``VecNormalize``) and the same training seed: first SB3's PPO (torch on the file's
``torch_threads``), then SBX's (JAX), and reports for each the wall time of ``learn`` (SBX's includes
XLA's compilation, which a fresh process pays again), the env steps/s and the final model's mean cost
on the validation seeds 2,000,000.. over ``jump-lq``'s on the same seeds.

It answers whether another well-kept learner library would train the recipe much faster than SB3
(docs/agents.md, "Fast PPO": 1.2x, and SBX was not adopted). SBX is not a
dependency (``pip install sbx-rl``, which brings JAX, flax, optax and tfp-nightly); without it the SBX
row is refused with the install command. The values are translated, not retuned (:func:`sbx_kwargs`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from mjs_env.protocol import VALIDATION_SEED0

__all__ = ["RECIPE", "LIBRARIES", "NormalizedPolicy", "side_by_side", "report", "sbx_kwargs", "train"]

RECIPE = "ppo-fast.yml"
"""the recipe both libraries train: a file in ``agents/hyperparams``"""

LIBRARIES = ("sb3", "sbx")
"""the libraries :func:`side_by_side` trains, in this order"""


def sbx_kwargs(algo_kwargs: dict[str, Any]) -> dict[str, Any]:
    """SB3's PPO keywords of a hyperparameter file as SBX's PPO takes them.

    Only ``policy_kwargs`` differ. ``optimizer_kwargs`` are torch's (the fused Adam) and are dropped:
    SBX builds its own optax Adam. ``ortho_init`` is made explicit: SB3's policy initializes
    orthogonally by default, SBX's does not, and without it SBX starts from another network.
    """
    kwargs = dict(algo_kwargs)
    policy_kwargs = {k: v for k, v in dict(kwargs.get("policy_kwargs") or {}).items()
                     if k != "optimizer_kwargs"}
    policy_kwargs.setdefault("ortho_init", True)
    kwargs["policy_kwargs"] = policy_kwargs
    return kwargs


class NormalizedPolicy:
    """A trained model behind its ``VecNormalize`` statistics: ``predict`` takes raw observations.

    Parameters
    ----------
    model : object
        SB3 or SBX algorithm (``model.predict``).
    venv : VecNormalize
        Its training stack; its statistics are frozen here (``training = False``).
    """

    def __init__(self, model: Any, venv: Any) -> None:
        self.model = model
        self.venv = venv
        venv.training = False

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = self.venv.normalize_obs(np.asarray(observation, dtype=np.float32))
        action, _ = self.model.predict(obs, deterministic=deterministic)
        return np.asarray(action), state


def _algorithm(library: str) -> Any:
    if library == "sb3":
        from stable_baselines3 import PPO
        return PPO
    if library == "sbx":
        try:
            from sbx import PPO as SBXPPO
        except ImportError as exc:
            raise ValueError(f"library 'sbx': SBX is not installed ({exc}); pip install sbx-rl") from exc
        return SBXPPO
    raise ValueError(f"library: expected one of {LIBRARIES}, got {library!r}")


def train(library: str, steps: int, seed: int = 0, hyperparams: str | Path | None = None
          ) -> tuple[NormalizedPolicy, dict[str, Any]]:
    """Train PPO of ``library`` (``"sb3"`` or ``"sbx"``) on ``hyperparams`` (default :data:`RECIPE`)
    for ``steps`` env steps; returns the policy and a row (``library``, ``steps``, ``learn_s``,
    ``env_steps_per_s``, ``torch_threads``)."""
    import torch
    from stable_baselines3.common.logger import Logger

    from agents.envs import make_train_env
    from agents.hyperparameters import DEFAULT_HYPERPARAMS_DIR, load_hyperparams
    from mjs_env._checks import as_int

    steps = as_int("steps", steps, 1)
    algorithm = _algorithm(library)
    hp = load_hyperparams("ppo", hyperparams or DEFAULT_HYPERPARAMS_DIR / RECIPE)
    threads = hp.torch_threads or 1
    torch.set_num_threads(threads)
    venv = make_train_env(hp.n_envs, seed, {}, hp.normalize, hp.vec_env or "dummy")
    kwargs = hp.algo_kwargs if library == "sb3" else sbx_kwargs(hp.algo_kwargs)
    extra = {"device": "cpu"} if library == "sb3" else {}
    model = algorithm(hp.policy, venv, seed=seed, verbose=0, **extra, **kwargs)
    model.set_logger(Logger(None, []))  # no output (SB3's default logger makes a folder in the temp dir)
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    row = {"library": library, "steps": int(model.num_timesteps), "learn_s": wall,
           "env_steps_per_s": model.num_timesteps / wall, "torch_threads": threads}
    return NormalizedPolicy(model, venv), row


def side_by_side(steps: int = 1_000_000, seed: int = 0, episodes: int = 20,
                 libraries: tuple[str, ...] = LIBRARIES, hyperparams: str | Path | None = None
                 ) -> dict[str, Any]:
    """Each of ``libraries`` trained by :func:`train`, one after the other in this process, its final
    model scored on ``episodes`` validation seeds from 2,000,000 against ``jump-lq``; printed
    (:func:`report`). Rows as :func:`train`'s plus ``validation_cost`` and ``ratio_to_jump_lq``."""
    from agents.bc import make_expert
    from agents.evaluation import evaluate_cost
    from agents.runs import git_commit, versions
    from mjs_env._checks import as_int

    episodes = as_int("episodes", episodes, 1)
    for library in libraries:
        _algorithm(library)  # a missing library is refused before any training
    reference = float(np.mean(evaluate_cost(make_expert("jump-lq"), episodes, VALIDATION_SEED0)))
    rows = []
    for library in libraries:
        policy, row = train(library, steps, seed, hyperparams)
        cost = float(np.mean(evaluate_cost(policy, episodes, VALIDATION_SEED0)))
        rows.append({**row, "validation_cost": cost, "ratio_to_jump_lq": cost / reference})
    result = {"recipe": str(hyperparams or RECIPE), "seed": seed, "episodes": episodes,
              "validation_seed0": VALIDATION_SEED0, "jump_lq_cost": reference, "rows": rows,
              "versions": versions(), "commit": git_commit()}
    print(report(result))
    return result


def report(result: dict[str, Any]) -> str:
    """The table :func:`side_by_side` measured, one row per library."""
    lines = [f"PPO on {result['recipe']}, training seed {result['seed']}: final model on validation seeds "
             f"{result['validation_seed0']}.. ({result['episodes']}), jump-lq {result['jump_lq_cost']:.4f}",
             f"{'library':<8} {'steps':>9} {'learn s':>8} {'env steps/s':>12} {'/ jump-lq':>10}"]
    lines += [f"{r['library']:<8} {r['steps']:>9d} {r['learn_s']:>8.1f} {r['env_steps_per_s']:>12.0f} "
              f"{r['ratio_to_jump_lq']:>10.3f}" for r in result["rows"]]
    return "\n".join(lines)


if __name__ == "__main__":
    from mjs_ism.commands.sbx_side_by_side import main

    raise SystemExit(main())
