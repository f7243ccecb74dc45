"""Bounded disturbances d(t) with ``||d||_inf <= amplitude``, sampled on the control grid.

The paper normalizes the bound to 1 (the default); larger amplitudes are stress tests.

Each generator is a small object that, given its own random stream, yields the value of ``d`` held
over control interval ``k`` (a sampled-and-held disturbance, which is what keeps the simulator exact).
Values are produced in chunks, so a stream's draws never depend on how far an episode runs or on the
policy: the disturbance of an episode depends only on its seed.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["DISTURBANCES", "Disturbance", "make_disturbance"]

FloatArray = NDArray[np.float64]
_CHUNK = 1024


class Disturbance:
    """Base class: ``reset(rng, dim, dt)`` then ``value(k)`` for k = 0, 1, 2, ... in order.

    Parameters
    ----------
    amplitude : float
        Bound on ``||d||_inf`` (>= 0; the paper normalizes it to 1).
    """

    name = "base"

    def __init__(self, amplitude: float = 1.0) -> None:
        if not (np.isfinite(amplitude) and amplitude >= 0.0):
            raise ValueError(f"amplitude: expected a finite float >= 0, got {amplitude!r}")
        self.amplitude = float(amplitude)
        self._buf = np.zeros((0, 1))
        self._start = 0

    def reset(self, rng: np.random.Generator, dim: int, dt: float) -> None:
        self._rng, self._dim, self._dt = rng, int(dim), float(dt)
        self._buf = np.zeros((0, dim))
        self._start = 0
        self._init_state()

    def value(self, k: int) -> FloatArray:
        """``d`` held over interval ``k`` (``k`` must not go back before the current chunk)."""
        while k >= self._start + len(self._buf):
            self._start += len(self._buf)
            self._buf = np.clip(self._chunk(self._start, _CHUNK), -self.amplitude, self.amplitude)
        return self._buf[k - self._start]

    def _init_state(self) -> None:
        pass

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
        if not (np.isfinite(frequency) and frequency > 0):
            raise ValueError(f"frequency: expected a float > 0 Hz, got {frequency!r}")
        self.frequency = float(frequency)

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
        if not (np.isfinite(hold) and hold > 0):
            raise ValueError(f"hold: expected a mean hold time > 0 s, got {hold!r}")
        self.hold = float(hold)

    def _init_state(self) -> None:
        self._current = self._rng.uniform(-self.amplitude, self.amplitude, size=self._dim)
        self._left = self._draw_hold()

    def _draw_hold(self) -> int:
        return max(1, int(np.ceil(self._rng.exponential(self.hold) / self._dt)))

    def _chunk(self, k0: int, size: int) -> FloatArray:
        out = np.empty((size, self._dim))
        k = 0
        while k < size:
            take = min(self._left, size - k)
            out[k : k + take] = self._current
            k += take
            self._left -= take
            if self._left == 0:
                self._current = self._rng.uniform(-self.amplitude, self.amplitude, size=self._dim)
                self._left = self._draw_hold()
        return out


class BandLimitedNoise(Disturbance):
    """Gaussian noise through an exact first-order low-pass (cut-off ``bandwidth`` Hz), clipped.

    The stationary standard deviation is ``amplitude / 3`` before clipping, so clipping is rare.
    """

    name = "noise"

    def __init__(self, amplitude: float = 1.0, bandwidth: float = 1.0) -> None:
        super().__init__(amplitude)
        if not (np.isfinite(bandwidth) and bandwidth > 0):
            raise ValueError(f"bandwidth: expected a float > 0 Hz, got {bandwidth!r}")
        self.bandwidth = float(bandwidth)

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
