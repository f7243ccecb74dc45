"""The ``MJS-ISM-v0`` Gymnasium environment."""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import hypot
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from mjs_env.disturbances import Disturbance, make_disturbance
from mjs_env.markov import ModeChain
from mjs_env.plant import MJSPlant, paper_plant, validate_generator
from mjs_env.simulator import JumpSimulator

__all__ = ["EnvConfig", "MJSISMEnv", "OBSERVATIONS"]

FloatArray = NDArray[np.float64]
OBSERVATIONS = ("state", "output")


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
        ``"state"`` or ``"output"`` (see :class:`MJSISMEnv`).
    observe_mode : bool
        Whether the one-hot mode ends the observation.
    """

    plant: MJSPlant
    dt: float
    u_max: float
    obs_scale: float
    observation: str
    observe_mode: bool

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


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name}: expected a float > 0, got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name}: expected a finite float > 0, got {value!r}")
    return float(value)


def _nonneg(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name}: expected a float >= 0, got {value!r}")
    if not (np.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: expected a finite float >= 0, got {value!r}")
    return float(value)


def _range(name: str, value: Any, positive: bool = False) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected a pair (low, high) or None, got {value!r}") from exc
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi) or (positive and lo <= 0):
        kind = "0 < low <= high" if positive else "low <= high"
        raise ValueError(f"{name}: expected finite {kind}, got {value!r}")
    return lo, hi


class MJSISMEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    r"""Output tracking on a Markovian jump linear plant hit by mismatched disturbances.

    ## Description

    The plant is Section 6 of Shen, Zhang and Yi (2021), an aircraft-like model with two modes that
    switch by a continuous-time Markov chain with generator ``Pi = [[-2, 2], [0.9, -0.9]]`` (1/s)::

        x' = A_i x + B_i u + C_i h + C_d,i d,    y = D_i x,    e = y - y_h
        h = V_i sigma,  sigma' = W_i sigma       (exosystem disturbance, harmonic, ~1 Hz)
        ||d||_inf <= 1                           (bounded disturbance, sampled and held)

    The task is to make the output ``y`` track the reference ``y_h`` (30 by default) while the mode
    switches. Between control instants the input is held (zero-order hold) and the dynamics are
    propagated exactly with the matrix exponential, split at every jump instant. The switching signal
    and the disturbances depend only on the seed, never on the actions, so two policies run with one
    seed face the same modes and disturbances.

    ## Action Space

    ``Box(-1, 1, (p,), float32)`` with ``p = 1`` for the paper plant. The applied input is
    ``u = clip(a, -1, 1) * u_max`` (``u_max = 100`` by default). Actions outside [-1, 1] are clipped,
    and ``info["u_raw"] = a * u_max`` reports the unclipped value. An action of the wrong shape or
    with a NaN/inf raises ``ValueError``.

    ## Observation Space

    ``Box(-b, b, (k,), float32)`` with ``b = 2 (max(1, ||D_i||) divergence_bound + max|y_h|) /
    obs_scale`` (518 by default; the mode entries lie in [0, 1]). Every continuous entry is its
    physical value divided by ``obs_scale`` (100 by default); values are clipped to the bounds,
    which only happens on the step that diverges. With ``observation="state"`` (default) and the paper plant:

    | Index | Observation                               | Unit      |
    |-------|-------------------------------------------|-----------|
    | 0-3   | plant state x_1..x_4 / obs_scale          | state     |
    | 4     | integral of e, xi = int_0^t e / obs_scale | output*s  |
    | 5     | tracking error e = y - y_h / obs_scale    | output    |
    | 6     | reference y_h / obs_scale                 | output    |
    | 7-8   | one-hot mode r_t (only if observe_mode)   | -         |

    With ``observation="output"``, entries 0-3 are replaced by the single output ``y / obs_scale``
    (indices shift accordingly). ``observe_mode=False`` drops the one-hot mode.

    ## Rewards

    Per step, with ``e`` at the end of the step and ``u`` the applied input::

        c = min((e / e_scale)^2 + r_u * (u / u_max)^2, c_max),     reward = -c * dt

    with ``e_scale = 10``, ``r_u = 0.01``, ``c_max = 100``. So each reward lies in
    ``[-c_max * dt, 0]`` and the return over the default 10 s lies in ``[-1000, 0]``, plus
    ``-divergence_penalty`` (1000) on the step that diverges. The episode cost is ``-return``.

    ## Starting State

    ``x(0) = [20, -20, 40, -20]``, ``xi(0) = 0``, ``sigma(0) = [0.04, 0.98]``, mode 1 (index 0) and
    ``y_h = 30``, as in the paper. Domain randomization: ``x0_range`` adds ``U(-r, r)`` to each x(0)
    entry, ``sigma0_range`` likewise for sigma(0), ``random_mode0`` draws the initial mode from the
    stationary distribution, ``y_h_range`` draws y_h uniformly, ``rate_scale_range`` multiplies Pi by
    a uniform factor (faster or slower switching). All draws come from seeded streams.

    ## Episode End

    ``terminated`` is True only on divergence: a non-finite state or ``||x_bar||_2`` above
    ``divergence_bound`` (1e4). The time limit (1000 steps = 10 s by default, ``max_episode_steps``)
    is reported as ``truncated`` by Gymnasium's ``TimeLimit``; the env itself never truncates.

    ## Info

    ``reset`` and ``step`` return ``t`` (s), ``mode`` (0-based), ``h``, ``h`` true value,
    ``d`` (held over the last step), ``y``, ``y_d``, ``e``, ``y_h``, ``u`` (applied, physical units),
    ``u_raw`` (unclipped), ``x_bar`` (unscaled augmented state [x, xi]), ``sigma``, ``jumps`` (number
    of mode jumps in the last step) and ``cost`` (the step cost c).

    ## Arguments

    Every argument is a ``gym.make`` keyword::

        gym.make("MJS-ISM-v0", plant=None, dt=0.01, u_max=100.0, y_h=None, disturbance="piecewise",
                 disturbance_amplitude=1.0, observation="state", observe_mode=True, obs_scale=100.0,
                 e_scale=10.0, r_u=0.01, c_max=100.0, divergence_bound=1e4,
                 divergence_penalty=1000.0, x0_range=0.0, sigma0_range=0.0, random_mode0=False,
                 y_h_range=None, rate_scale_range=None, render_mode=None)

    ``plant`` is an :class:`~mjs_env.plant.MJSPlant` (default :func:`~mjs_env.plant.paper_plant`);
    ``disturbance`` is ``"none"``, ``"sinusoid"``, ``"piecewise"`` (random piecewise-constant, mean
    hold 1 s) or ``"noise"`` (band-limited), or a :class:`~mjs_env.disturbances.Disturbance`.

    ## Version History

    * v0: initial version.

    ## Example

    >>> import gymnasium as gym
    >>> import mjs_env
    >>> env = gym.make("MJS-ISM-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["mode"], float(info["y_h"][0])
    ((9,), 0, 30.0)
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> round(info["t"], 2), terminated, truncated
    (0.01, False, False)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        plant: MJSPlant | None = None,
        dt: float = 0.01,
        u_max: float = 100.0,
        y_h: float | None = None,
        disturbance: str | Disturbance = "piecewise",
        disturbance_amplitude: float = 1.0,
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
        render_mode: str | None = None,
    ) -> None:
        if plant is None:
            plant = paper_plant()
        if not isinstance(plant, MJSPlant):
            raise TypeError(f"plant: expected an MJSPlant or None, got {type(plant).__name__}")
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation: expected one of {OBSERVATIONS}, got {observation!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: expected None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.plant = plant
        self.dt = _positive("dt", dt)
        self.u_max = _positive("u_max", u_max)
        if y_h is not None:
            plant = plant.replace(y_h=np.full(plant.n_outputs, float(y_h)))
            self.plant = plant
        self.disturbance = make_disturbance(disturbance, disturbance_amplitude)
        self.obs_scale = _positive("obs_scale", obs_scale)
        self.e_scale = _positive("e_scale", e_scale)
        self.r_u = _nonneg("r_u", r_u)
        self.c_max = _positive("c_max", c_max)
        self.divergence_bound = _positive("divergence_bound", divergence_bound)
        self.divergence_penalty = _nonneg("divergence_penalty", divergence_penalty)
        self.x0_range = _nonneg("x0_range", x0_range)
        self.sigma0_range = _nonneg("sigma0_range", sigma0_range)
        self.random_mode0 = bool(random_mode0)
        self.y_h_range = _range("y_h_range", y_h_range)
        self.rate_scale_range = _range("rate_scale_range", rate_scale_range, positive=True)
        self.render_mode = render_mode
        self.config = EnvConfig(plant, self.dt, self.u_max, self.obs_scale, observation,
                                bool(observe_mode))
        self._slices = self.config.obs_slices()

        self.sim = JumpSimulator(plant, self.dt)
        p = plant.n_inputs
        self.action_space = spaces.Box(-1.0, 1.0, shape=(p,), dtype=np.float32)
        # Finite bounds that hold while ||x_bar|| <= divergence_bound (|D x| <= ||D|| ||x||, plus the
        # largest reference), with a factor 2 to spare; on the diverging step the observation is
        # clipped to them (termination follows anyway).
        d_norm = max(1.0, max(float(np.linalg.norm(Di, 2)) for Di in plant.D))
        yh_max = float(np.max(np.abs(plant.y_h)))
        if self.y_h_range is not None:
            yh_max = max(yh_max, *(abs(v) for v in self.y_h_range))
        bound = 2.0 * (d_norm * self.divergence_bound + yh_max) / self.obs_scale
        high = np.full(self.config.obs_dim, bound, dtype=np.float32)
        low = -high
        if "mode" in self._slices:
            low[self._slices["mode"]] = 0.0
            high[self._slices["mode"]] = 1.0
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low, self._obs_high = low, high
        self._p = p
        self._a_shape = (p,)
        self._out = self._output_maps()
        k = self.config.obs_dim
        ny = plant.n_outputs
        self._k_obs = k
        self._mode0 = self._slices["mode"].start if "mode" in self._slices else -1
        self._rows = {
            "y": slice(k, k + ny),
            "e": slice(k + ny, k + 2 * ny),
            "h": slice(k + 2 * ny, k + 2 * ny + plant.n_h),
            "y_d": slice(k + 2 * ny + plant.n_h, self._out.shape[1]),
        }
        self._e_sl = self._rows["e"]
        # Outputs after one interval without a jump, stacked under the state: one product per step.
        self._out_F = np.concatenate([self.sim.F, self._out @ self.sim.F], axis=1)
        self._bound2 = self.divergence_bound**2
        self._n_xbar = plant.n_aug
        self._u_sl, self._d_sl = self.sim.u_slice, self.sim.d_slice
        self._e_r = slice(self.sim.n_s + self._e_sl.start, self.sim.n_s + self._e_sl.stop)
        self._inv_e2 = 1.0 / self.e_scale**2
        self._inv_u2 = 1.0 / self.u_max**2
        self._obs_bound = float(high[0])
        self._s: FloatArray | None = None
        self._history: dict[str, list[Any]] = {}

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        plant = self.plant
        # Independent child streams: initial state, mode chain, bounded disturbance. Their draws never
        # depend on the actions, which is what pairs two policies run with one seed.
        child = np.random.SeedSequence(int(self.np_random.integers(0, 2**63))).spawn(3)
        init_rng, chain_rng, dist_rng = (np.random.default_rng(s) for s in child)

        x0 = plant.x0 + init_rng.uniform(-self.x0_range, self.x0_range, plant.n_states)
        sigma0 = plant.sigma0 + init_rng.uniform(-self.sigma0_range, self.sigma0_range,
                                                 plant.n_exo)
        if self.y_h_range is not None:
            self._y_h = np.full(plant.n_outputs, init_rng.uniform(*self.y_h_range))
        else:
            self._y_h = np.array(plant.y_h, dtype=np.float64)
        Pi = plant.Pi
        if self.rate_scale_range is not None:
            Pi = validate_generator(plant.Pi * init_rng.uniform(*self.rate_scale_range))
        if self.random_mode0:
            mode0 = int(init_rng.choice(plant.n_modes, p=_probabilities(plant.stationary_distribution())))
        else:
            mode0 = plant.mode0
        self.Pi = Pi
        self.chain = ModeChain(Pi, chain_rng, mode0)
        self.disturbance.reset(dist_rng, plant.n_d, self.dt)

        sim = self.sim
        s = np.zeros(sim.n_s)
        s[: sim.n_z] = sim.initial_state(x0, sigma0)
        s[sim.y_h_slice] = self._y_h
        self._s = s
        self._k = 0
        Y = self._out[self.chain.mode] @ s
        info = self._info_from(Y, s, self.chain.mode, np.zeros(plant.n_inputs), 0, 0.0)
        if self.render_mode is not None:
            self._history = {k: [] for k in ("t", "y", "y_h", "u", "mode")}
            self._record(info)
        return self._obs_from(Y, self.chain.mode, False), info

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        if self._s is None:
            raise RuntimeError("MJSISMEnv: call reset() before step()")
        # Scalar work in plain Python: for a handful of numbers it is several times cheaper than
        # numpy's per-call overhead, and env.step is the hot path of every RL run.
        if type(action) is np.ndarray and action.shape == self._a_shape:
            a_list = action.tolist()
        else:
            a = np.asarray(action, dtype=np.float64)
            if a.shape != self._a_shape and not (a.size == self._p and a.ndim <= 1):
                raise ValueError(f"action: expected shape ({self._p},), got {np.shape(action)}")
            a_list = a.reshape(self._p).tolist()
        if not all(map(math.isfinite, a_list)):
            raise ValueError(f"action: expected finite values, got {a_list}")
        sim, u_max = self.sim, self.u_max
        s = self._s.copy()  # a fresh array: views handed out in earlier infos stay untouched
        clipped = [1.0 if v > 1.0 else -1.0 if v < -1.0 else v for v in a_list]
        s[self._u_sl] = [u_max * v for v in clipped]
        s[self._d_sl] = self.disturbance.value(self._k)
        t, chain = self._k * self.dt, self.chain
        if chain.next_time > t + self.dt:  # no jump in this interval: state and outputs at once
            R = self._out_F[chain.mode] @ s
            s, Y = R[: sim.n_s], R[sim.n_s :]
            jumps = 0
        else:
            s, jumps = sim.step_augmented(s, t, chain)
            Y = self._out[chain.mode] @ s
        self._s = s
        self._k += 1
        mode = chain.mode
        rl = R.tolist() if jumps == 0 else s.tolist() + Y.tolist()
        # NaN fails the comparison, so a non-finite state also counts as divergence.
        # math.hypot: the Euclidean norm in one C call (NaN in, NaN out; inf in, inf out). It can
        # differ from sqrt(sum of squares) only within an ulp or two of the bound.
        diverged = not hypot(*rl[: self._n_xbar]) <= self.divergence_bound
        # Sums of squares left to right, the order of the vector env's column sums (bitwise equal).
        e2 = u2 = 0.0
        for v in rl[self._e_r]:
            e2 += v * v
        for v in rl[sim.u_slice]:
            u2 += v * v
        cost = e2 * self._inv_e2 + self.r_u * u2 * self._inv_u2
        if not cost <= self.c_max:
            cost = self.c_max
        reward = -cost * self.dt
        if diverged:
            reward -= self.divergence_penalty
        obs = self._obs_from(Y, mode, diverged)
        # The unclipped input is the applied one (a view) unless the action left [-1, 1].
        u_raw = s[self._u_sl] if clipped == a_list else np.array([u_max * v for v in a_list])
        info = self._info_from(Y, s, mode, u_raw, jumps, cost)
        if self.render_mode is not None:
            self._record(info)
        return obs, reward, diverged, False, info

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        from mjs_env.rendering import render_history

        return render_history(self._history, self.dt)

    # -------------------------------------------------------------- helpers
    def _output_maps(self) -> FloatArray:
        """Per-mode linear maps ``Y = out[mode] @ s`` of the augmented simulator state.

        ``Y`` stacks the observation (mode entries excluded), y, e, h and y_d, so one small product
        per step gives everything the observation, the reward and the info need.
        """
        plant, sl, sc, sim = self.plant, self._slices, self.obs_scale, self.sim
        N, k, ny = plant.n_modes, self.config.obs_dim, plant.n_outputs
        rows = k + 2 * ny + plant.n_h + plant.D_d.shape[1]
        out = np.zeros((N, rows, sim.n_s))
        xs, yh = sim.x_slice, sim.y_h_slice
        for i in range(N):
            if "x" in sl:
                out[i, sl["x"], xs] = np.eye(plant.n_states) / sc
            else:
                out[i, sl["y"], xs] = plant.D[i] / sc
            out[i, sl["xi"], sim.xi_slice] = np.eye(ny) / sc
            out[i, sl["e"], xs] = plant.D[i] / sc
            out[i, sl["e"], yh] = -np.eye(ny) / sc
            out[i, sl["y_h"], yh] = np.eye(ny) / sc
            r = k
            out[i, r : r + ny, xs] = plant.D[i]  # y
            out[i, r + ny : r + 2 * ny, xs] = plant.D[i]  # e
            out[i, r + ny : r + 2 * ny, yh] = -np.eye(ny)
            r += 2 * ny
            out[i, r : r + plant.n_h, sim.sigma_slice] = plant.V[i]  # h
            r += plant.n_h
            out[i, r:, xs] = plant.D_d[i]  # y_d
            out[i, r:, sim.d_slice] = plant.E_d[i]
        return out

    def _obs_from(self, Y: FloatArray, mode: int, diverged: bool) -> NDArray[np.float32]:
        obs = Y[: self._k_obs].astype(np.float32)
        if self._mode0 >= 0:
            obs[self._mode0 + mode] = 1.0
        if diverged:  # the bounds hold by construction while ||x_bar|| <= divergence_bound
            obs = np.clip(np.nan_to_num(obs, nan=0.0), self._obs_low, self._obs_high)
        return obs

    def _info_from(
        self, Y: FloatArray, s: FloatArray, mode: int, u_raw: FloatArray, jumps: int, cost: float
    ) -> dict[str, Any]:
        # Views into arrays that are never written again: no copies needed.
        sim, r = self.sim, self._rows
        return {
            "t": self._k * self.dt,
            "mode": mode,
            "h": Y[r["h"]],
            "d": s[sim.d_slice],
            "y": Y[r["y"]],
            "y_d": Y[r["y_d"]],
            "e": Y[r["e"]],
            "y_h": s[sim.y_h_slice],
            "u": s[sim.u_slice],
            "u_raw": u_raw,
            "x_bar": s[sim.x_bar_slice],
            "sigma": s[sim.sigma_slice],
            "jumps": jumps,
            "cost": cost,
        }

    def _record(self, info: dict[str, Any]) -> None:
        h = self._history
        h["t"].append(info["t"])
        h["y"].append(float(info["y"][0]))
        h["y_h"].append(float(info["y_h"][0]))
        h["u"].append(float(info["u"][0]))
        h["mode"].append(info["mode"])


def _probabilities(p: FloatArray) -> FloatArray:
    q = np.clip(p, 0.0, None)
    return q / q.sum()
