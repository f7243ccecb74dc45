"""``MJSISMVectorEnv``: N copies of ``MJS-ISM-v0`` held in arrays and stepped together.

A linear jump system is stepped for every copy at once: the copies whose next mode jump lies beyond the
current interval (about 99 % of them at 10 ms) all take the precomputed one-step map of their mode, so
the step is one batched matrix product per mode; only the copies with a jump inside the interval are
split at their jump instants, and those too are propagated together (one batched matrix exponential
per jump round). Disturbances are fetched from each copy's own generator in whole chunks, so the
per-step cost of ``d`` is one fancy index.

The arrays hold one column per copy (the state is ``(n_s, num_envs)``): the per-copy reductions of a
step (divergence, cost) then run over contiguous rows. The batched env is built on the single env's
public API only (:func:`~mjs_env.tables.step_tables`, :func:`~mjs_env.episode.draw_episode_starts`,
:meth:`~mjs_env.markov.ModeChain.restart`, :func:`~mjs_env.markov.two_mode_holding_blocks`,
:meth:`~mjs_env.disturbances.Disturbance.chunk_at`), so a change of a draw or a table there changes
both envs alike.

Every copy ``k`` reproduces the single env ``gym.make("MJS-ISM-v0").reset(seed=s + k)`` (Gymnasium's
``SyncVectorEnv`` convention for an int seed) and its later unseeded resets, draw for draw: the
modes, jump times, disturbances, initial states and references are the same numbers. The arithmetic
of the state update is the same linear map, computed with differently ordered floating-point sums, so
by default the trajectories agree to about 1e-13 relative (see ``bitwise`` below and docs/vector.md).

Gymnasium reaches it with ``gymnasium.make_vec("MJS-ISM-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` (the registration names this class).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from mjs_env import _checks, _kernels
from mjs_env.disturbances import CHUNK, Disturbance, start_episodes
from mjs_env.env import MJSISMEnv
from mjs_env.episode import draw_episode_starts
from mjs_env.linalg import jump_split
from mjs_env.protocol import MAX_EPISODE_STEPS
from mjs_env.vector_modes import BatchedModes

__all__ = ["MJSISMVectorEnv", "INFO_KEYS"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Reductions as bare ufunc calls: ndarray.max()/.any() go through two Python wrappers each, which on
# arrays of a thousand copies costs as much as the reduction.
# (Typed loosely: numpy 2.5's stubs reject 1-D arrays in the reductions' overloads.)
_max: Callable[..., Any] = np.maximum.reduce
_any: Callable[..., Any] = np.logical_or.reduce

# The info keys of the single env, in its order.
INFO_KEYS = ("t", "mode", "h", "d", "y", "y_d", "e", "y_h", "u", "u_raw", "x_bar", "sigma", "jumps",
             "cost")

def _pcg64_generator() -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(0))


class MJSISMVectorEnv(VectorEnv):  # type: ignore[type-arg]
    r"""``num_envs`` copies of :class:`~mjs_env.env.MJSISMEnv`, stepped together in arrays.

    Parameters
    ----------
    num_envs : int
        Number of copies (>= 1).
    max_episode_steps : int or None
        Each copy is truncated after this many steps (``truncated`` True), like the single env under
        ``gym.make``'s ``TimeLimit``; default the registered 1000 (10 s at dt = 0.01). None: never.
    autoreset_mode : AutoresetMode or str
        ``NEXT_STEP`` (default, as :class:`gymnasium.vector.SyncVectorEnv`): the step after a copy's
        episode ended resets it and ignores its action (reward 0, both flags False, the reset info).
        ``SAME_STEP``: the copy is reset in the step that ended it; ``infos["final_obs"]`` and
        ``infos["final_info"]`` hold the last observation and info. ``DISABLED``: no autoreset; reset
        finished copies with ``reset(options={"reset_mask": mask})``; stepping one raises.
    bitwise : bool
        False (default): batched products and batched matrix exponentials; every copy agrees with the
        single env to floating-point rounding (relative differences ~1e-13, see docs/vector.md).
        True: every product is done as the single env does it (one matrix-vector product per copy,
        the simulator's own jump split), which makes the trajectories bit-for-bit identical to the
        single env's on the same machine, at a few times the cost.
    **kwargs
        Every keyword of :class:`~mjs_env.env.MJSISMEnv` (``plant``, ``dt``, ``u_max``, ``y_h``,
        ``disturbance``, ``disturbance_amplitude``, ``observation``, ``observe_mode``, ``obs_scale``,
        ``e_scale``, ``r_u``, ``c_max``, ``divergence_bound``, ``divergence_penalty``, ``x0_range``,
        ``sigma0_range``, ``random_mode0``, ``y_h_range``, ``rate_scale_range``), validated by it.
        ``render_mode`` must be None (use ``SyncVectorEnv`` to render). A ``Disturbance`` instance is
        deep-copied once per copy.

    Attributes
    ----------
    single_env : MJSISMEnv
        The single env built from the keywords: it validated them, and its ``settings``, ``tables``,
        spaces and ``disturbance`` are what the copies share. It is never stepped (the copies'
        episodes live in the batched arrays); read its configuration, don't reset it.

    Notes
    -----
    Spaces: ``single_observation_space`` and ``single_action_space`` are the single env's;
    ``observation_space`` and ``action_space`` are their batches (leading axis ``num_envs``).
    Actions of shape ``(num_envs, p)`` (or ``(num_envs,)`` when ``p = 1``), finite; else ValueError.

    ``infos`` follow Gymnasium's vector convention: a dict with the single env's keys (``t``,
    ``mode``, ``h``, ``d``, ``y``, ``y_d``, ``e``, ``y_h``, ``u``, ``u_raw``, ``x_bar``, ``sigma``,
    ``jumps``, ``cost``), each an array with a leading ``num_envs`` axis, plus a boolean mask
    ``"_" + key`` telling which copies carry it. The state-derived arrays are views of one array
    that is never written again (so they are not C-contiguous); copy them to modify them.

    Seeding: ``reset(seed=s)`` seeds copy ``k`` with ``s + k`` (or takes a list of seeds); a copy's
    later resets, automatic or not, continue its own stream, exactly as a single env would.
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = MAX_EPISODE_STEPS,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        bitwise: bool = False,
        **kwargs: Any,
    ) -> None:
        self.num_envs = _checks.as_int("num_envs", num_envs, low=1)
        self.max_episode_steps = (None if max_episode_steps is None
                                  else _checks.as_int("max_episode_steps", max_episode_steps, low=1))
        try:
            self.autoreset_mode = (autoreset_mode if isinstance(autoreset_mode, AutoresetMode)
                                   else AutoresetMode(autoreset_mode))
        except ValueError as exc:
            raise ValueError(
                f"autoreset_mode: expected one of {[m.value for m in AutoresetMode]}, "
                f"got {autoreset_mode!r}") from exc
        self.bitwise = _checks.as_bool("bitwise", bitwise)
        if kwargs.get("render_mode") is not None:
            raise ValueError(f"render_mode: the vector env does not render, expected None, got "
                             f"{kwargs['render_mode']!r} (render single envs or a SyncVectorEnv)")
        # The single env validates every keyword and builds the settings, the step tables and the
        # spaces; the copies are stepped from those, the public API both envs are built on.
        env = MJSISMEnv(**kwargs)
        self.single_env = env
        settings, tables = env.settings, env.tables
        self.settings, self.tables = settings, tables
        self.config = env.config
        self.plant = settings.plant
        self.sim = tables.sim
        self.dt = settings.dt
        self.u_max = settings.u_max
        self.metadata = dict(self.metadata)
        self.metadata["autoreset_mode"] = self.autoreset_mode
        self.render_mode = None
        self.single_observation_space = env.observation_space
        self.single_action_space = env.action_space
        self.observation_space = batch_space(env.observation_space, self.num_envs)
        self.action_space = batch_space(env.action_space, self.num_envs)

        N, sim, ns = self.num_envs, self.sim, tables.n_s
        plant = self.plant
        self._ns = ns
        self._p = plant.n_inputs
        self._n_modes = plant.n_modes
        self._out = tables.out  # (modes, n_Y, ns): outputs Y of a state
        self._out_F = tables.out_F  # (modes, ns + n_Y, ns): [next state; its outputs], no jump
        self._n_R = self._out_F.shape[1]
        # Rows of R = [s; Y] (one column per copy).
        self._rows = {key: slice(sl.start + ns, sl.stop + ns) for key, sl in tables.rows.items()}
        k_obs, m0 = tables.obs_dim, tables.mode_start
        self._k_obs = k_obs
        self._k_cont = m0 if m0 >= 0 else k_obs  # the continuous entries come first, then the mode
        self._obs_all = slice(ns, ns + k_obs)
        self._mode_rows = slice(ns + self._k_cont, ns + k_obs)  # the one-hot mode in R
        # The block product of _product (up to 4 modes; beyond, a product per mode).
        self._W: FloatArray | None = None
        if 1 < self._n_modes <= 4:
            self._W = np.zeros((self._n_modes, ns, N))
            self._F_blocks = np.ascontiguousarray(np.concatenate(list(self._out_F), axis=1))
        # The compiled loops of the default step (mjs_env._kernels), where they apply: the block
        # product's plants (2 to 4 modes), not bitwise; None: the NumPy code below.
        self._kern = None if self.bitwise or self._W is None else _kernels.load()
        self._e_rows = range(self._rows["e"].start, self._rows["e"].stop)
        self._u_rows = range(sim.u_slice.start, sim.u_slice.stop)
        self._n_xbar = tables.n_x_bar
        # The info arrays that are rows of R (the others are t, mode, u_raw, jumps and cost).
        self._info_rows = (self._rows["h"], sim.d_slice, self._rows["y"], self._rows["y_d"],
                           self._rows["e"], sim.y_h_slice, sim.u_slice, sim.x_bar_slice,
                           sim.sigma_slice)
        self._bound, self._bound2 = tables.divergence_bound, tables.divergence_bound2
        # No copy with norm^2 below this is within 1e-9 of the bound^2 (the hypot re-check zone).
        self._near_lo = self._bound2 * (1.0 - 2e-9)
        self._split = jump_split(sim.S, self.dt)  # the exact propagation over jump splits

        # One disturbance object per copy (each draws from its copy's stream). Their values are read
        # a whole chunk at a time into _dbuf unless a subclass overrides value().
        self._dists: list[Disturbance] = [copy.deepcopy(env.disturbance) for _ in range(N)]
        self._chunked = env.disturbance.chunked
        self._n_d = plant.n_d
        # Copy i's chunk is _dbuf[:, :, i]; _didx[i] = (k - k0) * N + i indexes the value of its next
        # step in the flattened (CHUNK, N) buffer: the copies' values of one step lie side by side
        # (one gather of nearby entries per step), and no copy reaches the end of its chunk before
        # _d_left more steps.
        self._dbuf = np.zeros((self._n_d, CHUNK if self._chunked else 1, N))
        self._dflat = self._dbuf.reshape(self._n_d, -1)
        self._dstart = np.zeros(N, dtype=np.int64)
        self._didx = np.arange(N, dtype=np.int64)
        self._d_left = 0
        # Per copy: the episode stream, and the chain's and disturbance's generators (re-seeded in
        # place at each reset by draw_episode_starts) and the chain (restarted at each reset).
        self._rngs: list[np.random.Generator | None] = [None] * N
        self._chain_rngs = [_pcg64_generator() for _ in range(N)]
        self._dist_rngs = [_pcg64_generator() for _ in range(N)]
        # The copies' modes, next jump times and chains, and the jumps of a step; the arrays are
        # shared (written in place), the one-hot columns ``_oh`` feed the block product.
        modes = BatchedModes(plant, N, sim, tables.out, self._split, self._kern, self._W, self.bitwise,
                             self._chain_rngs)
        self._modes = modes
        self._mode, self._oh, self._next_time = modes.mode, modes.oh, modes.next_time
        self._mode_ids = modes.mode_ids
        self._S: FloatArray = np.zeros((ns, N))  # the state after the last step (a view of its R)
        self._S_in = np.zeros((ns, N))  # scratch: the state with this step's u and d
        self._k = np.zeros(N, dtype=np.int64)
        self._autoreset: NDArray[np.bool_] = np.zeros(N, dtype=bool)
        self._any_autoreset = False
        self._obs: NDArray[np.float32] = np.zeros((N, k_obs), dtype=np.float32)
        self._all = np.ones(N, dtype=bool)
        self._all.setflags(write=False)
        self._arange = np.arange(N)
        self._started = False

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset the copies: all of them, or those of ``options["reset_mask"]``.

        ``seed``: None (fresh entropy for never-seeded copies, else each copy continues its stream),
        an int ``s`` (copy ``k`` gets ``s + k``) or a list of ``num_envs`` ints or Nones.
        ``options``: None or a dict whose only key may be ``"reset_mask"``.
        """
        N = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * N
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            super().reset(seed=int(seed))
            seeds = [int(seed) + i for i in range(N)]
        elif isinstance(seed, (list, tuple)):
            seeds = list(seed)
            if len(seeds) != N:
                raise ValueError(f"seed: expected a list of num_envs={N} seeds, got length {len(seeds)}")
        else:
            raise TypeError(f"seed: expected None, an int or a list of {N} ints, got {seed!r}")
        if options is not None:
            if not isinstance(options, dict):
                raise TypeError(f"options: expected a dict or None, got {type(options).__name__}")
            _checks.check_keys("options", options, ("reset_mask",))
        mask = None if options is None else options.get("reset_mask")
        if mask is None:
            ix: IntArray = self._arange
        else:
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (N,)):
                raise ValueError(f"options['reset_mask']: expected a bool array of shape ({N},), got "
                                 f"{type(mask).__name__} {getattr(mask, 'shape', '')}")
            if not self._started and not mask.all():
                raise ValueError("options['reset_mask']: the first reset must reset every copy")
            ix = np.flatnonzero(mask)  # type: ignore[assignment]  # intp (numpy 2.2 stubs)
            if ix.size == 0:
                raise ValueError("options['reset_mask']: expected at least one True entry")
        R = np.zeros((self._n_R, N))
        R[: self._ns] = self._S
        self._reset_rows(ix, [seeds[i] for i in ix.tolist()], R)
        if mask is None:
            self._d_left = CHUNK
        self._S = R[: self._ns]
        self._autoreset[ix] = False
        self._any_autoreset = bool(self._autoreset.any())
        self._started = True
        zeros_p = np.zeros((N, self._p))
        obs, info = self._build(R, zeros_p, np.zeros(N, dtype=np.int64), np.zeros(N),
                                np.zeros(N, dtype=bool))
        if mask is not None:
            obs[~mask] = self._obs[~mask]
            info = self._masked_info(info, mask)
        self._obs = obs
        return obs.copy(), info

    def step(
        self, actions: NDArray[Any]
    ) -> tuple[NDArray[np.float32], FloatArray, NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """Step every copy with its row of ``actions`` (shape (num_envs, p), normalized units).

        One interval in stages, each a function per path (compiled loops, NumPy, bitwise): the inputs
        and disturbances held over it (:meth:`_stage_compiled` / :meth:`_stage_numpy`), the state at
        its end with the jumps inside it (:meth:`_advance`), the costs and divergence
        (:meth:`_score_compiled` / :meth:`_score_numpy`), then the resets, observations and infos.
        """
        if not self._started:
            raise RuntimeError("MJSISMVectorEnv: call reset() before step()")
        a = self._check_actions(actions)
        N = self.num_envs
        reset_ix: IntArray | None = None
        if self._any_autoreset:
            if self.autoreset_mode is AutoresetMode.DISABLED:
                raise RuntimeError(
                    f"MJSISMVectorEnv: copies {np.flatnonzero(self._autoreset).tolist()} ended their "
                    "episode; reset them with reset(options={'reset_mask': mask}) (autoreset DISABLED)")
            if self.autoreset_mode is AutoresetMode.NEXT_STEP:
                reset_ix = np.flatnonzero(self._autoreset)
        compiled = self._kern is not None
        with np.errstate(over="ignore", invalid="ignore"):
            S = self._S_in  # scratch: R of earlier steps (and their infos' views) stay untouched
            if self._chunked:
                self._advance_chunks(reset_ix)
            stage = self._stage_compiled if compiled else self._stage_numpy
            u_raw, t, jump = stage(a, S)
            if not self._chunked:
                skip = set() if reset_ix is None else set(reset_ix.tolist())
                for i in range(N):
                    if i not in skip:
                        S[self.sim.d_slice, i] = self._dists[i].value(int(self._k[i]))
            if reset_ix is not None:
                jump[reset_ix] = False
            R, jumps = self._advance(S, t, jump)
            self._k = k = self._k + 1
            score = self._score_compiled if compiled else self._score_numpy
            obs_k, cost, reward, norm2, worst = score(R)
            diverged, any_div = self._diverged(R, norm2, worst)
            if any_div:
                reward[diverged] -= self.tables.divergence_penalty
            if reset_ix is not None:
                self._reset_rows(reset_ix, [None] * reset_ix.size, R)
                for arr in (diverged, cost, reward, u_raw, jumps):
                    arr[reset_ix] = 0
                if any_div:  # the copies just reset may have been the diverged ones
                    any_div = bool(_any(diverged))
                if obs_k is not None:  # their new episodes' first observations
                    self._observe_rows(R, reset_ix, obs_k)
            self._S = R[: self._ns]
            obs, info = self._build(R, u_raw, jumps, cost, diverged, any_div, obs_k)
            terminated = diverged
            if self.max_episode_steps is not None and _max(k) >= self.max_episode_steps:
                truncated = k >= self.max_episode_steps
                done = terminated | truncated
                any_done = True
            else:  # nobody at the time limit (one reduction instead of a comparison and an any)
                truncated = np.zeros(N, dtype=bool)
                done, any_done = terminated.copy(), any_div
            if self.autoreset_mode is AutoresetMode.SAME_STEP:
                if any_done:
                    obs, info = self._same_step_reset(done, R, obs, info, u_raw, jumps, cost, diverged)
                self._any_autoreset = False
            else:
                self._autoreset = done
                self._any_autoreset = any_done
        self._obs = obs
        return obs.copy(), reward, terminated, truncated, info

    def _advance_chunks(self, reset_ix: IntArray | None) -> None:
        """Chunked disturbances: fetch the next chunks of the copies at the end of theirs."""
        N, didx = self.num_envs, self._didx
        if reset_ix is not None:  # their action is ignored: any index of their chunk will do
            didx[reset_ix] = reset_ix
        if self._d_left <= 0:
            self._refill(np.flatnonzero(didx >= CHUNK * N))
            self._d_left = CHUNK - int(_max(didx)) // N
        self._d_left -= 1

    def _stage_compiled(self, a: NDArray[Any], S: FloatArray
                        ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """:meth:`_stage_numpy` in one compiled loop (``d`` too, when chunked)."""
        assert self._kern is not None
        N, sim = self.num_envs, self.sim
        u_raw: FloatArray = np.empty((N, self._p))
        t: FloatArray = np.empty(N)
        jump: NDArray[np.bool_] = np.empty(N, dtype=bool)
        self._kern.stage(self._S, S, self._W, self._mode, a, self.u_max, u_raw, sim.u_slice.start,
                         sim.d_slice.start, self._chunked, self._dflat, self._didx, self._k, self.dt,
                         self._next_time, t, jump)
        return u_raw, t, jump

    def _stage_numpy(self, a: NDArray[Any], S: FloatArray
                     ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """``S``: the last state with this step's input (and chunked ``d``); the raw inputs, the
        interval's start times and which copies jump inside it."""
        sim = self.sim
        np.copyto(S, self._S)
        # u_max * clip(a, -1, 1), as the single env computes it, is clip(u_max * a, -u_max,
        # u_max) (both round the same product, and the clipped values are exact).
        u_raw = np.multiply(a, self.u_max, dtype=np.float64)
        u = S[sim.u_slice]
        np.minimum(u_raw.T, self.u_max, out=u)
        np.maximum(u, -self.u_max, out=u)
        if self._chunked:
            np.take(self._dflat, self._didx, axis=1, out=S[sim.d_slice])
            self._didx += self.num_envs
        t = cast(FloatArray, self._k * self.dt)
        jump = self._next_time <= t + self.dt
        return u_raw, t, jump

    def _advance(self, S: FloatArray, t: FloatArray, jump: NDArray[np.bool_]
                 ) -> tuple[FloatArray, IntArray]:
        """``R = [s; Y]`` at the end of the interval for every copy, and each copy's jumps in it."""
        jumps = np.zeros(self.num_envs, dtype=np.int64)
        jump_ix = jump.nonzero()[0]
        if self.bitwise:
            R = self._product(S)
            if jump_ix.size:
                self._modes.step_bitwise(jump_ix, S, t, R, jumps)
            return R, jumps
        multi = self._modes.first_jumps(jump_ix, S, t, jumps) if jump_ix.size else None
        R = self._product(S)
        if multi is not None:
            self._modes.finish_jumps(*multi, self._S_in, R, jumps)
        return R, jumps

    def _score_compiled(self, R: FloatArray) -> tuple[NDArray[np.float32] | None, FloatArray,
                                                      FloatArray, FloatArray, float]:
        """Norm, cost, reward, one-hot mode rows and observations in one compiled loop."""
        assert self._kern is not None
        N, tb = self.num_envs, self.tables
        obs_k = np.empty((N, self._k_obs), dtype=np.float32)
        cost: FloatArray = np.empty(N)
        reward: FloatArray = np.empty(N)
        norm2: FloatArray = np.empty(N)
        e_rows, u_rows = self._e_rows, self._u_rows
        worst = self._kern.finish(R, self._n_xbar, e_rows.start, e_rows.stop, u_rows.start,
                                  u_rows.stop, tb.inv_e2, tb.r_u, tb.inv_u2, tb.c_max, self.dt,
                                  self._ns, self._k_obs, self._mode_rows.start, self._mode, obs_k,
                                  cost, reward, norm2)
        return obs_k, cost, reward, norm2, worst

    def _score_numpy(self, R: FloatArray) -> tuple[NDArray[np.float32] | None, FloatArray,
                                                   FloatArray, FloatArray, float]:
        """The squared norms of ``x_bar`` and their largest, the costs and rewards of the step
        (no observations: :meth:`_build` forms them)."""
        tb = self.tables
        X = R[: self._n_xbar]
        norm2 = np.einsum("ij,ij->j", X, X)
        cost = (_sum_sq(R, self._e_rows) * tb.inv_e2
                + tb.r_u * _sum_sq(R, self._u_rows) * tb.inv_u2)
        np.fmin(cost, tb.c_max, out=cost)  # c_max where cost > c_max or NaN, as the single env
        reward = cost * -self.dt  # = -cost * dt exactly (negation is exact)
        return None, cost, reward, norm2, _max(norm2)

    def _diverged(self, R: FloatArray, norm2: FloatArray, worst: float
                  ) -> tuple[NDArray[np.bool_], bool]:
        """Which copies left the bound on ``||x_bar||`` this step, and whether any did."""
        if worst < self._near_lo:  # the common case: every copy well inside the bound
            return np.zeros(self.num_envs, dtype=bool), False  # (a NaN max goes on below)
        diverged = ~(norm2 <= self._bound2)
        # The single env tests math.hypot(x_bar) <= bound; that and sqrt(norm2) differ by a
        # few ulps at most, so only copies this close to the bound can decide otherwise.
        near = np.flatnonzero(np.abs(norm2 - self._bound2) <= 1e-9 * self._bound2)
        X = R[: self._n_xbar]
        for i in near.tolist():
            diverged[i] = not math.hypot(*X[:, i].tolist()) <= self._bound
        return diverged, bool(_any(diverged))

    @property
    def divergence_penalty(self) -> float:
        """Extra cost charged on the step that diverges (the single env's ``divergence_penalty``)."""
        return float(self.tables.divergence_penalty)

    def close_extras(self, **kwargs: Any) -> None:
        self._dists.clear()
        self._modes.chains = []

    def __repr__(self) -> str:
        return f"MJSISMVectorEnv(num_envs={self.num_envs}, bitwise={self.bitwise})"

    # -------------------------------------------------------------- helpers
    def _check_actions(self, actions: Any) -> NDArray[np.floating[Any]]:
        """``actions`` as a float array of shape (N, p) (float32 kept: the step casts it exactly)."""
        N, p = self.num_envs, self._p
        if type(actions) is np.ndarray and actions.dtype.kind == "f":
            a = actions
        else:
            try:
                a = np.asarray(actions)
            except (TypeError, ValueError) as exc:  # ragged sequences
                raise TypeError(f"actions: expected a numeric array of shape ({N}, {p}), got "
                                f"{type(actions).__name__}") from exc
            if a.dtype.kind not in "iuf":
                raise TypeError(f"actions: expected a numeric array of shape ({N}, {p}), got "
                                f"{type(actions).__name__} of dtype {a.dtype}")
            if a.dtype.kind != "f":
                a = a.astype(np.float64)
        if a.shape != (N, p):
            if p == 1 and a.shape == (N,):
                a = a.reshape(N, 1)
            else:
                raise ValueError(f"actions: expected shape ({N}, {p}), got {np.shape(actions)}")
        # One reduction: a NaN or inf makes the sum non-finite (so may an overflowing sum of finite
        # values, which the exact check below then clears).
        if not math.isfinite(float(a.sum(dtype=np.float64))):
            finite = np.isfinite(a)
            if not finite.all():
                bad = np.flatnonzero(~finite.all(axis=1)).tolist()
                raise ValueError(f"actions: expected finite values, got non-finite rows {bad}")
        return a

    def _product(self, S: FloatArray) -> FloatArray:
        """``R[:, i] = out_F[mode_i] @ S[:, i]`` for every copy: the next state and its outputs."""
        n_modes, N = self._n_modes, self.num_envs
        mode = self._mode
        out_F = self._out_F
        if self.bitwise:
            # One matrix-vector product per copy, as the single env computes it (numpy hands each
            # slice of a stacked product to BLAS gemv with the same operands, hence the same rounding).
            R: FloatArray = np.empty((self._n_R, N))
            Sr = np.ascontiguousarray(S.T)
            for m in range(n_modes):
                ix = np.flatnonzero(mode == m)
                if ix.size:
                    R[:, ix] = np.matmul(out_F[m], Sr[ix][:, :, None])[:, :, 0].T
            return R
        if n_modes == 1:
            return np.asarray(out_F[0] @ S, dtype=np.float64)
        if self._W is not None:
            # One product for all copies and modes: block m of W holds the states of the copies in
            # mode m (zeros elsewhere), and [out_F[0], out_F[1], ...] @ W applies each copy its map.
            # Cheaper than a product per mode with the column gathers and scatters it needs.
            if self._kern is None:  # (the kernels wrote W: stage, then bracket for the jumps)
                np.multiply(S, self._oh[:, None, :], out=self._W)
            return np.asarray(self._F_blocks @ self._W.reshape(-1, N), dtype=np.float64)
        counts = np.bincount(mode, minlength=n_modes)
        major = int(np.argmax(counts))
        R = np.asarray(out_F[major] @ S, dtype=np.float64)
        for m in range(n_modes):
            if m != major and counts[m]:
                ix = np.flatnonzero(mode == m)
                R[:, ix] = out_F[m] @ S[:, ix]
        return R

    def _refill(self, ix: IntArray) -> None:
        """Fetch the next chunk of disturbance values of copies ``ix`` from their own streams."""
        k = self._k
        for i in ix.tolist():
            k0, buf = self._dists[i].chunk_at(int(k[i]))
            self._dbuf[:, :, i] = buf.T
            self._dstart[i] = k0
            self._didx[i] = (int(k[i]) - k0) * self.num_envs + i

    def _write_chunks(self, ix: IntArray, chunks: FloatArray) -> None:
        """Write ``chunks[j]`` (shape (CHUNK, n_d)) to column ``ix[j]`` of the disturbance buffer.

        The transposed copy goes by runs of consecutive copies, at most 64 at a time, each stacked
        on its own: a fancy index on the buffer's last axis, or one transposed copy of a thousand
        stacked chunks, strides through memory and costs ~4x as much (9 ms instead of 2.2 for a full
        reset of 1024 copies).
        """
        dbuf, K = self._dbuf, ix.size
        bounds = [0, *(np.flatnonzero(np.diff(ix) != 1) + 1).tolist(), K]
        starts = ix[bounds[:-1]].tolist()
        for a, b, i0 in zip(bounds[:-1], bounds[1:], starts, strict=True):
            for c in range(a, b, 64):
                e = min(b, c + 64)
                dbuf[:, :, i0 + c - a : i0 + e - a] = chunks[c:e].transpose(2, 1, 0)

    def _reset_rows(self, ix: IntArray, seeds: list[int | None], R: FloatArray) -> None:
        """Start a new episode in copies ``ix``: the single env's draws; writes their columns of R."""
        plant, ns = self.plant, self._ns
        ixl = ix.tolist()
        rngs = []
        for i, seed in zip(ixl, seeds, strict=True):
            rng = self._rngs[i]
            if seed is not None or rng is None:
                rng = self._rngs[i] = seeding.np_random(seed)[0]
            rngs.append(rng)
        starts = draw_episode_starts(
            rngs, self.settings,
            generators=([self._chain_rngs[i] for i in ixl], [self._dist_rngs[i] for i in ixl]))
        n_d, dt = self._n_d, self.dt
        for j, i in enumerate(ixl):
            self._chain_rngs[i], self._dist_rngs[i] = starts.chain_rngs[j], starts.dist_rngs[j]
        self._modes.restart(ix, starts, plant)
        # The episodes' disturbances and their first chunks (each stream is its disturbance's own).
        chunks = start_episodes([self._dists[i] for i in ixl], starts.dist_rngs, n_d, dt)
        if chunks is not None:  # (K, CHUNK, n_d) -> columns ix of the (n_d, CHUNK, N) buffer
            self._write_chunks(ix, chunks)
        self._modes.set_modes(ix, starts.mode0)
        self._k[ix] = 0
        self._dstart[ix] = 0
        self._didx[ix] = ix
        S0 = starts.states(self.sim)
        R[:ns, ix] = S0.T
        # One matrix-vector product per copy, as MJSISMEnv.reset computes it.
        R[ns:, ix] = np.matmul(self._out[starts.mode0], S0[:, :, None])[:, :, 0].T

    def _observe_rows(self, R: FloatArray, ix: IntArray, obs: NDArray[np.float32]) -> None:
        """Rows ``ix`` of ``obs`` (and the one-hot mode rows of their columns of ``R``) from ``R``."""
        if self._k_cont < self._k_obs:
            R[self._mode_rows, ix] = self._mode_ids == self._mode[ix]
        obs[ix] = R[self._obs_all, ix].T

    def _build(self, R: FloatArray, u_raw: FloatArray, jumps: IntArray, cost: FloatArray,
               diverged: NDArray[np.bool_], any_div: bool | None = None,
               obs: NDArray[np.float32] | None = None
               ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Observations and the batched info dict from the stacked ``R = [state; outputs]``
        (``obs``: the observations already made, with the mode rows of ``R``, by the kernels)."""
        if obs is None:
            if self._k_cont < self._k_obs:  # the one-hot mode rows of R (zero in out and out_F)
                np.equal(self._mode_ids, self._mode, out=R[self._mode_rows])
            obs = np.ascontiguousarray(R[self._obs_all].T, dtype=np.float32)
        if any_div or (any_div is None and _any(diverged)):
            # The bounds hold by construction while ||x_bar|| <= divergence_bound.
            d_ix = np.flatnonzero(diverged)
            obs[d_ix] = np.clip(np.nan_to_num(obs[d_ix], nan=0.0), self.tables.obs_low,
                                self.tables.obs_high)
        m = self._all
        h, d, y, y_d, e, y_h, u, x_bar, sigma = self._info_rows
        info: dict[str, Any] = {
            "t": self._k * self.dt, "_t": m,
            "mode": self._mode.copy(), "_mode": m,
            "h": R[h].T, "_h": m,
            "d": R[d].T, "_d": m,
            "y": R[y].T, "_y": m,
            "y_d": R[y_d].T, "_y_d": m,
            "e": R[e].T, "_e": m,
            "y_h": R[y_h].T, "_y_h": m,
            "u": R[u].T, "_u": m,
            "u_raw": u_raw, "_u_raw": m,
            "x_bar": R[x_bar].T, "_x_bar": m,
            "sigma": R[sigma].T, "_sigma": m,
            "jumps": jumps, "_jumps": m,
            "cost": cost, "_cost": m,
        }
        return obs, info

    def _masked_info(self, info: dict[str, Any], mask: NDArray[np.bool_]) -> dict[str, Any]:
        """Only the copies of ``mask`` carry the keys: other rows zeroed, masks set to ``mask``."""
        out: dict[str, Any] = {}
        for key in INFO_KEYS:
            v = np.zeros_like(info[key], order="C")
            v[mask] = info[key][mask]
            out[key] = v
            out["_" + key] = mask.copy()
        return out

    def _same_step_reset(self, done: NDArray[np.bool_], R: FloatArray, obs: NDArray[np.float32],
                         info: dict[str, Any], u_raw: FloatArray, jumps: IntArray, cost: FloatArray,
                         diverged: NDArray[np.bool_]) -> tuple[NDArray[np.float32], dict[str, Any]]:
        ix = np.flatnonzero(done)
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in ix.tolist():
            final_obs[i] = obs[i].copy()
        final_info = self._masked_info(info, done)
        R = R.copy()
        self._reset_rows(ix, [None] * ix.size, R)
        u_raw, jumps, cost, diverged = u_raw.copy(), jumps.copy(), cost.copy(), diverged.copy()
        for arr in (u_raw, jumps, cost, diverged):
            arr[ix] = 0
        self._S = R[: self._ns]
        obs, info = self._build(R, u_raw, jumps, cost, diverged)
        info["final_obs"] = final_obs
        info["_final_obs"] = done.copy()
        info["final_info"] = final_info
        info["_final_info"] = done.copy()
        return obs, info


def _sum_sq(R: FloatArray, rows: range) -> FloatArray:
    # Row by row, in index order, like the single env's Python sum over the same entries.
    acc: FloatArray | None = None
    for c in rows:
        v = R[c]
        acc = v * v if acc is None else acc + v * v
    if acc is None:
        return np.zeros(R.shape[1])
    return acc
