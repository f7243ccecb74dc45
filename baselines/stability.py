"""Mean-square stability tests for Markov jump linear systems (MJLS), continuous and sampled.

Continuous time: ``x' = A_r x`` with ``r`` a CTMC of generator ``Pi``. The second moments per mode,
``X_i(t) = E[x x^T 1{r_t = i}]``, obey ``X_i' = A_i X_i + X_i A_i^T + sum_j pi_ji X_j``; vectorized,
``vec(X)' = G vec(X)`` with ``G = blockdiag(A_i (+) A_i) + Pi^T (x) I``, where
``A (+) A = I (x) A + A (x) I`` is the Kronecker sum. The system is mean-square stable iff ``G`` is
Hurwitz [1, Thm 3.15].

Sampled: ``x_{k+1} = Phi_{r_k} x_k`` with ``r_k`` a DTMC of transition matrix ``P``. Then
``X_j(k+1) = sum_i p_ij Phi_i X_i Phi_i^T`` and the system is mean-square stable iff the spectral radius
of ``T = (P^T (x) I) blockdiag(Phi_i (x) Phi_i)`` is below one [2, Thm 3.9].

**The sampled-data approximation.** For the env (ZOH control every ``dt`` seconds, the mode chain in
continuous time) we use ``P = expm(Pi dt)`` and ``Phi_i`` the exact one-interval closed-loop transition
of mode ``i`` (:func:`closed_loop_sampled`). The sequence of modes at the sample instants is then exactly
a DTMC with matrix ``P``, so that part is exact. What is approximated is the inside of an interval: the
env switches the plant's dynamics at the jump instant (mid-interval) while the DTMC model keeps mode
``r_k`` for the whole interval and jumps at the next sample. A jump falls inside a given interval with
probability ``1 - exp(pi_ii dt)`` (about 2% at ``dt = 0.01`` for the paper plant) and then changes the
interval's transition by ``O(dt ||A_i - A_j||)``, so the error in ``T`` is
``O(|pi_ii| dt^2 max ||A_i - A_j||)`` per step: negligible next to a stability margin of order ``dt``
times a closed-loop decay rate, but not zero. The tests confirm the verdicts with Monte Carlo runs of the
exact jump simulator, which switches mid-interval.

References
----------
[1] O.L.V. Costa, M.D. Fragoso, M.G. Todorov, *Continuous-Time Markov Jump Linear Systems*, Springer 2013.
[2] O.L.V. Costa, M.D. Fragoso, R.P. Marques, *Discrete-Time Markov Jump Linear Systems*, Springer 2005.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import block_diag, expm
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigs

from baselines._plant_checks import as_gain_stack, as_generator, as_square_stack, check_dt, check_plant
from mjs_env.plant import MJSPlant

FloatArray = NDArray[np.float64]

__all__ = [
    "StabilityResult",
    "closed_loop_continuous",
    "closed_loop_sampled",
    "jump_probabilities",
    "ms_stability_continuous",
    "ms_stability_sampled",
    "second_moment_generator",
    "second_moment_operator",
    "zoh_augmented",
]

# Above this many second moments (N n^2) the dense eigenvalue problem (cubic cost) gives way to ARPACK on
# the sparse operator. The second-moment maps preserve the cone of PSD matrices, so their dominant
# eigenvalue (largest real part for G, largest modulus for T) is real (Krein-Rutman), which is the
# eigenvalue ARPACK's "LR"/"LM" modes converge to first.
DENSE_LIMIT = 400
# (A dense eigenvalue problem of N n^2 = 1500 takes seconds and is repeated inside the Riccati
# iterations: 60 modes stalled jump-lq for minutes. ARPACK on the sparse operator takes milliseconds.)


@dataclass(frozen=True)
class StabilityResult:
    """Verdict of a mean-square stability test.

    Attributes
    ----------
    stable : bool
        True iff mean-square stable.
    abscissa_or_radius : float
        Continuous: the spectral abscissa (largest real part) of the second-moment generator, stable iff
        < 0. Sampled: the spectral radius of the second-moment operator, stable iff < 1.
    kind : str
        ``"continuous"`` or ``"sampled"``.
    """

    stable: bool
    abscissa_or_radius: float
    kind: str

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {"stable": self.stable, "abscissa_or_radius": self.abscissa_or_radius, "kind": self.kind}


def second_moment_generator(A_cl: ArrayLike, Pi: ArrayLike) -> FloatArray:
    """``G = blockdiag(A_i (+) A_i) + Pi^T (x) I_{n^2}``, shape (N n^2, N n^2)."""
    A = as_square_stack("A_cl", A_cl)
    N, n, _ = A.shape
    P = as_generator("Pi", Pi, N)
    eye = np.eye(n)
    blocks = [np.kron(eye, Ai) + np.kron(Ai, eye) for Ai in A]
    return np.asarray(block_diag(*blocks) + np.kron(P.T, np.eye(n * n)), dtype=np.float64)


def second_moment_operator(Phi_cl: ArrayLike, P: ArrayLike) -> FloatArray:
    """``T = (P^T (x) I_{n^2}) blockdiag(Phi_i (x) Phi_i)``, shape (N n^2, N n^2)."""
    Phi = as_square_stack("Phi_cl", Phi_cl)
    N, n, _ = Phi.shape
    Pm = _as_stochastic("P", P, N)
    blocks = [np.kron(Fi, Fi) for Fi in Phi]
    return np.asarray(np.kron(Pm.T, np.eye(n * n)) @ block_diag(*blocks), dtype=np.float64)


def _sparse_generator(A: FloatArray, P: FloatArray) -> sp.csr_matrix:
    N, n, _ = A.shape
    eye = sp.identity(n, format="csr")
    blocks = [sp.kron(eye, sp.csr_matrix(Ai)) + sp.kron(sp.csr_matrix(Ai), eye) for Ai in A]
    return sp.csr_matrix(sp.block_diag(blocks) + sp.kron(sp.csr_matrix(P.T), sp.identity(n * n)))


def _sparse_operator(Phi: FloatArray, P: FloatArray) -> sp.csr_matrix:
    N, n, _ = Phi.shape
    blocks = [sp.kron(sp.csr_matrix(Fi), sp.csr_matrix(Fi)) for Fi in Phi]
    return sp.csr_matrix(sp.kron(sp.csr_matrix(P.T), sp.identity(n * n)) @ sp.block_diag(blocks))


def _dominant(M: sp.csr_matrix, which: str) -> complex | None:
    try:
        vals = eigs(M, k=1, which=which, tol=1e-12, maxiter=20000, return_eigenvectors=False)
    except (ArpackNoConvergence, ArpackError):
        return None
    return complex(vals[0])


def ms_stability_continuous(A_cl: ArrayLike, Pi: ArrayLike, method: str = "auto") -> StabilityResult:
    """Mean-square stability of the continuous-time MJLS ``x' = A_cl[r] x``.

    Parameters
    ----------
    A_cl : array_like, shape (N, n, n)
        Closed-loop matrices per mode, e.g. ``A_bar_i + B_bar_i K_i``.
    Pi : array_like, shape (N, N)
        Generator of the mode chain.

    method : {"auto", "dense", "sparse"}
        Dense eigenvalues, or ARPACK on the sparse generator; "auto" picks sparse above
        ``DENSE_LIMIT`` second moments.

    Returns
    -------
    StabilityResult
        ``abscissa_or_radius`` is the largest real part of the eigenvalues of the second-moment
        generator (:func:`second_moment_generator`); the second moment decays like ``exp(abscissa t)``.
    """
    A = as_square_stack("A_cl", A_cl)
    P = as_generator("Pi", Pi, A.shape[0])
    method = _check_method(method)
    size = A.shape[0] * A.shape[1] ** 2
    if method == "sparse" or (method == "auto" and size > DENSE_LIMIT):
        lam = _dominant(_sparse_generator(A, P), "LR")
        if lam is not None:
            return StabilityResult(stable=lam.real < 0.0, abscissa_or_radius=lam.real, kind="continuous")
    G = second_moment_generator(A, P)
    abscissa = float(np.max(np.linalg.eigvals(G).real))
    return StabilityResult(stable=abscissa < 0.0, abscissa_or_radius=abscissa, kind="continuous")


def ms_stability_sampled(Phi_cl: ArrayLike, P: ArrayLike, method: str = "auto") -> StabilityResult:
    """Mean-square stability of the discrete-time MJLS ``x_{k+1} = Phi_cl[r_k] x_k``.

    Parameters
    ----------
    Phi_cl : array_like, shape (N, n, n)
        One-step closed-loop transition per mode (:func:`closed_loop_sampled`).
    P : array_like, shape (N, N)
        Transition probabilities of the sampled mode chain, ``expm(Pi dt)`` (:func:`jump_probabilities`).
        See the module docstring for what treating the env's mid-interval jumps this way approximates.
    method : {"auto", "dense", "sparse"}
        As in :func:`ms_stability_continuous`.

    Returns
    -------
    StabilityResult
        ``abscissa_or_radius`` is the spectral radius of the second-moment operator; the second moment
        shrinks by about that factor per step.
    """
    Phi = as_square_stack("Phi_cl", Phi_cl)
    Pm = _as_stochastic("P", P, Phi.shape[0])
    method = _check_method(method)
    if method == "sparse" or (method == "auto" and Phi.shape[0] * Phi.shape[1] ** 2 > DENSE_LIMIT):
        lam = _dominant(_sparse_operator(Phi, Pm), "LM")
        if lam is not None:
            return StabilityResult(stable=abs(lam) < 1.0, abscissa_or_radius=abs(lam), kind="sampled")
    T = second_moment_operator(Phi, Pm)
    radius = float(np.max(np.abs(np.linalg.eigvals(T))))
    return StabilityResult(stable=radius < 1.0, abscissa_or_radius=radius, kind="sampled")


def jump_probabilities(Pi: ArrayLike, dt: float) -> FloatArray:
    """Transition matrix ``expm(Pi dt)`` of the mode chain observed every ``dt`` seconds (exact)."""
    P = as_generator("Pi", Pi)
    out = np.asarray(expm(P * check_dt(dt)), dtype=np.float64)
    # Rounding can leave entries of order -1e-17; clip them and renormalize the rows.
    out = np.clip(out, 0.0, None)
    return np.asarray(out / out.sum(axis=1, keepdims=True), dtype=np.float64)


def zoh_augmented(plant: MJSPlant, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact ZOH discretization ``(A_d, B_d)`` of the augmented pair ``(A_bar_i, B_bar_i)`` of (5).

    ``[[A_d, B_d], [0, I]] = expm([[A_bar, B_bar], [0, 0]] dt)`` (Van Loan), per mode; shapes
    (N, n_aug, n_aug) and (N, n_aug, p). The reference and disturbance inputs are left out: they do not
    affect stability and enter the affine law separately.
    """
    check_plant(plant)
    h = check_dt(dt)
    Ab, Bb = plant.A_bar, plant.B_bar
    N, na, p = Bb.shape
    Ad = np.empty((N, na, na))
    Bd = np.empty((N, na, p))
    for i in range(N):
        big = np.zeros((na + p, na + p))
        big[:na, :na] = Ab[i]
        big[:na, na:] = Bb[i]
        E = expm(big * h)
        Ad[i], Bd[i] = E[:na, :na], E[:na, na:]
    return Ad, Bd


def closed_loop_continuous(plant: MJSPlant, K: ArrayLike) -> FloatArray:
    """``A_bar_i + B_bar_i K_i`` per mode for ``u = K_i x_bar``; K has shape (N, p, n_aug)."""
    check_plant(plant)
    Kg = as_gain_stack("K", K, (plant.n_modes, plant.n_inputs, plant.n_aug))
    return np.asarray(plant.A_bar + plant.B_bar @ Kg, dtype=np.float64)


def closed_loop_sampled(plant: MJSPlant, dt: float, K: ArrayLike) -> FloatArray:
    """Exact one-interval closed-loop transition ``A_d,i + B_d,i K_i`` with ``u = K_i x_bar`` held.

    Parameters
    ----------
    plant : MJSPlant
    dt : float
        Hold interval in seconds.
    K : array_like, shape (N, p, n_aug)
        Gains in the ``u = +K x_bar`` convention.

    Returns
    -------
    Phi_cl : ndarray, shape (N, n_aug, n_aug)
    """
    Ad, Bd = zoh_augmented(plant, dt)
    Kg = as_gain_stack("K", K, (plant.n_modes, plant.n_inputs, plant.n_aug))
    return np.asarray(Ad + Bd @ Kg, dtype=np.float64)


def _as_stochastic(name: str, value: ArrayLike, n_modes: int) -> FloatArray:
    try:
        P = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected a numeric (N, N) matrix, got {type(value).__name__}") from exc
    if P.shape != (n_modes, n_modes):
        raise ValueError(f"{name}: expected shape ({n_modes}, {n_modes}), got {P.shape}")
    if not np.all(np.isfinite(P)) or np.any(P < -1e-12):
        raise ValueError(f"{name}: expected finite non-negative transition probabilities, got {P.tolist()}")
    sums = P.sum(axis=1)
    if np.any(np.abs(sums - 1.0) > 1e-9):
        raise ValueError(f"{name}: every row must sum to one, got row sums {sums.tolist()}")
    return P


def _check_method(method: str) -> str:
    if method not in ("auto", "dense", "sparse"):
        raise ValueError(f"method: expected 'auto', 'dense' or 'sparse', got {method!r}")
    return method
