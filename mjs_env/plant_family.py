"""A seeded family of random plants of the paper's size: one stabilizable plant per seed.

``family_plant(seed)`` draws a two-mode jump plant with the sizes of Section 6 of the paper (``N = 2``
modes, ``n = 4`` states, ``p = 1`` input, ``n_y = 1`` tracked output, ``q = 2`` exosystem states, one
exosystem channel ``p_h = 1``, one bounded disturbance ``p_d = 1``, one measured output), so every
policy built for the paper's spaces runs on it. The same seed gives the same plant in any process
(the draw uses only ``numpy.random.default_rng`` seeded with the family tag and the seed); different
seeds give different plants. The seeds are the protocol's episode seeds (:data:`FAMILY_SEEDS`, the
union of the training, test and validation ranges), so training, model selection and scoring each
have their own plants.

Each mode is drawn and accepted only if (numpy only, no design):

* ``(A_i, B_i)`` is stabilizable, checked by the PBH test: for every eigenvalue ``lam`` of ``A_i``
  with ``Re lam >= -STABILITY_MARGIN``, the smallest singular value of ``[A_i - lam I, B_i]``,
  relative to the norm of that matrix, is at least :data:`PBH_TOL`;
* the augmented system of the error integral is stabilizable too (``[[A_i, B_i], [D_i, 0]]`` is well
  conditioned: no transmission zero at 0, so ``y = y_h`` has an equilibrium), and its steady-state
  input for the reference is at most :data:`U_SS_FRACTION` of the env's default actuator limit.

A draw that fails is rejected and the next draw of the same stream is tried (deterministically).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mjs_env.plant import MJSPlant
from mjs_env.protocol import SEED_RANGES

__all__ = ["FAMILY_SEEDS", "PBH_TOL", "U_SS_FRACTION", "family_plant", "pbh_margin", "stabilizable"]

FloatArray = NDArray[np.float64]

# Episode seeds with a plant: every protocol range (training, test, validation), [0, 3_000_000).
FAMILY_SEEDS = range(min(r.start for r in SEED_RANGES.values()), max(r.stop for r in SEED_RANGES.values()))
# Tag mixed into every stream, so the family's draws share no stream with the env's own.
_FAMILY_TAG = 0x5EED_FA11
PBH_TOL = 1e-2
STABILITY_MARGIN = 1e-6
U_SS_FRACTION = 0.5
_U_MAX = 100.0  # the env's default actuator limit (MJSISMEnv u_max)
_Y_H = 30.0  # the paper's reference
_MAX_DRAWS = 1000


def pbh_margin(A: FloatArray, B: FloatArray) -> float:
    """Smallest relative PBH margin of ``(A, B)`` over the eigenvalues with ``Re >= -STABILITY_MARGIN``.

    For each such eigenvalue ``lam``, ``sigma_min([A - lam I, B]) / ||[A - lam I, B]||_2``; the pair is
    stabilizable iff every one is positive. ``inf`` when ``A`` has no such eigenvalue (already stable).
    """
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A: expected a square matrix (n, n), got shape {A.shape}")
    if B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise ValueError(f"B: expected shape ({A.shape[0]}, p), got {B.shape}")
    n = A.shape[0]
    margin = np.inf
    for lam in np.linalg.eigvals(A):
        if lam.real < -STABILITY_MARGIN:
            continue
        M = np.hstack([A - lam * np.eye(n), B.astype(np.complex128)])
        s = np.linalg.svd(M, compute_uv=False)
        margin = min(margin, float(s[-1] / s[0]) if s[0] > 0 else 0.0)
    return float(margin)


def stabilizable(A: FloatArray, B: FloatArray, tol: float = PBH_TOL) -> bool:
    """Whether ``(A, B)`` passes the PBH stabilizability test with relative margin ``tol``."""
    return pbh_margin(A, B) >= tol


def _augmented(A: FloatArray, B: FloatArray, D: FloatArray) -> tuple[FloatArray, FloatArray]:
    n, ny = A.shape[0], D.shape[0]
    A_bar = np.block([[A, np.zeros((n, ny))], [D, np.zeros((ny, ny))]])
    B_bar = np.vstack([B, np.zeros((ny, B.shape[1]))])
    return A_bar, B_bar


def _mode_ok(A: FloatArray, B: FloatArray, D: FloatArray) -> bool:
    if not stabilizable(A, B):
        return False
    if not stabilizable(*_augmented(A, B, D)):
        return False
    M = np.block([[A, B], [D, np.zeros((1, 1))]])
    if np.linalg.cond(M) > 1e6:
        return False
    sol = np.linalg.solve(M, np.concatenate([np.zeros(A.shape[0]), [_Y_H]]))
    return bool(abs(sol[-1]) <= U_SS_FRACTION * _U_MAX)


def _draw_mode(rng: np.random.Generator) -> tuple[FloatArray, ...]:
    """One mode: ``A`` with a chosen spectrum (a real pair and a complex pair, in a random well
    conditioned basis), ``B``, ``C``, ``C_d``, ``D``, ``D_d``, ``W``, ``V`` at the paper's scales."""
    n = 4
    for _ in range(_MAX_DRAWS):
        T = rng.normal(size=(n, n))
        if np.linalg.cond(T) <= 20.0:
            break
    re = rng.uniform(-3.0, 0.5, size=3)  # real parts: some modes may be unstable
    im = rng.uniform(0.5, 6.0)
    J = np.zeros((n, n))
    J[0, 0], J[1, 1] = re[0], re[1]
    J[2:, 2:] = [[re[2], im], [-im, re[2]]]
    A = T @ J @ np.linalg.inv(T)
    B = rng.normal(size=(n, 1)) * rng.uniform(2.0, 20.0) / 2.0
    C = rng.normal(size=(n, 1))
    C_d = rng.normal(size=(n, 1)) * 0.3
    D = rng.normal(size=(1, n))
    D = D / np.linalg.norm(D) * rng.uniform(1.0, 3.0)
    D_d = rng.normal(size=(1, n))
    w = rng.uniform(3.0, 7.0)
    W = np.array([[0.0, w], [-w, -rng.uniform(0.0, 0.5)]])
    V = np.array([[rng.uniform(0.1, 3.0), 0.0]])
    return A, B, C, C_d, D, D_d, W, V


def _check_seed(seed: object) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed: expected an int in [{FAMILY_SEEDS.start}, {FAMILY_SEEDS.stop}), "
                        f"got {seed!r} ({type(seed).__name__})")
    if int(seed) not in FAMILY_SEEDS:
        raise ValueError(f"seed: expected an int in [{FAMILY_SEEDS.start}, {FAMILY_SEEDS.stop}) (the "
                         f"protocol's episode seeds), got {seed!r}")
    return int(seed)


def family_plant(seed: int) -> MJSPlant:
    """The plant of episode seed ``seed``: a random stabilizable two-mode plant of the paper's size.

    Parameters
    ----------
    seed : int
        An episode seed in :data:`FAMILY_SEEDS` (``[0, 3_000_000)``).

    Returns
    -------
    MJSPlant
        ``N = 2``, ``n = 4``, ``p = 1``, ``n_y = 1``, ``q = 2``, ``p_h = 1``, ``p_d = 1``; both modes pass
        the checks of the module docstring; ``Pi`` with exit rates in ``[0.5, 2.5]``; ``x(0)`` and
        ``sigma(0)`` of the paper's size; ``y_h = 30``; initial mode 0.

    Raises
    ------
    TypeError
        ``seed`` is not an int.
    ValueError
        ``seed`` is outside :data:`FAMILY_SEEDS`.
    RuntimeError
        No accepted draw in :data:`_MAX_DRAWS` tries (not seen on any seed tested).
    """
    s = _check_seed(seed)
    rng = np.random.default_rng([_FAMILY_TAG, s])
    modes = []
    for _ in range(2):
        for _ in range(_MAX_DRAWS):
            mode = _draw_mode(rng)
            if _mode_ok(mode[0], mode[1], mode[4]):
                modes.append(mode)
                break
        else:  # pragma: no cover - the acceptance rate is high
            raise RuntimeError(f"family_plant({s}): no stabilizable draw in {_MAX_DRAWS} tries")
    A, B, C, C_d, D, D_d, W, V = (np.stack(parts) for parts in zip(*modes, strict=True))
    rates = rng.uniform(0.5, 2.5, size=2)
    Pi = np.array([[-rates[0], rates[0]], [rates[1], -rates[1]]])
    x0 = rng.normal(size=4) * 20.0
    sigma0 = np.array([0.04, 0.98]) * rng.uniform(0.5, 2.0)
    E_d = np.full((2, 1, 1), 0.1)
    return MJSPlant(A=A, B=B, C=C, C_d=C_d, D=D, D_d=D_d, E_d=E_d, W=W, V=V, Pi=Pi, x0=x0,
                    sigma0=sigma0, mode0=0, y_h=np.array([_Y_H]))
