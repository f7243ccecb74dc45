"""Bounded disturbances d(t) with ``||d||_inf <= amplitude``, sampled on the control grid.

The paper normalizes the bound to 1 (the default); larger amplitudes are stress tests.

Each generator is a small object that, given its own random stream, yields the value of ``d`` held
over control interval ``k`` (a sampled-and-held disturbance, which is what keeps the simulator exact).
Values are produced in chunks, so a stream's draws never depend on how far an episode runs or on the
policy: the disturbance of an episode depends only on its seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import numpy as np
from numpy.typing import NDArray

from mjs_env import _checks
from mjs_env.draws import PairDraws, bulk_applies, draw_pairs

__all__ = ["CHUNK", "DISTURBANCES", "Disturbance", "make_disturbance", "start_episodes"]

FloatArray = NDArray[np.float64]
CHUNK = 1024
"""Intervals per chunk: values are drawn ``CHUNK`` at a time (:meth:`Disturbance.chunk_at`)."""


class Disturbance:
    """Base class: ``reset(rng, dim, dt)`` then ``value(k)`` for k = 0, 1, 2, ... in order.

    Subclasses implement ``_chunk(k0, size)`` (the values of intervals ``k0 .. k0 + size - 1``, drawn
    from ``self._rng``) and, if they keep a state, ``_init_state()``. The values of an episode are then
    drawn :data:`CHUNK` intervals at a time, so they do not depend on who reads them or how: the
    single env reads them one by one with :meth:`value`, the batched env a chunk at a time with
    :meth:`chunk_at`, and both get the same numbers.

    Parameters
    ----------
    amplitude : float
        Bound on ``||d||_inf`` (>= 0; the paper normalizes it to 1).
    """

    name = "base"

    def __init__(self, amplitude: float = 1.0) -> None:
        self.amplitude = _checks.nonneg("amplitude", amplitude)
        self._buf: FloatArray = np.zeros((0, 1))
        self._start = 0

    def reset(self, rng: np.random.Generator, dim: int, dt: float) -> None:
        """Start a new episode: values of ``dim`` channels on intervals of ``dt`` s, drawn from ``rng``."""
        self._rng, self._dim, self._dt = rng, int(dim), float(dt)
        self._buf = np.zeros((0, dim))
        self._start = 0
        self._init_state()

    @property
    def chunked(self) -> bool:
        """Whether :meth:`chunk_at` gives the values (True unless a subclass overrides :meth:`value`)."""
        return type(self).value is Disturbance.value

    def value(self, k: int) -> FloatArray:
        """``d`` held over interval ``k`` (``k`` must not go back before the current chunk)."""
        while k >= self._start + len(self._buf):
            self._next_chunk()
        return self._buf[k - self._start]

    def chunk_at(self, k: int) -> tuple[int, FloatArray]:
        """The chunk that holds interval ``k``: ``(k0, values)`` with ``values[k - k0]`` held over ``k``.

        ``values`` has shape ``(CHUNK, dim)`` and is read-only; ``k`` must not go back before the
        current chunk. The same draws as :meth:`value` (which reads from the same chunks).
        """
        if not self.chunked:
            raise TypeError(f"{type(self).__name__} overrides value(); read it with value(k)")
        while k >= self._start + len(self._buf):
            self._next_chunk()
        return self._start, self._buf

    def _next_chunk(self) -> None:
        self._start += len(self._buf)
        buf = self._chunk(self._start, CHUNK)
        if not self._within_bounds():
            buf = np.clip(buf, -self.amplitude, self.amplitude)
        if buf.shape != (CHUNK, self._dim):
            raise RuntimeError(f"{type(self).__name__}._chunk: expected shape {(CHUNK, self._dim)}, "
                               f"got {buf.shape}")
        buf.setflags(write=False)
        self._buf = buf

    def _init_state(self) -> None:
        pass

    def _within_bounds(self) -> bool:
        """Whether ``_chunk``'s values lie in ``[-amplitude, amplitude]`` by construction (no clip)."""
        return False

    def _chunk(self, k0: int, size: int) -> FloatArray:
        raise NotImplementedError


class NoDisturbance(Disturbance):
    """``d = 0``."""

    name = "none"

    def _chunk(self, k0: int, size: int) -> FloatArray:
        return np.zeros((size, self._dim))


class Sinusoid(Disturbance):
    """``d_j(t) = amplitude * sin(2 pi f t + phi_j)``, random phase per channel, ``f`` in Hz."""

    name = "sinusoid"

    def __init__(self, amplitude: float = 1.0, frequency: float = 0.5) -> None:
        super().__init__(amplitude)
        self.frequency = _checks.positive("frequency", frequency, unit="Hz")

    def _init_state(self) -> None:
        self._phase = self._rng.uniform(0.0, 2.0 * np.pi, size=self._dim)

    def _chunk(self, k0: int, size: int) -> FloatArray:
        t = (k0 + np.arange(size)) * self._dt
        return self.amplitude * np.sin(2.0 * np.pi * self.frequency * t[:, None] + self._phase)


class PiecewiseConstant(Disturbance):
    """Uniform values in ``[-amplitude, amplitude]`` held for exponential times (mean ``hold`` s)."""

    name = "piecewise"

    def __init__(self, amplitude: float = 1.0, hold: float = 1.0) -> None:
        super().__init__(amplitude)
        self.hold = _checks.positive("hold", hold, unit="s (mean hold time)")

    def _init_state(self) -> None:
        self._pending: tuple[PairDraws, int, int] | None = None
        self._current = self._draw_value()
        self._left = self._draw_hold()

    def _within_bounds(self) -> bool:
        # -a + 2a * u with u in [0, 1) lies in [-a, a] after rounding (each rounding is monotone and
        # -a + 2a = a exactly), so the clip would return the same array; a subclass's _chunk is
        # clipped.
        return type(self)._chunk is PiecewiseConstant._chunk

    def _draw_value(self) -> float | FloatArray:
        # rng.uniform(low, high) is low + (high - low) * rng.random(), the same draw and the same
        # arithmetic (NumPy's random_uniform), at a third of the call's cost; one channel: a scalar.
        a = self.amplitude
        lo, span = -a, a - (-a)
        if not math.isfinite(span):  # rng.uniform refuses it (OverflowError), as it did; every
            return self._rng.uniform(-a, a)  # episode starts here (_init_state), so _chunk need not
        return lo + span * (self._rng.random() if self._dim == 1 else self._rng.random(self._dim))

    def _draw_hold(self) -> int:
        # rng.exponential(scale) is scale * rng.standard_exponential() (NumPy's random_exponential).
        return math.ceil(self.hold * self._rng.standard_exponential() / self._dt) or 1

    def _chunk(self, k0: int, size: int) -> FloatArray:
        # The segments as (value, length) and one np.repeat: a chunk holds ~size * dt / hold
        # segments, and a NumPy call per segment would cost more than its two draws. The draws are
        # those of _draw_value and _draw_hold, inlined (a chunk is drawn at every reset of a copy).
        if getattr(self, "_pending", None) is not None:  # undo the bulk draws the chunk left unused
            draws, row, used = cast(tuple[PairDraws, int, int], self._pending)
            draws.keep(row, self._rng, used)
            self._pending = None
        return self._segments([], [], size, self._left, self._current)

    def _segments(self, values: list[float | FloatArray], lengths: list[int], k: int, left: int,
                  current: float | FloatArray) -> FloatArray:
        """The chunk from the segments ``values``/``lengths`` already drawn on, ``k`` intervals to
        go, the current segment's value and intervals left; draws the rest from ``self._rng``."""
        size = k + sum(lengths)
        rng, a, dim, hold, dt = self._rng, self.amplitude, self._dim, self.hold, self._dt
        random, exponential, ceil = rng.random, rng.standard_exponential, math.ceil
        lo, span = -a, a - (-a)
        while left < k:  # the segments that end inside this chunk
            values.append(current)
            lengths.append(left)
            k -= left
            current = lo + span * (random() if dim == 1 else random(dim))
            left = ceil(hold * exponential() / dt) or 1  # math.ceil, as np.ceil: at least 1 interval
        values.append(current)  # the segment that the chunk's end cuts (or ends exactly at it)
        lengths.append(k)
        left -= k
        if left == 0:
            current = lo + span * (random() if dim == 1 else random(dim))
            left = ceil(hold * exponential() / dt) or 1
        self._left, self._current = left, current
        if dim == 1:
            return np.repeat(np.array(values, dtype=np.float64), lengths).reshape(size, 1)
        return np.repeat(np.array(values, dtype=np.float64).reshape(-1, dim), lengths, axis=0)


# Pairs drawn per copy for a first chunk in bulk: the mean number of segments and 3 standard
# deviations more (a chunk that needs more goes on by the scalar path; drawing more pairs would
# cut more rows at an exponential off the ziggurat's fast path).
def _pairs_for_chunk(hold_steps: float) -> int:
    mean = CHUNK / max(hold_steps, 1.0) + 2.0
    return int(mean + 3.0 * math.sqrt(mean) + 2.0)


def _bulk_first_chunks(dists: Sequence[PiecewiseConstant], rngs: Sequence[np.random.Generator],
                       dt: float) -> tuple[FloatArray, list[int]]:
    """The first chunks of one-channel piecewise disturbances, from bulk draws (:mod:`mjs_env.draws`).

    Each stream is pairs (``random()`` for a value, ``standard_exponential()`` for its hold), as
    ``_init_state`` and ``_chunk`` draw them; segment ``j`` lasts ``h_j = ceil(hold E_j / dt) or 1``
    intervals and the chunk ends inside segment ``J``, the first with ``h_0 + ... + h_J >= CHUNK``.
    Where a draw leaves NumPy's fast path before the chunk's end, the scalar path goes on from the
    exact pairs. Returns the chunks (K, CHUNK) and the rows left to the caller (no exact pair, or an
    infinite span: rewound to where they were, for the scalar path and its errors).
    """
    K = len(dists)
    a = np.array([d.amplitude for d in dists])
    hold = np.array([d.hold for d in dists])
    M = _pairs_for_chunk(float(np.min(hold)) / dt)
    draws = draw_pairs(rngs, M, exponential_first=False)
    with np.errstate(over="ignore", invalid="ignore"):  # (an infinite span: the scalar path refuses)
        lo, span = -a, a - (-a)
        values = lo[:, None] + span[:, None] * draws.uniform
        lengths = np.ceil(hold[:, None] * draws.exponential / dt)
    lengths[lengths == 0.0] = 1.0  # (math.ceil(...) or 1)
    ends = np.cumsum(lengths, axis=1)
    inside = ends >= CHUNK
    J = np.argmax(inside, axis=1)
    rows = np.arange(K)
    crossed = inside[rows, J]
    exact_end = crossed & (ends[rows, J] == CHUNK)
    used = J + 1 + exact_end  # the pairs the scalar path draws (one more when a segment ends at CHUNK)
    finite = np.isfinite(span) & np.isfinite(lengths[rows, J])
    ok = crossed & finite & (used <= draws.valid)
    # Per-row lengths: the segments before J whole, segment J cut at CHUNK, nothing after.
    cols = np.arange(M)[None, :]
    before = np.where(J > 0, ends[rows, np.maximum(J - 1, 0)], 0.0)
    cut = np.where(cols < J[:, None], lengths, 0.0)
    cut[rows, J] = CHUNK - before
    cut[~ok] = 0.0
    cut[~ok, 0] = CHUNK  # placeholders, overwritten below or by the caller's scalar draws
    fill = np.where(ok[:, None], values, 0.0)
    chunks = np.repeat(fill.ravel(), cut.ravel().astype(np.int64)).reshape(K, CHUNK)
    failed = []
    for k in range(K):
        d, rng = dists[k], rngs[k]
        if not ok[k]:  # (~20 %: a draw off NumPy's fast path before the chunk's end)
            v = int(draws.valid[k])
            if v == 0 or not finite[k]:
                draws.keep(k, rng, 0)  # back to the episode's start: the scalar path draws it
                failed.append(k)
                continue
            # The scalar path goes on from the v exact pairs: segments 0..v-2 whole, v-1 current
            # (the chunk's end lies beyond segment v-2, since the crossing is at v-1 or later).
            d._rng, d._dim, d._dt, d._start, d._pending = rng, 1, dt, 0, None
            n = v - 1
            chunk = d._segments(values[k, :n].tolist(), lengths[k, :n].astype(np.int64).tolist(),
                                CHUNK - int(ends[k, n - 1] if n else 0.0),
                                math.ceil(d.hold * float(draws.exponential[k, n]) / dt) or 1,
                                float(values[k, n]))
            chunks[k] = chunk[:, 0]
            buf = chunks[k].reshape(CHUNK, 1)
            buf.setflags(write=False)
            d._buf = buf
            continue
        # The unused pairs are undone only if a next chunk is drawn (episodes past CHUNK steps).
        d._pending = (draws, k, int(used[k]))
        j = int(J[k])
        d._rng, d._dim, d._dt = rng, 1, dt
        d._start = 0
        buf = chunks[k].reshape(CHUNK, 1)
        buf.setflags(write=False)  # (a view: the caller's array is made read-only too)
        d._buf = buf
        if exact_end[k]:
            d._current = float(values[k, j + 1])
            d._left = math.ceil(d.hold * float(draws.exponential[k, j + 1]) / dt) or 1
        else:  # the rest of segment J, as a Python int (the lengths array is float)
            d._current = float(values[k, j])
            d._left = (math.ceil(d.hold * float(draws.exponential[k, j]) / dt) or 1) - int(
                CHUNK - before[k])
    return chunks, failed


def start_episodes(dists: Sequence[Disturbance], rngs: Sequence[np.random.Generator], dim: int,
                   dt: float) -> FloatArray | None:
    """``dists[k].reset(rngs[k], dim, dt)`` for every k, and their first chunks stacked.

    Returns a read-only array of shape (K, CHUNK, dim) whose row ``k`` is ``dists[k].chunk_at(0)[1]``
    (the disturbances may hold views of it), or None
    if a disturbance is not chunked (it is reset, nothing drawn ahead). The same draws and numbers as
    the calls one by one; one-channel :class:`PiecewiseConstant` disturbances (the env's default) are
    drawn in bulk from their PCG64 streams (:func:`mjs_env.draws.draw_pairs`), ~10x faster.
    """
    if not all(d.chunked for d in dists):
        for d, rng in zip(dists, rngs, strict=True):
            d.reset(rng, dim, dt)
        return None
    bulk = (dim == 1 and len(dists) > 1 and bulk_applies(rngs)
            and all(type(d) is PiecewiseConstant for d in dists))
    todo: Sequence[int]
    if bulk:
        chunks, todo = _bulk_first_chunks(cast(Sequence[PiecewiseConstant], dists), rngs, float(dt))
        out = chunks.reshape(len(dists), CHUNK, 1)
    else:
        out, todo = np.empty((len(dists), CHUNK, dim)), range(len(dists))
    for k in todo:
        dists[k].reset(rngs[k], dim, dt)
        out[k] = dists[k].chunk_at(0)[1]
    out.setflags(write=False)
    return out


class BandLimitedNoise(Disturbance):
    """Gaussian noise through an exact first-order low-pass (cut-off ``bandwidth`` Hz), clipped.

    The stationary standard deviation is ``amplitude / 3`` before clipping, so clipping is rare.
    """

    name = "noise"

    def __init__(self, amplitude: float = 1.0, bandwidth: float = 1.0) -> None:
        super().__init__(amplitude)
        self.bandwidth = _checks.positive("bandwidth", bandwidth, unit="Hz")

    def _init_state(self) -> None:
        self._std = self.amplitude / 3.0
        self._a = float(np.exp(-2.0 * np.pi * self.bandwidth * self._dt))
        self._state = self._rng.normal(0.0, self._std, size=self._dim)

    def _chunk(self, k0: int, size: int) -> FloatArray:
        noise = self._rng.normal(0.0, self._std * np.sqrt(1.0 - self._a**2), size=(size, self._dim))
        out = np.empty((size, self._dim))
        s = self._state
        for k in range(size):
            out[k] = s
            s = self._a * s + noise[k]
        self._state = s
        return out


DISTURBANCES: dict[str, Callable[..., Disturbance]] = {
    cls.name: cls for cls in (NoDisturbance, Sinusoid, PiecewiseConstant, BandLimitedNoise)
}


def make_disturbance(kind: str | Disturbance, amplitude: float = 1.0, **kwargs: float) -> Disturbance:
    """Build a disturbance by name (one of :data:`DISTURBANCES`) or pass an instance through."""
    if isinstance(kind, Disturbance):
        return kind
    if kind not in DISTURBANCES:
        raise ValueError(f"disturbance: expected one of {sorted(DISTURBANCES)}, got {kind!r}")
    return DISTURBANCES[kind](amplitude=amplitude, **kwargs)
