"""Bulk draws (mjs_env.draws) against NumPy's own scalar calls, and their users: the holding-time
blocks of the two-mode chains and the first chunks of piecewise disturbances."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mjs_env import draws
from mjs_env.disturbances import CHUNK, PiecewiseConstant, Sinusoid, start_episodes
from mjs_env.markov import two_mode_holding_blocks, two_mode_holding_draws


def _pair(rng: np.random.Generator, exponential_first: bool) -> tuple[float, float]:
    if exponential_first:
        e = rng.standard_exponential()
        return e, rng.random()
    u = rng.random()
    return rng.standard_exponential(), u


def test_tables_are_read_off_numpy_and_reproduce_it() -> None:
    tables = draws.ziggurat_tables()
    assert tables is not None and draws.bulk_draws_available()
    assert tables.ke.shape == (256,) and tables.we.shape == (256,)
    # The fast path's acceptance fraction: ~98 % of the 2**53 values of r over the layers.
    assert 0.95 < float(np.sum(tables.ke.astype(np.float64))) / (256 * 2.0**53) < 0.995
    # Every fast-path draw is r * we[layer]: against standard_exponential on a generator set to
    # output a chosen raw value (the oracle), for values off the bisection's points.
    oracle = draws.Oracle()
    rng = np.random.default_rng(5)
    for layer in rng.integers(0, 256, 40).tolist():
        r = int(rng.integers(1, max(2, int(tables.ke[layer]))))
        x, fast = oracle.exponential_of(r, layer)
        assert fast == (r < int(tables.ke[layer]))
        if fast:
            assert x == r * float(tables.we[layer])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 80), exponential_first=st.booleans(),
       k=st.integers(1, 6))
def test_bulk_pairs_are_numpys_scalar_calls(seed: int, count: int, exponential_first: bool,
                                            k: int) -> None:
    gens = [np.random.Generator(np.random.PCG64(seed + i)) for i in range(k)]
    refs = [np.random.Generator(np.random.PCG64(seed + i)) for i in range(k)]
    got = draws.draw_pairs(gens, count, exponential_first)
    assert got.bulk
    for i in range(k):
        n = int(got.valid[i])
        assert 0 <= n <= count
        want = [_pair(refs[i], exponential_first) for _ in range(count)]
        assert list(zip(got.exponential[i, :n].tolist(), got.uniform[i, :n].tolist(),
                        strict=True)) == want[:n]
        assert np.all(np.isnan(got.exponential[i, n:]))
        # The generator stands just after the exact pairs: its next pair is the reference's pair n.
        check = np.random.Generator(np.random.PCG64(seed + i))
        for _ in range(n):
            _pair(check, exponential_first)
        assert gens[i].bit_generator.state == check.bit_generator.state
        cut = n // 2  # keep() undoes pairs exactly
        got.keep(i, gens[i], cut)
        assert _pair(gens[i], exponential_first) == want[cut]


def test_a_cut_row_is_cut_at_a_draw_off_the_fast_path() -> None:
    # Over many rows some exponential leaves the fast path: the row stops right before it, and the
    # scalar call there uses more than one raw output (what makes the cut necessary).
    gens = [np.random.Generator(np.random.PCG64(i)) for i in range(200)]
    got = draws.draw_pairs(gens, 40, exponential_first=True)
    cut = np.flatnonzero(got.valid < 40)
    assert 0.3 < cut.size / 200 < 0.9
    for i in cut[:20].tolist():
        bg = gens[i].bit_generator
        before = copy.deepcopy(bg.state)
        gens[i].standard_exponential()
        one = np.random.Generator(np.random.PCG64(0))
        one.bit_generator.state = before
        one.bit_generator.random_raw(1)
        assert bg.state != one.bit_generator.state  # more than one output consumed


def test_scalar_fallback_without_tables_or_pcg64(monkeypatch: pytest.MonkeyPatch) -> None:
    mt = [np.random.Generator(np.random.MT19937(3))]
    got = draws.draw_pairs(mt, 12)
    ref = np.random.Generator(np.random.MT19937(3))
    assert not got.bulk and got.valid.tolist() == [12]
    assert [(float(e), float(u)) for e, u in zip(got.exponential[0], got.uniform[0], strict=True)] \
        == [_pair(ref, True) for _ in range(12)]
    with pytest.raises(ValueError, match="cannot be undone"):
        got.keep(0, mt[0], 3)
    monkeypatch.setattr(draws, "ziggurat_tables", lambda: None)
    pcg = [np.random.Generator(np.random.PCG64(4))]
    got = draws.draw_pairs(pcg, 5, exponential_first=False)
    ref = np.random.Generator(np.random.PCG64(4))
    assert not got.bulk
    assert [(float(e), float(u)) for e, u in zip(got.exponential[0], got.uniform[0], strict=True)] \
        == [_pair(ref, False) for _ in range(5)]


def test_bad_count_is_refused() -> None:
    g = [np.random.default_rng(0)]
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="count"):
            draws.draw_pairs(g, bad)  # type: ignore[arg-type]
    got = draws.draw_pairs(g, 3)
    with pytest.raises(ValueError, match="pairs"):
        got.keep(0, g[0], int(got.valid[0]) + 1)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 40), k=st.integers(1, 5))
def test_holding_blocks_are_the_chains_draws(seed: int, count: int, k: int) -> None:
    gens = [np.random.default_rng(seed + i) for i in range(k)]
    refs = [np.random.default_rng(seed + i) for i in range(k)]
    E, valid = two_mode_holding_blocks(gens, count)
    for i in range(k):
        n = int(valid[i])
        assert E[i, :n].tolist() == two_mode_holding_draws(refs[i], n)
        # and the chain's later draws go on from the same place
        assert two_mode_holding_draws(gens[i], 3) == two_mode_holding_draws(refs[i], 3)


def _one_by_one(dists: list, seed: int, dim: int, dt: float, n_chunks: int) -> list[np.ndarray]:
    out = []
    for i, d in enumerate(dists):
        d.reset(np.random.default_rng(seed + i), dim, dt)
        out.append(np.concatenate([d.chunk_at(c * CHUNK)[1] for c in range(n_chunks)]))
    return out


@pytest.mark.parametrize("hold, amplitude, dt", [(1.0, 1.0, 0.01), (0.013, 0.3, 0.01),
                                                  (50.0, 2.0, 0.01), (1.0, 0.0, 0.01),
                                                  (0.5, 1.0, 0.002), (1e-9, 1.0, 0.01)])
def test_first_chunks_in_bulk_equal_the_disturbances_own(hold: float, amplitude: float,
                                                         dt: float) -> None:
    # Short holds (segments of one interval), holds longer than a chunk (the first segment covers
    # it), amplitude 0; then the later chunks, which undo the bulk's unused pairs first.
    K = 40
    base = PiecewiseConstant(amplitude=amplitude, hold=hold)
    bulk = [copy.deepcopy(base) for _ in range(K)]
    chunks = start_episodes(bulk, [np.random.default_rng(100 + i) for i in range(K)], 1, dt)
    ref = _one_by_one([copy.deepcopy(base) for _ in range(K)], 100, 1, dt, 3)
    assert chunks is not None and chunks.shape == (K, CHUNK, 1) and not chunks.flags.writeable
    for i in range(K):
        assert np.array_equal(chunks[i], ref[i][:CHUNK])
        later = np.concatenate([bulk[i].chunk_at(c * CHUNK)[1] for c in range(3)])
        assert np.array_equal(later, ref[i])
        left = bulk[i]._left
        assert isinstance(left, int) and left >= 1


def test_start_episodes_for_other_disturbances_and_channels() -> None:
    for base, dim in ((PiecewiseConstant(hold=0.2), 2), (Sinusoid(), 1)):
        K = 6
        a = [copy.deepcopy(base) for _ in range(K)]
        got = start_episodes(a, [np.random.default_rng(7 + i) for i in range(K)], dim, 0.01)
        ref = _one_by_one([copy.deepcopy(base) for _ in range(K)], 7, dim, 0.01, 1)
        assert got is not None
        for i in range(K):
            assert np.array_equal(got[i], ref[i])


def test_the_overflowing_amplitude_is_refused_in_bulk_as_one_by_one() -> None:
    dists = [PiecewiseConstant(amplitude=1e308) for _ in range(3)]
    with pytest.raises(OverflowError):
        start_episodes(dists, [np.random.default_rng(i) for i in range(3)], 1, 0.01)
