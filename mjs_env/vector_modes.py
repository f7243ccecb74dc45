"""The mode processes of the batched env's copies, in arrays, and the jumps of one step.

:class:`BatchedModes` holds each copy's mode, next jump time and chain, and takes the jumps that fall
inside a control interval: copy by copy with the simulator's own split (bitwise), or batched, with
the exact propagation of :class:`~mjs_env.linalg.JumpSplit` and, for two-mode chains, the holding
times pre-drawn in bulk from each copy's chain generator (the chain's own draws).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjs_env.episode import EpisodeStarts
from mjs_env.linalg import JumpSplit
from mjs_env.markov import ModeChain, two_mode_holding_blocks, two_mode_holding_draws
from mjs_env.plant import MJSPlant
from mjs_env.simulator import JumpSimulator

__all__ = ["HOLD_BLOCK", "REFILL", "BatchedModes"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Holding times pre-drawn per copy (two-mode chains) in bulk at each reset: a copy jumps ~13 times in
# a default episode, and the bulk gives ~18 of 24 on average (it stops at the first draw off NumPy's
# fast path); a copy that uses them up draws REFILL more by scalar calls.
HOLD_BLOCK = 24
REFILL = 8


# A bare ufunc reduction: ndarray.any() goes through two Python wrappers.
_any: Callable[..., Any] = np.logical_or.reduce


class BatchedModes:
    """The modes of ``N`` copies: arrays of modes and next jump times, the chains, the jump paths.

    Parameters
    ----------
    plant : MJSPlant
        The nominal plant (its generator ``Pi`` and initial mode).
    N : int
        Number of copies.
    sim : JumpSimulator
        The exact simulator (the bitwise path's split).
    out : ndarray, shape (N_modes, n_Y, n_s)
        Outputs of a state, per mode (:class:`~mjs_env.tables.StepTables`).
    split : JumpSplit
        The exact propagation over sub-intervals.
    kern : module or None
        The compiled loops (:mod:`mjs_env._kernels`), None for the NumPy code.
    W : ndarray or None
        The block product's work array of the env, which the compiled loops write.
    bitwise : bool
        Whether the chains jump themselves (the single env's split, copy by copy).
    chain_rngs : list of numpy.random.Generator
        The copies' chain generators: the env's list, whose entries it replaces at each reset.
    """

    def __init__(self, plant: MJSPlant, N: int, sim: JumpSimulator, out: FloatArray, split: JumpSplit,
                 kern: Any, W: FloatArray | None, bitwise: bool,
                 chain_rngs: list[np.random.Generator]) -> None:
        self.sim, self.out, self.ns, self.dt = sim, out, sim.n_s, sim.dt
        self.split, self.kern, self.W = split, kern, W
        self.chain_rngs = chain_rngs
        n_modes = plant.n_modes
        self.mode = np.zeros(N, dtype=np.int64)
        self.next_time = np.zeros(N)
        self.mode_ids = np.arange(n_modes)[:, None]
        # The one-hot of each copy's mode as floats (column i: mode_i), kept by set_modes where the
        # modes change (a few copies per step) for the env's block product: multiplying by a bool mask
        # casts 2 n_s N entries every step (~4 us of ~30 at N = 1024).
        self.oh = np.zeros((n_modes, N))
        self.oh[0] = 1.0  # (as mode: all 0 until the first reset)
        template = ModeChain(plant.Pi, np.random.default_rng(0), plant.mode0)
        self.chains: list[ModeChain] = [copy.copy(template) for _ in range(N)]
        # Two modes, both left at a positive rate (the default plant), default mode: the jumps are
        # taken in arrays (_jump_rows): each jump goes to the other mode, its holding time is the
        # mode's mean times a standard exponential pre-drawn HOLD_BLOCK at a time from the copy's
        # chain generator (two_mode_holding_blocks: the chain's own draws), so the chain objects only
        # draw each episode's first holding time (restart). Else (and bitwise) the chains jump.
        means = template.mean_holding_times
        self.vector_jumps = (not bitwise and n_modes == 2 and all(math.isfinite(m) for m in means))
        self._hold_means = np.tile(np.asarray(means, dtype=np.float64), (N, 1))  # (N, 2)
        self._hold_E = np.zeros((N, HOLD_BLOCK))
        self._hold_pos = np.zeros(N, dtype=np.int64)  # the next of the copy's drawn holding times
        self._hold_n = np.zeros(N, dtype=np.int64)  # how many it has

    def set_modes(self, ix: IntArray, modes: IntArray) -> None:
        """Copies ``ix`` are now in ``modes``: the mode array and the product's one-hot columns."""
        self.mode[ix] = modes
        self.oh[:, ix] = self.mode_ids == modes

    def step_bitwise(self, ix: IntArray, S: FloatArray, t: FloatArray, R: FloatArray,
                     jumps: IntArray) -> None:
        """Copies ``ix`` jump inside their interval: the simulator's own split, copy by copy."""
        ns, sim = self.ns, self.sim
        for i in ix.tolist():
            chain = self.chains[i]
            s, n_j = sim.step_augmented(S[:, i].copy(), float(t[i]), chain)
            R[:ns, i] = s
            R[ns:, i] = self.out[chain.mode] @ s
            jumps[i] = n_j
            self.mode[i] = chain.mode
            self.next_time[i] = chain.next_time

    def first_jumps(self, ix: IntArray, S: FloatArray, t: FloatArray, jumps: IntArray
                    ) -> tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray] | None:
        """Copies ``ix`` jump inside their interval: take their first jump, before the product.

        A copy with one jump, at ``t + tau`` from mode ``a`` to ``b``, ends the interval at
        ``F_b(dt - tau) F_a(tau) s = F_b(dt) [F_b(-tau) F_a(tau) s]``: its column of ``S`` becomes the
        bracket (one tabulated product, :meth:`~mjs_env.linalg.JumpSplit.bracket`) and its mode ``b``, and
        the step's product does the rest, outputs included. Copies with more jumps (or every copy, for
        plants too fast for the table) are returned for :meth:`finish_jumps`, their columns untouched.
        """
        split = self.split
        if self.vector_jumps and self.kern is not None and split.H is not None:
            return self._first_jumps_compiled(ix, S, t, jumps)
        mode_a = self.mode[ix]
        t_jump = self.next_time[ix]
        if self.vector_jumps:
            mode_b, nxt = self._jump_rows(ix, mode_a, t_jump)
        else:
            chains = [self.chains[i] for i in ix.tolist()]
            mode_b = np.array([chain.jump()[1] for chain in chains], dtype=np.int64)
            nxt = np.array([chain.next_time for chain in chains])
        t0 = t[ix]
        t_end = t0 + self.dt
        more = nxt <= t_end
        self.set_modes(ix, mode_b)
        self.next_time[ix] = nxt
        jumps[ix] = 1
        if split.H is None:
            return ix, mode_a, t0, t_jump, t_end
        one: IntArray | slice = slice(None)
        rest = None
        if _any(more):
            one = np.flatnonzero(~more)
            m = np.flatnonzero(more)
            rest = ix[m], mode_a[m], t0[m], t_jump[m], t_end[m]
        cols = ix[one]
        if cols.size:
            if self.kern is not None:
                self.kern.bracket(split.H, split.grid_h, split.grid_n, S, self.W, cols,
                                  mode_a[one], mode_b[one], t_jump[one] - t0[one])
            else:
                S[:, cols] = split.bracket(S[:, cols].T, mode_a[one], mode_b[one],
                                           t_jump[one] - t0[one]).T
        return rest

    def _first_jumps_compiled(self, ix: IntArray, S: FloatArray, t: FloatArray, jumps: IntArray
                              ) -> tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray] | None:
        """:meth:`first_jumps` of two-mode chains in one compiled loop (the same operations)."""
        split = self.split
        assert self.kern is not None and split.H is not None
        K = ix.size
        t_jump = np.empty(K)
        more = np.empty(K, dtype=np.int64)
        refill = np.empty(K, dtype=np.int64)
        n_more, n_refill = self.kern.two_mode_jumps(
            ix, self.mode, self.oh, self.next_time, self._hold_E, self._hold_pos, self._hold_n,
            self._hold_means, t, self.dt, jumps, split.H, split.grid_h, split.grid_n, S, self.W,
            t_jump, more, refill)
        if n_refill:
            self._refill_holds(refill[:n_refill])
        if not n_more:
            return None
        m = more[:n_more]
        cols = ix[m]
        t0 = t[cols]
        return cols, 1 - self.mode[cols], t0, t_jump[m], t0 + self.dt

    def _start_in_bulk(self, ix: IntArray, rngs: list[np.random.Generator], mode0: IntArray
                       ) -> None:
        """Copies ``ix`` start their two-mode chains (nominal rates) in ``mode0``: the first holding
        time, the one :meth:`ModeChain.restart` draws (``0.0 + mean * E``, its float operations), and
        the next ``HOLD_BLOCK`` in one bulk draw. The chain objects are not used for these copies
        (their jumps are taken in arrays), so they are not restarted."""
        E, valid = two_mode_holding_blocks(rngs, HOLD_BLOCK + 1)
        self.next_time[ix] = 0.0 + self._hold_means[ix, mode0] * E[:, 0]
        self._hold_E[ix] = E[:, 1:]
        self._hold_n[ix] = np.maximum(valid - 1, 0)
        self._hold_pos[ix] = 0
        for j in np.flatnonzero(valid == 0).tolist():  # the first draw left NumPy's fast path
            i = int(ix[j])  # (the generator stands at its start: the chain draws it)
            chain = self.chains[i]
            chain.restart(rngs[j], int(mode0[j]))
            self.next_time[i] = chain.next_time
        none = ix[self._hold_n[ix] == 0]
        if none.size:  # every copy holds a draw before its next jump
            self._refill_holds(none)

    def _refill_holds(self, ix: IntArray) -> None:
        """Copies ``ix`` used their pre-drawn holding times: the next ``REFILL`` by scalar calls."""
        for i in ix.tolist():
            self._hold_E[i, :REFILL] = two_mode_holding_draws(self.chain_rngs[i], REFILL)
            self._hold_n[i] = REFILL
            self._hold_pos[i] = 0

    def _jump_rows(self, ix: IntArray, mode_a: IntArray, t_jump: FloatArray
                   ) -> tuple[IntArray, FloatArray]:
        """Copies ``ix`` (two-mode chains) take their pending jump, at ``t_jump`` from ``mode_a``.

        Returns the new modes (the other ones) and the next jump times, ``t_jump + mean * E``, the
        same float operations as :meth:`ModeChain.jump` on the same draws ``E``.
        """
        # Every copy holds a draw at its next jump (restart and _refill_holds see to it).
        pos = self._hold_pos[ix]
        E = self._hold_E[ix, pos]
        pos += 1
        self._hold_pos[ix] = pos
        used_up = pos >= self._hold_n[ix]
        if _any(used_up):  # the pre-drawn block is used up: the next few by scalar calls
            self._refill_holds(ix[used_up])
        mode_b = 1 - mode_a
        return mode_b, t_jump + self._hold_means[ix, mode_b] * E

    def finish_jumps(self, ix: IntArray, mode_a: IntArray, t0: FloatArray, t_jump: FloatArray,
                     t_end: FloatArray, S_in: FloatArray, R: FloatArray, jumps: IntArray) -> None:
        """Copies ``ix`` took their first jump (at ``t_jump``, from ``mode_a``): split the rest of the
        interval at each further jump, batched, and write their columns of ``R``."""
        ns = self.ns
        chains = [] if self.vector_jumps else [self.chains[i] for i in ix.tolist()]
        s = self.split.propagate(S_in[:, ix].T, mode_a, t_jump - t0)
        t_cur = t_jump
        mode = self.mode[ix]
        next_time = self.next_time[ix]
        n_jumps = np.ones(ix.size, dtype=np.int64)
        sub = np.flatnonzero(next_time <= t_end)
        while sub.size:
            s[sub] = self.split.propagate(s[sub], mode[sub], next_time[sub] - t_cur[sub])
            t_cur[sub] = next_time[sub]
            if self.vector_jumps:
                mode[sub], next_time[sub] = self._jump_rows(ix[sub], mode[sub], next_time[sub])
            else:
                todo = [chains[j] for j in sub.tolist()]
                mode[sub] = [chain.jump()[1] for chain in todo]
                next_time[sub] = [chain.next_time for chain in todo]
            n_jumps[sub] += 1
            sub = sub[next_time[sub] <= t_end[sub]]
        s = self.split.propagate(s, mode, t_end - t_cur)
        self.set_modes(ix, mode)
        self.next_time[ix] = next_time
        jumps[ix] = n_jumps
        R[:ns, ix] = s.T
        R[ns:, ix] = np.matmul(self.out[mode], s[:, :, None])[:, :, 0].T

    def restart(self, ix: IntArray, starts: EpisodeStarts, plant: MJSPlant) -> None:
        """Copies ``ix`` start new episodes from ``starts`` (row ``j`` for copy ``ix[j]``): their chains
        or pre-drawn holding times and next jump times (the modes are set by :meth:`set_modes`)."""
        ixl = ix.tolist()
        nominal = starts.rate_scale is None
        mode0 = starts.mode0.tolist()
        if self.vector_jumps and nominal:
            self._start_in_bulk(ix, starts.chain_rngs, starts.mode0)
        else:
            next_times = []
            for j, i in enumerate(ixl):
                if nominal:
                    chain = self.chains[i]
                    chain.restart(starts.chain_rngs[j], mode0[j])
                else:
                    chain = ModeChain(starts.generator_matrix(j, plant), starts.chain_rngs[j], mode0[j])
                    self.chains[i] = chain
                    if self.vector_jumps:
                        self._hold_means[i] = chain.mean_holding_times
                next_times.append(chain.next_time)
            self.next_time[ix] = next_times
            if self.vector_jumps:  # the next holding times, after the chain's first, in bulk
                self._hold_E[ix], self._hold_n[ix] = two_mode_holding_blocks(starts.chain_rngs,
                                                                             HOLD_BLOCK)
                self._hold_pos[ix] = 0
                none = ix[self._hold_n[ix] == 0]  # (the first draw left NumPy's fast path)
                if none.size:  # every copy holds a draw before its next jump
                    self._refill_holds(none)
