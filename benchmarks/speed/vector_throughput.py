"""Throughput of the batched :class:`~mjs_env.vector.MJSISMVectorEnv` on one core.

Compares env-steps/s of the batched env at N = 1, 64, 1024 copies (its default batched mode and its
``bitwise`` mode) with the single env (``gym.make``), with ``SyncVectorEnv`` of 8 single envs and with
Gymnasium's ``Pendulum-v1`` (``gym.make``, single env), all in one process, and prints the ratio of
the default batched env at N = 1024 to ``Pendulum-v1`` (the figure we hold it to: floor 50, goal 100).
Every variant runs the same workload: random actions drawn before the timed loop, the registered
1000-step horizon, autoresets (or resets) inside the loop; the batched env runs at least 1200 batched
steps, so every copy's episode ends and autoresets at least once. The variants alternate over the repeats
so that machine noise hits all alike; the figure is the median over repeats (the best is printed
too). The bare cost of the batched step's matrix products (the same products on the same arrays,
nothing else) is timed alike and the step's time is reported as a multiple of it.

One core: ``OMP_NUM_THREADS``/``OPENBLAS_NUM_THREADS``/``MKL_NUM_THREADS`` are set to 1 before
NumPy is imported when this module is run as ``python -m benchmarks.speed.vector_throughput``; if NumPy
was imported before (e.g. from another program), the result says ``"threads_pinned": false``.

``--profile`` prints instead where the batched step at N = 1024 spends its time: per-section
wall-clock timers over the benchmark's 1200 steps (resets included) and a cProfile of 300 of them.

``--ppo STEPS`` additionally trains PPO for STEPS env steps on the batched env (SB3 adapter) and on
``DummyVecEnv`` of the single env, with the same seeds and hyperparameters, and reports the mean
episode cost of each trained policy on the same held-out seeds.
"""

from __future__ import annotations

import os
import sys

# Pinned if numpy loads after the lines below; or, imported again by ``python -m``'s entry point
# (mjs_ism.commands.vector_throughput), if the copy run as __main__ pinned them.
_THREADS_PINNED = ("numpy" not in sys.modules
                   or bool(getattr(sys.modules.get("__main__"), "_THREADS_PINNED", False)))
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import functools  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from typing import Any  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import mjs_env  # noqa: E402,F401  (registers MJS-ISM-v0)
from mjs_env.protocol import MAX_EPISODE_STEPS, TEST_SEED0  # noqa: E402
from mjs_env.vector import MJSISMVectorEnv  # noqa: E402

__all__ = ["profile_sections", "run", "SECTIONS", "time_bare_products", "time_batched", "time_pendulum",
           "time_single", "time_sync", "train_ppo_pair"]

RATIO_N = 1024  # the batched env's size in the headline ratio to Pendulum-v1


def _actions(steps: int, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, n, 1)).astype(np.float32)


class _Timer:
    """Wall-clock and process CPU time of a block (the CPU time excludes waiting for a busy core)."""

    def __enter__(self) -> _Timer:
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self.wall
        self.cpu = time.process_time() - self.cpu

    def rates(self, n: int) -> tuple[float, float]:
        return n / self.wall, n / max(self.cpu, 1e-9)


def _time_vector(env: Any, n: int, steps: int, seed: int) -> tuple[float, float]:
    """Env-steps/s (wall, CPU) of a vector env of ``n`` copies over ``steps`` steps of random actions."""
    actions = _actions(steps, n, seed)
    env.reset(seed=seed)
    step = env.step
    with _Timer() as timer:
        for k in range(steps):
            step(actions[k])
    return timer.rates(n * steps)


def time_batched(n: int, steps: int, seed: int = 0, bitwise: bool = False) -> tuple[float, float]:
    """Env-steps/s (wall, CPU) of ``MJSISMVectorEnv(num_envs=n)`` over ``steps`` batched steps."""
    return _time_vector(MJSISMVectorEnv(num_envs=n, bitwise=bitwise), n, steps, seed)


def time_single(steps: int, seed: int = 0, env_id: str = "MJS-ISM-v0") -> tuple[float, float]:
    """Steps/s (wall, CPU) of ``gym.make(env_id)``, reset on episode end inside the loop."""
    env = gym.make(env_id)
    space = env.action_space
    assert isinstance(space, gym.spaces.Box)
    actions = np.random.default_rng(seed).uniform(space.low, space.high,
                                                  (steps, *space.shape)).astype(space.dtype)
    env.reset(seed=seed)
    step, reset = env.step, env.reset
    with _Timer() as timer:
        for k in range(steps):
            _, _, terminated, truncated, _ = step(actions[k])
            if terminated or truncated:
                reset()
    return timer.rates(steps)


def time_pendulum(steps: int, seed: int = 0) -> tuple[float, float]:
    """Steps/s (wall, CPU) of Gymnasium's ``gym.make("Pendulum-v1")``, the same loop as the single env."""
    return time_single(steps, seed, env_id="Pendulum-v1")


def time_sync(n: int, steps: int, seed: int = 0) -> tuple[float, float]:
    """Env-steps/s (wall, CPU) of ``SyncVectorEnv`` of ``n`` single envs (next-step autoreset)."""
    return _time_vector(gym.vector.SyncVectorEnv([lambda: gym.make("MJS-ISM-v0") for _ in range(n)]),
                        n, steps, seed)


def time_bare_products(n: int, steps: int, seed: int = 0, bitwise: bool = False) -> float:
    """CPU seconds per call of the batched step's matrix products alone, on random states.

    The default mode's product: one ``[out_F[0], out_F[1], ...] @ W`` over the modes' blocks (the
    tables of :func:`mjs_env.tables.step_tables`); bitwise: one ``out_F[mode] @ s`` per copy.
    """
    env = MJSISMVectorEnv(num_envs=n, bitwise=bitwise)
    out_F = env.tables.out_F
    n_modes, _, ns = out_F.shape
    rng = np.random.default_rng(seed)
    if bitwise:
        S = rng.normal(size=(n, ns, 1))
        mode = rng.integers(0, n_modes, n)
        F = out_F[mode]

        def product() -> None:
            np.matmul(F, S)
    else:
        F_blocks = np.ascontiguousarray(np.concatenate(list(out_F), axis=1))
        W = rng.normal(size=(n_modes * ns, n))

        def product() -> None:
            F_blocks @ W
    with _Timer() as timer:
        for _ in range(steps):
            product()
    return timer.cpu / steps


# The step's parts (methods of MJSISMVectorEnv), timed by profile_sections; nested ones (_product
# inside _advance, which also takes the jumps; _write_chunks inside _reset_rows) count in both. The
# compiled kernels (mjs_env._kernels) stage u and d in _stage_compiled and form the cost and the
# observations in _score_compiled; without them _stage_numpy and _score_numpy run.
SECTIONS = ("_check_actions", "_stage_compiled", "_stage_numpy", "_advance", "_product",
             "_score_compiled", "_score_numpy", "_diverged", "_reset_rows", "_write_chunks", "_build")


def profile_sections(n: int = RATIO_N, steps: int = int(1.2 * MAX_EPISODE_STEPS), seed: int = 0
                     ) -> dict[str, float]:
    """Microseconds per batched step spent in each of the step's parts (:data:`SECTIONS`), and
    ``"step"`` for the whole step, over ``steps`` steps of random actions at ``n`` copies."""
    env = MJSISMVectorEnv(num_envs=n)
    actions = _actions(steps, n, seed)
    env.reset(seed=seed)
    spent = dict.fromkeys(SECTIONS, 0.0)
    for name in SECTIONS:
        method = getattr(env, name)

        def timed(*args: Any, _method: Callable[..., Any] = method, _name: str = name, **kw: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return _method(*args, **kw)
            finally:
                spent[_name] += time.perf_counter() - t0

        setattr(env, name, timed)  # on the instance: the class stays as it is
    t0 = time.perf_counter()
    for k in range(steps):
        env.step(actions[k])
    out = {"step": (time.perf_counter() - t0) / steps * 1e6}
    out.update({name: v / steps * 1e6 for name, v in spent.items()})
    return out


def _print_profile(seed: int) -> dict[str, float]:
    import cProfile
    import pstats

    sections = profile_sections(seed=seed)
    print(f"batched env, N = {RATIO_N}, per step over {int(1.2 * MAX_EPISODE_STEPS)} steps (wall clock, "
          "nested parts count in their callers too):")
    for name, us in sorted(sections.items(), key=lambda kv: -kv[1]):
        print(f"  {name:>16}: {us:8.1f} us")
    env = MJSISMVectorEnv(num_envs=RATIO_N)
    actions = _actions(1200, RATIO_N, seed)
    env.reset(seed=seed)
    for k in range(900):  # into the episodes; the last 300 steps hold the autoresets at step 1000
        env.step(actions[k])
    profiler = cProfile.Profile()
    profiler.enable()
    for k in range(900, 1200):
        env.step(actions[k])
    profiler.disable()
    print()
    print("cProfile of steps 900-1200 (by own time):")
    pstats.Stats(profiler).sort_stats("tottime").print_stats(15)
    return sections


def _summary(values: list[tuple[float, float]]) -> dict[str, Any]:
    wall, cpu = [v[0] for v in values], [v[1] for v in values]
    return {"median": statistics.median(wall), "best": max(wall), "cpu_median": statistics.median(cpu),
            "cpu_best": max(cpu), "all": wall, "cpu_all": cpu}


def _time_batched_repeat(n: int, steps: int, seed: int, bitwise: bool, r: int
                         ) -> tuple[float, float]:
    return time_batched(n, steps, seed + r, bitwise)


def throughput(sizes: list[int], steps: int, repeats: int, seed: int, sync_n: int = 8
               ) -> dict[str, Any]:
    """Time every variant ``repeats`` times, alternating; medians and bests of env-steps/s."""
    variants: dict[str, Callable[[int], tuple[float, float]]] = {
        "pendulum": lambda r: time_pendulum(steps, seed + r),
        "single": lambda r: time_single(steps, seed + r),
        f"sync{sync_n}": lambda r: time_sync(sync_n, max(1, steps // sync_n), seed + r),
    }
    for n in sizes:
        # At least 1.2 horizons (1200 steps), so that every copy's episode ends and autoresets
        # inside the timed loop; small N run as many env steps as the single env.
        batched_steps = max(int(1.2 * MAX_EPISODE_STEPS), steps // n)
        for bitwise in (False, True):
            name = f"batched{n}" + ("_bitwise" if bitwise else "")
            variants[name] = functools.partial(_time_batched_repeat, n, batched_steps, seed, bitwise)
    time_single(1000, seed)  # warm-up: imports and caches
    time_batched(64, 100, seed)
    samples: dict[str, list[tuple[float, float]]] = {name: [] for name in variants}
    for r in range(repeats):
        for name, fn in variants.items():
            samples[name].append(fn(r))
            wall, cpu = samples[name][-1]
            print(f"  repeat {r + 1}/{repeats} {name:>20}: {wall:>13,.0f} env-steps/s wall, "
                  f"{cpu:>13,.0f} per CPU s", flush=True)
    out = {name: _summary(v) for name, v in samples.items()}
    # The headline: per repeat, the default batched env at N = 1024 over Pendulum-v1 (CPU rates, so
    # that waiting for a busy core does not count), and the median of those ratios.
    key = f"batched{RATIO_N}"
    if key in samples:
        ratios = [b[1] / p[1] for b, p in zip(samples[key], samples["pendulum"], strict=True)]
        walls = [b[0] / p[0] for b, p in zip(samples[key], samples["pendulum"], strict=True)]
        out["ratio_vs_pendulum"] = {"variant": key, "median": statistics.median(ratios),
                                    "all": ratios, "wall_median": statistics.median(walls)}
    return out


def train_ppo_pair(timesteps: int, n_envs: int = 8, seed: int = 0, eval_episodes: int = 10,
                   bitwise: bool = False) -> dict[str, Any]:
    """PPO on the batched env (SB3 adapter) and on DummyVecEnv of the single env, same seeds.

    Both use the same hyperparameters and seed; each trained policy is scored on the single env
    (``DummyVecEnv``) over ``eval_episodes`` held-out episodes from ``TEST_SEED0``. The episode
    cost is minus the return.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

    from agents.vec_env import MJSISMSB3VecEnv

    torch.set_num_threads(1)
    makers: dict[str, Callable[[], VecEnv]] = {
        "batched": lambda: VecMonitor(MJSISMSB3VecEnv(num_envs=n_envs, bitwise=bitwise)),
        "dummy_vec_env": lambda: DummyVecEnv([lambda: Monitor(gym.make("MJS-ISM-v0"))
                                              for _ in range(n_envs)]),
    }
    out: dict[str, Any] = {"timesteps": timesteps, "n_envs": n_envs, "seed": seed,
                           "bitwise": bitwise, "eval_episodes": eval_episodes}
    for name, make in makers.items():
        venv = make()
        model = PPO("MlpPolicy", venv, n_steps=max(8, 2048 // n_envs), batch_size=256, seed=seed,
                    device="cpu", verbose=0)
        model.set_logger(Logger(None, []))  # no output (SB3's default logger makes a folder in the temp dir)
        t0 = time.perf_counter()
        model.learn(timesteps)
        elapsed = time.perf_counter() - t0
        eval_env = DummyVecEnv([lambda: Monitor(gym.make("MJS-ISM-v0"))])
        eval_env.seed(TEST_SEED0)
        returns, _ = evaluate_policy(model, eval_env, n_eval_episodes=eval_episodes,
                                     deterministic=True, return_episode_rewards=True)
        costs = [-float(r) for r in np.atleast_1d(returns)]
        out[name] = {"mean_cost": statistics.mean(costs), "std_cost": statistics.pstdev(costs),
                     "costs": costs, "train_s": elapsed}
        print(f"  PPO {timesteps} steps on {name:>13}: mean episode cost "
              f"{out[name]['mean_cost']:.2f} +- {out[name]['std_cost']:.2f} "
              f"(train {elapsed:.0f} s)", flush=True)
        venv.close()
    return out


def run(sizes: Sequence[int] = (1, 64, 1024), steps: int = 20000, repeats: int = 3, seed: int = 0,
        ppo: int = 0, ppo_bitwise: bool = False, profile: bool = False, no_throughput: bool = False
        ) -> dict[str, Any]:
    """``python -m benchmarks.speed.vector_throughput``: the timings its flags ask for, printed; the
    result its ``--json`` writes."""
    sizes = list(sizes)
    if steps < 1 or repeats < 1 or any(n < 1 for n in sizes) or ppo < 0:
        raise ValueError(f"--steps, --repeats and --sizes must be >= 1 and --ppo >= 0, got "
                         f"{steps}, {repeats}, {sizes}, {ppo}")
    result: dict[str, Any] = {"threads_pinned": _THREADS_PINNED,
                              "omp_threads": os.environ.get("OMP_NUM_THREADS"),
                              "steps": steps, "repeats": repeats}
    if profile:
        result["profile_us_per_step"] = _print_profile(seed)
        return result
    if not no_throughput:
        _run_throughput(sizes, steps, repeats, seed, result)
    if ppo:
        print()
        result["ppo"] = train_ppo_pair(ppo, seed=seed, bitwise=ppo_bitwise)
    return result


def _run_throughput(sizes: list[int], steps: int, repeats: int, seed: int, result: dict[str, Any]) -> None:
    print(f"env-steps/s, one core (threads pinned: {_THREADS_PINNED}), {repeats} repeats")
    result["throughput"] = thr = throughput(sizes, steps, repeats, seed)
    bare = {}
    for n in sizes:
        for bitwise in (False, True):
            name = f"batched{n}" + ("_bitwise" if bitwise else "")
            t_bare = min(time_bare_products(n, 2000, seed, bitwise) for _ in range(3))
            t_step = n / thr[name]["cpu_median"]
            bare[name] = {"bare_product_s": t_bare, "step_s": t_step, "ratio": t_step / t_bare}
    result["bare_products"] = bare
    single, pend = thr["single"]["cpu_median"], thr["pendulum"]["cpu_median"]
    print("\nmedians over repeats; 'per CPU s' divides by the process CPU time (what one idle core "
          "would take)")
    print(f"{'variant':>20} {'wall /s':>13} {'per CPU s':>13} {'x single':>9} {'x Pendulum':>11} "
          f"{'step/products':>14}")
    for name, v in thr.items():
        if name == "ratio_vs_pendulum":
            continue
        ratio = f"{bare[name]['ratio']:.1f}" if name in bare else "-"
        print(f"{name:>20} {v['median']:>13,.0f} {v['cpu_median']:>13,.0f} "
              f"{v['cpu_median'] / single:>9.1f} {v['cpu_median'] / pend:>11.1f} {ratio:>14}")
    if "ratio_vs_pendulum" in thr:
        r = thr["ratio_vs_pendulum"]
        print(f"\nbatched env, N = {RATIO_N}, over Pendulum-v1 (same process, per CPU s, median of "
              f"{len(r['all'])} repeats): {r['median']:.1f}x (wall clock {r['wall_median']:.1f}x); "
              "floor 50x, goal 100x")


if __name__ == "__main__":
    from mjs_ism.commands.vector_throughput import main

    raise SystemExit(main())
