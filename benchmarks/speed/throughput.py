"""Env throughput: ``gym.make("MJS-ISM-v0")`` against Gymnasium's ``Pendulum-v1``, in one process.

Both envs are stepped the same way: made with ``gym.make`` (so with the same wrapper stack), random
actions drawn before the timed loop, reset on episode end inside the loop, and the two alternate over
several repeats so that machine noise hits both alike. The figure reported is the median over repeats
of steps/s, and the median of the per-repeat ratios.

Run ``mjs-ism throughput`` or ``python -m benchmarks.speed.throughput``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np

import mjs_env  # noqa: F401  (registers MJS-ISM-v0)

__all__ = ["add_arguments", "main", "run", "time_env"]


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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=100_000,
                        help="env steps per timed repeat (default 100000, about 1 s)")
    parser.add_argument("--repeats", type=int, default=7,
                        help="alternating repeats of both envs; medians are reported (default 7)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the actions and resets")


def run(args: argparse.Namespace) -> dict[str, Any]:
    if args.steps < 1 or args.repeats < 1:
        raise ValueError(f"--steps and --repeats must be >= 1, got {args.steps} and {args.repeats}")
    time_env("MJS-ISM-v0", 1000, args.seed)  # warm-up: imports, caches
    time_env("Pendulum-v1", 1000, args.seed)
    mjs, pend, ratios = [], [], []
    for r in range(args.repeats):
        m = time_env("MJS-ISM-v0", args.steps, args.seed + r)
        p = time_env("Pendulum-v1", args.steps, args.seed + r)
        mjs.append(m)
        pend.append(p)
        ratios.append(m / p)
        print(f"repeat {r + 1}/{args.repeats}: MJS-ISM-v0 {m:,.0f} steps/s, "
              f"Pendulum-v1 {p:,.0f} steps/s, ratio {m / p:.2f}")
    result = {
        "mjs_steps_per_s": statistics.median(mjs),
        "pendulum_steps_per_s": statistics.median(pend),
        "ratio": statistics.median(ratios),
        "steps": args.steps,
        "repeats": args.repeats,
        "mjs_all": mjs,
        "pendulum_all": pend,
    }
    print(f"median: MJS-ISM-v0 {result['mjs_steps_per_s']:,.0f} steps/s, Pendulum-v1 "
          f"{result['pendulum_steps_per_s']:,.0f} steps/s, ratio {result['ratio']:.2f}")
    return result


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.speed.throughput``: the same as ``mjs-ism throughput`` (no ``--json``)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.speed.throughput",
                                     description=(__doc__ or "").split("\n\n")[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        run(args)
    except ValueError as exc:
        parser.error(str(exc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
