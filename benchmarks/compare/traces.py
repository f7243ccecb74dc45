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
from benchmarks.policies import PolicyFailure
from benchmarks.scenarios import Scenario
from mjs_env.protocol import MAX_EPISODE_STEPS
from mjs_env.rollout import END_NONFINITE, END_TERMINATED, END_TRUNCATED, Episodes, StepView, run_episodes

__all__ = [
    "ObservationShapeError",
    "PolicyError",
    "rollout",
    "rollout_each",
    "rollout_vector",
]


class PolicyError(PolicyFailure):
    """A policy's ``predict`` raised: the comparison reports that policy as "error" and goes on
    (``label`` and ``cause`` as :class:`~benchmarks.policies.PolicyFailure`)."""

    def __init__(self, label: str, cause: BaseException) -> None:
        super().__init__(label, "predict raised ", cause)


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


class _Checked:
    """The policy under test as the runner calls it: its observation shape checked on the first call,
    what ``predict`` raises named (:class:`PolicyError`), its actions checked for shape ``(B, p)``,
    and its ``last_h_hat`` of each call kept, one entry per step (None where it has none)."""

    def __init__(self, policy: Any, label: str, p: int) -> None:
        self.policy, self.label, self.p = policy, label, p
        self.h_hat: list[tuple[np.ndarray, np.ndarray | None]] = []  # (rows acting, last_h_hat (B, .))
        self._first = True
        self._h_hat: Any = None

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        B = observation.shape[0]
        if self._first:
            space, got = getattr(self.policy, "observation_space", None), observation.shape[1:]
            if space is not None and getattr(space, "shape", None) not in (None, got):
                raise ObservationShapeError(self.label, tuple(space.shape), tuple(got))
            self._first = False
        try:
            action, state = self.policy.predict(observation, state=state, episode_start=episode_start,
                                                deterministic=deterministic)
        except Exception as exc:  # noqa: BLE001 - re-raised with the policy named; compare reports it
            raise PolicyError(self.label, exc) from exc
        a = np.asarray(action, dtype=np.float64)
        if a.size != B * self.p:
            raise ValueError(f"policy {self.label!r}: expected actions of shape ({B}, {self.p}) for a batch "
                             f"of {B} observations, got shape {np.shape(action)}")
        self._h_hat = getattr(self.policy, "last_h_hat", None)
        return a.reshape(B, self.p).astype(np.float32), state

    def keep_h_hat(self, step: StepView) -> None:
        """``observe`` callback: this step's ``last_h_hat`` (B, .), or None when absent or malformed."""
        hh, B = self._h_hat, len(step.active)
        if hh is not None:
            hh = np.asarray(hh, dtype=np.float64)
            hh = hh.reshape(B, -1) if hh.size and hh.size % B == 0 else None  # ignore a malformed one
        self.h_hat.append((step.active, hh))

    def h_hat_of(self, row: int) -> np.ndarray | None:
        """Row ``row``'s estimates at each observation it acted on, or None unless every step had one."""
        acted = [hh for active, hh in self.h_hat if active[row]]
        rows = [hh[row] for hh in acted if hh is not None]
        return np.array(rows, dtype=np.float64) if rows and len(rows) == len(acted) else None


_TRACE_KEYS = ("t", "e", "y", "y_h", "u", "mode", "jumps", "h")
_REASONS = {END_TRUNCATED: "time limit", END_TERMINATED: "diverged", END_NONFINITE: "non-finite action"}


def _traces(done: Episodes, checked: _Checked, unwrapped: Any) -> list[Trace]:
    """The comparison's traces of the runner's episodes (a non-finite action is charged the env's
    divergence penalty, as a diverging state is)."""
    dt, u_max, penalty = float(unwrapped.dt), float(unwrapped.u_max), float(unwrapped.divergence_penalty)
    traces = []
    for j, H in enumerate(done.history):
        end = done.ends[j]
        traces.append(Trace(t=H["t"], e=H["e"], y=H["y"], y_h=H["y_h"], u=H["u"], mode=H["mode"],
                            jumps=H["jumps"], reward=done.rewards[j], dt=dt, u_max=u_max, h=H.get("h"),
                            h_hat=checked.h_hat_of(j), diverged=end != END_TRUNCATED,
                            penalty=penalty if end == END_NONFINITE else 0.0, reason=_REASONS[end]))
    return traces


def _run(policy: Any, seeds: Sequence[int], envs: Any, p: int, label: str) -> tuple[Episodes, _Checked]:
    checked = _Checked(policy, label, p)
    done = run_episodes(checked, seeds, envs=envs, record_info=_TRACE_KEYS, stop_on_nonfinite=True,
                        observe=checked.keep_h_hat)
    return done, checked


def rollout(policy: Any, scenario: Scenario, seeds: Sequence[int], max_steps: int | None = None,
            label: str = "policy") -> list[Trace]:
    """Run one episode per seed, all in lockstep, with one ``predict`` call per step for the batch.

    A non-finite action ends that episode as diverged (charged the env's divergence penalty, as a
    diverging state is); the other episodes go on. Finished episodes keep receiving their last
    observation, and their actions are ignored.
    """
    envs = _envs(scenario, max_steps, len(seeds))
    p = int(np.prod(envs[0].action_space.shape or (1,)))
    done, checked = _run(policy, seeds, envs, p, label)
    return _traces(done, checked, envs[0].unwrapped)


def rollout_vector(policy: Any, scenario: Scenario, seeds: Sequence[int], max_steps: int | None = None,
                   label: str = "policy", bitwise: bool = False) -> list[Trace]:
    """:func:`rollout` on the batched :class:`mjs_env.vector.MJSISMVectorEnv`: one env step per step.

    The same episodes as :func:`rollout` (copy ``k`` is the single env seeded ``seeds[k]``): identical
    traces with ``bitwise=True``, equal to rounding otherwise (docs/vector.md). Finished copies are
    autoreset by the vector env and their data ignored, as :func:`rollout` ignores finished episodes.
    """
    from mjs_env.vector import MJSISMVectorEnv

    kwargs = dict(scenario.env_kwargs)
    plant = scenario.env_plant()
    if plant is not None:
        kwargs["plant"] = plant
    horizon = int(max_steps) if max_steps is not None else MAX_EPISODE_STEPS
    env = MJSISMVectorEnv(num_envs=len(seeds), max_episode_steps=horizon, bitwise=bitwise, **kwargs)
    try:
        p = int(np.prod(env.single_action_space.shape or (1,)))
        done, checked = _run(policy, seeds, env, p, label)
        return _traces(done, checked, env)
    finally:
        env.close()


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
