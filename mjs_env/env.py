"""The ``MJS-ISM-v0`` Gymnasium environment, and the public pieces both envs are built on.

:class:`MJSISMEnv` is the single env. The batched :class:`~mjs_env.vector.MJSISMVectorEnv` steps the
same model for many copies at once; it shares with the single env, through this module's public API
and nothing else:

* :func:`validate_settings` -> :class:`EnvSettings`: every keyword checked once, the same way;
* :func:`step_tables` -> :class:`StepTables`: the per-mode output maps, the no-jump step matrices,
  the index slices, the observation bounds and the cost constants;
* :func:`draw_episode_starts` -> :class:`EpisodeStarts`: the start of an episode (initial state,
  reference, switching rates, initial mode and the mode chain's and disturbance's generators),
  drawn from the env's generator in one fixed order.

Renaming a cache or reordering a draw here therefore changes both envs alike.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from math import hypot
from types import MappingProxyType
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from mjs_env import _checks
from mjs_env.disturbances import Disturbance, make_disturbance
from mjs_env.markov import ModeChain
from mjs_env.plant import MJSPlant, paper_plant, validate_generator
from mjs_env.simulator import JumpSimulator

__all__ = [
    "MAX_DIVERGENCE_BOUND",
    "MAX_JUMPS_PER_STEP",
    "OBSERVATIONS",
    "EnvConfig",
    "EnvSettings",
    "EpisodeStarts",
    "MJSISMEnv",
    "StepTables",
    "draw_episode_starts",
    "step_tables",
    "validate_settings",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
OBSERVATIONS = ("state", "output")

MAX_JUMPS_PER_STEP = 1000.0
"""Most expected mode jumps per control interval, ``dt * max_i(-Pi_ii) * max rate scale``.

Each jump inside an interval costs a matrix exponential, so this bounds the work of one step
(about 30 ms at the limit); a larger ``dt`` or faster switching is refused with a ValueError."""

MAX_DIVERGENCE_BOUND = 1e30
"""Largest ``divergence_bound`` accepted: its square and the observation bounds must stay finite."""

_F32_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True)
class EnvConfig:
    """What a model-based policy needs to read the observation and act like the env expects.

    Attributes
    ----------
    plant : MJSPlant
        The nominal plant (before any per-episode randomization of the switching rates).
    dt : float
        Control interval, s.
    u_max : float
        Actuator limit: the applied input is ``clip(action, -1, 1) * u_max``.
    obs_scale : float
        Every continuous observation entry is its physical value divided by this.
    observation : str
        ``"state"`` or ``"output"`` (see :class:`MJSISMEnv`).
    observe_mode : bool
        Whether the one-hot mode ends the observation.
    e_scale : float
        Error scale of the reward, ``c = (e / e_scale)^2 + r_u (u / u_max)^2`` (part of the task's
        published cost, so a designer may use it; the policies never read ``info``).
    r_u : float
        Input weight of the reward.
    rate_scale_range : (float, float) or None
        The env's per-episode factor on the generator, ``Pi`` times ``U(low, high)`` (None: 1). The
        ``plant`` keeps the nominal ``Pi``; a design may use the task's switching statistics from here.
    disturbance_amplitude : float
        The bound on ``||d||_inf`` of the env's bounded disturbance (the task's disturbance statistics,
        as ``rate_scale_range`` is its switching statistics).
    """

    plant: MJSPlant
    dt: float
    u_max: float
    obs_scale: float
    observation: str
    observe_mode: bool
    e_scale: float = 10.0
    r_u: float = 0.01
    rate_scale_range: tuple[float, float] | None = None
    disturbance_amplitude: float = 1.0

    def obs_slices(self) -> dict[str, slice]:
        """Named slices of the observation vector."""
        p = self.plant
        n, ny, N = p.n_states, p.n_outputs, p.n_modes
        if self.observation == "state":
            sizes = [("x", n), ("xi", ny), ("e", ny), ("y_h", ny)]
        else:
            sizes = [("y", ny), ("xi", ny), ("e", ny), ("y_h", ny)]
        if self.observe_mode:
            sizes.append(("mode", N))
        out, k = {}, 0
        for name, size in sizes:
            out[name] = slice(k, k + size)
            k += size
        return out

    @property
    def obs_dim(self) -> int:
        return max(s.stop for s in self.obs_slices().values())

    def decode(self, obs: NDArray[Any]) -> dict[str, FloatArray]:
        """Physical values of the entries of one observation (the mode as an int array)."""
        o = np.asarray(obs, dtype=np.float64)
        out: dict[str, FloatArray] = {}
        for name, sl in self.obs_slices().items():
            out[name] = (np.array([np.argmax(o[sl])]) if name == "mode"
                         else o[sl] * self.obs_scale)
        return out


@dataclass(frozen=True)
class EnvSettings:
    """Every keyword of ``MJS-ISM-v0`` that shapes an episode, validated (see :func:`validate_settings`).

    The attributes are the keywords of :class:`MJSISMEnv` of the same names, as floats, bools and
    pairs; ``plant`` already carries a ``y_h`` keyword as its reference. ``disturbance`` and
    ``render_mode`` are not here: the env holds the disturbance object and renders.
    """

    plant: MJSPlant
    dt: float
    u_max: float
    obs_scale: float
    observation: str
    observe_mode: bool
    e_scale: float
    r_u: float
    c_max: float
    divergence_bound: float
    divergence_penalty: float
    x0_range: float
    sigma0_range: float
    random_mode0: bool
    y_h_range: tuple[float, float] | None
    rate_scale_range: tuple[float, float] | None

    @property
    def config(self) -> EnvConfig:
        """The :class:`EnvConfig` a model-based policy reads."""
        return EnvConfig(self.plant, self.dt, self.u_max, self.obs_scale, self.observation,
                         self.observe_mode, self.e_scale, self.r_u, self.rate_scale_range)

    @property
    def randomized_start(self) -> bool:
        """Whether any start draw (x0, sigma0, y_h, rate scale, mode0) is randomized."""
        return bool(self.x0_range or self.sigma0_range or self.random_mode0
                    or self.y_h_range is not None or self.rate_scale_range is not None)


def validate_settings(
    plant: MJSPlant | None = None,
    dt: float = 0.01,
    u_max: float = 100.0,
    y_h: float | None = None,
    observation: str = "state",
    observe_mode: bool = True,
    obs_scale: float = 100.0,
    e_scale: float = 10.0,
    r_u: float = 0.01,
    c_max: float = 100.0,
    divergence_bound: float = 1e4,
    divergence_penalty: float = 1000.0,
    x0_range: float = 0.0,
    sigma0_range: float = 0.0,
    random_mode0: bool = False,
    y_h_range: tuple[float, float] | None = None,
    rate_scale_range: tuple[float, float] | None = None,
) -> EnvSettings:
    """Check the keywords of :class:`MJSISMEnv` (those of the same names) and bundle them.

    Raises
    ------
    TypeError
        A keyword of the wrong type: a string or a bool for a number (``dt="0.01"``, ``y_h=True``),
        anything but a bool for ``observe_mode`` or ``random_mode0`` (``"False"`` is refused:
        ``bool("False")`` is True), anything but an :class:`~mjs_env.plant.MJSPlant` for ``plant``.
    ValueError
        A value out of range; ``divergence_bound`` above :data:`MAX_DIVERGENCE_BOUND`; a ``dt`` whose
        expected mode jumps per step exceed :data:`MAX_JUMPS_PER_STEP`.
    """
    if plant is None:
        plant = paper_plant()
    if not isinstance(plant, MJSPlant):
        raise TypeError(f"plant: expected an MJSPlant or None, got {type(plant).__name__}")
    _checks.one_of("observation", observation, OBSERVATIONS)
    dt_ = _checks.positive("dt", dt)
    if y_h is not None:
        plant = plant.replace(y_h=np.full(plant.n_outputs, _checks.as_float("y_h", y_h)))
    scales = _checks.as_pair("rate_scale_range", rate_scale_range, positive_low=True)
    # Bound the work of one step: every jump inside an interval costs a matrix exponential.
    rate = float(np.max(-np.diag(plant.Pi))) * (scales[1] if scales is not None else 1.0)
    if dt_ * rate > MAX_JUMPS_PER_STEP:
        raise ValueError(
            f"dt: {dt_:g} s with the largest exit rate {rate:g} 1/s (-Pi_ii, times rate_scale_range's "
            f"high end) expects {dt_ * rate:.3g} mode jumps per step; at most {MAX_JUMPS_PER_STEP:g} "
            "are allowed (each costs a matrix exponential): lower dt or the switching rates")
    return EnvSettings(
        plant=plant,
        dt=dt_,
        u_max=_checks.positive("u_max", u_max),
        obs_scale=_checks.positive("obs_scale", obs_scale),
        observation=observation,
        observe_mode=_checks.as_bool("observe_mode", observe_mode),
        e_scale=_checks.positive("e_scale", e_scale),
        r_u=_checks.nonneg("r_u", r_u),
        c_max=_checks.positive("c_max", c_max),
        divergence_bound=_checks.as_float("divergence_bound", divergence_bound, low=0.0,
                                          strict_low=True, high=MAX_DIVERGENCE_BOUND),
        divergence_penalty=_checks.nonneg("divergence_penalty", divergence_penalty),
        x0_range=_checks.nonneg("x0_range", x0_range),
        sigma0_range=_checks.nonneg("sigma0_range", sigma0_range),
        random_mode0=_checks.as_bool("random_mode0", random_mode0),
        y_h_range=_checks.as_pair("y_h_range", y_h_range),
        rate_scale_range=scales,
    )


@dataclass(frozen=True, eq=False)
class StepTables:
    """Per-mode tables of one step of ``MJS-ISM-v0``, built once by :func:`step_tables`.

    ``s = [x, xi, sigma, u, d, y_h]`` is the simulator's augmented state (its slices are those of
    ``sim``). ``Y = out[mode] @ s`` stacks what the observation, the reward and the info need:
    ``Y[:obs_dim]`` is the observation before float32 rounding (the one-hot mode entries are 0 in
    ``out`` and set by the env), then ``y``, ``e``, ``h`` and ``y_d`` (``rows``). Every array is
    read-only.

    Attributes
    ----------
    sim : JumpSimulator
        The exact simulator (``F``, ``S``, slices, the jump split).
    n_s : int
        Size of ``s``.
    out : ndarray, shape (N, n_Y, n_s)
        Outputs of a state, per mode.
    out_F : ndarray, shape (N, n_s + n_Y, n_s)
        ``[F_i; out_i F_i]``: the state after one interval without a jump and its outputs, in one
        product.
    obs_dim : int
        Length of the observation.
    mode_start : int
        Index of the first one-hot mode entry in the observation, -1 if the mode is not observed.
    rows : mapping
        Slices ``"y"``, ``"e"``, ``"h"``, ``"y_d"`` of ``Y``.
    obs_low, obs_high : ndarray (float32)
        The observation space's bounds.
    n_x_bar : int
        ``s[:n_x_bar]`` is ``x_bar = [x, xi]``, whose norm decides divergence.
    divergence_bound, divergence_bound2 : float
        The bound on ``||x_bar||_2`` and its square.
    dt, u_max, r_u, c_max, divergence_penalty : float
        The settings of the same names.
    inv_e2, inv_u2 : float
        ``1 / e_scale**2`` and ``1 / u_max**2``: ``c = min(|e|^2 inv_e2 + r_u |u|^2 inv_u2, c_max)``.
    """

    sim: JumpSimulator
    n_s: int
    out: FloatArray
    out_F: FloatArray
    obs_dim: int
    mode_start: int
    rows: Mapping[str, slice]
    obs_low: NDArray[np.float32]
    obs_high: NDArray[np.float32]
    n_x_bar: int
    divergence_bound: float
    divergence_bound2: float
    dt: float
    u_max: float
    r_u: float
    c_max: float
    divergence_penalty: float
    inv_e2: float
    inv_u2: float

    # Copies (pickle, deepcopy) stay read-only: ``rows`` (a mappingproxy, which neither pickles nor
    # deep-copies) travels as a dict, and unpickled arrays come back writeable.
    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "rows": dict(self.rows)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, rows=MappingProxyType(state["rows"]))
        for arr in (self.out, self.out_F, self.obs_low, self.obs_high):
            arr.setflags(write=False)


def observation_bound(settings: EnvSettings) -> float:
    """Half-width ``b`` of the continuous entries of the observation space (see :class:`MJSISMEnv`).

    ``b = 2 (max(1, ||D_i||_2) R + max|y_h|) / obs_scale`` with ``R = max(divergence_bound, the
    largest ||x(0)|| that x0_range allows)``: the bounds hold while ``||x_bar|| <= divergence_bound``
    and at every reset, with a factor 2 to spare.
    """
    plant = settings.plant
    d_norm = max(1.0, max(float(np.linalg.norm(Di, 2)) for Di in plant.D))
    yh_max = float(np.max(np.abs(plant.y_h)))
    if settings.y_h_range is not None:
        yh_max = max(yh_max, *(abs(v) for v in settings.y_h_range))
    reach = max(settings.divergence_bound,
                float(np.linalg.norm(np.abs(plant.x0) + settings.x0_range)))
    bound = 2.0 * (d_norm * reach + yh_max) / settings.obs_scale
    if not bound <= _F32_MAX / 2:
        raise ValueError(
            f"divergence_bound, x0_range, y_h, obs_scale: the observation bound 2 (max(1, ||D||) "
            f"max(divergence_bound, max ||x(0)||) + max|y_h|) / obs_scale = {bound:.3g} exceeds the "
            "float32 range of the observations; lower the bound, the ranges or raise obs_scale")
    return bound


def step_tables(settings: EnvSettings) -> StepTables:
    """Build the :class:`StepTables` of ``settings`` (one simulator, its matrix exponentials)."""
    plant, cfg = settings.plant, settings.config
    sim = JumpSimulator(plant, settings.dt)
    sl, sc = cfg.obs_slices(), settings.obs_scale
    N, k, ny = plant.n_modes, cfg.obs_dim, plant.n_outputs
    n_Y = k + 2 * ny + plant.n_h + plant.D_d.shape[1]
    out = np.zeros((N, n_Y, sim.n_s))
    xs, yh = sim.x_slice, sim.y_h_slice
    for i in range(N):
        if "x" in sl:
            out[i, sl["x"], xs] = np.eye(plant.n_states) / sc
        else:
            out[i, sl["y"], xs] = plant.D[i] / sc
        out[i, sl["xi"], sim.xi_slice] = np.eye(ny) / sc
        out[i, sl["e"], xs] = plant.D[i] / sc
        out[i, sl["e"], yh] = -np.eye(ny) / sc
        out[i, sl["y_h"], yh] = np.eye(ny) / sc
        r = k
        out[i, r : r + ny, xs] = plant.D[i]  # y
        out[i, r + ny : r + 2 * ny, xs] = plant.D[i]  # e
        out[i, r + ny : r + 2 * ny, yh] = -np.eye(ny)
        r += 2 * ny
        out[i, r : r + plant.n_h, sim.sigma_slice] = plant.V[i]  # h
        r += plant.n_h
        out[i, r:, xs] = plant.D_d[i]  # y_d
        out[i, r:, sim.d_slice] = plant.E_d[i]
    rows = {
        "y": slice(k, k + ny),
        "e": slice(k + ny, k + 2 * ny),
        "h": slice(k + 2 * ny, k + 2 * ny + plant.n_h),
        "y_d": slice(k + 2 * ny + plant.n_h, n_Y),
    }
    # Outputs after one interval without a jump, stacked under the state: one product per step.
    out_F = np.concatenate([sim.F, out @ sim.F], axis=1)
    bound = observation_bound(settings)
    high = np.full(k, bound, dtype=np.float32)
    low = -high
    if "mode" in sl:
        low[sl["mode"]] = 0.0
        high[sl["mode"]] = 1.0
    for arr in (out, out_F, low, high):
        arr.setflags(write=False)
    return StepTables(
        sim=sim, n_s=sim.n_s, out=out, out_F=out_F, obs_dim=k,
        mode_start=sl["mode"].start if "mode" in sl else -1, rows=MappingProxyType(rows),
        obs_low=low, obs_high=high, n_x_bar=plant.n_aug,
        divergence_bound=settings.divergence_bound,
        divergence_bound2=settings.divergence_bound**2,
        dt=settings.dt, u_max=settings.u_max, r_u=settings.r_u, c_max=settings.c_max,
        divergence_penalty=settings.divergence_penalty,
        inv_e2=1.0 / settings.e_scale**2, inv_u2=1.0 / settings.u_max**2,
    )


@dataclass(frozen=True, eq=False)
class EpisodeStarts:
    """The starts of K episodes, row ``k`` drawn from the k-th generator (:func:`draw_episode_starts`).

    Attributes
    ----------
    x0 : ndarray, shape (K, n)
        Initial plant states.
    sigma0 : ndarray, shape (K, q)
        Initial exosystem states.
    y_h : ndarray, shape (K, ny)
        References.
    rate_scale : ndarray, shape (K,), or None
        Factors on the generator ``Pi`` (None: ``rate_scale_range`` is None and ``Pi`` is nominal).
    mode0 : ndarray of int, shape (K,)
        Initial modes.
    chain_rngs, dist_rngs : list of numpy.random.Generator
        Each episode's streams for its mode chain and its bounded disturbance.
    """

    x0: FloatArray
    sigma0: FloatArray
    y_h: FloatArray
    rate_scale: FloatArray | None
    mode0: IntArray
    chain_rngs: list[np.random.Generator]
    dist_rngs: list[np.random.Generator]

    def __len__(self) -> int:
        return len(self.mode0)

    def generator_matrix(self, k: int, plant: MJSPlant) -> FloatArray:
        """``Pi`` of episode ``k``: ``plant.Pi`` itself, or ``plant.Pi * rate_scale[k]`` validated."""
        if self.rate_scale is None:
            return plant.Pi
        return validate_generator(plant.Pi * self.rate_scale[k])

    def states(self, sim: JumpSimulator) -> FloatArray:
        """Augmented simulator states ``s(0) = [x0, 0, sigma0, 0, 0, y_h]``, shape (K, n_s)."""
        s = np.zeros((len(self), sim.n_s))
        s[:, sim.x_slice] = self.x0
        s[:, sim.sigma_slice] = self.sigma0
        s[:, sim.y_h_slice] = self.y_h
        return s


# SeedSequence's hash constants (numpy/random/bit_generator.pyx, O'Neill's seed_seq_fe) and PCG64's
# multiplier: the batched seeding below reproduces SeedSequence(entropy).spawn(3)[i] followed by PCG64
# bit for bit (tests/test_env.py checks it against NumPy on edge and random entropies).
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_M32, _M128 = 0xFFFFFFFF, (1 << 128) - 1
_PCG64_MULT = 0x2360ED051FC65DA44385DF649FCCF645
_BATCH_SEEDING = 16  # from this many episodes on, hashing them together is cheaper (~0.3 ms a call)


def _spawned_seed_words(entropy: Sequence[int], children: Sequence[int]) -> NDArray[np.uint64]:
    """``SeedSequence(e).spawn(3)[c].generate_state(4, np.uint64)`` for every ``e`` and ``c``, batched.

    Returns shape (K, C, 4). Valid for entropies below 2**64 (two 32-bit words, padded to the pool
    size of 4 as SeedSequence pads a spawned child's entropy) and the default pool size.
    """
    e = np.asarray(entropy, dtype=np.uint64)
    K, C = e.size, len(children)
    lo = np.broadcast_to((e & np.uint64(_M32)).astype(np.uint32)[:, None], (K, C))
    hi = np.broadcast_to((e >> np.uint64(32)).astype(np.uint32)[:, None], (K, C))
    zero = np.zeros((K, C), dtype=np.uint32)
    key = np.broadcast_to(np.asarray(children, dtype=np.uint32)[None, :], (K, C))
    hash_const = _INIT_A
    sh = np.uint32(16)

    def hashmix(v: NDArray[np.uint32]) -> NDArray[np.uint32]:
        nonlocal hash_const
        v = v ^ np.uint32(hash_const)
        hash_const = (hash_const * _MULT_A) & _M32
        v = v * np.uint32(hash_const)
        return v ^ (v >> sh)

    def mix(x: NDArray[np.uint32], y: NDArray[np.uint32]) -> NDArray[np.uint32]:
        r = np.uint32(_MIX_L) * x - np.uint32(_MIX_R) * y
        return r ^ (r >> sh)

    with np.errstate(over="ignore"):  # uint32 arithmetic wraps, as in C
        pool = [hashmix(w) for w in (lo, hi, zero, zero)]
        for i_src in range(4):
            for i_dst in range(4):
                if i_src != i_dst:
                    pool[i_dst] = mix(pool[i_dst], hashmix(pool[i_src]))
        for i_dst in range(4):  # the spawn key, the one entropy word beyond the pool
            pool[i_dst] = mix(pool[i_dst], hashmix(key))
        words, hb = [], _INIT_B
        for i in range(8):
            v = pool[i % 4] ^ np.uint32(hb)
            hb = (hb * _MULT_B) & _M32
            v = v * np.uint32(hb)
            words.append(v ^ (v >> sh))
    w = np.stack(words, axis=-1).astype(np.uint64)
    return np.asarray(w[..., 0::2] | (w[..., 1::2] << np.uint64(32)), dtype=np.uint64)


def _seed_pcg64(rng: np.random.Generator, words: Sequence[int]) -> None:
    """Give ``rng`` (PCG64) the state ``PCG64(seed_seq)`` starts from, ``words`` its generate_state."""
    s = (words[0] << 64) | words[1]
    inc = ((((words[2] << 64) | words[3]) << 1) | 1) & _M128
    state = (((inc + s) & _M128) * _PCG64_MULT + inc) & _M128  # pcg64_srandom_r: two LCG steps
    rng.bit_generator.state = {"bit_generator": "PCG64", "state": {"state": state, "inc": inc},
                               "has_uint32": 0, "uinteger": 0}


def _pcg64_generator() -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(0))


def draw_episode_starts(
    rngs: Sequence[np.random.Generator],
    settings: EnvSettings,
    generators: tuple[list[np.random.Generator], list[np.random.Generator]] | None = None,
) -> EpisodeStarts:
    """Draw the start of one episode from each generator of ``rngs``, in a fixed order.

    From each ``rng``: one ``rng.integers(0, 2**63)``, the entropy of a ``SeedSequence`` spawned into
    three children: the start draws, the mode chain, the bounded disturbance. The start draws, in
    this order: ``x0 = plant.x0 + U(-x0_range, x0_range)^n``, ``sigma0`` likewise with
    ``sigma0_range``, then ``y_h ~ U(y_h_range)`` if set, the rate scale ``~ U(rate_scale_range)``
    if set, and the initial mode from the stationary distribution if ``random_mode0``. (With none of
    these randomized the start stream is not drawn from, which gives the same numbers.) The children
    never see an action, which is what pairs two policies run with one seed.

    Parameters
    ----------
    rngs : sequence of numpy.random.Generator
        One per episode (the env's ``np_random``; a batched env's copy streams).
    settings : EnvSettings
        The env's settings.
    generators : (list, list) of PCG64 Generators, optional
        Existing chain and disturbance generators, one each per episode, that may be re-seeded in
        place (the batched env keeps one pair per copy instead of building 2 objects per reset):
        they are when at least 16 episodes are drawn together, else new generators are built. Use
        the returned ones. A re-seeded generator's ``bit_generator.seed_seq`` is stale; its draws
        are those of a fresh generator.

    Returns
    -------
    EpisodeStarts
        Row ``k`` from ``rngs[k]``; the same numbers whatever ``len(rngs)`` (tested).
    """
    K = len(rngs)
    plant = settings.plant
    entropy = [int(rng.integers(0, 2**63)) for rng in rngs]
    randomized = settings.randomized_start
    if generators is not None:
        chain_rngs, dist_rngs = generators
        if len(chain_rngs) != K or len(dist_rngs) != K:
            raise ValueError(f"generators: expected two lists of {K} generators, got lengths "
                             f"{len(chain_rngs)} and {len(dist_rngs)}")
    init_rngs: list[np.random.Generator] = []
    words: list[list[list[int]]] = []
    hashed = K >= _BATCH_SEEDING
    if hashed:
        if generators is None:
            chain_rngs = [_pcg64_generator() for _ in range(K)]
            dist_rngs = [_pcg64_generator() for _ in range(K)]
        children = (0, 1, 2) if randomized else (1, 2)
        words = _spawned_seed_words(entropy, children).tolist()
        for k in range(K):
            _seed_pcg64(chain_rngs[k], words[k][-2])
            _seed_pcg64(dist_rngs[k], words[k][-1])
        if randomized:
            scratch = _pcg64_generator()  # the start draws are used here only: one generator will do
            init_rngs = [scratch] * K
    else:
        # NumPy's own path: SeedSequence(e, spawn_key=(i,)) is SeedSequence(e).spawn(3)[i].
        chain_rngs = [np.random.default_rng(np.random.SeedSequence(e, spawn_key=(1,))) for e in entropy]
        dist_rngs = [np.random.default_rng(np.random.SeedSequence(e, spawn_key=(2,))) for e in entropy]
        if randomized:
            init_rngs = [np.random.default_rng(np.random.SeedSequence(e, spawn_key=(0,)))
                         for e in entropy]
    n, q, ny = plant.n_states, plant.n_exo, plant.n_outputs
    if not randomized:
        # U(-0, 0) draws are all +0.0 and x + 0.0 is what they would give: the same numbers, no draws.
        return EpisodeStarts(
            x0=np.broadcast_to(plant.x0 + 0.0, (K, n)).copy(),
            sigma0=np.broadcast_to(plant.sigma0 + 0.0, (K, q)).copy(),
            y_h=np.broadcast_to(np.asarray(plant.y_h, dtype=np.float64), (K, ny)).copy(),
            rate_scale=None, mode0=np.full(K, plant.mode0, dtype=np.int64),
            chain_rngs=list(chain_rngs), dist_rngs=list(dist_rngs))
    x0, sigma0 = np.empty((K, n)), np.empty((K, q))
    y_h = np.broadcast_to(np.asarray(plant.y_h, dtype=np.float64), (K, ny)).copy()
    scale_range = settings.rate_scale_range
    scale = np.ones(K) if scale_range is not None else None
    mode0 = np.full(K, plant.mode0, dtype=np.int64)
    pi = None
    if settings.random_mode0:
        pi = np.clip(plant.stationary_distribution(), 0.0, None)
        pi = pi / pi.sum()
    for k in range(K):
        init = init_rngs[k]
        if hashed:
            _seed_pcg64(init, words[k][0])
        x0[k] = plant.x0 + init.uniform(-settings.x0_range, settings.x0_range, n)
        sigma0[k] = plant.sigma0 + init.uniform(-settings.sigma0_range, settings.sigma0_range, q)
        if settings.y_h_range is not None:
            y_h[k] = init.uniform(*settings.y_h_range)
        if scale is not None and scale_range is not None:
            scale[k] = init.uniform(*scale_range)
        if pi is not None:
            mode0[k] = int(init.choice(plant.n_modes, p=pi))
    return EpisodeStarts(x0=x0, sigma0=sigma0, y_h=y_h, rate_scale=scale, mode0=mode0,
                         chain_rngs=list(chain_rngs), dist_rngs=list(dist_rngs))


class MJSISMEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    r"""Output tracking on a Markovian jump linear plant hit by mismatched disturbances.

    ## Description

    The plant is Section 6 of Shen, Zhang and Yi (2021), an aircraft-like model with two modes that
    switch by a continuous-time Markov chain with generator ``Pi = [[-2, 2], [0.9, -0.9]]`` (1/s)::

        x' = A_i x + B_i u + C_i h + C_d,i d,    y = D_i x,    e = y - y_h
        h = V_i sigma,  sigma' = W_i sigma       (exosystem disturbance, harmonic, ~1 Hz)
        ||d||_inf <= 1                           (bounded disturbance, sampled and held)

    The task is to make the output ``y`` track the reference ``y_h`` (30 by default) while the mode
    switches. Between control instants the input is held (zero-order hold) and the dynamics are
    propagated exactly with the matrix exponential, split at every jump instant. The switching signal
    and the disturbances depend only on the seed, never on the actions, so two policies run with one
    seed face the same modes and disturbances.

    ## Action Space

    ``Box(-1, 1, (p,), float32)`` with ``p = 1`` for the paper plant. The applied input is
    ``u = clip(a, -1, 1) * u_max`` (``u_max = 100`` by default). Actions outside [-1, 1] are clipped,
    and ``info["u_raw"] = a * u_max`` reports the unclipped value. An action of the wrong shape or
    with a NaN/inf raises ``ValueError``; a non-numeric one (a string, None, bools) ``TypeError``.

    ## Observation Space

    ``Box(-b, b, (k,), float32)`` with ``b = 2 (max(1, ||D_i||) R + max|y_h|) / obs_scale`` and
    ``R = max(divergence_bound, max ||x(0)||)``, the largest start ``x0_range`` allows (518 by
    default; the mode entries lie in [0, 1]). Every continuous entry is its physical value divided by
    ``obs_scale`` (100 by default). Reset observations always lie inside; step observations are
    clipped to the bounds, which only happens on the step that diverges. With
    ``observation="state"`` (default) and the paper plant:

    | Index | Observation                               | Unit      |
    |-------|-------------------------------------------|-----------|
    | 0-3   | plant state x_1..x_4 / obs_scale          | state     |
    | 4     | integral of e, xi = int_0^t e / obs_scale | output*s  |
    | 5     | tracking error e = y - y_h / obs_scale    | output    |
    | 6     | reference y_h / obs_scale                 | output    |
    | 7-8   | one-hot mode r_t (only if observe_mode)   | -         |

    With ``observation="output"``, entries 0-3 are replaced by the single output ``y / obs_scale``
    (indices shift accordingly). ``observe_mode=False`` drops the one-hot mode.

    ## Rewards

    Per step, with ``e`` at the end of the step and ``u`` the applied input::

        c = min((e / e_scale)^2 + r_u * (u / u_max)^2, c_max),     reward = -c * dt

    with ``e_scale = 10``, ``r_u = 0.01``, ``c_max = 100``. So each reward lies in
    ``[-c_max * dt, 0]`` and the return over the default 10 s lies in ``[-1000, 0]``, plus
    ``-divergence_penalty`` (1000) on the step that diverges. The episode cost is ``-return``.

    ## Starting State

    ``x(0) = [20, -20, 40, -20]``, ``xi(0) = 0``, ``sigma(0) = [0.04, 0.98]``, mode 1 (index 0) and
    ``y_h = 30``, as in the paper. Domain randomization: ``x0_range`` adds ``U(-r, r)`` to each x(0)
    entry, ``sigma0_range`` likewise for sigma(0), ``random_mode0`` draws the initial mode from the
    stationary distribution, ``y_h_range`` draws y_h uniformly, ``rate_scale_range`` multiplies Pi by
    a uniform factor (faster or slower switching). All draws come from seeded streams.

    ## Episode End

    ``terminated`` is True only on divergence: a non-finite state or ``||x_bar||_2`` above
    ``divergence_bound`` (1e4). The time limit (1000 steps = 10 s by default, ``max_episode_steps``)
    is reported as ``truncated`` by Gymnasium's ``TimeLimit``; the env itself never truncates.
    After ``terminated``, ``step`` raises ``RuntimeError`` until ``reset()`` (Gymnasium's convention:
    a diverged episode is over; stepping on would charge the penalty again). ``reset`` takes no
    ``options``: None or ``{}``, and any key raises ``ValueError``.

    ## Info

    ``reset`` and ``step`` return ``t`` (s), ``mode`` (0-based), ``h``, ``h`` true value,
    ``d`` (held over the last step), ``y``, ``y_d``, ``e``, ``y_h``, ``u`` (applied, physical units),
    ``u_raw`` (unclipped), ``x_bar`` (unscaled augmented state [x, xi]), ``sigma``, ``jumps`` (number
    of mode jumps in the last step) and ``cost`` (the step cost c).

    ## Arguments

    Every argument is a ``gym.make`` keyword::

        gym.make("MJS-ISM-v0", plant=None, dt=0.01, u_max=100.0, y_h=None, disturbance="piecewise",
                 disturbance_amplitude=1.0, observation="state", observe_mode=True, obs_scale=100.0,
                 e_scale=10.0, r_u=0.01, c_max=100.0, divergence_bound=1e4,
                 divergence_penalty=1000.0, x0_range=0.0, sigma0_range=0.0, random_mode0=False,
                 y_h_range=None, rate_scale_range=None, render_mode=None)

    ``plant`` is an :class:`~mjs_env.plant.MJSPlant` (default :func:`~mjs_env.plant.paper_plant`);
    ``disturbance`` is ``"none"``, ``"sinusoid"``, ``"piecewise"`` (random piecewise-constant, mean
    hold 1 s) or ``"noise"`` (band-limited), or a :class:`~mjs_env.disturbances.Disturbance`.
    Numbers must be ints or floats (``"0.01"``, ``True`` and lists are refused with ``TypeError``),
    ``observe_mode`` and ``random_mode0`` bools (``"False"`` is refused, not read as True). Limits:
    ``divergence_bound <= 1e30`` (:data:`MAX_DIVERGENCE_BOUND`), and ``dt`` times the largest exit
    rate ``max_i(-Pi_ii)`` (times ``rate_scale_range``'s high end) at most 1000 expected jumps per
    step (:data:`MAX_JUMPS_PER_STEP`), which bounds the work of one step (ValueError otherwise).

    ## Rendering

    ``render_mode="rgb_array"`` draws the episode so far (output, reference, input, mode) as an
    image. ``metadata["render_fps"]`` is 100, one frame per control step at the default
    ``dt = 0.01`` s (``1 / dt``).

    ## Copying

    The env (bare or wrapped by ``gym.make``) pickles and deep-copies; a copy continues the same
    episode exactly (its random streams are copied with it).

    ## Version History

    * v0: initial version.

    ## Example

    >>> import gymnasium as gym
    >>> import mjs_env
    >>> env = gym.make("MJS-ISM-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["mode"], float(info["y_h"][0])
    ((9,), 0, 30.0)
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> round(info["t"], 2), terminated, truncated
    (0.01, False, False)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}  # 1 / dt at the default dt = 0.01 s

    def __init__(
        self,
        plant: MJSPlant | None = None,
        dt: float = 0.01,
        u_max: float = 100.0,
        y_h: float | None = None,
        disturbance: str | Disturbance = "piecewise",
        disturbance_amplitude: float = 1.0,
        observation: str = "state",
        observe_mode: bool = True,
        obs_scale: float = 100.0,
        e_scale: float = 10.0,
        r_u: float = 0.01,
        c_max: float = 100.0,
        divergence_bound: float = 1e4,
        divergence_penalty: float = 1000.0,
        x0_range: float = 0.0,
        sigma0_range: float = 0.0,
        random_mode0: bool = False,
        y_h_range: tuple[float, float] | None = None,
        rate_scale_range: tuple[float, float] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: expected None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        settings = validate_settings(
            plant=plant, dt=dt, u_max=u_max, y_h=y_h, observation=observation,
            observe_mode=observe_mode, obs_scale=obs_scale, e_scale=e_scale, r_u=r_u, c_max=c_max,
            divergence_bound=divergence_bound, divergence_penalty=divergence_penalty,
            x0_range=x0_range, sigma0_range=sigma0_range, random_mode0=random_mode0,
            y_h_range=y_h_range, rate_scale_range=rate_scale_range)
        self.settings = settings
        self.disturbance = make_disturbance(disturbance, disturbance_amplitude)
        self.render_mode = render_mode
        tables = step_tables(settings)
        self.tables = tables
        self.config = dataclasses.replace(settings.config, disturbance_amplitude=self.disturbance.amplitude)
        # The settings as attributes, as before (baselines and scripts read env.unwrapped.dt etc.).
        self.plant, self.dt, self.u_max = settings.plant, settings.dt, settings.u_max
        self.obs_scale, self.e_scale, self.r_u = settings.obs_scale, settings.e_scale, settings.r_u
        self.c_max, self.divergence_bound = settings.c_max, settings.divergence_bound
        self.divergence_penalty = settings.divergence_penalty
        self.x0_range, self.sigma0_range = settings.x0_range, settings.sigma0_range
        self.random_mode0 = settings.random_mode0
        self.y_h_range, self.rate_scale_range = settings.y_h_range, settings.rate_scale_range
        self.sim = tables.sim
        p = self.plant.n_inputs
        self.action_space = spaces.Box(-1.0, 1.0, shape=(p,), dtype=np.float32)
        self.observation_space = spaces.Box(tables.obs_low, tables.obs_high, dtype=np.float32)

        # Hot-path copies of the tables (attribute reads of a local object are the cheapest).
        sim = self.sim
        self._p = p
        self._a_shape = (p,)
        self._out, self._out_F = tables.out, tables.out_F
        self._k_obs, self._mode0 = tables.obs_dim, tables.mode_start
        self._rows = dict(tables.rows)  # a plain dict: the env pickles (a mappingproxy does not)
        self._obs_low, self._obs_high = tables.obs_low, tables.obs_high
        self._n_s, self._n_xbar = tables.n_s, tables.n_x_bar
        self._u_sl, self._d_sl = sim.u_slice, sim.d_slice
        e_sl = tables.rows["e"]
        self._e_r = slice(sim.n_s + e_sl.start, sim.n_s + e_sl.stop)
        self._inv_e2, self._inv_u2 = tables.inv_e2, tables.inv_u2
        self._s: FloatArray | None = None
        self._terminated = False
        self._history: dict[str, list[Any]] = {}

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode (see Starting State). ``options``: None or ``{}``; the env takes no options,
        so any key raises ValueError (domain randomization is set by the constructor's keywords)."""
        if options is not None:
            if not isinstance(options, dict):
                raise TypeError(f"options: expected a dict or None, got {type(options).__name__}")
            _checks.check_keys("options", options, ())
        super().reset(seed=seed)
        plant, sim = self.plant, self.sim
        start = draw_episode_starts([self.np_random], self.settings)
        self.Pi = start.generator_matrix(0, plant)
        self.chain = ModeChain(self.Pi, start.chain_rngs[0], int(start.mode0[0]))
        self.disturbance.reset(start.dist_rngs[0], plant.n_d, self.dt)
        s = start.states(sim)[0]
        self._y_h = start.y_h[0]
        self._s = s
        self._k = 0
        self._terminated = False
        Y = self._out[self.chain.mode] @ s
        info = self._info_from(Y, s, self.chain.mode, np.zeros(plant.n_inputs), 0, 0.0)
        if self.render_mode is not None:
            self._history = {k: [] for k in ("t", "y", "y_h", "u", "mode")}
            self._record(info)
        return self._obs_from(Y, self.chain.mode, False), info

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        if self._s is None:  # before the first reset, or after a termination (then _terminated)
            if self._terminated:
                raise RuntimeError("MJSISMEnv: the episode terminated (diverged); call reset() "
                                   "before stepping again")
            raise RuntimeError("MJSISMEnv: call reset() before step()")
        # Scalar work in plain Python: for a handful of numbers it is several times cheaper than
        # numpy's per-call overhead, and env.step is the hot path of every RL run.
        if type(action) is np.ndarray and action.shape == self._a_shape and action.dtype.kind == "f":
            a_list = action.tolist()
        else:
            a_list = self._action_list(action)
        if not all(map(math.isfinite, a_list)):
            raise ValueError(f"action: expected finite values, got {a_list}")
        sim, u_max = self.sim, self.u_max
        s = self._s.copy()  # a fresh array: views handed out in earlier infos stay untouched
        clipped = [1.0 if v > 1.0 else -1.0 if v < -1.0 else v for v in a_list]
        s[self._u_sl] = [u_max * v for v in clipped]
        s[self._d_sl] = self.disturbance.value(self._k)
        t, chain = self._k * self.dt, self.chain
        if chain.next_time > t + self.dt:  # no jump in this interval: state and outputs at once
            R = self._out_F[chain.mode] @ s
            s, Y = R[: sim.n_s], R[sim.n_s :]
            jumps = 0
        else:
            s, jumps = sim.step_augmented(s, t, chain)
            Y = self._out[chain.mode] @ s
        self._s = s
        self._k += 1
        mode = chain.mode
        rl = R.tolist() if jumps == 0 else s.tolist() + Y.tolist()
        # NaN fails the comparison, so a non-finite state also counts as divergence.
        # math.hypot: the Euclidean norm in one C call (NaN in, NaN out; inf in, inf out). It can
        # differ from sqrt(sum of squares) only within an ulp or two of the bound.
        diverged = not hypot(*rl[: self._n_xbar]) <= self.divergence_bound
        # Sums of squares left to right, the order of the vector env's column sums (bitwise equal).
        e2 = u2 = 0.0
        for v in rl[self._e_r]:
            e2 += v * v
        for v in rl[sim.u_slice]:
            u2 += v * v
        cost = e2 * self._inv_e2 + self.r_u * u2 * self._inv_u2
        if not cost <= self.c_max:
            cost = self.c_max
        reward = -cost * self.dt
        if diverged:
            reward -= self.divergence_penalty
            self._terminated, self._s = True, None
        obs = self._obs_from(Y, mode, diverged)
        # The unclipped input is the applied one (a view) unless the action left [-1, 1].
        u_raw = s[self._u_sl] if clipped == a_list else np.array([u_max * v for v in a_list])
        info = self._info_from(Y, s, mode, u_raw, jumps, cost)
        if self.render_mode is not None:
            self._record(info)
        return obs, reward, diverged, False, info

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        from mjs_env.rendering import render_history

        return render_history(self._history, self.dt)

    # -------------------------------------------------------------- helpers
    def _action_list(self, action: Any) -> list[float]:
        """The entries of an action that is not a float array of shape (p,), checked."""
        p = self._p
        what = f"action: expected a numeric array of shape ({p},), got {action!r}"
        try:
            a = np.asarray(action)
        except (TypeError, ValueError) as exc:  # ragged sequences
            raise TypeError(what) from exc
        if a.dtype.kind not in "iuf":  # strings, None (object), bools
            raise TypeError(f"{what} ({type(action).__name__})")
        if a.shape != self._a_shape and not (a.size == p and a.ndim <= 1):
            raise ValueError(f"action: expected shape ({p},), got {np.shape(action)}")
        return list(a.astype(np.float64).reshape(p).tolist())

    def _output_maps(self) -> FloatArray:
        """Per-mode linear maps ``Y = out[mode] @ s`` of the augmented simulator state.

        ``Y`` stacks the observation (mode entries excluded), y, e, h and y_d, so one small product
        per step gives everything the observation, the reward and the info need
        (``self.tables.out``, read-only; see :class:`StepTables`).
        """
        return self.tables.out

    def _obs_from(self, Y: FloatArray, mode: int, diverged: bool) -> NDArray[np.float32]:
        obs = Y[: self._k_obs].astype(np.float32)
        if self._mode0 >= 0:
            obs[self._mode0 + mode] = 1.0
        if diverged:  # the bounds hold by construction while ||x_bar|| <= divergence_bound
            obs = np.clip(np.nan_to_num(obs, nan=0.0), self._obs_low, self._obs_high)
        return obs

    def _info_from(
        self, Y: FloatArray, s: FloatArray, mode: int, u_raw: FloatArray, jumps: int, cost: float
    ) -> dict[str, Any]:
        # Views into arrays that are never written again: no copies needed.
        sim, r = self.sim, self._rows
        return {
            "t": self._k * self.dt,
            "mode": mode,
            "h": Y[r["h"]],
            "d": s[sim.d_slice],
            "y": Y[r["y"]],
            "y_d": Y[r["y_d"]],
            "e": Y[r["e"]],
            "y_h": s[sim.y_h_slice],
            "u": s[sim.u_slice],
            "u_raw": u_raw,
            "x_bar": s[sim.x_bar_slice],
            "sigma": s[sim.sigma_slice],
            "jumps": jumps,
            "cost": cost,
        }

    def _record(self, info: dict[str, Any]) -> None:
        h = self._history
        h["t"].append(info["t"])
        h["y"].append(float(info["y"][0]))
        h["y_h"].append(float(info["y_h"][0]))
        h["u"].append(float(info["u"][0]))
        h["mode"].append(info["mode"])
