"""The keywords of ``MJS-ISM-v0``, checked once: :func:`validate_settings` -> :class:`EnvSettings`.

Both envs (:class:`~mjs_env.env.MJSISMEnv` and the batched
:class:`~mjs_env.vector.MJSISMVectorEnv`) build from these; :class:`EnvConfig` is the part a
model-based policy reads.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjs_env import _checks
from mjs_env.plant import MJSPlant, paper_plant

__all__ = [
    "MAX_DIVERGENCE_BOUND",
    "MAX_JUMPS_PER_STEP",
    "OBSERVATIONS",
    "EnvConfig",
    "EnvSettings",
    "validate_settings",
]

FloatArray = NDArray[np.float64]
OBSERVATIONS = ("state", "output")

MAX_JUMPS_PER_STEP = 1000.0
"""Most expected mode jumps per control interval, ``dt * max_i(-Pi_ii) * max rate scale``.

Each jump inside an interval costs a matrix exponential, so this bounds the work of one step
(about 30 ms at the limit); a larger ``dt`` or faster switching is refused with a ValueError."""

MAX_DIVERGENCE_BOUND = 1e30
"""Largest ``divergence_bound`` accepted: its square and the observation bounds must stay finite."""




@dataclass(frozen=True)
class EnvConfig:
    """What a model-based policy needs to read the observation and act like the env expects.

    Attributes
    ----------
    plant : MJSPlant
        The nominal plant (before any per-episode randomization of the switching rates).
    dt : float
        Control interval, s.
    u_max : float
        Actuator limit: the applied input is ``clip(action, -1, 1) * u_max``.
    obs_scale : float
        Every continuous observation entry is its physical value divided by this.
    observation : str
        ``"state"`` or ``"output"`` (see :class:`~mjs_env.env.MJSISMEnv`).
    observe_mode : bool
        Whether the one-hot mode ends the observation.
    e_scale : float
        Error scale of the reward, ``c = (e / e_scale)^2 + r_u (u / u_max)^2`` (part of the task's
        published cost, so a designer may use it; the policies never read ``info``).
    r_u : float
        Input weight of the reward.
    rate_scale_range : (float, float) or None
        The env's per-episode factor on the generator, ``Pi`` times ``U(low, high)`` (None: 1). The
        ``plant`` keeps the nominal ``Pi``; a design may use the task's switching statistics from here.
    disturbance_amplitude : float
        The bound on ``||d||_inf`` of the env's bounded disturbance (the task's disturbance statistics,
        as ``rate_scale_range`` is its switching statistics).
    """

    plant: MJSPlant
    dt: float
    u_max: float
    obs_scale: float
    observation: str
    observe_mode: bool
    e_scale: float = 10.0
    r_u: float = 0.01
    rate_scale_range: tuple[float, float] | None = None
    disturbance_amplitude: float = 1.0

    def obs_slices(self) -> dict[str, slice]:
        """Named slices of the observation vector."""
        p = self.plant
        n, ny, N = p.n_states, p.n_outputs, p.n_modes
        if self.observation == "state":
            sizes = [("x", n), ("xi", ny), ("e", ny), ("y_h", ny)]
        else:
            sizes = [("y", ny), ("xi", ny), ("e", ny), ("y_h", ny)]
        if self.observe_mode:
            sizes.append(("mode", N))
        out, k = {}, 0
        for name, size in sizes:
            out[name] = slice(k, k + size)
            k += size
        return out

    @property
    def obs_dim(self) -> int:
        return max(s.stop for s in self.obs_slices().values())

    def decode(self, obs: NDArray[Any]) -> dict[str, FloatArray]:
        """Physical values of the entries of one observation (the mode as an int array)."""
        o = np.asarray(obs, dtype=np.float64)
        out: dict[str, FloatArray] = {}
        for name, sl in self.obs_slices().items():
            out[name] = (np.array([np.argmax(o[sl])]) if name == "mode"
                         else o[sl] * self.obs_scale)
        return out


@dataclass(frozen=True, kw_only=True)
class EnvSettings(EnvConfig):
    """Every keyword of ``MJS-ISM-v0`` that shapes an episode, validated (see :func:`validate_settings`).

    The attributes are those of :class:`EnvConfig` and the env's other keywords of the same names, as
    floats, bools and pairs; ``plant`` already carries a ``y_h`` keyword as its reference and
    ``disturbance_amplitude`` is the env's disturbance's own. The disturbance object and
    ``render_mode`` are not here: the env holds the one and renders.
    """

    c_max: float
    divergence_bound: float
    divergence_penalty: float
    x0_range: float
    sigma0_range: float
    random_mode0: bool
    y_h_range: tuple[float, float] | None

    @property
    def config(self) -> EnvConfig:
        """The :class:`EnvConfig` a model-based policy reads (the fields it shares with the settings)."""
        return EnvConfig(**{f.name: getattr(self, f.name) for f in fields(EnvConfig)})

    @property
    def randomized_start(self) -> bool:
        """Whether any start draw (x0, sigma0, y_h, rate scale, mode0) is randomized."""
        return bool(self.x0_range or self.sigma0_range or self.random_mode0
                    or self.y_h_range is not None or self.rate_scale_range is not None)


def validate_settings(
    plant: MJSPlant | None = None,
    dt: float = 0.01,
    u_max: float = 100.0,
    y_h: float | None = None,
    observation: str = "state",
    observe_mode: bool = True,
    obs_scale: float = 100.0,
    e_scale: float = 10.0,
    r_u: float = 0.01,
    c_max: float = 100.0,
    divergence_bound: float = 1e4,
    divergence_penalty: float = 1000.0,
    x0_range: float = 0.0,
    sigma0_range: float = 0.0,
    random_mode0: bool = False,
    y_h_range: tuple[float, float] | None = None,
    rate_scale_range: tuple[float, float] | None = None,
    disturbance_amplitude: float = 1.0,
) -> EnvSettings:
    """Check the keywords of :class:`~mjs_env.env.MJSISMEnv` (those of the same names) and bundle them.

    Raises
    ------
    TypeError
        A keyword of the wrong type: a string or a bool for a number (``dt="0.01"``, ``y_h=True``),
        anything but a bool for ``observe_mode`` or ``random_mode0`` (``"False"`` is refused:
        ``bool("False")`` is True), anything but an :class:`~mjs_env.plant.MJSPlant` for ``plant``.
    ValueError
        A value out of range; ``divergence_bound`` above :data:`MAX_DIVERGENCE_BOUND`; a ``dt`` whose
        expected mode jumps per step exceed :data:`MAX_JUMPS_PER_STEP`.
    """
    if plant is None:
        plant = paper_plant()
    if not isinstance(plant, MJSPlant):
        raise TypeError(f"plant: expected an MJSPlant or None, got {type(plant).__name__}")
    _checks.one_of("observation", observation, OBSERVATIONS)
    dt_ = _checks.positive("dt", dt)
    if y_h is not None:
        plant = plant.replace(y_h=np.full(plant.n_outputs, _checks.as_float("y_h", y_h)))
    scales = _checks.as_pair("rate_scale_range", rate_scale_range, positive_low=True)
    # Bound the work of one step: every jump inside an interval costs a matrix exponential.
    rate = float(np.max(-np.diag(plant.Pi))) * (scales[1] if scales is not None else 1.0)
    if dt_ * rate > MAX_JUMPS_PER_STEP:
        raise ValueError(
            f"dt: {dt_:g} s with the largest exit rate {rate:g} 1/s (-Pi_ii, times rate_scale_range's "
            f"high end) expects {dt_ * rate:.3g} mode jumps per step; at most {MAX_JUMPS_PER_STEP:g} "
            "are allowed (each costs a matrix exponential): lower dt or the switching rates")
    return EnvSettings(
        plant=plant,
        dt=dt_,
        u_max=_checks.positive("u_max", u_max),
        obs_scale=_checks.positive("obs_scale", obs_scale),
        observation=observation,
        observe_mode=_checks.as_bool("observe_mode", observe_mode),
        e_scale=_checks.positive("e_scale", e_scale),
        r_u=_checks.nonneg("r_u", r_u),
        c_max=_checks.positive("c_max", c_max),
        divergence_bound=_checks.as_float("divergence_bound", divergence_bound, low=0.0,
                                          strict_low=True, high=MAX_DIVERGENCE_BOUND),
        divergence_penalty=_checks.nonneg("divergence_penalty", divergence_penalty),
        x0_range=_checks.nonneg("x0_range", x0_range),
        sigma0_range=_checks.nonneg("sigma0_range", sigma0_range),
        random_mode0=_checks.as_bool("random_mode0", random_mode0),
        y_h_range=_checks.as_pair("y_h_range", y_h_range),
        rate_scale_range=scales,
        disturbance_amplitude=_checks.nonneg("disturbance_amplitude", disturbance_amplitude),
    )

