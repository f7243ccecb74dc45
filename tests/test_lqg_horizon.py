"""The episode-length law of jump-lqg: the backward recursion against an exact forward evaluation of the
expected cost (second moments, written out here), its optimality, its limit (the stationary design),
the policy's step counter, and its errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.lqg import LQGPolicy, check_horizon, design_plant, jump_lqg, task_plant
from baselines.lqg_horizon import horizon_law
from baselines.registry import make_baseline
from benchmarks.scenarios import episode_cost, get_scenario

VALIDATION = 2_000_000


def _random_model(seed: int, N: int = 2, nq: int = 2, n: int = 3, p: int = 1
                  ) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(N, N, nq, n, n)) * 0.6
    B = rng.normal(size=(N, N, nq, n, p))
    w = rng.uniform(0.1, 1.0, size=(N, N, nq))
    w /= w.sum(axis=(1, 2), keepdims=True)
    Qe = np.stack([(m := rng.normal(size=(n, n))) @ m.T + 0.1 * np.eye(n) for _ in range(N)])
    R = np.diag(rng.uniform(0.1, 1.0, size=p))
    return A, B, w, Qe, R


def _expected_cost(A: np.ndarray, B: np.ndarray, w: np.ndarray, Qe: np.ndarray, R: np.ndarray,
                   K: np.ndarray, zeta0: np.ndarray, mode0: int) -> float:
    """Forward: the second moments E[zeta zeta^T 1{r_k = i}] of the model under u_k = K[k, r_k] zeta_k,
    and the expected cost sum_k E[u_k^T R u_k + zeta_{k+1}^T Qe_{r_{k+1}} zeta_{k+1}]."""
    N = A.shape[0]
    X = np.zeros((N, len(zeta0), len(zeta0)))
    X[mode0] = np.outer(zeta0, zeta0)
    cost = 0.0
    for k in range(K.shape[0]):
        new = np.zeros_like(X)
        for i in range(N):
            cost += float(np.trace(K[k, i].T @ R @ K[k, i] @ X[i]))
            for j in range(N):
                for q in range(A.shape[2]):
                    C = A[i, j, q] + B[i, j, q] @ K[k, i]
                    new[j] += w[i, j, q] * C @ X[i] @ C.T
        cost += sum(float(np.trace(Qe[j] @ new[j])) for j in range(N))
        X = new
    return cost


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), steps=st.integers(1, 6))
def test_the_value_is_the_expected_cost_and_the_gains_are_optimal(seed: int, steps: int) -> None:
    # On any model (random transitions, weights, horizon): the cost-to-go P0 is the exact expected cost
    # of the law, and perturbing any gain at any step costs more.
    A, B, w, Qe, R = _random_model(seed)
    law = horizon_law(A, B, w, Qe, R, steps, np.zeros((A.shape[0], B.shape[-1], A.shape[-1])))
    rng = np.random.default_rng(seed + 1)
    zeta0 = rng.normal(size=A.shape[-1])
    for mode0 in range(A.shape[0]):
        J = _expected_cost(A, B, w, Qe, R, law.K, zeta0, mode0)
        assert J == pytest.approx(float(zeta0 @ law.P0[mode0] @ zeta0), rel=1e-9)
        for _ in range(3):
            K = law.K.copy()
            K[rng.integers(steps), rng.integers(A.shape[0])] += 0.05 * rng.normal(size=K.shape[2:])
            assert _expected_cost(A, B, w, Qe, R, K, zeta0, mode0) > J * (1 - 1e-12)


@pytest.mark.slow  # over the fast tier's budget; .ci/run runs it
def test_far_from_the_end_the_law_is_the_stationary_design() -> None:
    # The stationary design is solved by other means (Newton on the coupled Riccati equations, coupled
    # Sylvester and tracking equations); the first gains of a long horizon converge to [K, N_w, N_ff].
    cfg = get_scenario("default").policy_config()
    plant = task_plant(cfg)
    d = jump_lqg(plant, cfg.dt, horizon=20000)
    K0 = d.law.K[0] if d.law is not None else None
    assert K0 is not None
    na, nw = plant.n_aug, d.N_w.shape[-1]
    np.testing.assert_allclose(K0[:, :, :na], d.lq.K, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(K0[:, :, na:na + nw], d.N_w, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(K0[:, :, na + nw:], d.tracking.N_ff, rtol=1e-4, atol=1e-6)
    # Over the env's 1000 steps they are not: the integral's weight is tiny, its mode slow.
    d1000 = jump_lqg(plant, cfg.dt)
    assert d1000.law is not None and d1000.law.steps == 1000
    assert not np.allclose(d1000.law.K[0][:, :, :na], d.lq.K, rtol=1e-2)


def test_the_policy_counts_the_episode_steps() -> None:
    sc = get_scenario("default")
    cfg = sc.policy_config()
    pol = make_baseline("jump-lqg", cfg)
    assert isinstance(pol, LQGPolicy) and pol.design.law is not None
    env = sc.make_env(max_steps=5)
    obs, _ = env.reset(seed=VALIDATION)
    state, start = None, np.array([True])
    for k in range(5):
        _, state = pol.predict(obs[None], state, start)
        assert state[0, -1] == k + 1
        start = np.array([False])
        obs, *_ = env.step(np.zeros(1))
    _, state = pol.predict(obs[None], state, np.array([True]))  # a new episode starts the count again
    assert state[0, -1] == 1
    # Past the horizon: the stationary law of the same design, which the certificate covers.
    law, d = pol.design.law, pol.design
    g = law.gain(np.array([law.steps + 3, 0, law.steps - 1]))
    np.testing.assert_array_equal(g[0], np.concatenate([d.lq.K, d.N_w, d.tracking.N_ff], axis=2))
    np.testing.assert_array_equal(g[1:], law.K[[0, law.steps - 1]])
    assert d.ms_stable.stable


def test_the_episode_law_beats_the_stationary_one_where_the_jumps_are_frequent() -> None:
    # Two validation seeds of fast-switching, 10 s episodes: measured 0.83x jump-lq (4 seeds), where
    # the stationary law is 1.004x.
    sc = get_scenario("fast-switching")
    cfg = sc.policy_config()
    new, old = make_baseline("jump-lqg", cfg), make_baseline("jump-lqg-stationary", cfg)
    lq = make_baseline("jump-lq", cfg)
    for seed in (VALIDATION, VALIDATION + 1):
        c_new, c_old, c_lq = (episode_cost(p, sc, seed) for p in (new, old, lq))
        assert c_new < 0.9 * c_lq and c_new < 0.9 * c_old


def test_rates_and_horizon_choices() -> None:
    cfg = get_scenario("fast-switching").policy_config()
    # "auto": the task's rates for the episode law; the stationary law keeps the nominal ones here.
    np.testing.assert_allclose(design_plant(cfg).Pi, task_plant(cfg).Pi)
    assert design_plant(cfg, horizon="infinite") is cfg.plant
    assert jump_lqg(cfg.plant, cfg.dt, horizon="infinite").law is None
    old = make_baseline("jump-lqg-stationary", cfg)
    assert isinstance(old, LQGPolicy) and old.design.law is None
    assert old.design.options["horizon"] == "infinite"


@pytest.mark.parametrize("bad", [0, -3, 2.5, "inf", True, None])
def test_a_bad_horizon_is_named(bad: object) -> None:
    with pytest.raises((ValueError, TypeError), match="horizon"):
        check_horizon(bad)
    cfg = dataclasses.replace(get_scenario("default").policy_config())
    with pytest.raises((ValueError, TypeError), match="horizon"):
        make_baseline("jump-lqg", cfg, design={"horizon": bad})


def test_shape_errors_are_named() -> None:
    A, B, w, Qe, R = _random_model(0)
    after = np.zeros((2, 1, 3))
    with pytest.raises(ValueError, match="w: expected shape"):
        horizon_law(A, B, w[:, :, :1], Qe, R, 3, after)
    with pytest.raises(ValueError, match="B: expected shape"):
        horizon_law(A, B[..., :2, :], w, Qe, R, 3, after)
    with pytest.raises(ValueError, match="K_after: expected shape"):
        horizon_law(A, B, w, Qe, R, 3, after[:, :, :2])
    with pytest.raises(ValueError, match="steps"):
        horizon_law(A, B, w, Qe, R, 0, after)


def test_the_horizon_study_runs_and_its_windows_add_up(capsys: pytest.CaptureFixture[str]) -> None:
    from benchmarks.lqg_horizon_study import study

    out = study(seeds=1, long_steps=1000)
    for row in out["jump_lq"].values():  # 10 s episodes twice: by episode_cost and by the 5 s windows
        assert len(row["per 5 s"]) == 2
        assert sum(row["per 5 s"]) == pytest.approx(row["10 s"], rel=1e-9)
    assert out["jump_lqg"]["jump-lqg"] < out["jump_lqg"]["jump-lqg-stationary"]
    assert "jump-lq for the task's rates" in capsys.readouterr().out
