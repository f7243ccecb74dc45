"""Statistics of the exact mode-chain sampler against the chain's law."""

from __future__ import annotations

import numpy as np
import pytest

from mjs_env import ModeChain, sample_path, stationary_distribution

PI_PAPER = np.array([[-2.0, 2.0], [0.9, -0.9]])
PI_THREE = np.array([[-3.0, 1.0, 2.0], [0.5, -0.5, 0.0], [1.0, 3.0, -4.0]])


@pytest.mark.parametrize("Pi", [PI_PAPER, PI_THREE])
def test_holding_times_and_jump_probabilities(Pi: np.ndarray) -> None:
    rng = np.random.default_rng(123)
    N = Pi.shape[0]
    holds: list[list[float]] = [[] for _ in range(N)]
    counts = np.zeros((N, N))
    chain = ModeChain(Pi, rng, 0)
    t = 0.0
    for _ in range(40_000):
        mode = chain.mode
        t_next, m = chain.jump()
        holds[mode].append(t_next - t)
        counts[mode, m] += 1
        t = t_next
    for i in range(N):
        h = np.array(holds[i])
        mean, se = h.mean(), h.std(ddof=1) / np.sqrt(len(h))
        # Exponential holding time with mean 1/|pi_ii|: within 5 standard errors.
        assert abs(mean - 1.0 / -Pi[i, i]) < 5 * se
        # Its coefficient of variation is 1 (the exponential law, not a fixed hold).
        assert abs(h.std() / h.mean() - 1.0) < 0.05
        # Jump probabilities pi_ij / -pi_ii, within 5 binomial standard errors.
        p_hat = counts[i] / counts[i].sum()
        p = np.where(np.arange(N) == i, 0.0, Pi[i] / -Pi[i, i])
        se_p = np.sqrt(p * (1 - p) / counts[i].sum())
        assert np.all(np.abs(p_hat - p) <= 5 * se_p + 1e-12)


@pytest.mark.parametrize("Pi", [PI_PAPER, PI_THREE])
def test_long_run_occupation_is_stationary(Pi: np.ndarray) -> None:
    rng = np.random.default_rng(7)
    T, paths = 40.0, 400
    occ = np.zeros((paths, Pi.shape[0]))
    for k in range(paths):
        times, modes = sample_path(Pi, T, rng, mode0=int(rng.integers(Pi.shape[0])))
        durations = np.diff(np.append(times, T))
        np.add.at(occ[k], modes, durations / T)
    est = occ.mean(axis=0)
    se = occ.std(axis=0, ddof=1) / np.sqrt(paths)
    p = stationary_distribution(Pi)
    # Bias from the initial mode decays like 1/(T * gap); with T = 40 s it is below 1%.
    assert np.all(np.abs(est - p) < 5 * se + 0.01)


def test_absorbing_mode_never_leaves() -> None:
    chain = ModeChain(np.array([[0.0, 0.0], [1.0, -1.0]]), np.random.default_rng(0), 0)
    assert chain.next_time == np.inf


def test_path_depends_only_on_the_seed() -> None:
    a = sample_path(PI_PAPER, 10.0, np.random.default_rng(5))
    b = sample_path(PI_PAPER, 10.0, np.random.default_rng(5))
    c = sample_path(PI_PAPER, 10.0, np.random.default_rng(6))
    np.testing.assert_array_equal(a[0], b[0])
    assert len(a[0]) != len(c[0]) or not np.array_equal(a[0], c[0])


def test_bad_mode0() -> None:
    with pytest.raises(ValueError, match=r"mode0: expected an int in \[0, 2\), got 5"):
        ModeChain(PI_PAPER, np.random.default_rng(0), 5)
