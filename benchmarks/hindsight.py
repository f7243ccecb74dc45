"""The clairvoyant reference ``hindsight``: the optimal input of an episode whose future is known.

The env's switching signal, bounded disturbance ``d`` and exosystem state ``sigma`` never depend on the
actions (docs/plant.md), so for one seed the whole episode is fixed except the input. With the held
input ``u_k`` over step ``k`` and the exact step map of the env's simulator (split at the step's jump
instants), the simulated state ``z = [x, xi, sigma]`` obeys

    z_{k+1} = Phi_k z_k + Gamma_u,k u_k + c_k,      c_k = Gamma_d,k d_k + Gamma_yh,k y_h,

and the error at the end of step ``k`` is ``e_{k+1} = D_{r_{k+1}} x_{k+1} - y_h``: affine in the input
sequence. The episode's *unclipped* cost

    J(u) = sum_{k=1..K} dt ((|e_k| / e_scale)^2 + r_u (|u_{k-1}| / u_max)^2),      |u_k| <= u_max

(the env's per-step cost without the cap ``c_max``) is then a convex quadratic over a box: one QP per
episode, solved here in its sparse form (inputs and states as variables, the dynamics as equality
constraints; banded, so the interior-point solver Clarabel takes a fraction of a second for 1000 steps).

Its optimum is a lower bound on the unclipped cost of every policy, causal or not, on that episode:
any policy's applied inputs satisfy the box and give the same affine error. The env's (clipped) cost of
the hindsight inputs is at most the optimum and equals it when no step reaches ``c_max``. The gap between
a causal policy and ``hindsight`` is its design gap (policy / best causal) times the information gap (best
causal / hindsight); only the second is the price of not knowing the future (DESIGN-NOTES 8;
``mjs-ism compare --gap``, :mod:`benchmarks.compare.gap`). The model is
the env's own plant (the perturbed one in ``perturbed-plant``), so the bound holds for the env as run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import clarabel
import gymnasium as gym
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from mjs_env.env import MJSISMEnv
from mjs_env.protocol import MAX_EPISODE_STEPS
from mjs_env.settings import EnvConfig

__all__ = ["EpisodeProblem", "HindsightError", "HindsightPolicy", "episode_problem", "solve_episode"]

FloatArray = NDArray[np.float64]


class HindsightError(RuntimeError):
    """The clairvoyant QP could not be solved, or the policy is used out of step with its episode.

    Attributes
    ----------
    seed : int or None
        The episode's seed.
    status : str
        The solver status, or what went wrong.
    """

    def __init__(self, message: str, seed: int | None = None, status: str = "") -> None:
        super().__init__(message)
        self.seed = seed
        self.status = status


@dataclass(eq=False)
class EpisodeProblem:
    """The affine episode model: per step, ``z_{k+1} = Phi[k] z_k + G_u[k] a_k + c[k]`` with ``a_k =
    u_k / u_max`` and the error ``e_{k+1} = E[k] z_{k+1} - y_h``.

    Attributes
    ----------
    z0 : (n_z,) initial ``[x, xi, sigma]``.
    Phi : (K, n_z, n_z), G_u : (K, n_z, p) (input in normalized units), c : (K, n_z).
    E : (K, n_y, n_z) error map at the end of each step (mode after the step).
    y_h : (n_y,) reference.
    modes : (K + 1,) mode at t_k; jumps : (K,) jumps in step k (``t_k < t <= t_{k+1}``).
    jump_times, jump_modes : (J,) every jump instant in (0, K dt] and the mode entered there.
    d : (K, p_d) bounded disturbance held over step k; ``sigma(0)`` is ``z0[n + n_y:]``.
    dt, e_scale, r_u, u_max, c_max : the env's cost parameters.
    """

    z0: FloatArray
    Phi: FloatArray
    G_u: FloatArray
    c: FloatArray
    E: FloatArray
    y_h: FloatArray
    modes: NDArray[np.int64]
    jumps: NDArray[np.int64]
    jump_times: FloatArray
    jump_modes: NDArray[np.int64]
    d: FloatArray
    dt: float
    e_scale: float
    r_u: float
    u_max: float
    c_max: float

    @property
    def horizon(self) -> int:
        return int(self.Phi.shape[0])

    def simulate(self, a: FloatArray) -> tuple[FloatArray, FloatArray]:
        """States ``z_1..z_K`` and errors ``e_1..e_K`` for normalized inputs ``a`` of shape (K, p)."""
        K = self.horizon
        a = np.asarray(a, dtype=np.float64).reshape(K, -1)
        z = self.z0.copy()
        Z = np.empty((K, z.size))
        for k in range(K):
            z = self.Phi[k] @ z + self.G_u[k] @ a[k] + self.c[k]
            Z[k] = z
        e = np.einsum("kij,kj->ki", self.E, Z) - self.y_h
        return Z, e

    def step_costs(self, a: FloatArray) -> FloatArray:
        """Unclipped per-step costs ``(|e_k| / e_scale)^2 + r_u |a_{k-1}|^2`` (not times dt)."""
        a = np.asarray(a, dtype=np.float64).reshape(self.horizon, -1)
        _, e = self.simulate(a)
        return np.sum(e**2, axis=1) / self.e_scale**2 + self.r_u * np.sum(a**2, axis=1)

    def cost(self, a: FloatArray) -> float:
        """The unclipped episode cost ``J`` of normalized inputs ``a``."""
        return float(np.sum(self.step_costs(a)) * self.dt)


def _horizon(env: gym.Env[Any, Any]) -> int:
    """The time limit of a ``gym.make`` env (its TimeLimit wrapper), else the registered default."""
    e: Any = env
    while e is not None:
        if isinstance(e, gym.wrappers.TimeLimit):
            return int(e._max_episode_steps)
        e = getattr(e, "env", None)
    return MAX_EPISODE_STEPS


def episode_problem(env: gym.Env[Any, Any], seed: int, horizon: int | None = None) -> EpisodeProblem:
    """Reset ``env`` with ``seed`` and read the episode's future from it: the mode path with the jump
    instants (the env's chain, drawn lazily from its own stream), ``d`` (the env's disturbance object)
    and ``sigma(0)``, ``x(0)``, ``y_h`` (the reset info). The env is reset but never stepped; its chain
    and disturbance are consumed, so it must be private to the caller.
    """
    base: Any = env.unwrapped
    if not isinstance(base, MJSISMEnv):
        raise TypeError(f"env: expected an MJS-ISM-v0 env, got {type(base).__name__}")
    K = _horizon(env) if horizon is None else int(horizon)
    _, info = env.reset(seed=int(seed))
    sim, chain, dist = base.sim, base.chain, base.disturbance
    n_z, dt = sim.n_z, float(base.dt)
    plant = base.plant
    z0 = np.concatenate([np.asarray(info["x_bar"], dtype=np.float64),
                         np.asarray(info["sigma"], dtype=np.float64)])
    y_h = np.asarray(info["y_h"], dtype=np.float64).copy()
    eye = np.eye(sim.n_s)
    Phi = np.empty((K, n_z, n_z))
    G_u = np.empty((K, n_z, plant.n_inputs))
    c = np.empty((K, n_z))
    E = np.zeros((K, plant.n_outputs, n_z))
    modes = np.empty(K + 1, dtype=np.int64)
    jumps = np.empty(K, dtype=np.int64)
    d = np.empty((K, plant.n_d))
    jump_times: list[float] = []
    jump_modes: list[int] = []
    modes[0] = chain.mode
    for k in range(K):
        # The step map of the augmented s = [z, u, d, y_h]: the env's propagation (JumpSimulator.
        # step_augmented: the same test for a jump in the interval, the same split at the jump
        # instants), applied to the identity, with the jump instants recorded on the way.
        t, t_end = k * dt, (k + 1) * dt
        M = sim.F[chain.mode]
        jumps[k] = 0
        if chain.next_time <= t_end:
            M = eye
            while chain.next_time <= t_end:
                t_jump = chain.next_time
                M = sim.propagate_augmented(M, chain.mode, t_jump - t)
                t, new_mode = chain.jump()
                jump_times.append(t)
                jump_modes.append(new_mode)
                jumps[k] += 1
            M = sim.propagate_augmented(M, chain.mode, t_end - t)
        d[k] = dist.value(k)
        Phi[k] = M[:n_z, :n_z]
        G_u[k] = M[:n_z, sim.u_slice] * base.u_max
        c[k] = M[:n_z, sim.d_slice] @ d[k] + M[:n_z, sim.y_h_slice] @ y_h
        modes[k + 1] = chain.mode
        E[k][:, sim.x_slice] = plant.D[chain.mode]
    return EpisodeProblem(z0=z0, Phi=Phi, G_u=G_u, c=c, E=E, y_h=y_h, modes=modes, jumps=jumps,
                          jump_times=np.array(jump_times), jump_modes=np.array(jump_modes, dtype=np.int64),
                          d=d, dt=dt, e_scale=float(base.e_scale), r_u=float(base.r_u),
                          u_max=float(base.u_max), c_max=float(base.c_max))


def solve_episode(problem: EpisodeProblem, tol: float = 1e-10) -> tuple[FloatArray, dict[str, Any]]:
    """Minimize the unclipped cost over ``|a_k| <= 1``: the sparse QP, solved by Clarabel.

    Variables ``[a_0..a_{K-1}, z_1..z_K]``; objective ``J / dt`` (the sum of per-step costs, which keeps
    its scale independent of ``dt``); the dynamics as equalities; the box as two inequalities per input.

    Returns
    -------
    a : (K, p) optimal normalized inputs (clipped to [-1, 1] against the solver's last digits).
    info : dict
        ``objective`` (``J(a)`` recomputed by forward simulation), ``solver_objective`` (Clarabel's, same
        scale), ``status``, ``iterations``, ``solve_time`` (s).
    """
    P_ = problem
    K, n_z, p = P_.horizon, P_.Phi.shape[1], P_.G_u.shape[2]
    na, nzv = K * p, K * n_z
    w_e = 1.0 / P_.e_scale**2
    # Objective 1/2 x' P x + q' x: P = 2 blockdiag(r_u I, w_e E_k' E_k), q_z = -2 w_e E_k' y_h.
    Q = 2.0 * w_e * np.einsum("kij,kil->kjl", P_.E, P_.E)
    P_mat = sp.block_diag([sp.identity(na) * (2.0 * P_.r_u), sp.block_diag(list(Q))], format="csc")
    q = np.concatenate([np.zeros(na), (-2.0 * w_e * np.einsum("kij,i->kj", P_.E, P_.y_h)).reshape(-1)])
    const = K * w_e * float(P_.y_h @ P_.y_h)
    # Equalities z_{k+1} - Phi_k z_k - G_k a_k = c_k (+ Phi_0 z_0 for k = 0).
    A_za = sp.block_diag(list(-P_.G_u), format="csc")  # (K n_z, K p)
    A_zz = sp.identity(nzv, format="csc")
    if K > 1:  # -Phi_k one block below the diagonal: row block k, column block k - 1
        sub = sp.block_diag(list(-P_.Phi[1:]), format="csc")
        A_zz = A_zz + sp.bmat([[None, sp.csc_matrix((n_z, n_z))], [sub, None]], format="csc")
    b_eq = P_.c.copy()
    b_eq[0] += P_.Phi[0] @ P_.z0
    A_eq = sp.hstack([A_za, A_zz], format="csc")
    A_box = sp.hstack([sp.vstack([sp.identity(na), -sp.identity(na)]), sp.csc_matrix((2 * na, nzv))],
                      format="csc")
    A = sp.vstack([A_eq, A_box], format="csc")
    b = np.concatenate([b_eq.reshape(-1), np.ones(2 * na)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = tol
    settings.tol_ktratio = 1e-8
    settings.max_iter = 200
    cones = [clarabel.ZeroConeT(nzv), clarabel.NonnegativeConeT(2 * na)]
    t0 = time.perf_counter()
    solver = clarabel.DefaultSolver(sp.triu(P_mat, format="csc"), q, A, b, cones, settings)
    sol = solver.solve()
    elapsed = time.perf_counter() - t0
    status = str(sol.status)
    if "Solved" not in status:  # Solved or AlmostSolved
        raise HindsightError(f"hindsight QP over {K} steps: Clarabel status {status}", status=status)
    a = np.clip(np.asarray(sol.x[:na]).reshape(K, p), -1.0, 1.0)
    return a, {"objective": P_.cost(a), "solver_objective": (float(sol.obj_val) + const) * P_.dt,
               "status": status, "iterations": int(sol.iterations), "solve_time": elapsed}


class HindsightPolicy:
    """Plays back the clairvoyant optimum of the current episode (see the module docstring).

    Parameters
    ----------
    config : EnvConfig
        The env's configuration; used to check the observations the policy is fed against the episode it
        solved (the plant state of every step, when ``observation="state"``).

    Attributes
    ----------
    needs_episode_seed : bool
        True: the caller must call :meth:`begin_episode` with the episode's env factory and seed before
        the episode's first ``predict``.
    problem : EpisodeProblem or None
        The current episode's affine model.
    objective : float
        The QP optimum ``J*`` of the current episode (unclipped cost, a lower bound for every policy).
    solve_info : dict
        Solver status, iterations and times of the current episode.
    """

    needs_episode_seed = True
    name = "hindsight"

    def __init__(self, config: EnvConfig) -> None:
        if not isinstance(config, EnvConfig):
            raise TypeError(f"config: expected an mjs_env.EnvConfig (env.unwrapped.config), "
                            f"got {type(config).__name__}")
        self.config = config
        self.problem: EpisodeProblem | None = None
        self.objective = float("nan")
        self.solve_info: dict[str, Any] = {}
        self._a: FloatArray | None = None
        self._x: FloatArray | None = None
        self._k = 0
        self._seed: int | None = None

    def begin_episode(self, make_env: Callable[[], gym.Env[Any, Any]], seed: int) -> None:
        """Solve the episode ``make_env()`` gives when reset with ``seed`` (a private env, closed after)."""
        t0 = time.perf_counter()
        env = make_env()
        try:
            problem = episode_problem(env, seed)
        finally:
            env.close()
        t1 = time.perf_counter()
        a, info = solve_episode(problem)
        info["build_time"] = t1 - t0
        info["total_time"] = time.perf_counter() - t0
        Z, _ = problem.simulate(a)
        n = self.config.plant.n_states
        self._x = np.vstack([problem.z0[None, :n], Z[:, :n]])
        self.problem, self._a, self.solve_info = problem, a, info
        self.objective = float(info["objective"])
        self._k = 0
        self._seed = int(seed)

    def predict(self, observation: NDArray[Any], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], Any]:
        """The optimal action (``u / u_max``) of the next step of the episode begun last.

        ``observation`` is one observation (shape ``(k,)``) or a batch of one (``(1, k)``); with
        ``episode_start`` true the playback restarts at step 0. Raises :class:`HindsightError` before
        :meth:`begin_episode`, past the horizon, or when the observed plant state is not the one the
        solved episode predicts (a different seed or env).
        """
        if self._a is None or self._x is None:
            raise HindsightError("hindsight: call begin_episode(make_env, seed) before predict",
                                 status="no episode")
        obs = np.asarray(observation)
        batched = obs.ndim == 2
        if obs.ndim not in (1, 2) or (batched and obs.shape[0] != 1):
            raise ValueError(f"observation: expected shape ({self.config.obs_dim},) or (1, "
                             f"{self.config.obs_dim}) (one episode at a time), got {obs.shape}")
        if episode_start is not None and bool(np.any(episode_start)):
            self._k = 0
        k = self._k
        if k >= len(self._a):
            raise HindsightError(f"hindsight: step {k} is past the solved horizon of {len(self._a)} steps "
                                 f"(seed {self._seed})", seed=self._seed, status="past horizon")
        if self.config.observation == "state":
            x_obs = self.config.decode(obs.reshape(-1))["x"]
            x_pred = self._x[k]
            # Loose on purpose: the float32 observations and actions (6e-8 relative) make the played
            # path drift from the solved one by ~1e-6 over 1000 steps; another seed differs by O(0.1).
            if not np.all(np.abs(x_obs - x_pred) <= 1e-3 * (np.abs(x_pred) + 1.0)):
                raise HindsightError(f"hindsight: the observed state at step {k} is {x_obs.tolist()}, "
                                     f"the solved episode (seed {self._seed}) has {x_pred.tolist()}: not "
                                     "the same episode", seed=self._seed, status="out of step")
        self._k = k + 1
        action = self._a[k].astype(np.float32)
        return (action[None, :] if batched else action), state
