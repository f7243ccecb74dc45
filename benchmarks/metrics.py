"""Per-episode metrics of a tracking run and their statistics over seeds.

An episode is recorded as a :class:`Trace`: the samples the env reports in ``info`` at ``reset``
(``k = 0``, ``t = 0``) and after every step (``k = 1..K``, ``t_k = k dt``). Conventions:

* ``|e|`` is the Euclidean norm of the tracking error vector (the absolute value for one output).
* Error integrals (IAE, ISE, ITAE) use the trapezoidal rule on the samples ``t_0..t_K``: the state,
  hence ``e``, is continuous in time, and the rule is second-order accurate.
* Input integrals are exact: ``u_k`` (``info["u"]`` after step ``k``) is held over ``(t_{k-1}, t_k]``,
  so ``int u^2 dt = sum_k ||u_k||^2 dt``.
* "After the transient" means the samples with ``t_k >= T_tr`` (``transient``, 2 s by default).
* The cost splits by the step that incurs it (step ``k`` ends at ``t_k``): the transient (``t_k <=
  T_tr``), the window after a mode jump (``t_k > T_tr`` and ``0 <= t_k - t_j < jump_window`` for a
  step ``j`` that contains a jump, ``jump_window`` 0.5 s by default) and the rest. The three parts add
  up to ``cost`` per episode (to rounding); a divergence penalty goes to the part of the step that ended
  the episode. Their means over seeds (:func:`summarize`) are over the episodes that did not diverge,
  ``cost``'s over all of them, so the means add up only where none diverged.

See ``docs/compare.md`` for every formula.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import stdtrit

from mjs_env._checks import nonneg

__all__ = [
    "METRICS",
    "MetricOptions",
    "Trace",
    "bootstrap_ratio_ci",
    "episode_metrics",
    "mean_ci",
    "paired_difference",
    "summarize",
]

FloatArray = NDArray[np.float64]

# name -> (unit, one-line definition); the order is the order of tables and files.
METRICS: dict[str, tuple[str, str]] = {
    "return": ("-", "sum of rewards (divergence penalty included)"),
    "cost": ("-", "episode cost = -return"),
    "cost_transient": ("-", "cost of the steps with t_k <= T_tr"),
    "cost_steady": ("-", "cost of the steps with t_k > T_tr"),
    "cost_after_jumps": ("-", "cost of the steps with t_k > T_tr that end within jump_window after a jump"),
    "cost_rest": ("-", "cost - cost_transient - cost_after_jumps (steps after T_tr away from jumps)"),
    "iae": ("output*s", "int |e| dt"),
    "ise": ("output^2*s", "int |e|^2 dt"),
    "itae": ("output*s^2", "int t |e| dt"),
    "mean_abs_e_after_transient": ("output", "mean of |e(t_k)| over t_k >= T_tr"),
    "max_abs_e_after_transient": ("output", "max of |e(t_k)| over t_k >= T_tr"),
    "recovery_time": ("s", "mean time after a switch (t >= T_tr) until |e| re-enters the band and stays"),
    "recovered_fraction": ("-", "fraction of switches after T_tr from which |e| recovered"),
    "overshoot": ("output", "largest excursion of y past y_h, away from y(0), over t <= T_tr"),
    "overshoot_pct": ("%", "overshoot / |y_h - y(0)| * 100"),
    "peak_abs_u": ("input", "max_k ||u_k||_inf"),
    "control_energy": ("input^2*s", "int ||u||^2 dt"),
    "tv_u": ("input", "total variation sum_k ||u_k - u_{k-1}||_1 (chattering)"),
    "time_at_limit": ("s", "time with some |u| at the actuator limit u_max"),
    "frac_y_within_y_h": ("-", "fraction of samples k >= 1 with |y| <= |y_h| (every output)"),
    "h_rms": ("disturbance", "RMS of ||h - h_hat|| over the whole episode, t_k >= 0 (observer policies)"),
    "h_rms_after_transient": ("disturbance", "RMS of ||h - h_hat|| over the observations with t_k >= T_tr"),
}


@dataclass(frozen=True)
class MetricOptions:
    """Definitions behind the metrics.

    Attributes
    ----------
    transient : float
        Length ``T_tr`` of the initial transient, s. "After the transient" means ``t >= T_tr``.
    band : float
        Recovery band as a fraction of ``|y_h|``: recovered means ``|e| <= band * |y_h|``.
    hold : float
        Time ``|e|`` must stay in the band to count as recovered, s (or until the next switch or the
        end of the episode, whichever comes first).
    jump_window : float
        Length of the window after a mode jump whose steps make ``cost_after_jumps``, s: the step
        that contains the jump and the following steps that end less than ``jump_window`` after it
        (50 steps for 0.5 s at dt = 0.01). 0 makes ``cost_after_jumps`` zero.
    """

    transient: float = 2.0
    band: float = 0.05
    hold: float = 0.2
    jump_window: float = 0.5

    def __post_init__(self) -> None:
        for name in ("transient", "band", "hold", "jump_window"):
            nonneg(name, getattr(self, name), unit="s" if name != "band" else "")
        if self.band <= 0:
            raise ValueError(f"band: expected a fraction > 0 of |y_h|, got {self.band!r}")


@dataclass
class Trace:
    """One episode, as sampled by the env's ``info`` at reset (row 0) and after each step.

    Attributes
    ----------
    t : (K+1,) time, s.
    e, y, y_h : (K+1, n_y) tracking error, output, reference.
    u : (K+1, p) applied input (row 0 is the zero the env reports at reset).
    mode : (K+1,) int mode after each step.
    jumps : (K+1,) int number of mode jumps in the step that ends at t_k.
    reward : (K,) reward of step k = 1..K.
    dt : float control interval, s.
    u_max : float actuator limit.
    h : (K+1, p_h) true exosystem disturbance, or None.
    h_hat : (M, p_h) the policy's estimate at the observations k = 0..M-1, or None.
    diverged : bool whether the episode ended by divergence (or a non-finite action).
    penalty : float extra cost charged outside the rewards (a non-finite action is charged the
        env's divergence penalty, because the env cannot step with it).
    reason : str why the episode ended: "time limit", "diverged", "non-finite action".
    """

    t: FloatArray
    e: FloatArray
    y: FloatArray
    y_h: FloatArray
    u: FloatArray
    mode: NDArray[np.int64]
    jumps: NDArray[np.int64]
    reward: FloatArray
    dt: float
    u_max: float
    h: FloatArray | None = None
    h_hat: FloatArray | None = None
    diverged: bool = False
    penalty: float = 0.0
    reason: str = "time limit"
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        K1 = len(self.t)
        self.t = np.asarray(self.t, dtype=np.float64).reshape(K1)
        for name in ("e", "y", "y_h", "u"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            setattr(self, name, arr.reshape(K1, -1))
        self.mode = np.asarray(self.mode, dtype=np.int64).reshape(K1)
        self.jumps = np.asarray(self.jumps, dtype=np.int64).reshape(K1)
        self.reward = np.asarray(self.reward, dtype=np.float64).reshape(-1)
        if self.reward.shape != (K1 - 1,):
            raise ValueError(f"reward: expected shape ({K1 - 1},) for {K1} samples, got {self.reward.shape}")
        if self.h is not None:
            self.h = np.asarray(self.h, dtype=np.float64).reshape(K1, -1)
        if self.h_hat is not None:
            self.h_hat = np.asarray(self.h_hat, dtype=np.float64)
            self.h_hat = self.h_hat.reshape(self.h_hat.shape[0], -1)

    @classmethod
    def from_infos(
        cls,
        infos: Sequence[Mapping[str, Any]],
        rewards: Sequence[float],
        dt: float,
        u_max: float,
        h_hat: Sequence[Any] | None = None,
        **kwargs: Any,
    ) -> Trace:
        """Build a trace from the env's reset info followed by its step infos."""
        if len(infos) < 1:
            raise ValueError("infos: expected at least the reset info, got none")

        def col(key: str) -> FloatArray:
            return np.array([np.asarray(i[key], dtype=np.float64).reshape(-1) for i in infos])

        return cls(
            t=np.array([float(i["t"]) for i in infos]),
            e=col("e"), y=col("y"), y_h=col("y_h"), u=col("u"),
            mode=np.array([int(i["mode"]) for i in infos]),
            jumps=np.array([int(i["jumps"]) for i in infos]),
            reward=np.asarray(rewards, dtype=np.float64),
            dt=dt, u_max=u_max,
            h=col("h") if "h" in infos[0] else None,
            h_hat=None if h_hat is None or len(h_hat) == 0 else np.array(h_hat, dtype=np.float64),
            **kwargs,
        )


def _trapz(f: FloatArray, t: FloatArray) -> float:
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))


def _recovery(abs_e: FloatArray, band: FloatArray, jumps: NDArray[np.int64], t: FloatArray,
              start: int, hold_samples: int) -> tuple[float, float]:
    """Mean recovery time after the switches at samples >= start, and the recovered fraction."""
    jump_idx = np.flatnonzero(jumps > 0)
    jump_idx = jump_idx[jump_idx >= start]
    if len(jump_idx) == 0:
        return math.nan, math.nan
    K1 = len(t)
    bad = np.concatenate([[0], np.cumsum(abs_e > band)])  # bad[m] = out-of-band samples in [0, m)
    times, recovered = [], 0
    ends = np.append(np.flatnonzero(jumps > 0), K1)
    for kj in jump_idx:
        end = int(ends[np.searchsorted(ends, kj, side="right")])  # next switch (exclusive) or K+1
        m = np.arange(kj, end)
        stop = np.minimum(m + hold_samples, end)
        ok = np.flatnonzero(bad[stop] - bad[m] == 0)
        if len(ok):
            recovered += 1
            times.append(t[m[ok[0]]] - t[kj])
        else:  # censored: it did not recover before the next switch; a lower bound
            times.append(t[end - 1] - t[kj])
    return float(np.mean(times)), recovered / len(jump_idx)


def _after_jumps(t: FloatArray, jumps: NDArray[np.int64], window: float, dt: float) -> NDArray[np.bool_]:
    """Mask over the steps ``k = 1..K``: step ``k`` ends within ``window`` after a step with a jump.

    Step ``k`` is in the window when ``0 <= t_k - t_j < window`` for some ``j`` with ``jumps[j] > 0``
    (``t_j`` is the end of the step that contains the jump; the jump itself lies in ``(t_{j-1}, t_j]``,
    so the window covers ``window`` seconds from the jump to within one step).
    """
    K = len(t) - 1
    mask = np.zeros(K, dtype=bool)
    if K == 0 or window <= 0:
        return mask
    jump_t = t[np.flatnonzero(jumps > 0)]
    if len(jump_t) == 0:
        return mask
    tk = t[1:]
    # The latest jump at or before t_k decides: it is the nearest one behind the step's end.
    idx = np.searchsorted(jump_t, tk + 1e-9 * dt, side="right") - 1
    has = idx >= 0
    mask[has] = tk[has] - jump_t[idx[has]] < window - 1e-9 * dt
    return mask


def episode_metrics(trace: Trace, options: MetricOptions | None = None) -> dict[str, float]:
    """Every metric of :data:`METRICS` for one episode, plus ``steps``, ``duration`` and ``diverged``.

    Metrics that need a quantity the episode lacks are NaN: no sample after the transient, no switch
    after the transient (recovery), no ``h_hat`` (observer RMS), ``y(0) = y_h`` (overshoot_pct).
    """
    opt = options or MetricOptions()
    tr = trace
    t, dt = tr.t, tr.dt
    abs_e = np.linalg.norm(tr.e, axis=1)
    after = t >= opt.transient - 1e-9 * dt
    steps = len(tr.reward)
    ret = float(np.sum(tr.reward)) - tr.penalty
    in_tr = t[1:] <= opt.transient + 1e-9 * dt
    near = _after_jumps(t, tr.jumps, opt.jump_window, dt) & ~in_tr
    rest = ~in_tr & ~near
    cost_transient = 0.0 - float(np.sum(tr.reward[in_tr]))  # 0.0 - x: no -0.0
    cost_steady = 0.0 - float(np.sum(tr.reward[~in_tr]))
    cost_after_jumps = 0.0 - float(np.sum(tr.reward[near]))
    cost_rest = 0.0 - float(np.sum(tr.reward[rest]))
    if tr.penalty:  # charged where the episode ended: the part of its last step
        if steps == 0 or in_tr[-1]:
            cost_transient += tr.penalty
        else:
            cost_steady += tr.penalty
            if near[-1]:
                cost_after_jumps += tr.penalty
            else:
                cost_rest += tr.penalty

    # Overshoot of the initial step response, so over the transient window: the excursions that the
    # switches cause later are measured by max_abs_e_after_transient.
    y0 = tr.y[0]
    win = t <= opt.transient + 1e-9 * dt
    y_w, yh = tr.y[win], tr.y_h[win]
    direction = np.sign(yh[0] - y0)
    past = np.max(direction * (y_w - yh), axis=0)
    past = np.where(direction == 0, np.max(np.abs(y_w - yh), axis=0), past)
    overshoot = float(max(0.0, np.max(past)))
    gap = float(np.max(np.abs(yh[0] - y0)))
    overshoot_pct = 100.0 * overshoot / gap if gap > 0 else math.nan

    u = tr.u[1:]
    band = opt.band * np.linalg.norm(tr.y_h, axis=1)
    hold_samples = max(1, int(round(opt.hold / dt)) + 1)
    start = int(np.searchsorted(t, opt.transient - 1e-9 * dt))
    rec_time, rec_frac = _recovery(abs_e, band, tr.jumps, t, start, hold_samples)

    h_rms = h_rms_after = math.nan
    if tr.h is not None and tr.h_hat is not None and len(tr.h_hat):
        M = min(len(tr.h_hat), len(t))
        err2 = np.sum((tr.h[:M] - tr.h_hat[:M]) ** 2, axis=1)
        h_rms = float(np.sqrt(np.mean(err2)))
        if np.any(after[:M]):
            h_rms_after = float(np.sqrt(np.mean(err2[after[:M]])))

    return {
        "return": ret,
        "cost": -ret,
        "cost_transient": cost_transient,
        "cost_steady": cost_steady,
        "cost_after_jumps": cost_after_jumps,
        "cost_rest": cost_rest,
        "iae": _trapz(abs_e, t),
        "ise": _trapz(abs_e**2, t),
        "itae": _trapz(t * abs_e, t),
        "mean_abs_e_after_transient": float(np.mean(abs_e[after])) if np.any(after) else math.nan,
        "max_abs_e_after_transient": float(np.max(abs_e[after])) if np.any(after) else math.nan,
        "recovery_time": rec_time,
        "recovered_fraction": rec_frac,
        "overshoot": overshoot,
        "overshoot_pct": overshoot_pct,
        "peak_abs_u": float(np.max(np.abs(u))) if steps else 0.0,
        "control_energy": float(np.sum(u**2) * dt),
        "tv_u": float(np.sum(np.abs(np.diff(u, axis=0)))) if steps > 1 else 0.0,
        "time_at_limit": float(np.sum(np.any(np.abs(u) >= tr.u_max * (1 - 1e-9), axis=1)) * dt),
        "frac_y_within_y_h": (float(np.mean(np.all(np.abs(tr.y[1:]) <= np.abs(tr.y_h[1:]), axis=1)))
                              if steps else math.nan),
        "h_rms": h_rms,
        "h_rms_after_transient": h_rms_after,
        "steps": float(steps),
        "duration": float(t[-1] - t[0]),
        "diverged": float(tr.diverged),
    }


# ------------------------------------------------------------------------------------------ stats
def mean_ci(values: Sequence[float] | FloatArray, level: float = 0.95) -> dict[str, Any]:
    """Mean, sample std and the t-based confidence interval of the mean of the finite values.

    The interval is ``mean +- t_{(1+level)/2, n-1} * std / sqrt(n)`` (Student t, ``n - 1`` degrees of
    freedom); with fewer than two finite values it is ``[nan, nan]``.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    n = len(v)
    if n == 0:
        return {"mean": math.nan, "std": math.nan, "ci95": [math.nan, math.nan], "n": 0}
    mean = float(np.mean(v))
    if n < 2:
        return {"mean": mean, "std": math.nan, "ci95": [math.nan, math.nan], "n": 1}
    std = float(np.std(v, ddof=1))
    half = float(stdtrit(n - 1, 0.5 + level / 2)) * std / math.sqrt(n)
    return {"mean": mean, "std": std, "ci95": [mean - half, mean + half], "n": n}


def paired_difference(a: Sequence[float] | FloatArray, b: Sequence[float] | FloatArray,
                      level: float = 0.95) -> dict[str, Any]:
    """Per-seed differences ``a_s - b_s`` over the seeds where both are finite: mean, std, t CI."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.shape != y.shape:
        raise ValueError(f"paired values: expected equal shapes, got {x.shape} and {y.shape}")
    keep = np.isfinite(x) & np.isfinite(y)
    return mean_ci(x[keep] - y[keep], level)


def bootstrap_ratio_ci(a: Sequence[float] | FloatArray, b: Sequence[float] | FloatArray,
                       n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> list[float]:
    """Paired percentile-bootstrap interval of ``mean(a) / mean(b)``, resampling seeds together
    (``scipy.stats.bootstrap`` with ``paired=True``, ``method="percentile"``).

    Deterministic: the resampling uses ``numpy.random.default_rng(seed)``. A resample whose
    ``mean(b)`` is 0 has no ratio and is left out of the interval.
    """
    from scipy.stats import bootstrap

    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    n = len(x)
    if n < 2:
        return [math.nan, math.nan]

    def ratio(u: FloatArray, v: FloatArray, axis: int = -1) -> FloatArray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.asarray(np.mean(u, axis=axis) / np.mean(v, axis=axis))

    with np.errstate(divide="ignore", invalid="ignore"):  # its standard error of a ratio without a value
        res = bootstrap((x, y), ratio, n_resamples=n_boot, paired=True, vectorized=True, method="percentile",
                        confidence_level=level, rng=np.random.default_rng(seed))
    r = np.asarray(res.bootstrap_distribution)
    if np.isfinite(r).all():
        lo, hi = res.confidence_interval
        return [float(lo), float(hi)]
    r = r[np.isfinite(r)]  # scipy's quantiles do not skip the resamples without a ratio
    if len(r) == 0:
        return [math.nan, math.nan]
    lo, hi = np.quantile(r, [0.5 - level / 2, 0.5 + level / 2])
    return [float(lo), float(hi)]


def summarize(per_episode: Sequence[Mapping[str, float]]) -> dict[str, dict[str, Any]]:
    """Mean, std, t-CI of every metric over the episodes that did not diverge.

    ``return`` and ``cost`` (whose divergence penalty is part of the definition) use every episode.
    """
    out: dict[str, dict[str, Any]] = {}
    ok = [m for m in per_episode if not m.get("diverged")]
    for name in METRICS:
        rows = per_episode if name in ("return", "cost") else ok
        out[name] = mean_ci([m.get(name, math.nan) for m in rows])
    return out
