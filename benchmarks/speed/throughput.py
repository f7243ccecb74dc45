"""Env throughput: ``gym.make("MJS-ISM-v0")`` against Gymnasium's ``Pendulum-v1``, in one process.

Both envs are stepped the same way: made with ``gym.make`` (so with the same wrapper stack), random
actions drawn before the timed loop, reset on episode end inside the loop, and the two alternate over
several repeats so that machine noise hits both alike. The figure reported is the median over repeats
of steps/s, and the median of the per-repeat ratios.

Run ``mjs-ism throughput`` or ``python -m benchmarks.speed.throughput``.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np

import mjs_env  # noqa: F401  (registers MJS-ISM-v0)

__all__ = ["run", "time_env"]


def time_env(env_id: str, steps: int, seed: int = 0, **kwargs: Any) -> float:
    """Steps per second of ``gym.make(env_id, **kwargs)`` over ``steps`` random-action steps."""
    env = gym.make(env_id, **kwargs)
    space = env.action_space
    assert isinstance(space, gym.spaces.Box)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(space.low, space.high, size=(steps, *space.shape)).astype(space.dtype)
    env.reset(seed=seed)
    step, reset = env.step, env.reset
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, terminated, truncated, _ = step(actions[k])
        if terminated or truncated:
            reset()
    elapsed = time.perf_counter() - t0
    env.close()
    return steps / elapsed


def run(steps: int = 100_000, repeats: int = 7, seed: int = 0) -> dict[str, Any]:
    """``mjs-ism throughput``: ``repeats`` alternating timings of ``steps`` steps of each env, printed;
    the medians and every repeat's figure."""
    if steps < 1 or repeats < 1:
        raise ValueError(f"--steps and --repeats must be >= 1, got {steps} and {repeats}")
    time_env("MJS-ISM-v0", 1000, seed)  # warm-up: imports, caches
    time_env("Pendulum-v1", 1000, seed)
    mjs, pend, ratios = [], [], []
    for r in range(repeats):
        m = time_env("MJS-ISM-v0", steps, seed + r)
        p = time_env("Pendulum-v1", steps, seed + r)
        mjs.append(m)
        pend.append(p)
        ratios.append(m / p)
        print(f"repeat {r + 1}/{repeats}: MJS-ISM-v0 {m:,.0f} steps/s, "
              f"Pendulum-v1 {p:,.0f} steps/s, ratio {m / p:.2f}")
    result = {
        "mjs_steps_per_s": statistics.median(mjs),
        "pendulum_steps_per_s": statistics.median(pend),
        "ratio": statistics.median(ratios),
        "steps": steps,
        "repeats": repeats,
        "mjs_all": mjs,
        "pendulum_all": pend,
    }
    print(f"median: MJS-ISM-v0 {result['mjs_steps_per_s']:,.0f} steps/s, Pendulum-v1 "
          f"{result['pendulum_steps_per_s']:,.0f} steps/s, ratio {result['ratio']:.2f}")
    return result


if __name__ == "__main__":
    from mjs_ism.commands.throughput import main

    raise SystemExit(main())
