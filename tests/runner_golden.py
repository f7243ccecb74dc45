"""The outputs of every episode-scoring path on a few seeds, as flat named arrays, and their digests.

``tests/data/runner_golden.json`` holds the digest (dtype, shape, SHA-256 of the bytes, and the sum
for a reader) of each array, recorded from each path's own episode loop; ``tests/test_runner_golden.py``
checks that the paths, all on :func:`mjs_env.rollout.run_episodes`, reproduce every array bit for
bit (equal digests: same dtype, shape and bytes). Regenerate the file (only when the env's numerics
change on purpose) with ``python tests/runner_golden.py`` from the repository root.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

GOLDEN = Path(__file__).resolve().parent / "data" / "runner_golden.json"
TEST_SEEDS = (1_000_000, 1_000_001, 1_000_002)
STEPS = 300  # 3 s episodes: jumps, the observer's transient and the nan/push early ends all happen
TRACE_ARRAYS = ("t", "e", "y", "y_h", "u", "mode", "jumps", "reward", "h", "h_hat")
PAPER_ARRAYS = ("t", "mode", "x", "y", "y_h", "h", "h_hat", "s", "u", "e", "rewards")


def _traces(out: dict[str, np.ndarray], prefix: str, traces: list[Any]) -> None:
    for k, tr in enumerate(traces):
        for name in TRACE_ARRAYS:
            value = getattr(tr, name)
            out[f"{prefix}/{k}/{name}"] = np.array([]) if value is None else np.asarray(value)
        out[f"{prefix}/{k}/end"] = np.array([tr.diverged, tr.penalty, tr.reason], dtype=object).astype(str)


def outputs() -> dict[str, np.ndarray]:
    """Every scoring path's outputs, keyed ``path/policy/.../array``."""
    from agents.evaluation import evaluate_cost
    from agents.evaluation import rollout as agent_rollout
    from baselines.registry import make_baseline
    from benchmarks.compare import rollout, rollout_vector
    from benchmarks.hidden_mode import measure
    from benchmarks.lqg_horizon_study import window_costs
    from benchmarks.paper import run_episode
    from benchmarks.policies import build_policy, parse_policy_spec
    from benchmarks.scenarios import episode_cost, get_scenario
    from mjs_env.registration import make

    out: dict[str, np.ndarray] = {}
    for scenario in ("default", "perturbed-plant"):
        sc = get_scenario(scenario)
        for spec in ("jump-lq", "ism", "test_compare:make_nan", "test_compare:make_push"):
            label = spec.rsplit(":", 1)[-1]
            policy = build_policy(parse_policy_spec(spec), sc.policy_config())
            _traces(out, f"compare/{scenario}/{label}", rollout(policy, sc, TEST_SEEDS, STEPS, label))
            for bitwise in (True, False):
                _traces(out, f"compare-vector-{bitwise}/{scenario}/{label}",
                        rollout_vector(policy, sc, TEST_SEEDS, STEPS, label, bitwise=bitwise))
        out[f"episode_cost/{scenario}"] = np.array(
            [episode_cost(make_baseline("jump-lq", sc.policy_config()), sc, s, STEPS) for s in TEST_SEEDS])
    for name in ("ism", "ism-printed-literal"):
        tr = run_episode(name, TEST_SEEDS[0], 1000, {})  # the literal design diverges at 4.15 s
        for key in PAPER_ARRAYS:
            out[f"paper/{name}/{key}"] = np.asarray(tr[key])
        out[f"paper/{name}/diverged_at"] = np.array([np.nan if tr["diverged_at"] is None else tr["diverged_at"]])
    fast = get_scenario("fast-switching")
    out["window_costs"] = np.array(window_costs(make_baseline("jump-lq", fast.policy_config()), fast,
                                                2_000_000, 1200, 100))
    hidden = measure("ism-hidden", TEST_SEEDS, max_steps=STEPS)
    for key in ("cost_hidden", "cost_observed", "mode_errors", "steps"):
        out[f"hidden_mode/{key}"] = np.asarray(hidden[key])
    env = make(max_episode_steps=STEPS)
    expert = make_baseline("ism", env.unwrapped.config)
    env.close()
    data = agent_rollout(expert, 2, TEST_SEEDS[0], {"max_episode_steps": STEPS})
    for key in ("obs", "actions", "episode", "costs"):
        out[f"agents/{key}"] = getattr(data, key)
    out["agents/evaluate_cost"] = np.array(evaluate_cost(expert, 3, TEST_SEEDS[0], {"max_episode_steps": STEPS}))
    return out


def digest(a: np.ndarray) -> dict[str, Any]:
    """``dtype``, ``shape``, ``sha256`` of the C-ordered bytes and (for a reader) ``sum`` of an array."""
    a = np.ascontiguousarray(a)
    total = float(np.sum(a)) if a.dtype.kind in "biuf" else None
    total = total if total is not None and np.isfinite(total) else None
    data = a.tobytes() if a.dtype.kind != "U" else "\x00".join(a.ravel().tolist()).encode()
    return {"dtype": str(a.dtype), "shape": list(a.shape), "sha256": hashlib.sha256(data).hexdigest(),
            "sum": total}


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    digests = {key: digest(value) for key, value in outputs().items()}
    lines = [f"{json.dumps(key)}: {json.dumps(digests[key])}" for key in sorted(digests)]
    GOLDEN.write_text("{\n" + ",\n".join(lines) + "\n}\n")
    print(f"{GOLDEN}: {len(digests)} arrays, {GOLDEN.stat().st_size / 1e3:.0f} kB")
