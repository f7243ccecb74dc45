"""The episode loop: seeded episodes of any policy with SB3's ``predict``, side by side, typed results.

:func:`run_episodes` is the project's one episode loop: every scoring path (compare, the sweep,
training's validation and test scores, tuning, behaviour cloning, ship cards, the paper's figures,
the hidden-mode study) runs its episodes here. It runs one episode per seed in lockstep, either on
one single env per seed or on one batched env (:class:`mjs_env.vector.MJSISMVectorEnv`) whose copy
``k`` is seeded ``seeds[k]``: one batched ``predict`` per step over every row (a finished episode's
row keeps its last observation and is predicted but not stepped, so the batch shape never changes),
a stateful policy's ``state`` threaded through, ``episode_start`` True on the first step only.

It returns :class:`Episodes`: costs, lengths, how each episode ended, the rewards and, on request,
the transitions and a history of chosen ``info`` keys. An ``observe`` callback sees each step's
batch after ``predict`` (e.g. to score a policy's mode estimate against the env's ``info``, which
the policy itself never reads, or to keep a policy's internal estimates for a figure).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, overload

import numpy as np
from numpy.typing import NDArray

from mjs_env.registration import make

__all__ = ["END_NONFINITE", "END_TERMINATED", "END_TRUNCATED", "Episodes", "Policy", "StepView",
           "run_episodes"]

END_TERMINATED = "terminated"  # the env ended the episode (MJS-ISM-v0: the state diverged)
END_TRUNCATED = "truncated"  # the time limit
END_NONFINITE = "non-finite action"  # the policy's action was NaN or inf (``stop_on_nonfinite``)


class Policy(Protocol):
    """What an episode needs of a policy: SB3's ``predict``."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = False) -> tuple[Any, Any]: ...


class _RowInfos(Sequence[Mapping[str, Any]]):
    """The batched env's ``info`` (arrays with a leading copy axis) read as one mapping per row, built
    only when a row is read (the batched path is the fast one; most callbacks read no info)."""

    def __init__(self, info: Mapping[str, Any], n: int) -> None:
        self._info, self._n = info, n

    def __len__(self) -> int:
        return self._n

    @overload
    def __getitem__(self, k: int) -> Mapping[str, Any]: ...

    @overload
    def __getitem__(self, k: slice) -> Sequence[Mapping[str, Any]]: ...

    def __getitem__(self, k: int | slice) -> Mapping[str, Any] | Sequence[Mapping[str, Any]]:
        if isinstance(k, slice):
            return [self[i] for i in range(self._n)[k]]
        if not -self._n <= k < self._n:
            raise IndexError(f"row {k} of {self._n}")
        return {key: value[k] for key, value in self._info.items()
                if isinstance(value, np.ndarray) and value.shape[:1] == (self._n,)}

    def __iter__(self) -> Iterator[Mapping[str, Any]]:
        return (self[i] for i in range(self._n))


@dataclass(frozen=True)
class StepView:
    """One step of the lockstep batch, as the ``observe`` callback sees it.

    Attributes
    ----------
    policy : object
        The policy (after its ``predict`` of this step).
    active : ndarray (B,) of bool
        The rows still running (about to be stepped, unless their action is non-finite and
        ``stop_on_nonfinite`` ends them).
    infos : sequence of mapping
        Each row's latest ``info`` (of its reset, then of its last step); on the batched env, each
        row's slice of the batched ``info``.
    actions : ndarray (B, p) of float32
        This step's actions (a finished row's action is not applied).
    """

    policy: Any
    active: NDArray[np.bool_]
    infos: Sequence[Mapping[str, Any]]
    actions: NDArray[np.float32]


@dataclass(frozen=True)
class Episodes:
    """Episodes of one policy, one per seed.

    Attributes
    ----------
    seeds : tuple of int
        The episodes' seeds, in row order.
    costs : ndarray (B,)
        Episode costs (``-return``, summed step by step).
    lengths : ndarray (B,) of int
        Steps taken per episode.
    ends : tuple of str
        How each episode ended: :data:`END_TRUNCATED` (time limit), :data:`END_TERMINATED` (the env
        ended it) or :data:`END_NONFINITE` (its last action was not finite; not applied).
    rewards : tuple of ndarray (length,)
        Each episode's rewards, step by step.
    history : tuple of dict
        Each episode's recorded ``info`` keys: ``key -> ndarray (length + 1, ...)``, the reset's
        ``info[key]`` then each step's (empty dicts unless ``record_info``).
    obs, actions : ndarray (T, obs_dim), (T, p)
        The observations the policy acted on and its actions (as float32, before the env's clipping),
        episode after episode (empty unless recorded).
    episode : ndarray (T,) of int
        Row of each recorded transition.
    """

    seeds: tuple[int, ...]
    costs: NDArray[np.float64]
    lengths: NDArray[np.int64]
    ends: tuple[str, ...]
    rewards: tuple[NDArray[np.float64], ...]
    history: tuple[dict[str, NDArray[Any]], ...]
    obs: NDArray[np.float32]
    actions: NDArray[np.float32]
    episode: NDArray[np.int64]


class _Log:
    """Transitions of the rows that acted, kept step by step and ordered episode after episode."""

    def __init__(self, on: bool) -> None:
        self.on = on
        self.obs: list[NDArray[np.float32]] = []
        self.act: list[NDArray[np.float32]] = []
        self.ep: list[NDArray[np.int64]] = []

    def add(self, obs: NDArray[Any], action: NDArray[np.float32], rows: NDArray[np.int64]) -> None:
        if self.on:
            self.obs.append(obs[rows].copy())
            self.act.append(action[rows].copy())
            self.ep.append(rows.copy())

    def arrays(self, obs_dim: int) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.int64]]:
        if not self.on:
            return np.zeros((0, obs_dim), np.float32), np.zeros((0, 0), np.float32), np.zeros(0, np.int64)
        ep = np.concatenate(self.ep)
        order = np.argsort(ep, kind="stable")  # episode after episode, time order kept within each
        return np.concatenate(self.obs)[order], np.concatenate(self.act)[order], ep[order]


def _nonfinite(action: NDArray[np.float32]) -> NDArray[np.bool_]:
    return ~np.all(np.isfinite(action), axis=1)


def run_episodes(policy: Policy, seeds: Sequence[int], env_kwargs: dict[str, Any] | None = None, *,
                 make_env: Callable[[], Any] | None = None, envs: Any = None, deterministic: bool = True,
                 record: bool = False, record_info: Sequence[str] = (), stop_on_nonfinite: bool = False,
                 observe: Callable[[StepView], None] | None = None) -> Episodes:
    """Run one episode per seed in lockstep (see the module docstring).

    Parameters
    ----------
    policy : Policy
        ``predict(observation, state, episode_start, deterministic) -> (action, state)``.
    seeds : sequence of int
        One episode per seed (at least one).
    env_kwargs : dict, optional
        ``gym.make("MJS-ISM-v0", **env_kwargs)`` (``max_episode_steps`` included), one env per seed,
        closed at the end. At most one of ``env_kwargs``, ``make_env`` and ``envs``.
    make_env : callable, optional
        Makes one env (e.g. :meth:`mjs_env.scenario.Scenario.make_env`), one per seed, closed at the end.
    envs : sequence of env, or batched env, optional
        Envs made by the caller, used and left open: one single env per seed, or one batched env with
        ``num_envs == len(seeds)`` (reset with the list of seeds; a finished copy's autoreset is not
        seen: its row stays finished).
    deterministic : bool
        Passed to ``predict``.
    record : bool
        Keep the observations and actions.
    record_info : sequence of str
        ``info`` keys to keep step by step (:attr:`Episodes.history`); a key missing from the reset's
        ``info`` is left out.
    stop_on_nonfinite : bool
        End a row whose action is NaN or inf there, without stepping it (:data:`END_NONFINITE`); by
        default the action goes to the env (``MJSISMEnv`` raises ValueError on it).
    observe : callable, optional
        Called after each step's ``predict`` with a :class:`StepView`.
    """
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("seeds: expected at least one seed, got none")
    given = [name for name, v in (("env_kwargs", env_kwargs), ("make_env", make_env), ("envs", envs))
             if v is not None]
    if len(given) > 1:
        raise ValueError(f"env_kwargs: give one of env_kwargs, make_env and envs, got {' and '.join(given)}")
    options = _Options(deterministic, _Log(record), tuple(record_info), stop_on_nonfinite, observe)
    if envs is not None and hasattr(envs, "num_envs"):
        if envs.num_envs != len(seeds):
            raise ValueError(f"envs: expected a batched env of {len(seeds)} copies (one per seed), "
                             f"got num_envs={envs.num_envs}")
        return _run_batched(policy, seeds, envs, options)
    if envs is not None:
        envs = list(envs)
        if len(envs) != len(seeds):
            raise ValueError(f"envs: expected one env per seed ({len(seeds)}), got {len(envs)}")
        return _run_single(policy, seeds, envs, options)
    maker = make_env if make_env is not None else (lambda: make(**(env_kwargs or {})))
    own = [maker() for _ in seeds]
    try:
        return _run_single(policy, seeds, own, options)
    finally:
        for env in own:
            env.close()


@dataclass(frozen=True)
class _Options:
    deterministic: bool
    log: _Log
    record_info: tuple[str, ...]
    stop_on_nonfinite: bool
    observe: Callable[[StepView], None] | None


class _Lockstep:
    """What the two paths share: each row's cost, length, end and whether it still runs, the policy's
    state and ``episode_start``, and the step's ``predict`` with what follows it before the env step."""

    def __init__(self, seeds: tuple[int, ...], o: _Options) -> None:
        B = len(seeds)
        self.seeds, self.o, self.B = seeds, o, B
        self.cost = np.zeros(B)
        self.lengths = np.zeros(B, dtype=np.int64)
        self.ends = [END_TRUNCATED] * B
        self.active = np.ones(B, dtype=bool)
        self.state: Any = None
        self.start = np.ones(B, dtype=bool)

    def act(self, policy: Policy, obs: NDArray[Any], infos: Sequence[Mapping[str, Any]]
            ) -> NDArray[np.float32]:
        """One batched ``predict``, the ``observe`` call (with a copy of a list of ``infos``: the caller
        updates its list in place) and the log; a non-finite row ends here when ``stop_on_nonfinite``.
        Returns the actions ``(B, p)`` (step only the rows still active)."""
        o = self.o
        action, self.state = policy.predict(obs, state=self.state, episode_start=self.start,
                                            deterministic=o.deterministic)
        action = np.asarray(action, dtype=np.float32).reshape(self.B, -1)
        self.start = np.zeros(self.B, dtype=bool)
        if o.observe is not None:
            o.observe(StepView(policy, self.active.copy(), list(infos) if isinstance(infos, list) else infos,
                               action))
        o.log.add(obs, action, np.flatnonzero(self.active))
        if o.stop_on_nonfinite:
            bad = self.active & _nonfinite(action)
            for k in np.flatnonzero(bad):
                self.ends[k] = END_NONFINITE
            self.active &= ~bad
        return action

    def finish(self, k: int, terminated: bool) -> None:
        self.ends[k] = END_TERMINATED if terminated else END_TRUNCATED
        self.active[k] = False

    def episodes(self, rewards: tuple[NDArray[np.float64], ...], history: tuple[dict[str, NDArray[Any]], ...],
                 obs_dim: int) -> Episodes:
        return Episodes(self.seeds, self.cost, self.lengths, tuple(self.ends), rewards, history,
                        *self.o.log.arrays(obs_dim))


def _run_single(policy: Policy, seeds: tuple[int, ...], envs: list[Any], o: _Options) -> Episodes:
    """One single env per seed."""
    run = _Lockstep(seeds, o)
    first = [env.reset(seed=s) for env, s in zip(envs, seeds, strict=True)]
    obs = np.stack([ob for ob, _ in first])
    infos = [info for _, info in first]
    keys = [k for k in o.record_info if k in infos[0]]
    hist: list[dict[str, list[Any]]] = [{k: [info[k]] for k in keys} for info in infos]
    rewards: list[list[float]] = [[] for _ in seeds]
    cost, lengths = run.cost, run.lengths
    while run.active.any():
        action = run.act(policy, obs, infos)
        for k in np.flatnonzero(run.active):
            ob, r, terminated, truncated, infos[k] = envs[k].step(action[k])
            cost[k] -= float(r)
            rewards[k].append(float(r))
            lengths[k] += 1
            obs[k] = ob
            for key in keys:
                hist[k][key].append(infos[k][key])
            if terminated or truncated:
                run.finish(int(k), terminated)
    history = tuple({key: np.array(v) for key, v in h.items()} for h in hist)
    return run.episodes(tuple(np.array(r, dtype=np.float64) for r in rewards), history, obs.shape[1])


def _run_batched(policy: Policy, seeds: tuple[int, ...], env: Any, o: _Options) -> Episodes:
    """One batched env whose copy ``k`` runs seed ``seeds[k]``."""
    run = _Lockstep(seeds, o)
    B, active = run.B, run.active
    obs, info = env.reset(seed=list(seeds))
    keys = [k for k in o.record_info if k in info]
    hist: dict[str, list[NDArray[Any]]] = {k: [np.array(info[k])] for k in keys}
    step_rewards: list[NDArray[np.float64]] = []
    while active.any():
        action = run.act(policy, obs, _RowInfos(info, B))
        applied = action.copy()
        applied[~active] = 0.0  # finished copies: any finite action, their results are not read
        obs, r, terminated, truncated, info = env.step(applied)
        r = np.array(r, dtype=np.float64)
        step_rewards.append(r)
        for key in keys:
            hist[key].append(np.array(info[key]))
        run.cost[active] -= r[active]
        run.lengths[active] += 1
        for k in np.flatnonzero(active & (terminated | truncated)):
            run.finish(int(k), bool(terminated[k]))
    H = {key: np.stack(v) for key, v in hist.items()}
    R = np.stack(step_rewards)
    n = run.lengths.tolist()
    history = tuple({key: H[key][: n[k] + 1, k] for key in keys} for k in range(B))
    return run.episodes(tuple(R[: n[k], k] for k in range(B)), history, obs.shape[1])
