"""``python -m benchmarks.hidden_mode``: the hidden-mode policies against the mode-observed experts.

The policies themselves are :mod:`baselines.mode_estimation`; this script measures them (docs/hidden-mode.md).
Both runs of a policy use the same seeds, so they face the same modes and disturbances; the mode
errors are scored against ``info["mode"]`` here only: the policies never see ``info``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import mjs_env
from baselines.mode_estimation import HIDDEN_BASELINES
from baselines.registry import make_baseline
from mjs_env._checks import one_of
from mjs_env.rollout import StepView, run_episodes
from mjs_env.settings import EnvConfig

__all__ = ["measure", "measure_all"]

FloatArray = NDArray[np.float64]


def _episodes(policy: Any, seeds: Sequence[int], max_steps: int, env_kwargs: dict[str, Any],
              record_mode: bool) -> tuple[FloatArray, int, int]:
    """Lockstep episodes of ``policy``: per-seed costs (-return), and mode errors / steps scored against
    ``info["mode"]`` (the scoring only: the policy never sees ``info``)."""
    counts = [0, 0]

    def score(step: StepView) -> None:
        true_mode = np.array([info["mode"] for info in step.infos])
        counts[0] += int(np.sum((step.policy.last_mode_hat != true_mode)[step.active]))
        counts[1] += int(step.active.sum())

    done = run_episodes(policy, seeds, {**env_kwargs, "max_episode_steps": max_steps},
                        observe=score if record_mode else None)
    return done.costs, counts[0], counts[1]


def measure(name: str, seeds: Sequence[int], max_steps: int = 1000,
            env_kwargs: dict[str, Any] | None = None,
            estimator: dict[str, Any] | None = None) -> dict[str, Any]:
    """Score the hidden-mode policy ``name`` against its inner baseline with the mode observed.

    Both run the same seeds on ``gym.make("MJS-ISM-v0", **env_kwargs)``, the hidden-mode policy with
    ``observe_mode=False`` and the inner one with ``observe_mode=True`` (everything else equal, so the
    episodes face the same modes and disturbances). ``estimator``: :class:`ModeEstimator` keywords.

    Returns
    -------
    dict
        ``policy``, ``inner``, ``seeds``, ``cost_hidden`` and ``cost_observed`` (per seed, -return),
        ``mean_cost_hidden``, ``mean_cost_observed``, ``ratio`` (of the means), ``max_seed_ratio``,
        ``mode_errors``, ``steps`` and ``mode_error_rate`` (estimated mode != ``info["mode"]``, over the
        steps the policy acted on).
    """
    one_of("name", name, tuple(HIDDEN_BASELINES))
    kw = dict(env_kwargs or {})
    mjs_env.register_envs()

    def config(observe: bool) -> EnvConfig:
        env = gym.make(mjs_env.ENV_ID, disable_env_checker=True, **{**kw, "observe_mode": observe})
        cfg: EnvConfig = env.unwrapped.config  # type: ignore[attr-defined]
        env.close()
        return cfg

    inner = HIDDEN_BASELINES[name]
    c_obs, _, _ = _episodes(make_baseline(inner, config(True)), seeds, max_steps,
                            {**kw, "observe_mode": True}, record_mode=False)
    c_hid, wrong, steps = _episodes(make_baseline(name, config(False), estimator=dict(estimator or {})),
                                    seeds, max_steps,
                                    {**kw, "observe_mode": False}, record_mode=True)
    return {"policy": name, "inner": inner, "seeds": [int(s) for s in seeds], "env_kwargs": kw,
            "estimator": dict(estimator or {}),
            "cost_hidden": c_hid, "cost_observed": c_obs,
            "mean_cost_hidden": float(c_hid.mean()), "mean_cost_observed": float(c_obs.mean()),
            "ratio": float(c_hid.mean() / c_obs.mean()), "max_seed_ratio": float(np.max(c_hid / c_obs)),
            "mode_errors": wrong, "steps": steps, "mode_error_rate": wrong / steps if steps else float("nan")}


def measure_all(policies: Sequence[str], seeds: Sequence[int], max_steps: int = 1000,
                env_kwargs: dict[str, Any] | None = None, estimator: dict[str, Any] | None = None,
                where: str = "validation") -> list[dict[str, Any]]:
    """:func:`measure` for each of ``policies`` on the same ``seeds`` (of the range ``where``), one
    console line per policy; the results in that order."""
    results = []
    for name in policies:
        r = measure(name, seeds, max_steps, env_kwargs=env_kwargs, estimator=estimator)
        results.append(r)
        print(f"{name} on {len(seeds)} {where} seeds from {seeds[0]}: "
              f"mean cost {r['mean_cost_hidden']:.4f} (mode hidden) vs {r['mean_cost_observed']:.4f} "
              f"({r['inner']}, mode observed): "
              f"ratio {r['ratio']:.4f}, worst seed {r['max_seed_ratio']:.4f}; "
              f"mode errors {r['mode_errors']}/{r['steps']} = {r['mode_error_rate']:.2e}")
    return results


if __name__ == "__main__":
    from mjs_ism.commands.hidden_mode import main

    raise SystemExit(main())
