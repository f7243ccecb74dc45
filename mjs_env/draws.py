"""Exact bulk draws: what interleaved ``rng.standard_exponential()`` / ``rng.random()`` calls return.

The mode chain (a holding time, then a uniform for the next mode, per jump) and the piecewise
disturbance (a uniform value, then an exponential hold, per segment) draw pairs of scalars from their
own PCG64 generators. One scalar call costs ~0.3 us of Python overhead; the batched env makes tens of
them per step. :func:`draw_pairs` takes ``2 * count`` raw 64-bit outputs from each generator in one
``random_raw`` call and turns them into the same doubles NumPy would have returned:

- ``random()`` is ``(u >> 11) * 2**-53`` (NumPy's ``next_double``), always one output;
- ``standard_exponential()`` is NumPy's ziggurat: with ``r = u >> 3``, ``i = r & 255`` and
  ``r >>= 8``, it returns ``r * we[i]`` when ``r < ke[i]`` (the fast path, ~98.9 % of the draws, one
  output); otherwise it draws more outputs. The pairs up to the first exponential that leaves the
  fast path are exact; the generator is rewound (``PCG64.advance`` by minus the unused outputs, exact
  modulo the period ``2**128``) to just after them, so the caller's scalar calls go on from there.
  :meth:`PairDraws.keep` undoes the exact pairs a caller did not use.

NumPy does not expose ``we`` and ``ke``; :func:`ziggurat_tables` reads them off NumPy itself, exactly:
a PCG64 state whose next output is any chosen ``u`` can be written down (the output function of the
XSL-RR step is the identity on states below ``2**64``), so ``standard_exponential`` can be asked for
``r = 1`` (it returns ``we[i]``) and, by bisection on ``r``, for the first ``r`` off the fast path
(``ke[i]``). The tables are then checked against scalar calls on fresh generators; if NumPy ever draws
differently, the check fails, :func:`bulk_draws_available` is False and every caller keeps its scalar
calls (same numbers, slower). NumPy promises no stream compatibility across versions for
``Generator``; this module promises only to reproduce the installed NumPy's own draws.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

__all__ = ["bulk_applies", "bulk_draws_available", "draw_pairs", "Oracle", "PairDraws", "ziggurat_tables",
           "ZigguratTables"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_M64, _M128 = (1 << 64) - 1, (1 << 128) - 1
_PCG64_MULT = 0x2360ED051FC65DA44385DF649FCCF645
_PCG64_MULT_INV = pow(_PCG64_MULT, -1, 1 << 128)
_TWO53 = 1 << 53
_DOUBLE_UNIT = 1.0 / 9007199254740992.0  # 2**-53, NumPy's next_double scale


@dataclass(frozen=True)
class ZigguratTables:
    """NumPy's exponential ziggurat: fast path ``r < ke[i]``, value ``r * we[i]`` (256 layers)."""

    ke: NDArray[np.uint64]
    we: FloatArray


@dataclass(frozen=True)
class PairDraws:
    """``count`` pairs drawn from each of ``K`` generators by :func:`draw_pairs`.

    Attributes
    ----------
    exponential, uniform : ndarray, shape (K, count)
        Pair ``j`` of generator ``k``: ``exponential[k, j]`` and ``uniform[k, j]`` are the numbers
        the scalar calls would return, for ``j < valid[k]``; NaN beyond.
    valid : ndarray of int, shape (K,)
        Exact leading pairs per generator (those before the first exponential off the ziggurat's fast
        path); generator ``k`` now stands just after them.
    bulk : bool
        Whether they were drawn in bulk (else by scalar calls, all valid: :meth:`keep` cannot undo).
    """

    exponential: FloatArray
    uniform: FloatArray
    valid: IntArray
    bulk: bool = True

    def keep(self, k: int, rng: np.random.Generator, pairs: int) -> None:
        """Leave ``rng`` (row ``k``'s generator) just after its first ``pairs`` pairs, as if only those
        were drawn (``0 <= pairs <= valid[k]``): the next scalar calls return the others again."""
        n = int(self.valid[k])
        if not 0 <= pairs <= n:
            raise ValueError(f"pairs: expected an int in [0, {n}] (the exact pairs of row {k}), "
                             f"got {pairs!r}")
        if pairs == n:
            return
        if not self.bulk:
            raise ValueError("keep: these pairs were drawn by scalar calls and cannot be undone")
        _rewind(rng, 2 * (n - pairs))  # fast-path pairs: one output per draw


class Oracle:
    """A Generator whose next raw output can be set: NumPy's own functions of one chosen output."""

    def __init__(self) -> None:
        self.bit_generator = np.random.PCG64(0)
        self.generator = np.random.Generator(self.bit_generator)
        self._inc = 1

    def set_next_output(self, u: int) -> None:
        # The step is state <- state * MULT + inc, then output = rotr64(hi ^ lo, state >> 122): a
        # post-step state u < 2**64 outputs u itself (hi = 0, rotation 0).
        pre = ((u - self._inc) * _PCG64_MULT_INV) & _M128
        self.bit_generator.state = {"bit_generator": "PCG64",
                                    "state": {"state": pre, "inc": self._inc},
                                    "has_uint32": 0, "uinteger": 0}

    def exponential_of(self, r: int, layer: int) -> tuple[float, bool]:
        """``standard_exponential()`` on the output with ziggurat value ``r`` and layer ``layer``, and
        whether it took the fast path (used exactly one output)."""
        u = ((r << 8) | layer) << 3
        self.set_next_output(u)
        x = float(self.generator.standard_exponential())
        return x, self.bit_generator.state["state"]["state"] == u


def _read_tables() -> ZigguratTables | None:
    oracle = Oracle()
    ke = np.zeros(256, dtype=np.uint64)
    we = np.zeros(256)
    for layer in range(256):
        x, fast = oracle.exponential_of(1, layer)
        if not fast:  # a layer with (almost) no fast path: ke is 0 or 1, we never multiplies
            ke[layer] = 1 if oracle.exponential_of(0, layer)[1] else 0
            continue
        if not x > 0.0:
            return None
        we[layer] = x  # 1 * we[layer], exactly
        lo, hi = 1, _TWO53  # fast(lo) holds; the first r off the fast path lies in (lo, hi]
        if oracle.exponential_of(_TWO53 - 1, layer)[1]:
            ke[layer] = _TWO53
            continue
        hi = _TWO53 - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if oracle.exponential_of(mid, layer)[1]:
                lo = mid
            else:
                hi = mid
        ke[layer] = hi
    return ZigguratTables(ke=ke, we=we)


def _scalar_pair(rng: np.random.Generator, exponential_first: bool) -> tuple[float, float]:
    if exponential_first:
        e = rng.standard_exponential()
        return e, rng.random()
    u = rng.random()
    return rng.standard_exponential(), u


def _tables_reproduce_numpy(tables: ZigguratTables) -> bool:
    """Bulk pairs against scalar calls on 64 fresh generators, 48 pairs each, both orders, and
    :meth:`PairDraws.keep` at a cut of each row."""
    for exponential_first in (True, False):
        gens = [np.random.Generator(np.random.PCG64(1000 + k)) for k in range(64)]
        refs = [np.random.Generator(np.random.PCG64(1000 + k)) for k in range(64)]
        draws = _bulk_pairs(gens, 48, exponential_first, tables)
        if int(draws.valid.sum()) < 64 * 10:  # far fewer exact pairs than the ziggurat gives
            return False
        for k, (gen, ref) in enumerate(zip(gens, refs, strict=True)):
            n = int(draws.valid[k])
            want = [_scalar_pair(ref, exponential_first) for _ in range(n + 1)]
            got = list(zip(draws.exponential[k, :n].tolist(), draws.uniform[k, :n].tolist(),
                           strict=True))
            if got != want[:n]:
                return False
            cut = (7 * k) % (n + 1)  # undo to a cut (n: none), then the next pair is the reference's
            draws.keep(k, gen, cut)
            if _scalar_pair(gen, exponential_first) != want[cut]:
                return False
    return True


@functools.lru_cache(maxsize=1)
def ziggurat_tables() -> ZigguratTables | None:
    """NumPy's exponential ziggurat tables, read off the installed NumPy and checked (~50 ms, once
    per process); None if NumPy's draws do not follow them (then callers draw scalar by scalar)."""
    tables = _read_tables()
    if tables is None or not _tables_reproduce_numpy(tables):
        return None
    return tables


def bulk_draws_available() -> bool:
    """Whether :func:`draw_pairs` reproduces the installed NumPy (else it draws scalar by scalar)."""
    return ziggurat_tables() is not None


def _rewind(rng: np.random.Generator, outputs: int) -> None:
    # PCG64.advance(-n) goes back n outputs (exact: the step is an LCG modulo its period 2**128).
    cast(np.random.PCG64, rng.bit_generator).advance(-outputs)


def _is_pcg64(rng: np.random.Generator) -> bool:
    return type(rng.bit_generator) is np.random.PCG64


def _scalar_pairs(rngs: Sequence[np.random.Generator], count: int, exponential_first: bool
                  ) -> PairDraws:
    K = len(rngs)
    E, U = np.empty((K, count)), np.empty((K, count))
    for k, rng in enumerate(rngs):
        exponential, random = rng.standard_exponential, rng.random
        for j in range(count):
            if exponential_first:
                E[k, j] = exponential()
                U[k, j] = random()
            else:
                U[k, j] = random()
                E[k, j] = exponential()
    return PairDraws(E, U, np.full(K, count, dtype=np.int64), bulk=False)


def _convert(raw: NDArray[np.uint64], exponential_first: bool, tables: ZigguratTables
             ) -> tuple[FloatArray, FloatArray, IntArray]:
    """Raw outputs (rows of pairs) to (exponentials, uniforms, exact leading pairs per row)."""
    e_raw, u_raw = (raw[:, 0::2], raw[:, 1::2]) if exponential_first else (raw[:, 1::2], raw[:, 0::2])
    r = e_raw >> np.uint64(3)
    layer = (r & np.uint64(0xFF)).astype(np.intp)
    r >>= np.uint64(8)
    fast = r < tables.ke[layer]
    E = r.astype(np.float64) * tables.we[layer]
    U = (u_raw >> np.uint64(11)).astype(np.float64) * _DOUBLE_UNIT
    # Exact pairs: those before the first exponential off the fast path (argmin finds the first
    # False; a row of all True has none).
    first_slow = np.argmin(fast, axis=1)
    n = fast.shape[1]
    valid = np.where(fast[np.arange(fast.shape[0]), first_slow], n, first_slow).astype(np.int64)
    return E, U, valid


def _bulk_pairs(rngs: Sequence[np.random.Generator], count: int, exponential_first: bool,
                tables: ZigguratTables) -> PairDraws:
    K = len(rngs)
    raw = np.empty((K, 2 * count), dtype=np.uint64)
    for k, rng in enumerate(rngs):
        raw[k] = rng.bit_generator.random_raw(2 * count)
    E, U, valid = _convert(raw, exponential_first, tables)
    for k in np.flatnonzero(valid < count).tolist():
        n = int(valid[k])
        _rewind(rngs[k], 2 * (count - n))  # back to just after the exact pairs
        E[k, n:] = np.nan
        U[k, n:] = np.nan
    return PairDraws(E, U, valid)


def bulk_applies(rngs: Sequence[np.random.Generator]) -> bool:
    """Whether :func:`draw_pairs` on ``rngs`` draws in bulk (then :meth:`PairDraws.keep` may undo
    pairs)."""
    return bulk_draws_available() and all(_is_pcg64(rng) for rng in rngs)


def draw_pairs(rngs: Sequence[np.random.Generator], count: int, exponential_first: bool = True
               ) -> PairDraws:
    """Draw ``count`` (exponential, uniform) pairs from each generator, as scalar calls would.

    Parameters
    ----------
    rngs : sequence of numpy.random.Generator
        The generators, each advanced as ``valid[k]`` pairs of scalar calls would advance it.
    count : int
        Pairs per generator (>= 1).
    exponential_first : bool
        True: each pair is ``standard_exponential()`` then ``random()`` (a mode chain's jump); False:
        ``random()`` then ``standard_exponential()`` (a piecewise disturbance's segment).

    Returns
    -------
    PairDraws
        With PCG64 generators and :func:`bulk_draws_available`: one raw call per generator, and the
        pairs before the first exponential off the ziggurat's fast path (~2 % of the draws) exact
        (``valid``); the caller draws on from there by scalar calls. Otherwise scalar calls, all
        ``count`` pairs valid (then :meth:`PairDraws.keep` cannot undo pairs).
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise ValueError(f"count: expected an int >= 1, got {count!r}")
    tables = ziggurat_tables()
    if tables is None or not bulk_applies(rngs):
        return _scalar_pairs(rngs, int(count), exponential_first)
    return _bulk_pairs(rngs, int(count), exponential_first, tables)
