"""``MJSISMVectorEnv``: N copies of ``MJS-ISM-v0`` held in arrays and stepped together.

A linear jump system is stepped for every copy at once: the copies whose next mode jump lies beyond the
current interval (about 99 % of them at 10 ms) all take the precomputed one-step map of their mode, so
the step is one batched matrix product per mode; only the copies with a jump inside the interval are
split at their jump instants, and those too are propagated together (one batched matrix exponential
per jump round). Disturbances are fetched from each copy's own generator in whole chunks, so the
per-step cost of ``d`` is one fancy index.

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
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray
from scipy.linalg import expm

from mjs_env.disturbances import _CHUNK, Disturbance
from mjs_env.env import MJSISMEnv
from mjs_env.markov import ModeChain
from mjs_env.plant import validate_generator
from mjs_env.registration import MAX_EPISODE_STEPS

__all__ = ["MJSISMVectorEnv", "expm_stack", "INFO_KEYS"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# The info keys of the single env, in its order.
INFO_KEYS = ("t", "mode", "h", "d", "y", "y_d", "e", "y_h", "u", "u_raw", "x_bar", "sigma", "jumps",
             "cost")

# Pade [13/13] coefficients and the 1-norm bound up to which it is accurate to unit roundoff
# (Higham, "The scaling and squaring method for the matrix exponential revisited", SIMAX 2005).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def expm_stack(A: FloatArray) -> FloatArray:
    """Matrix exponentials of a stack ``A`` of shape (K, n, n), all at once.

    Scaling and squaring with the [13/13] Pade approximant (Higham 2005), with one scaling for the
    whole stack chosen from its largest 1-norm: each slice is then approximated to unit roundoff, as
    by :func:`scipy.linalg.expm`, but the K exponentials cost a handful of batched products instead
    of K Python-level calls. The results agree with SciPy's to rounding, not bit for bit.
    """
    A = np.asarray(A, dtype=np.float64)
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ValueError(f"A: expected a stack of square matrices (K, n, n), got shape {A.shape}")
    K, n, _ = A.shape
    if K == 0:
        return A.copy()
    norm = float(np.max(np.sum(np.abs(A), axis=1)))
    s = max(0, math.ceil(math.log2(norm / _THETA13))) if norm > _THETA13 else 0
    if s:
        A = A / 2.0**s
    b = _PADE13
    eye = np.eye(n)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2
             + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    E = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        E = E @ E
    return np.asarray(E, dtype=np.float64)


def _taylor_terms(nu: float) -> int:
    """Terms of the Taylor series of ``expm(A) v`` with ``||A||_1 <= nu <= 1`` for unit roundoff.

    The remainder after ``m`` terms is at most ``nu^(m+1) / (m+1)! e^nu ||v||``; ``m`` is the first
    that brings it below ``2^-56``.
    """
    m, bound = 0, math.e * nu
    while bound > 2.0**-56:
        m += 1
        bound *= nu / (m + 1)
    return m


def _check_num_envs(num_envs: Any) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
        raise TypeError(f"num_envs: expected an int >= 1, got {num_envs!r}")
    if num_envs < 1:
        raise ValueError(f"num_envs: expected an int >= 1, got {num_envs!r}")
    return int(num_envs)


def _check_max_steps(value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"max_episode_steps: expected an int >= 1 or None, got {value!r}")
    if value < 1:
        raise ValueError(f"max_episode_steps: expected an int >= 1 or None, got {value!r}")
    return int(value)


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
        :func:`scipy.linalg.expm` at jumps), which makes the trajectories bit-for-bit identical to
        the single env's on the same machine, at a few times the cost.
    **kwargs
        Every keyword of :class:`~mjs_env.env.MJSISMEnv` (``plant``, ``dt``, ``u_max``, ``y_h``,
        ``disturbance``, ``disturbance_amplitude``, ``observation``, ``observe_mode``, ``obs_scale``,
        ``e_scale``, ``r_u``, ``c_max``, ``divergence_bound``, ``divergence_penalty``, ``x0_range``,
        ``sigma0_range``, ``random_mode0``, ``y_h_range``, ``rate_scale_range``), validated by it.
        ``render_mode`` must be None (use ``SyncVectorEnv`` to render). A ``Disturbance`` instance is
        deep-copied once per copy.

    Notes
    -----
    Spaces: ``single_observation_space`` and ``single_action_space`` are the single env's;
    ``observation_space`` and ``action_space`` are their batches (leading axis ``num_envs``).
    Actions of shape ``(num_envs, p)`` (or ``(num_envs,)`` when ``p = 1``), finite; else ValueError.

    ``infos`` follow Gymnasium's vector convention: a dict with the single env's keys (``t``,
    ``mode``, ``h``, ``d``, ``y``, ``y_d``, ``e``, ``y_h``, ``u``, ``u_raw``, ``x_bar``, ``sigma``,
    ``jumps``, ``cost``), each an array with a leading ``num_envs`` axis, plus a boolean mask
    ``"_" + key`` telling which copies carry it.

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
        self.num_envs = _check_num_envs(num_envs)
        self.max_episode_steps = _check_max_steps(max_episode_steps)
        try:
            self.autoreset_mode = (autoreset_mode if isinstance(autoreset_mode, AutoresetMode)
                                   else AutoresetMode(autoreset_mode))
        except ValueError as exc:
            raise ValueError(
                f"autoreset_mode: expected one of {[m.value for m in AutoresetMode]}, "
                f"got {autoreset_mode!r}") from exc
        if not isinstance(bitwise, (bool, np.bool_)):
            raise TypeError(f"bitwise: expected a bool, got {bitwise!r}")
        self.bitwise = bool(bitwise)
        if kwargs.get("render_mode") is not None:
            raise ValueError(f"render_mode: the vector env does not render, expected None, got "
                             f"{kwargs['render_mode']!r} (render single envs or a SyncVectorEnv)")
        # The single env validates every keyword and builds the spaces, the simulator and the output
        # maps; the vector env reuses them, so both read the configuration the same way.
        env = MJSISMEnv(**kwargs)
        self._env = env
        self.config = env.config
        self.plant = env.plant
        self.sim = env.sim
        self.dt = env.dt
        self.u_max = env.u_max
        self.metadata = dict(self.metadata)
        self.metadata["autoreset_mode"] = self.autoreset_mode
        self.render_mode = None
        self.single_observation_space = env.observation_space
        self.single_action_space = env.action_space
        self.observation_space = batch_space(env.observation_space, self.num_envs)
        self.action_space = batch_space(env.action_space, self.num_envs)

        N, sim = self.num_envs, self.sim
        self._ns = sim.n_s
        self._p = env._p
        self._k_obs = env._k_obs
        self._mode0 = env._mode0
        self._out = env._out  # (modes, rows, ns): outputs Y of a state
        self._out_F = env._out_F  # (modes, ns + rows, ns): [next state; its outputs], no jump
        self._out_FT = np.ascontiguousarray(np.transpose(env._out_F, (0, 2, 1)))
        self._rows = {key: slice(sl.start + self._ns, sl.stop + self._ns)
                      for key, sl in env._rows.items()}
        self._e_cols = range(self._rows["e"].start, self._rows["e"].stop)
        self._u_cols = range(sim.u_slice.start, sim.u_slice.stop)
        self._xbar_cols = range(0, env._n_xbar)
        self._obs_low, self._obs_high = env._obs_low, env._obs_high
        self._divergence_penalty = env.divergence_penalty
        self._bound, self._bound2 = env.divergence_bound, env._bound2
        self._inv_e2, self._inv_u2, self._r_u, self._c_max = (env._inv_e2, env._inv_u2, env.r_u,
                                                               env.c_max)
        self._Sc = sim.S  # continuous-time augmented generators, for the jump splits
        self._Sc_norm = np.abs(sim.S).sum(axis=1).max(axis=1)  # their 1-norms
        self._build_split_table()

        # One disturbance object per copy (each draws from its copy's stream). Their values are read
        # a whole chunk at a time into _dbuf unless a subclass overrides value().
        self._dists: list[Disturbance] = [copy.deepcopy(env.disturbance) for _ in range(N)]
        self._chunked = type(env.disturbance).value is Disturbance.value
        self._n_d = self.plant.n_d
        self._chunk = _CHUNK
        self._dbuf = np.zeros((N, _CHUNK if self._chunked else 1, self._n_d))
        self._dstart = np.zeros(N, dtype=np.int64)
        self._chains: list[ModeChain | None] = [None] * N
        self._rngs: list[np.random.Generator | None] = [None] * N
        # The chain tables of the nominal generator, shared by the copies that keep it.
        self._chain_template = ModeChain(self.plant.Pi, np.random.default_rng(0), self.plant.mode0)
        self._S = np.zeros((N, self._ns))
        self._k = np.zeros(N, dtype=np.int64)
        self._mode = np.zeros(N, dtype=np.int64)
        self._next_time = np.zeros(N)
        self._autoreset = np.zeros(N, dtype=bool)
        self._obs = np.zeros((N, self._k_obs), dtype=np.float32)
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
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options: expected a dict or None, got {type(options).__name__}")
        mask = None if options is None else options.get("reset_mask")
        if mask is None:
            ix = self._arange
        else:
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (N,)):
                raise ValueError(f"options['reset_mask']: expected a bool array of shape ({N},), got "
                                 f"{type(mask).__name__} {getattr(mask, 'shape', '')}")
            if not self._started and not mask.all():
                raise ValueError("options['reset_mask']: the first reset must reset every copy")
            ix = np.flatnonzero(mask)
            if ix.size == 0:
                raise ValueError("options['reset_mask']: expected at least one True entry")
        S = self._S.copy()
        R = np.zeros((N, self._ns + self._out.shape[1]))
        R[:, : self._ns] = S
        self._reset_rows(ix, [seeds[i] for i in ix], R)
        self._S = R[:, : self._ns]
        self._autoreset[ix] = False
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
        """Step every copy with its row of ``actions`` (shape (num_envs, p), normalized units)."""
        if not self._started:
            raise RuntimeError("MJSISMVectorEnv: call reset() before step()")
        a = self._check_actions(actions)
        N, ns, sim = self.num_envs, self._ns, self.sim
        if self.autoreset_mode is AutoresetMode.NEXT_STEP:
            reset_ix = np.flatnonzero(self._autoreset)
        else:
            if self.autoreset_mode is AutoresetMode.DISABLED and self._autoreset.any():
                raise RuntimeError(
                    f"MJSISMVectorEnv: copies {np.flatnonzero(self._autoreset).tolist()} ended their "
                    "episode; reset them with reset(options={'reset_mask': mask}) (autoreset DISABLED)")
            reset_ix = np.flatnonzero(self._autoreset[:0])
        with np.errstate(over="ignore", invalid="ignore"):
            S = self._S.copy()  # fresh: the arrays of earlier infos are never written again
            S[:, sim.u_slice] = np.minimum(np.maximum(a, -1.0), 1.0) * self.u_max
            k = self._k
            if self._chunked:
                off = k - self._dstart
                if reset_ix.size:
                    off[reset_ix] = 0
                refill = np.flatnonzero(off >= self._chunk)
                if refill.size:
                    self._refill(refill)
                    off = k - self._dstart
                    if reset_ix.size:
                        off[reset_ix] = 0
                S[:, sim.d_slice] = self._dbuf[self._arange, off]
            else:
                for i in range(N):
                    if self._autoreset[i] and reset_ix.size:
                        continue
                    S[i, sim.d_slice] = self._dists[i].value(int(k[i]))
            t: FloatArray = k * np.float64(self.dt)
            jump = ~(self._next_time > t + self.dt)
            if reset_ix.size:
                jump[reset_ix] = False
            R = self._product(S)
            jumps = np.zeros(N, dtype=np.int64)
            jump_ix = np.flatnonzero(jump)
            if jump_ix.size:
                self._step_jumps(jump_ix, S, t, R, jumps)
            self._k = k + 1
            X = R[:, : self._xbar_cols.stop]
            norm2 = np.einsum("ij,ij->i", X, X)
            diverged = ~(norm2 <= self._bound2)
            # The single env tests math.hypot(x_bar) <= bound; that and sqrt(norm2) differ by a few ulps
            # at most, so only copies this close to the bound can decide otherwise: redo those exactly.
            for i in np.flatnonzero(np.abs(norm2 - self._bound2) <= 1e-9 * self._bound2).tolist():
                diverged[i] = not math.hypot(*X[i].tolist()) <= self._bound
            cost = (self._sum_sq(R, self._e_cols) * self._inv_e2
                    + self._r_u * self._sum_sq(R, self._u_cols) * self._inv_u2)
            cost = np.where(cost <= self._c_max, cost, self._c_max)
            reward = -cost * self.dt
            reward[diverged] -= self._divergence_penalty
            u_raw = self.u_max * a
            if reset_ix.size:
                self._reset_rows(reset_ix, [None] * reset_ix.size, R)
                for arr in (diverged, cost, reward, u_raw, jumps):
                    arr[reset_ix] = 0
            self._S = R[:, :ns]
            obs, info = self._build(R, u_raw, jumps, cost, diverged)
            terminated = diverged
            truncated = (self._k >= self.max_episode_steps if self.max_episode_steps is not None
                         else np.zeros(N, dtype=bool))
            done = terminated | truncated
            if self.autoreset_mode is AutoresetMode.SAME_STEP and done.any():
                obs, info = self._same_step_reset(done, R, obs, info, u_raw, jumps, cost, diverged)
        self._autoreset = done if self.autoreset_mode is not AutoresetMode.SAME_STEP else done & False
        self._obs = obs
        return obs.copy(), reward, terminated, truncated, info

    @property
    def divergence_penalty(self) -> float:
        """Extra cost charged on the step that diverges (the single env's ``divergence_penalty``)."""
        return float(self._divergence_penalty)

    def close_extras(self, **kwargs: Any) -> None:
        self._dists.clear()
        self._chains = []

    def __repr__(self) -> str:
        return f"MJSISMVectorEnv(num_envs={self.num_envs}, bitwise={self.bitwise})"

    # -------------------------------------------------------------- helpers
    def _check_actions(self, actions: Any) -> FloatArray:
        N, p = self.num_envs, self._p
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (N, p):
            if p == 1 and a.shape == (N,):
                a = a.reshape(N, 1)
            else:
                raise ValueError(f"actions: expected shape ({N}, {p}), got {np.shape(actions)}")
        finite = np.isfinite(a)
        if not finite.all():
            bad = np.flatnonzero(~finite.all(axis=1)).tolist()
            raise ValueError(f"actions: expected finite values, got non-finite rows {bad}")
        return a

    def _product(self, S: FloatArray) -> FloatArray:
        """``R[i] = out_F[mode_i] @ S[i]`` for every copy: the next state and its outputs."""
        n_modes = self._out_F.shape[0]
        mode = self._mode
        if self.bitwise:
            # One matrix-vector product per copy, as the single env computes it (numpy hands each
            # slice to BLAS gemv with the same operands, hence the same rounding).
            R = np.empty((self.num_envs, self._out_F.shape[1]))
            for m in range(n_modes):
                ix = np.flatnonzero(mode == m)
                if ix.size:
                    R[ix] = np.matmul(self._out_F[m], S[ix][:, :, None])[:, :, 0]
            return R
        # Every copy through the map of the most common mode in one product, then the copies of
        # the other modes through theirs: this beats both products for all and a select, whose
        # masked copy costs more than the product itself at this size.
        counts = np.bincount(mode, minlength=n_modes)
        major = int(np.argmax(counts))
        R = S @ self._out_FT[major]
        if counts[major] < self.num_envs:
            for m in range(n_modes):
                if m != major and counts[m]:
                    ix = np.flatnonzero(mode == m)
                    R[ix] = S[ix] @ self._out_FT[m]
        return R

    def _step_jumps(self, ix: IntArray, S: FloatArray, t: FloatArray, R: FloatArray,
                    jumps: IntArray) -> None:
        """Copies ``ix`` have a jump inside their interval: split it exactly at the jump instants."""
        ns, sim = self._ns, self.sim
        if self.bitwise:
            for i in ix.tolist():
                chain = self._chains[i]
                assert chain is not None
                s, n_j = sim.step_augmented(S[i].copy(), float(t[i]), chain)
                R[i, :ns] = s
                R[i, ns:] = self._out[chain.mode] @ s
                jumps[i] = n_j
                self._mode[i] = chain.mode
                self._next_time[i] = chain.next_time
            return
        chains = [self._chains[i] for i in ix.tolist()]
        s = S[ix]
        t_cur = t[ix]
        t_end = t_cur + self.dt
        mode = self._mode[ix]
        next_time = self._next_time[ix]
        n_jumps = np.zeros(ix.size, dtype=np.int64)
        sub: IntArray | None = None  # None: all of ix (every copy of ix jumps at least once)
        while True:
            if sub is None:
                s = self._propagate(s, mode, next_time - t_cur)
                t_cur = next_time.copy()
                todo = chains
            else:
                s[sub] = self._propagate(s[sub], mode[sub], next_time[sub] - t_cur[sub])
                t_cur[sub] = next_time[sub]
                todo = [chains[j] for j in sub.tolist()]
            new_mode, new_next = [], []
            for chain in todo:
                assert chain is not None
                chain.jump()
                new_mode.append(chain.mode)
                new_next.append(chain.next_time)
            if sub is None:
                mode[:] = new_mode
                next_time[:] = new_next
                n_jumps += 1
                pending = np.flatnonzero(next_time <= t_end)
            else:
                mode[sub] = new_mode
                next_time[sub] = new_next
                n_jumps[sub] += 1
                pending = sub[next_time[sub] <= t_end[sub]]
            if pending.size == 0:  # the common case: one jump in the interval
                break
            sub = pending
        s = self._propagate(s, mode, t_end - t_cur)
        self._mode[ix] = mode
        self._next_time[ix] = next_time
        jumps[ix] = n_jumps
        R[ix, :ns] = s
        R[ix, ns:] = np.matmul(self._out[mode], s[:, :, None])[:, :, 0]

    def _build_split_table(self) -> None:
        """Tabulate ``G[mode, j, i] = F_mode(j h) S_mode^i / i!`` for the exact jump splits.

        ``h = dt / n`` with ``n`` such that ``||S_mode h||_1 <= 1/256`` (within a memory cap), and
        ``i = 0..m`` with ``m`` the Taylor terms that make ``expm(S r) = sum_i (S r)^i / i!`` exact to
        unit roundoff for ``|r| <= h`` (:func:`_taylor_terms`). ``F_mode(j h)`` is SciPy's expm.
        """
        S, dt = self.sim.S, self.dt
        n_modes, ns = S.shape[0], S.shape[1]
        norm = float(self._Sc_norm.max())
        cap = max(16, int(32e6 // (n_modes * 8 * ns * ns * 8)))  # ~32 MB at m = 7
        self._grid_n = int(min(cap, max(16, math.ceil(256 * norm * dt))))
        self._grid_h = dt / self._grid_n
        nu = norm * self._grid_h
        self._taylor_m = _taylor_terms(nu) if nu <= 1.0 else 0
        m = self._taylor_m
        G = np.zeros((n_modes, self._grid_n + 1, (m + 1) * ns, ns))
        for mode in range(n_modes):
            powers = [np.eye(ns)]
            for i in range(1, m + 1):
                powers.append(powers[-1] @ S[mode] / i)
            for j in range(self._grid_n + 1):
                F = expm(S[mode] * (j * self._grid_h))
                for i in range(m + 1):
                    G[mode, j, i * ns : (i + 1) * ns] = F @ powers[i]
        self._G = G
        self._powers_of_r = np.arange(m + 1)

    def _propagate(self, s: FloatArray, mode: IntArray, tau: FloatArray) -> FloatArray:
        """Exact ``expm(S_mode tau) @ s`` per row, batched, for ``0 <= tau <= dt``.

        ``tau = j h + r`` with ``h`` the grid step and ``0 <= r < h``; then
        ``expm(S tau) s = sum_i r^i G[mode, j, i] s`` with the tabulated ``G = F(j h) S^i / i!``: one
        gathered matrix-vector product per row and a weighted sum, whatever the batch. ``tau = 0``
        gives ``s`` exactly (``G[mode, 0, 0]`` is the identity and the other weights are 0).
        """
        if self._taylor_m == 0:  # a plant too fast for the grid: form the exponentials
            A = self._Sc[mode] * tau[:, None, None]
            return np.asarray(np.matmul(expm_stack(A), s[:, :, None])[:, :, 0], dtype=np.float64)
        j = (tau * (1.0 / self._grid_h)).astype(np.int64)
        np.minimum(j, self._grid_n, out=j)  # tau >= 0, so j >= 0
        r = tau - j * self._grid_h
        K, ns = s.shape
        Y = np.matmul(self._G[mode, j], s[:, :, None]).reshape(K, -1, ns)
        w = r[:, None] ** self._powers_of_r
        return np.asarray(np.einsum("kin,ki->kn", Y, w), dtype=np.float64)

    @staticmethod
    def _sum_sq(R: FloatArray, cols: range) -> FloatArray:
        # Column by column, left to right, like the single env's Python sum over the same entries.
        acc: FloatArray | None = None
        for c in cols:
            v = R[:, c]
            acc = v * v if acc is None else acc + v * v
        assert acc is not None
        return acc

    def _refill(self, ix: IntArray) -> None:
        """Fetch the next chunk of disturbance values of copies ``ix`` from their own streams."""
        k = self._k
        for i in ix.tolist():
            dist = self._dists[i]
            dist.value(int(k[i]))  # makes the Disturbance draw the chunk holding step k
            # Its buffer is the chunk just drawn (private to mjs_env.disturbances, read-only here).
            buf = dist._buf
            if buf.shape != (self._chunk, self._n_d):
                raise RuntimeError(f"disturbance chunk: expected shape {(self._chunk, self._n_d)}, "
                                   f"got {buf.shape}")
            self._dbuf[i] = buf
            self._dstart[i] = dist._start

    def _reset_rows(self, ix: IntArray, seeds: list[int | None], R: FloatArray) -> None:
        """Start a new episode in copies ``ix``: draws exactly as ``MJSISMEnv.reset``; writes R rows."""
        env, plant, sim = self._env, self.plant, self.sim
        n, q, N_modes = plant.n_states, plant.n_exo, plant.n_modes
        S0 = np.zeros((ix.size, self._ns))
        modes, next_times = [], []
        x_sl, sig_sl, yh_sl = sim.x_slice, sim.sigma_slice, sim.y_h_slice
        for j, (i, seed) in enumerate(zip(ix.tolist(), seeds, strict=True)):
            rng = self._rngs[i]
            if seed is not None or rng is None:
                rng, _ = seeding.np_random(seed)
                self._rngs[i] = rng
            # The same draws, from the same streams, in the same order as MJSISMEnv.reset.
            child = np.random.SeedSequence(int(rng.integers(0, 2**63))).spawn(3)
            init_rng, chain_rng, dist_rng = (np.random.default_rng(c) for c in child)
            S0[j, x_sl] = plant.x0 + init_rng.uniform(-env.x0_range, env.x0_range, n)
            S0[j, sig_sl] = plant.sigma0 + init_rng.uniform(-env.sigma0_range, env.sigma0_range, q)
            if env.y_h_range is not None:
                S0[j, yh_sl] = init_rng.uniform(*env.y_h_range)
            else:
                S0[j, yh_sl] = plant.y_h
            if env.rate_scale_range is not None:
                Pi = validate_generator(plant.Pi * init_rng.uniform(*env.rate_scale_range))
            else:
                Pi = None
            if env.random_mode0:
                pi = np.clip(plant.stationary_distribution(), 0.0, None)
                mode0 = int(init_rng.choice(N_modes, p=pi / pi.sum()))
            else:
                mode0 = plant.mode0
            chain = ModeChain(Pi, chain_rng, mode0) if Pi is not None else self._nominal_chain(
                chain_rng, mode0)
            self._chains[i] = chain
            self._dists[i].reset(dist_rng, plant.n_d, self.dt)
            modes.append(chain.mode)
            next_times.append(chain.next_time)
        self._mode[ix] = modes
        self._next_time[ix] = next_times
        self._k[ix] = 0
        # Past the buffer: the first step fetches the episode's first chunk.
        self._dstart[ix] = -(self._chunk + 1)
        R[ix, : self._ns] = S0
        mode = self._mode[ix]
        # One matrix-vector product per copy, as MJSISMEnv.reset computes it.
        R[ix, self._ns :] = np.matmul(self._out[mode], S0[:, :, None])[:, :, 0]

    def _nominal_chain(self, rng: np.random.Generator, mode0: int) -> ModeChain:
        """``ModeChain(plant.Pi, rng, mode0)`` without re-validating ``Pi`` and rebuilding its tables.

        A copy of a chain built once from the nominal generator, given its own stream and restarted
        as ``ModeChain.__init__`` starts one (the equivalence tests check that the paths agree).
        """
        chain = copy.copy(self._chain_template)
        chain._rng = rng
        chain.mode = chain.next_mode = int(mode0)
        chain.next_time = 0.0
        chain._draw_next(0.0)
        return chain

    def _build(self, R: FloatArray, u_raw: FloatArray, jumps: IntArray, cost: FloatArray,
               diverged: NDArray[np.bool_]) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Observations and the batched info dict from the stacked ``R = [state, outputs]``."""
        ns, sim, rows = self._ns, self.sim, self._rows
        obs = R[:, ns : ns + self._k_obs].astype(np.float32)
        if self._mode0 >= 0:
            obs[self._arange, self._mode0 + self._mode] = 1.0
        if diverged.any():  # the bounds hold by construction while ||x_bar|| <= divergence_bound
            d_ix = np.flatnonzero(diverged)
            obs[d_ix] = np.clip(np.nan_to_num(obs[d_ix], nan=0.0), self._obs_low, self._obs_high)
        m = self._all
        info: dict[str, Any] = {
            "t": self._k * self.dt, "_t": m,
            "mode": self._mode.copy(), "_mode": m,
            "h": R[:, rows["h"]], "_h": m,
            "d": R[:, sim.d_slice], "_d": m,
            "y": R[:, rows["y"]], "_y": m,
            "y_d": R[:, rows["y_d"]], "_y_d": m,
            "e": R[:, rows["e"]], "_e": m,
            "y_h": R[:, sim.y_h_slice], "_y_h": m,
            "u": R[:, sim.u_slice], "_u": m,
            "u_raw": u_raw, "_u_raw": m,
            "x_bar": R[:, sim.x_bar_slice], "_x_bar": m,
            "sigma": R[:, sim.sigma_slice], "_sigma": m,
            "jumps": jumps, "_jumps": m,
            "cost": cost, "_cost": m,
        }
        return obs, info

    def _masked_info(self, info: dict[str, Any], mask: NDArray[np.bool_]) -> dict[str, Any]:
        """Only the copies of ``mask`` carry the keys: other rows zeroed, masks set to ``mask``."""
        out: dict[str, Any] = {}
        for key in INFO_KEYS:
            v = np.zeros_like(info[key])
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
        self._S = R[:, : self._ns]
        obs, info = self._build(R, u_raw, jumps, cost, diverged)
        info["final_obs"] = final_obs
        info["_final_obs"] = done.copy()
        info["final_info"] = final_info
        info["_final_info"] = done.copy()
        return obs, info
