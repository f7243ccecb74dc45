"""Exact sampling of a continuous-time Markov chain (the mode process r_t).

Holding times in mode i are exponential with rate ``-pi_ii``; the next mode is drawn with probabilities
``pi_ij / -pi_ii``. Nothing is approximated by per-step Bernoulli draws, so the chain's law does not
depend on the control interval.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjs_env.draws import draw_pairs
from mjs_env.plant import validate_generator

__all__ = ["ModeChain", "sample_path", "two_mode_holding_blocks", "two_mode_holding_draws"]


class ModeChain:
    """A sample path of the chain, drawn lazily from its own generator.

    The path depends only on ``rng``'s state, ``mode0`` and ``Pi``: it is the same whatever the caller
    does between queries, which is what makes comparisons of policies paired.

    Parameters
    ----------
    Pi : array_like, shape (N, N)
        Generator of the chain.
    rng : numpy.random.Generator
        Random stream reserved for this chain.
    mode0 : int
        Mode at time 0.
    """

    __slots__ = ("_rates", "_means", "_jump_cdf", "_rng", "mode", "next_time", "next_mode")

    def __init__(self, Pi: ArrayLike, rng: np.random.Generator, mode0: int) -> None:
        P = validate_generator(Pi)
        n = P.shape[0]
        rates = -np.diag(P).copy()
        # Cumulative jump probabilities per row (unused for absorbing modes).
        jump = np.where(rates[:, None] > 0, P / np.maximum(rates[:, None], 1e-300), 0.0)
        np.fill_diagonal(jump, 0.0)
        # Python floats (the same float64 values): a draw then costs no NumPy call but the two
        # draws from rng, which matters at one draw per jump in the batched env.
        self._rates: list[float] = rates.tolist()
        # Mean holding times 1 / rate (inf for absorbing modes, never used): rng.exponential(scale)
        # is scale * rng.standard_exponential(), the same draw and product, without the division.
        self._means: list[float] = [1.0 / r if r > 0.0 else math.inf for r in self._rates]
        self._jump_cdf: list[list[float]] = np.cumsum(jump, axis=1).tolist()
        self.mode = self.next_mode = 0
        self.next_time = 0.0
        if not (isinstance(mode0, (int, np.integer)) and not isinstance(mode0, bool) and 0 <= mode0 < n):
            raise ValueError(f"mode0: expected an int in [0, {n}), got {mode0!r}")
        self.restart(rng, int(mode0))

    @property
    def mean_holding_times(self) -> list[float]:
        """``1 / -Pi_ii`` per mode, the float a holding time's exponential draw is scaled by (inf for
        an absorbing mode, which draws nothing)."""
        return list(self._means)

    @property
    def n_modes(self) -> int:
        """Number of modes of the chain."""
        return len(self._rates)

    def restart(self, rng: np.random.Generator, mode0: int) -> None:
        """Start a new path at time 0 in ``mode0``, drawn from ``rng``; the generator's tables stay.

        ``chain.restart(rng, mode0)`` leaves the chain exactly as ``ModeChain(Pi, rng, mode0)`` would
        build it (the same first draws from ``rng``), without validating ``Pi`` again: the batched env
        restarts one chain per copy at every reset.
        """
        if not 0 <= mode0 < len(self._rates):
            raise ValueError(f"mode0: expected an int in [0, {len(self._rates)}), got {mode0!r}")
        self._rng = rng
        self.mode = self.next_mode = int(mode0)
        self.next_time = 0.0
        self._draw_next(0.0)

    def _draw_next(self, t: float) -> None:
        mode = self.mode
        rate = self._rates[mode]
        if rate <= 0.0:  # absorbing mode: never leaves
            self.next_time = math.inf
            self.next_mode = mode
            return
        rng = self._rng
        self.next_time = t + self._means[mode] * rng.standard_exponential()
        cdf = self._jump_cdf[mode]
        u = rng.random() * cdf[-1]
        # bisect on the float64 values gives np.searchsorted's index, side for side.
        nxt = bisect.bisect_right(cdf, u)
        if nxt == mode:  # u landed on a zero-width diagonal slot
            nxt = bisect.bisect_left(cdf, u)
        self.next_mode = nxt

    def jump(self) -> tuple[float, int]:
        """Take the pending jump: return ``(time, new_mode)`` and draw the one after it."""
        t, m = self.next_time, self.next_mode
        self.mode = m
        self._draw_next(t)
        return t, m


def two_mode_holding_draws(rng: np.random.Generator, count: int) -> list[float]:
    """The next ``count`` holding-time draws of a two-mode chain on ``rng``, as :class:`ModeChain`
    makes them.

    Per jump a chain draws ``rng.exponential(mean)`` (``mean * rng.standard_exponential()``, the same
    number) and then ``rng.random()`` for the next mode, which with two modes (both left at a positive
    rate) is always the other one, whatever the draw. This makes those ``count`` pairs of draws and
    returns the standard exponentials: a caller that scales them by the new mode's
    :attr:`~ModeChain.mean_holding_times` entry and adds them to the jump time gets the chain's jump
    times bit for bit. Drawing a few jumps ahead changes nothing: the chain's generator serves no one
    else, and the next episode re-seeds it.
    """
    exponential, random = rng.standard_exponential, rng.random
    out = []
    for _ in range(count):
        out.append(exponential())
        random()
    return out


def two_mode_holding_blocks(rngs: Sequence[np.random.Generator], count: int
                            ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """:func:`two_mode_holding_draws` for many generators at once, in bulk.

    Returns ``(E, valid)``: ``E[k, :valid[k]]`` are the next standard exponentials of a two-mode
    chain on ``rngs[k]`` (``valid[k] <= count``: usually all, fewer where a draw leaves NumPy's fast
    path; the rest NaN), and ``rngs[k]`` stands after those ``valid[k]`` jumps' draws, so that
    :func:`two_mode_holding_draws` goes on from there. The numbers are its own, bit for bit
    (:func:`mjs_env.draws.draw_pairs`).
    """
    draws = draw_pairs(rngs, count, exponential_first=True)
    return draws.exponential, draws.valid


def sample_path(
    Pi: ArrayLike, t_end: float, rng: np.random.Generator, mode0: int = 0
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Jump times and modes of one path on ``[0, t_end]``.

    Returns
    -------
    times : ndarray, shape (K+1,)
        ``0`` followed by the jump instants before ``t_end``.
    modes : ndarray, shape (K+1,)
        Mode held from ``times[k]`` on.
    """
    chain = ModeChain(Pi, rng, mode0)
    times, modes = [0.0], [chain.mode]
    while chain.next_time <= t_end:
        t, m = chain.jump()
        times.append(t)
        modes.append(m)
    return np.array(times), np.array(modes, dtype=np.int64)
