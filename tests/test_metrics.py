"""Episode metrics on hand-made signals with closed-form values, and the statistics over seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.metrics import (
    METRICS,
    MetricOptions,
    Trace,
    bootstrap_ratio_ci,
    episode_metrics,
    mean_ci,
    paired_difference,
    summarize,
)

DT = 0.001


def make_trace(e, t_end=4.0, dt=DT, y_h=30.0, u=None, h=None, h_hat=None, jumps=None, reward=None,
               **kw) -> Trace:
    """A trace sampled at t_k = k dt with e given as a function of t (y = y_h + e)."""
    t = np.arange(round(t_end / dt) + 1) * dt
    e_k = np.asarray(e(t), dtype=float)
    K1 = len(t)
    return Trace(
        t=t, e=e_k, y=y_h + e_k, y_h=np.full(K1, y_h),
        u=np.zeros(K1) if u is None else u,
        mode=np.zeros(K1, dtype=int),
        jumps=np.zeros(K1, dtype=int) if jumps is None else jumps,
        reward=np.zeros(K1 - 1) if reward is None else reward,
        dt=dt, u_max=100.0, h=h, h_hat=h_hat, **kw,
    )


def test_ramp_closed_forms() -> None:
    a, T = 2.0, 4.0
    m = episode_metrics(make_trace(lambda t: a * t, T), MetricOptions(transient=1.0))
    # |e| = a t is linear, so the trapezoidal rule is exact for IAE; ISE and ITAE are cubic and the
    # rule's error is (T dt^2 / 12) max|f''| = T dt^2 a^2 / 6, far below the tolerance.
    assert m["iae"] == pytest.approx(a * T**2 / 2, rel=1e-12)
    assert m["ise"] == pytest.approx(a**2 * T**3 / 3, rel=1e-6)
    assert m["itae"] == pytest.approx(a * T**3 / 3, rel=1e-6)
    # Discrete mean over the uniform samples t_k in [1, 4] is exactly the midpoint value.
    assert m["mean_abs_e_after_transient"] == pytest.approx(a * (1.0 + T) / 2, rel=1e-12)
    assert m["max_abs_e_after_transient"] == pytest.approx(a * T, rel=1e-12)


def test_step_closed_forms() -> None:
    E, T = -3.0, 4.0
    m = episode_metrics(make_trace(lambda t: np.full_like(t, E), T))
    assert m["iae"] == pytest.approx(abs(E) * T, rel=1e-12)
    assert m["ise"] == pytest.approx(E**2 * T, rel=1e-12)
    assert m["itae"] == pytest.approx(abs(E) * T**2 / 2, rel=1e-12)
    assert m["mean_abs_e_after_transient"] == pytest.approx(abs(E))
    assert m["frac_y_within_y_h"] == 1.0  # y = 27 <= 30 throughout
    assert math.isnan(m["recovery_time"])  # no switch


def test_sine_closed_forms() -> None:
    A, w, periods = 1.5, 2 * np.pi, 4  # 4 full periods over T = 4 s
    T = periods * 2 * np.pi / w
    m = episode_metrics(make_trace(lambda t: A * np.sin(w * t), T))
    assert m["iae"] == pytest.approx(T * 2 * A / np.pi, rel=1e-5)
    assert m["ise"] == pytest.approx(A**2 * T / 2, rel=1e-5)
    # int_0^T t |sin(w t)| dt = T^2 / pi over a whole number of half periods.
    assert m["itae"] == pytest.approx(A * T**2 / np.pi, rel=1e-5)
    # Half the samples have e > 0 (y > y_h): the fraction within |y| <= y_h is one half.
    assert m["frac_y_within_y_h"] == pytest.approx(0.5, abs=2e-3)


def test_overshoot_of_second_order_step_response() -> None:
    zeta, wn, y_h = 0.3, 5.0, 30.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.arange(4001) * DT

    def y(t: np.ndarray) -> np.ndarray:
        return y_h * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2)
                                                     * np.sin(wd * t)))

    m = episode_metrics(make_trace(lambda t: y(t) - y_h, 4.0, y_h=y_h))
    # Textbook peak overshoot exp(-pi zeta / sqrt(1 - zeta^2)), reached at t = pi / wd.
    expected = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m["overshoot_pct"] == pytest.approx(100 * expected, rel=1e-5)
    assert m["overshoot"] == pytest.approx(y_h * expected, rel=1e-5)
    # A later excursion (a switch, after T_tr = 2 s) is not the step response's overshoot.
    e = y(t) - y_h
    e[3000:3100] = 20.0
    m2 = episode_metrics(make_trace(lambda _: e, 4.0, y_h=y_h))
    assert m2["overshoot"] == pytest.approx(m["overshoot"]) and m2["max_abs_e_after_transient"] == 20.0


def test_input_metrics() -> None:
    K1 = 4001
    u = np.where(np.arange(K1) % 2 == 0, 100.0, -50.0)  # alternates; |u| = u_max on even steps
    u[0] = 0.0  # the reset row, not an applied input
    m = episode_metrics(make_trace(lambda t: np.zeros_like(t), 4.0, u=u))
    n_even = len(range(2, K1, 2))
    assert m["peak_abs_u"] == 100.0
    assert m["control_energy"] == pytest.approx((n_even * 100.0**2 + (K1 - 1 - n_even) * 50.0**2) * DT)
    assert m["tv_u"] == pytest.approx(150.0 * (K1 - 2))
    assert m["time_at_limit"] == pytest.approx(n_even * DT)


def test_recovery_after_switches_and_censoring() -> None:
    tau, E0, y_h = 0.3, 10.0, 30.0
    band = 0.05 * y_h
    t = np.arange(8001) * DT
    e = np.zeros_like(t)
    jumps = np.zeros(len(t), dtype=int)
    # Switch at t = 3: e jumps to E0 and decays with time constant tau. Switch at t = 6: e jumps to
    # E0 and stays there, so that switch never recovers (censored until the episode end at 8 s).
    k1, k2 = 3000, 6000
    jumps[k1] = jumps[k2] = 1
    e[k1:k2] = E0 * np.exp(-(t[k1:k2] - t[k1]) / tau)
    e[k2:] = E0
    tr = make_trace(lambda _: e, 8.0, y_h=y_h, jumps=jumps)
    m = episode_metrics(tr, MetricOptions(transient=2.0, band=0.05, hold=0.2))
    expected_first = tau * math.log(E0 / band)  # |e| = band; then it decays further: it stays
    censored = t[-1] - t[k2]
    assert m["recovered_fraction"] == 0.5
    assert m["recovery_time"] == pytest.approx((expected_first + censored) / 2, abs=DT)
    # A switch inside the transient is not counted.
    jumps2 = jumps.copy()
    jumps2[k2] = 0
    jumps2[1000] = 1
    m2 = episode_metrics(make_trace(lambda _: e, 8.0, y_h=y_h, jumps=jumps2))
    assert m2["recovered_fraction"] == 1.0


def test_recovery_needs_the_hold() -> None:
    # e dips into the band for 0.1 s at t = 3.5, then leaves again until t = 5: with a 0.2 s hold the
    # dip does not count, and recovery is at t = 5.
    t = np.arange(8001) * DT
    e = np.where((t >= 3.0) & (t < 5.0), 5.0, 0.0)
    e[(t >= 3.5) & (t < 3.6)] = 0.0
    jumps = np.zeros(len(t), dtype=int)
    jumps[3000] = 1
    m = episode_metrics(make_trace(lambda _: e, 8.0, jumps=jumps), MetricOptions(hold=0.2))
    assert m["recovery_time"] == pytest.approx(2.0, abs=1.5 * DT)
    m_short = episode_metrics(make_trace(lambda _: e, 8.0, jumps=jumps), MetricOptions(hold=0.05))
    assert m_short["recovery_time"] == pytest.approx(0.5, abs=1.5 * DT)


def test_observer_rms_and_cost_split() -> None:
    t = np.arange(4001) * DT
    h = np.sin(2 * np.pi * t)
    rewards = np.full(4000, -DT)
    tr = make_trace(lambda t: np.zeros_like(t), 4.0, h=h, h_hat=np.zeros(4000), reward=rewards)
    m = episode_metrics(tr, MetricOptions(transient=1.0))
    assert m["h_rms"] == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    assert m["cost"] == pytest.approx(4.0)
    assert m["cost_transient"] == pytest.approx(1.0)
    assert m["cost_steady"] == pytest.approx(3.0)
    assert m["return"] == pytest.approx(-4.0)
    no_obs = episode_metrics(make_trace(lambda t: np.zeros_like(t), 4.0, h=h))
    assert math.isnan(no_obs["h_rms"])


def test_penalty_counts_in_cost() -> None:
    tr = make_trace(lambda t: np.zeros_like(t), 4.0, reward=np.zeros(4000), penalty=1000.0, diverged=True)
    m = episode_metrics(tr)
    assert m["cost"] == 1000.0 and m["cost_steady"] == 1000.0 and m["diverged"] == 1.0


def test_every_metric_is_reported() -> None:
    m = episode_metrics(make_trace(lambda t: t, 1.0))
    assert set(METRICS) <= set(m)


def test_options_reject_bad_values() -> None:
    with pytest.raises(ValueError, match="transient"):
        MetricOptions(transient=-1.0)
    with pytest.raises(ValueError, match="band"):
        MetricOptions(band=0.0)
    with pytest.raises(TypeError, match="hold"):
        MetricOptions(hold="1")  # type: ignore[arg-type]


@settings(max_examples=30, deadline=None)
@given(E=st.floats(-100, 100), T=st.floats(0.5, 5.0))
def test_constant_error_any_size(E: float, T: float) -> None:
    m = episode_metrics(make_trace(lambda t: np.full_like(t, E), T, dt=0.01))
    duration = m["duration"]
    assert m["iae"] == pytest.approx(abs(E) * duration, rel=1e-9, abs=1e-12)
    assert m["ise"] == pytest.approx(E**2 * duration, rel=1e-9, abs=1e-12)


# ------------------------------------------------------------------------------------- statistics
def test_mean_ci_matches_student_t() -> None:
    from scipy import stats

    v = np.array([1.0, 2.0, 3.0, 4.0, math.nan])
    r = mean_ci(v)
    half = stats.t.ppf(0.975, 3) * np.std(v[:4], ddof=1) / 2
    assert r["n"] == 4 and r["mean"] == 2.5
    assert r["ci95"] == pytest.approx([2.5 - half, 2.5 + half], rel=1e-12)
    assert math.isnan(mean_ci([1.0])["ci95"][0])


def test_mean_ci_coverage() -> None:
    # 2000 samples of n = 8 normals: the 95% interval must cover the true mean ~95% of the time
    # (binomial std 0.5%; tolerance 1.5%).
    rng = np.random.default_rng(0)
    X = rng.normal(3.0, 2.0, size=(2000, 8))
    hits = 0
    for row in X:
        lo, hi = mean_ci(row)["ci95"]
        hits += lo <= 3.0 <= hi
    assert abs(hits / 2000 - 0.95) < 0.015


def test_paired_difference_is_tighter_than_unpaired() -> None:
    rng = np.random.default_rng(1)
    common = rng.normal(100, 30, 40)  # seed-to-seed variation shared by both policies
    a, b = common + 1.0 + rng.normal(0, 0.5, 40), common + rng.normal(0, 0.5, 40)
    d = paired_difference(a, b)
    assert d["ci95"][0] < 1.0 < d["ci95"][1]
    assert d["ci95"][1] - d["ci95"][0] < 0.1 * (mean_ci(a)["ci95"][1] - mean_ci(a)["ci95"][0])
    with pytest.raises(ValueError, match="equal shapes"):
        paired_difference([1.0], [1.0, 2.0])


def test_bootstrap_ratio() -> None:
    rng = np.random.default_rng(2)
    b = rng.uniform(50, 150, 30)
    lo, hi = bootstrap_ratio_ci(2 * b, b)
    assert lo == pytest.approx(2.0) and hi == pytest.approx(2.0)
    a = b * rng.uniform(1.0, 2.0, 30)
    lo, hi = bootstrap_ratio_ci(a, b)
    assert lo < a.mean() / b.mean() < hi
    assert bootstrap_ratio_ci(a, b) == [lo, hi]  # seeded: deterministic


def test_summarize_excludes_diverged_except_cost() -> None:
    rows = [{**{k: 1.0 for k in METRICS}, "diverged": 0.0}, {**{k: 5.0 for k in METRICS}, "diverged": 1.0}]
    s = summarize(rows)
    assert s["iae"]["mean"] == 1.0 and s["iae"]["n"] == 1
    assert s["cost"]["mean"] == 3.0 and s["cost"]["n"] == 2


# ------------------------------------------------------------------ cost split around mode jumps
def _split_trace(**kw) -> Trace:
    """dt = 1/8 s over 4 s (32 steps), reward_k = -k/1024 (dyadic: every partial sum is exact), jumps in
    the steps ending at t = 0.75 (j = 6), 1.5 (j = 12) and 3.75 (j = 30)."""
    dt = 0.125
    jumps = np.zeros(33, dtype=int)
    jumps[[6, 12, 30]] = [1, 2, 1]
    return make_trace(lambda t: np.zeros_like(t), 4.0, dt=dt, jumps=jumps,
                      reward=-np.arange(1, 33) / 1024.0, **kw)


def test_cost_split_by_hand() -> None:
    m = episode_metrics(_split_trace(), MetricOptions(transient=1.0, jump_window=0.5))
    # Transient: steps k = 1..8 (t_k <= 1). Windows [t_j, t_j + 0.5): j = 6 -> k = 6..9 (only k = 9 is
    # after the transient), j = 12 -> k = 12..15, j = 30 -> k = 30..32. The rest: k = 10, 11, 16..29.
    assert m["cost"] == 528 / 1024
    assert m["cost_transient"] == 36 / 1024
    assert m["cost_after_jumps"] == (9 + 12 + 13 + 14 + 15 + 30 + 31 + 32) / 1024
    assert m["cost_rest"] == 336 / 1024
    assert m["cost_steady"] == m["cost_after_jumps"] + m["cost_rest"]
    # Exact identity on dyadic rewards (every sum is exact in binary floating point).
    assert m["cost_transient"] + m["cost_after_jumps"] + m["cost_rest"] == m["cost"]
    # A window of 0 leaves nothing after jumps; a window over the whole episode leaves no rest.
    m0 = episode_metrics(_split_trace(), MetricOptions(transient=1.0, jump_window=0.0))
    assert m0["cost_after_jumps"] == 0.0 and m0["cost_rest"] == m0["cost_steady"] == 492 / 1024
    m_all = episode_metrics(_split_trace(), MetricOptions(transient=0.0, jump_window=10.0))
    assert m_all["cost_rest"] == (1 + 2 + 3 + 4 + 5) / 1024  # only the steps before the first jump


def test_cost_split_penalty_goes_to_the_last_step() -> None:
    opt = MetricOptions(transient=1.0, jump_window=0.5)
    # Ended at k = 32, inside the window of the jump at t = 3.75.
    m = episode_metrics(_split_trace(penalty=1000.0, diverged=True), opt)
    assert m["cost"] == 1000.0 + 528 / 1024
    assert m["cost_after_jumps"] == 1000.0 + 156 / 1024
    assert m["cost_rest"] == 336 / 1024
    # Ended at k = 20 (t = 2.5), away from jumps: the rest is charged.
    full = _split_trace()
    cut = Trace(t=full.t[:21], e=full.e[:21], y=full.y[:21], y_h=full.y_h[:21], u=full.u[:21],
                mode=full.mode[:21], jumps=full.jumps[:21], reward=full.reward[:20], dt=full.dt,
                u_max=full.u_max, penalty=1000.0, diverged=True)
    mc = episode_metrics(cut, opt)
    assert mc["cost_rest"] == 1000.0 + (10 + 11 + sum(range(16, 21))) / 1024
    assert mc["cost_after_jumps"] == (9 + 12 + 13 + 14 + 15) / 1024
    # Ended inside the transient: the transient is charged.
    early = Trace(t=full.t[:5], e=full.e[:5], y=full.y[:5], y_h=full.y_h[:5], u=full.u[:5],
                  mode=full.mode[:5], jumps=full.jumps[:5], reward=full.reward[:4], dt=full.dt,
                  u_max=full.u_max, penalty=1000.0, diverged=True)
    me = episode_metrics(early, opt)
    assert me["cost_transient"] == 1000.0 + 10 / 1024 and me["cost_after_jumps"] == me["cost_rest"] == 0.0


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), window=st.floats(0.0, 3.0), transient=st.floats(0.0, 4.0),
       penalty=st.sampled_from([0.0, 1000.0]))
def test_cost_split_identity(seed: int, window: float, transient: float, penalty: float) -> None:
    rng = np.random.default_rng(seed)
    jumps = (rng.random(401) < 0.02).astype(int)
    jumps[0] = 0
    tr = make_trace(lambda t: np.zeros_like(t), 4.0, dt=0.01, jumps=jumps,
                    reward=-rng.uniform(0, 1, 400) * 0.01, penalty=penalty, diverged=penalty > 0)
    m = episode_metrics(tr, MetricOptions(transient=transient, jump_window=window))
    parts = m["cost_transient"] + m["cost_after_jumps"] + m["cost_rest"]
    assert parts == pytest.approx(m["cost"], rel=1e-12, abs=1e-12)
    assert m["cost_after_jumps"] + m["cost_rest"] == pytest.approx(m["cost_steady"], rel=1e-12, abs=1e-12)
    assert min(m["cost_after_jumps"], m["cost_rest"], m["cost_transient"]) >= 0.0


def test_h_rms_after_transient_window() -> None:
    # h_hat at the observations k = 0..K-1 (the last sample has none): 0 before T_tr, h - 0.5 after.
    dt, T, T_tr = 0.01, 4.0, 1.0
    t = np.arange(401) * dt
    h = np.sin(2 * np.pi * t)
    h_hat = np.where(t[:400] >= T_tr - 1e-12, h[:400] - 0.5, 0.0)
    m = episode_metrics(make_trace(lambda t: np.zeros_like(t), T, dt=dt, h=h, h_hat=h_hat),
                        MetricOptions(transient=T_tr))
    assert m["h_rms_after_transient"] == pytest.approx(0.5, rel=1e-12)
    before = h[:100] ** 2  # t_0..t_99 < T_tr
    expected = math.sqrt((before.sum() + 300 * 0.25) / 400)
    assert m["h_rms"] == pytest.approx(expected, rel=1e-12)


def test_jump_window_option_is_validated() -> None:
    with pytest.raises(ValueError, match="jump_window"):
        MetricOptions(jump_window=-0.1)
    with pytest.raises(ValueError, match="jump_window"):
        MetricOptions(jump_window=math.inf)
    with pytest.raises(TypeError, match="jump_window"):
        MetricOptions(jump_window="0.5")  # type: ignore[arg-type]
