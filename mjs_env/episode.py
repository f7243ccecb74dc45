"""The start of an episode of ``MJS-ISM-v0``: :func:`draw_episode_starts` -> :class:`EpisodeStarts`.

The initial state, reference, switching rates, initial mode and the mode chain's and disturbance's
generators, drawn from the env's generator in one fixed order. Both envs call this one function, so
reordering a draw here changes both alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mjs_env.plant import MJSPlant, validate_generator
from mjs_env.settings import EnvSettings
from mjs_env.simulator import JumpSimulator

__all__ = ["draw_episode_starts", "EpisodeStarts", "seed_pcg64", "spawned_seed_words"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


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


def spawned_seed_words(entropy: Sequence[int], children: Sequence[int]) -> NDArray[np.uint64]:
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


def seed_pcg64(rng: np.random.Generator, words: Sequence[int]) -> None:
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
        words = spawned_seed_words(entropy, children).tolist()
        for k in range(K):
            seed_pcg64(chain_rngs[k], words[k][-2])
            seed_pcg64(dist_rngs[k], words[k][-1])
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
            seed_pcg64(init, words[k][0])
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
