"""Episodes of one policy on a batch of seeds: lockstep on single envs, or on the batched env.

:func:`rollout` runs one ``gym.make`` env per seed and one batched ``predict`` per step;
:func:`rollout_vector` runs the same episodes on one :class:`mjs_env.vector.MJSISMVectorEnv`;
:func:`rollout_each` runs them one at a time for a policy that must be told each episode's seed
before it starts (``needs_episode_seed``, the hindsight reference).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from benchmarks.metrics import Trace
from benchmarks.scenarios import Scenario
from mjs_env.protocol import MAX_EPISODE_STEPS

__all__ = [
    "ObservationShapeError",
    "PolicyError",
    "rollout",
    "rollout_each",
    "rollout_vector",
]


class PolicyError(RuntimeError):
    """A policy's ``predict`` raised: the comparison reports that policy as "error" and goes on.

    Attributes
    ----------
    label : str
        The policy's label.
    cause : BaseException
        What ``predict`` raised (also ``__cause__``).
    """

    def __init__(self, label: str, cause: BaseException) -> None:
        super().__init__(f"policy {label!r}: predict raised {type(cause).__name__}: {cause}")
        self.label, self.cause = label, cause


class ObservationShapeError(ValueError):
    """The policy's observation space differs from the env's: the policy does not apply there.

    Attributes
    ----------
    label : str
        The policy's label.
    expected, got : tuple of int
        The policy's observation shape and the env's.
    """

    def __init__(self, label: str, expected: tuple[int, ...], got: tuple[int, ...]) -> None:
        super().__init__(f"policy {label!r} expects observations of shape {expected}, the env gives {got}")
        self.label, self.expected, self.got = label, expected, got


# Per-process pool of envs: making one costs tens of ms (matrix exponentials), and ``reset(seed=s)``
# redraws everything an episode depends on, so reusing an env changes no result.
_ENV_POOL: dict[tuple[str, int | None], list[Any]] = {}


def _envs(scenario: Scenario, max_steps: int | None, n: int) -> list[Any]:
    # Keyed on the scenario's content: two scenarios may share a name (a file and a built-in).
    pool = _ENV_POOL.setdefault((scenario.content_key(), max_steps), [])
    while len(pool) < n:
        pool.append(scenario.make_env(max_steps))
    return pool[:n]


def _check_obs_shape(policy: Any, obs: np.ndarray, label: str) -> None:
    pol_space = getattr(policy, "observation_space", None)
    if pol_space is not None and getattr(pol_space, "shape", None) not in (None, obs.shape[1:]):
        raise ObservationShapeError(label, tuple(pol_space.shape), tuple(obs.shape[1:]))


def _act(policy: Any, obs: np.ndarray, state: Any, start: np.ndarray, p: int, label: str
         ) -> tuple[np.ndarray, Any, np.ndarray | None]:
    """One batched ``predict``: actions ``(B, p)`` float32, the new state, ``last_h_hat`` ``(B, .)``."""
    B = obs.shape[0]
    try:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
    except Exception as exc:  # noqa: BLE001 - re-raised with the policy named; compare reports it
        raise PolicyError(label, exc) from exc
    a = np.asarray(action, dtype=np.float64)
    if a.size != B * p:
        raise ValueError(f"policy {label!r}: expected actions of shape ({B}, {p}) for a batch of {B} "
                         f"observations, got shape {np.shape(action)}")
    hh = getattr(policy, "last_h_hat", None)
    if hh is not None:
        hh = np.asarray(hh, dtype=np.float64)
        hh = hh.reshape(B, -1) if hh.size and hh.size % B == 0 else None  # ignore a malformed one
    return a.reshape(B, p).astype(np.float32), state, hh


def rollout(policy: Any, scenario: Scenario, seeds: Sequence[int], max_steps: int | None = None,
            label: str = "policy") -> list[Trace]:
    """Run one episode per seed, all in lockstep, with one ``predict`` call per step for the batch.

    A non-finite action ends that episode as diverged (charged the env's divergence penalty, as a
    diverging state is); the other episodes go on. Finished episodes keep receiving their last
    observation, and their actions are ignored.
    """
    B = len(seeds)
    envs = _envs(scenario, max_steps, B)
    first = [env.reset(seed=int(s)) for env, s in zip(envs, seeds, strict=True)]
    obs = np.stack([o for o, _ in first])
    infos: list[list[dict[str, Any]]] = [[i] for _, i in first]
    rewards: list[list[float]] = [[] for _ in range(B)]
    h_hat: list[list[Any]] = [[] for _ in range(B)]
    diverged = [False] * B
    reason = ["time limit"] * B
    penalty = [0.0] * B
    active = np.ones(B, dtype=bool)
    start = np.ones(B, dtype=bool)
    p = int(np.prod(envs[0].action_space.shape or (1,)))
    unwrapped: Any = envs[0].unwrapped
    _check_obs_shape(policy, obs, label)
    state = None
    while active.any():
        a, state, hh = _act(policy, obs, state, start, p, label)
        start = np.zeros(B, dtype=bool)
        for i in np.flatnonzero(active):
            if hh is not None:
                h_hat[i].append(hh[i])
            if not np.all(np.isfinite(a[i])):
                diverged[i], reason[i], active[i] = True, "non-finite action", False
                penalty[i] = float(unwrapped.divergence_penalty)
                continue
            o, r, terminated, truncated, info = envs[i].step(a[i])
            obs[i] = o
            rewards[i].append(float(r))
            infos[i].append(info)
            if terminated:
                diverged[i], reason[i] = True, "diverged"
            if terminated or truncated:
                active[i] = False
    dt, u_max = float(unwrapped.dt), float(unwrapped.u_max)
    return [Trace.from_infos(infos[i], rewards[i], dt, u_max, h_hat=h_hat[i] or None,
                             diverged=diverged[i], penalty=penalty[i], reason=reason[i])
            for i in range(B)]


_TRACE_KEYS = ("t", "e", "y", "y_h", "u", "mode", "jumps", "h")


def rollout_vector(policy: Any, scenario: Scenario, seeds: Sequence[int], max_steps: int | None = None,
                   label: str = "policy", bitwise: bool = False) -> list[Trace]:
    """:func:`rollout` on the batched :class:`mjs_env.vector.MJSISMVectorEnv`: one env step per step.

    The same episodes as :func:`rollout` (copy ``k`` is the single env seeded ``seeds[k]``): identical
    traces with ``bitwise=True``, equal to rounding otherwise (docs/vector.md). Finished copies are
    autoreset by the vector env and their data ignored, as :func:`rollout` ignores finished episodes.
    """
    from mjs_env.vector import MJSISMVectorEnv

    B = len(seeds)
    kwargs = dict(scenario.env_kwargs)
    plant = scenario.env_plant()
    if plant is not None:
        kwargs["plant"] = plant
    horizon = int(max_steps) if max_steps is not None else MAX_EPISODE_STEPS
    env = MJSISMVectorEnv(num_envs=B, max_episode_steps=horizon, bitwise=bitwise, **kwargs)
    obs, info = env.reset(seed=[int(s) for s in seeds])
    hist = {k: [np.array(info[k])] for k in _TRACE_KEYS if k in info}
    rewards: list[np.ndarray] = []
    h_hats: list[np.ndarray | None] = []
    n_steps = np.zeros(B, dtype=np.int64)  # env steps of each episode
    n_hat = np.zeros(B, dtype=np.int64)  # predict calls while active (as rollout records last_h_hat)
    diverged = np.zeros(B, dtype=bool)
    reason = ["time limit"] * B
    penalty = np.zeros(B)
    active = np.ones(B, dtype=bool)
    start = np.ones(B, dtype=bool)
    p = int(np.prod(env.single_action_space.shape or (1,)))
    _check_obs_shape(policy, obs, label)
    state = None
    while active.any():
        a, state, hh = _act(policy, obs, state, start, p, label)
        start = np.zeros(B, dtype=bool)
        h_hats.append(hh)
        n_hat[active] += 1
        bad = active & ~np.all(np.isfinite(a), axis=1)
        for i in np.flatnonzero(bad):
            reason[i] = "non-finite action"
        diverged |= bad
        penalty[bad] = env.divergence_penalty
        active &= ~bad
        a[~active] = 0.0  # finished or failed copies: any finite action, the results are ignored
        obs, r, terminated, truncated, info = env.step(a)
        rewards.append(np.array(r, dtype=np.float64))
        for k in hist:
            hist[k].append(np.array(info[k]))
        n_steps[active] += 1
        for i in np.flatnonzero(active & terminated):
            reason[i] = "diverged"
        diverged |= active & terminated
        active &= ~(terminated | truncated)
    env.close()
    H = {k: np.stack(v) for k, v in hist.items()}
    R = np.stack(rewards)

    def col(key: str, j: int, n: int) -> np.ndarray:
        return H[key][: n + 1, j].reshape(n + 1, -1).astype(np.float64)

    traces = []
    for j in range(B):
        n, m = int(n_steps[j]), int(n_hat[j])
        rows = [hh[j] for hh in h_hats[:m] if hh is not None]
        h_hat = np.array(rows, dtype=np.float64) if len(rows) == m and m else None
        traces.append(Trace(t=H["t"][: n + 1, j].astype(np.float64), e=col("e", j, n), y=col("y", j, n),
                            y_h=col("y_h", j, n), u=col("u", j, n),
                            mode=H["mode"][: n + 1, j].astype(np.int64),
                            jumps=H["jumps"][: n + 1, j].astype(np.int64), reward=R[:n, j],
                            dt=float(env.dt), u_max=float(env.u_max),
                            h=col("h", j, n) if "h" in H else None, h_hat=h_hat,
                            diverged=bool(diverged[j]), penalty=float(penalty[j]), reason=reason[j]))
    return traces


def rollout_each(policy: Any, scenario: Scenario, seeds: Sequence[int], max_steps: int | None = None,
                 label: str = "policy") -> list[Trace]:
    """:func:`rollout` one seed at a time, calling ``policy.begin_episode(make_env, seed)`` first.

    For a policy with ``needs_episode_seed = True`` (the hindsight reference): it plans each episode
    on a fresh env of the scenario (``make_env()``, same plant and time limit) reset with the seed,
    so it knows the episode's future; then it acts through ``predict`` as any policy does.
    """

    def make_env() -> Any:
        return scenario.make_env(max_steps)

    traces: list[Trace] = []
    for seed in seeds:
        try:
            policy.begin_episode(make_env, int(seed))
        except Exception as exc:  # noqa: BLE001 - as a raising predict: reported, the run goes on
            raise PolicyError(label, exc) from exc
        traces += rollout(policy, scenario, [int(seed)], max_steps, label)
    return traces
