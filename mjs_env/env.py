"""The ``MJS-ISM-v0`` Gymnasium environment, :class:`MJSISMEnv`.

The batched :class:`~mjs_env.vector.MJSISMVectorEnv` steps the same model for many copies at once;
it shares with the single env the public pieces both are built on, and nothing else:

* :func:`~mjs_env.settings.validate_settings` -> :class:`~mjs_env.settings.EnvSettings`: every
  keyword checked once, the same way;
* :func:`~mjs_env.tables.step_tables` -> :class:`~mjs_env.tables.StepTables`: the per-mode output
  maps, the no-jump step matrices, the index slices, the observation bounds and the cost constants;
* :func:`~mjs_env.episode.draw_episode_starts` -> :class:`~mjs_env.episode.EpisodeStarts`: the
  start of an episode, drawn from the env's generator in one fixed order.
"""

from __future__ import annotations

import math
from math import hypot
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from mjs_env import _checks
from mjs_env.disturbances import Disturbance, make_disturbance
from mjs_env.episode import draw_episode_starts
from mjs_env.markov import ModeChain
from mjs_env.plant import MJSPlant
from mjs_env.settings import validate_settings
from mjs_env.tables import step_tables

__all__ = ["MJSISMEnv"]

FloatArray = NDArray[np.float64]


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
    with a NaN/inf raises ``ValueError``; a non-numeric one (a string, None, bools) ``TypeError``.

    ## Observation Space

    ``Box(-b, b, (k,), float32)`` with ``b = 2 (max(1, ||D_i||) R + max|y_h|) / obs_scale`` and
    ``R = max(divergence_bound, max ||x(0)||)``, the largest start ``x0_range`` allows (518 by
    default; the mode entries lie in [0, 1]). Every continuous entry is its physical value divided by
    ``obs_scale`` (100 by default). Reset observations always lie inside; step observations are
    clipped to the bounds, which only happens on the step that diverges. With
    ``observation="state"`` (default) and the paper plant:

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
    After ``terminated``, ``step`` raises ``RuntimeError`` until ``reset()`` (Gymnasium's convention:
    a diverged episode is over; stepping on would charge the penalty again). ``reset`` takes no
    ``options``: None or ``{}``, and any key raises ``ValueError``.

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
    Numbers must be ints or floats (``"0.01"``, ``True`` and lists are refused with ``TypeError``),
    ``observe_mode`` and ``random_mode0`` bools (``"False"`` is refused, not read as True). Limits:
    ``divergence_bound <= 1e30`` (:data:`~mjs_env.settings.MAX_DIVERGENCE_BOUND`), and ``dt`` times
    the largest exit rate ``max_i(-Pi_ii)`` (times ``rate_scale_range``'s high end) at most 1000
    expected jumps per step (:data:`~mjs_env.settings.MAX_JUMPS_PER_STEP`), which bounds the work of
    one step (ValueError otherwise).

    ## Rendering

    ``render_mode="rgb_array"`` draws the episode so far (output, reference, input, mode) as an
    image. ``metadata["render_fps"]`` is 100, one frame per control step at the default
    ``dt = 0.01`` s (``1 / dt``).

    ## Copying

    The env (bare or wrapped by ``gym.make``) pickles and deep-copies; a copy continues the same
    episode exactly (its random streams are copied with it).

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

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}  # 1 / dt at the default dt = 0.01 s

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
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: expected None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        # The disturbance first: an object passed as ``disturbance`` brings its own amplitude.
        self.disturbance = make_disturbance(disturbance, disturbance_amplitude)
        settings = validate_settings(
            plant=plant, dt=dt, u_max=u_max, y_h=y_h, observation=observation,
            observe_mode=observe_mode, obs_scale=obs_scale, e_scale=e_scale, r_u=r_u, c_max=c_max,
            divergence_bound=divergence_bound, divergence_penalty=divergence_penalty,
            x0_range=x0_range, sigma0_range=sigma0_range, random_mode0=random_mode0,
            y_h_range=y_h_range, rate_scale_range=rate_scale_range,
            disturbance_amplitude=self.disturbance.amplitude)
        self.settings = settings
        self.render_mode = render_mode
        tables = step_tables(settings)
        self.tables = tables
        self.config = settings.config
        # The settings as attributes too: baselines and scripts read env.unwrapped.dt etc.
        self.plant, self.dt, self.u_max = settings.plant, settings.dt, settings.u_max
        self.obs_scale, self.e_scale, self.r_u = settings.obs_scale, settings.e_scale, settings.r_u
        self.c_max, self.divergence_bound = settings.c_max, settings.divergence_bound
        self.divergence_penalty = settings.divergence_penalty
        self.x0_range, self.sigma0_range = settings.x0_range, settings.sigma0_range
        self.random_mode0 = settings.random_mode0
        self.y_h_range, self.rate_scale_range = settings.y_h_range, settings.rate_scale_range
        self.sim = tables.sim
        p = self.plant.n_inputs
        self.action_space = spaces.Box(-1.0, 1.0, shape=(p,), dtype=np.float32)
        self.observation_space = spaces.Box(tables.obs_low, tables.obs_high, dtype=np.float32)

        # Hot-path copies of the tables (attribute reads of a local object are the cheapest).
        sim = self.sim
        self._p = p
        self._a_shape = (p,)
        self._out, self._out_F = tables.out, tables.out_F
        self._k_obs, self._mode0 = tables.obs_dim, tables.mode_start
        self._rows = dict(tables.rows)  # a plain dict: the env pickles (a mappingproxy does not)
        self._obs_low, self._obs_high = tables.obs_low, tables.obs_high
        self._n_s, self._n_xbar = tables.n_s, tables.n_x_bar
        self._u_sl, self._d_sl = sim.u_slice, sim.d_slice
        e_sl = tables.rows["e"]
        self._e_r = slice(sim.n_s + e_sl.start, sim.n_s + e_sl.stop)
        self._inv_e2, self._inv_u2 = tables.inv_e2, tables.inv_u2
        self._s: FloatArray | None = None
        self._terminated = False
        self._history: dict[str, list[Any]] = {}

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode (see Starting State). ``options``: None or ``{}``; the env takes no options,
        so any key raises ValueError (domain randomization is set by the constructor's keywords)."""
        if options is not None:
            if not isinstance(options, dict):
                raise TypeError(f"options: expected a dict or None, got {type(options).__name__}")
            _checks.check_keys("options", options, ())
        super().reset(seed=seed)
        plant, sim = self.plant, self.sim
        start = draw_episode_starts([self.np_random], self.settings)
        self.Pi = start.generator_matrix(0, plant)
        self.chain = ModeChain(self.Pi, start.chain_rngs[0], int(start.mode0[0]))
        self.disturbance.reset(start.dist_rngs[0], plant.n_d, self.dt)
        s = start.states(sim)[0]
        self._y_h = start.y_h[0]
        self._s = s
        self._k = 0
        self._terminated = False
        Y = self._out[self.chain.mode] @ s
        info = self._info_from(Y, s, self.chain.mode, np.zeros(plant.n_inputs), 0, 0.0)
        if self.render_mode is not None:
            self._history = {k: [] for k in ("t", "y", "y_h", "u", "mode")}
            self._record(info)
        return self._obs_from(Y, self.chain.mode, False), info

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        if self._s is None:  # before the first reset, or after a termination (then _terminated)
            if self._terminated:
                raise RuntimeError("MJSISMEnv: the episode terminated (diverged); call reset() "
                                   "before stepping again")
            raise RuntimeError("MJSISMEnv: call reset() before step()")
        # Scalar work in plain Python: for a handful of numbers it is several times cheaper than
        # numpy's per-call overhead, and env.step is the hot path of every RL run.
        if type(action) is np.ndarray and action.shape == self._a_shape and action.dtype.kind == "f":
            a_list = action.tolist()
        else:
            a_list = self._action_list(action)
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
            self._terminated, self._s = True, None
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
    def _action_list(self, action: Any) -> list[float]:
        """The entries of an action that is not a float array of shape (p,), checked."""
        p = self._p
        what = f"action: expected a numeric array of shape ({p},), got {action!r}"
        try:
            a = np.asarray(action)
        except (TypeError, ValueError) as exc:  # ragged sequences
            raise TypeError(what) from exc
        if a.dtype.kind not in "iuf":  # strings, None (object), bools
            raise TypeError(f"{what} ({type(action).__name__})")
        if a.shape != self._a_shape and not (a.size == p and a.ndim <= 1):
            raise ValueError(f"action: expected shape ({p},), got {np.shape(action)}")
        return list(a.astype(np.float64).reshape(p).tolist())

    def _output_maps(self) -> FloatArray:
        """Per-mode linear maps ``Y = out[mode] @ s`` of the augmented simulator state.

        ``Y`` stacks the observation (mode entries excluded), y, e, h and y_d, so one small product
        per step gives everything the observation, the reward and the info need
        (``self.tables.out``, read-only; see :class:`~mjs_env.tables.StepTables`).
        """
        return self.tables.out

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
