"""Continuous-time Markovian jump linear plant with mismatched disturbances.

The model is equations (1)-(5) of Shen, Zhang and Yi (2021)::

    x'     = A_i x + B_i u + C_i h + C_d,i d          (1)
    y      = D_i x
    y_d    = D_d,i x + E_d,i d
    h      = V_i sigma,   sigma' = W_i sigma          (3)
    x_bar  = [x; integral of (y - y_h)]               (4)

where ``i = r_t`` is a continuous-time Markov chain with generator ``Pi``. All per-mode matrices are
stored stacked with a leading mode axis, e.g. ``A`` has shape ``(N, n, n)``. The plant knows nothing of
Gymnasium, of controllers or of agents.

References
----------
H. Shen, X. Zhang, Y. Yi, "Integral Sliding Mode Anti-Disturbance Control for Markovian Jump Systems
with Mismatched Disturbances", Electronics 10(9):1075, 2021.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = ["MJSPlant", "paper_plant", "plant_key", "validate_generator", "stationary_distribution"]

# Tolerance on the row sums of a generator, relative to the largest rate in the row.
_GENERATOR_RTOL = 1e-9


def _as_stack(name: str, value: ArrayLike, n_modes: int | None) -> FloatArray:
    """Return ``value`` as a finite float array of shape (N, rows, cols), naming ``name`` on error."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected a numeric array, got {type(value).__name__}") from exc
    if arr.ndim == 2 and n_modes is not None:
        # One matrix for every mode.
        arr = np.broadcast_to(arr, (n_modes, *arr.shape)).copy()
    if arr.ndim != 3:
        raise ValueError(
            f"{name}: expected a stack of matrices of shape (N, rows, cols), got shape {arr.shape}"
        )
    if n_modes is not None and arr.shape[0] != n_modes:
        raise ValueError(f"{name}: expected {n_modes} modes (leading axis), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every entry must be finite, found non-finite values")
    arr.setflags(write=False)
    return arr


def _check_shape(name: str, arr: FloatArray, expected: tuple[int, ...]) -> None:
    if arr.shape != expected:
        raise ValueError(f"{name}: expected shape {expected}, got {arr.shape}")


def validate_generator(Pi: ArrayLike, name: str = "Pi") -> FloatArray:
    """Check that ``Pi`` is the generator (transition-rate matrix) of a continuous-time Markov chain.

    Parameters
    ----------
    Pi : array_like, shape (N, N)
        Candidate generator: off-diagonal rates ``pi_ij >= 0`` and rows summing to zero.
    name : str
        Name used in error messages.

    Returns
    -------
    Pi : ndarray, shape (N, N)
        A read-only float copy.

    Raises
    ------
    ValueError
        If ``Pi`` is not square, has non-finite entries, a negative off-diagonal rate, or a row whose
        sum is not zero.
    """
    P = np.array(Pi, dtype=np.float64)
    if P.ndim != 2 or P.shape[0] != P.shape[1] or P.shape[0] < 1:
        raise ValueError(f"{name}: expected a square (N, N) generator, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError(f"{name}: every rate must be finite, found non-finite values")
    off = P - np.diag(np.diag(P))
    if np.any(off < 0):
        i, j = np.argwhere(off < 0)[0]
        raise ValueError(
            f"{name}: off-diagonal rates must be >= 0, got {name}[{i},{j}] = {float(P[i, j])!r}"
        )
    sums = P.sum(axis=1)
    scale = np.maximum(np.abs(P).max(axis=1), 1.0)
    bad = np.abs(sums) > _GENERATOR_RTOL * scale
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(f"{name}: every row must sum to zero, row {i} sums to {float(sums[i])!r}")
    P.setflags(write=False)
    return P


def stationary_distribution(Pi: ArrayLike) -> FloatArray:
    """Stationary distribution ``p`` of the chain with generator ``Pi``: ``p Pi = 0``, ``sum(p) = 1``.

    Solved as a least-squares system, which is exact for an irreducible chain.
    """
    P = validate_generator(Pi)
    n = P.shape[0]
    lhs = np.vstack([P.T, np.ones((1, n))])
    rhs = np.zeros(n + 1)
    rhs[-1] = 1.0
    p, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return np.asarray(p, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class MJSPlant:
    """Immutable, validated Markovian jump linear system with mismatched disturbances.

    Shapes use ``N`` modes, ``n`` states, ``p`` inputs, ``p_h`` exosystem-disturbance channels,
    ``p_d`` bounded-disturbance channels, ``n_y`` tracked outputs, ``n_d`` measured outputs and ``q``
    exosystem states.

    Parameters
    ----------
    A : (N, n, n)      state matrices A_i.
    B : (N, n, p)      input matrices B_i.
    C : (N, n, p_h)    exosystem-disturbance input matrices C_i (h enters through C_i).
    C_d : (N, n, p_d)  bounded-disturbance input matrices C_d,i.
    D : (N, n_y, n)    tracked-output matrices D_i (y = D_i x).
    D_d : (N, n_d, n)  measured-output matrices D_d,i.
    E_d : (N, n_d, p_d) feedthrough of d into the measured output.
    W : (N, q, q)      exosystem dynamics W_i (sigma' = W_i sigma).
    V : (N, p_h, q)    exosystem output V_i (h = V_i sigma).
    Pi : (N, N)        generator of the mode chain.
    x0 : (n,)          nominal initial state.
    sigma0 : (q,)      nominal initial exosystem state.
    mode0 : int        nominal initial mode (0-based).
    y_h : (n_y,)       nominal reference.

    A 2-D array for a per-mode matrix is taken as the same matrix in every mode.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    C_d: FloatArray
    D: FloatArray
    D_d: FloatArray
    E_d: FloatArray
    W: FloatArray
    V: FloatArray
    Pi: FloatArray
    x0: FloatArray
    sigma0: FloatArray
    mode0: int = 0
    y_h: FloatArray = field(default_factory=lambda: np.zeros(1))

    def __post_init__(self) -> None:
        A = _as_stack("A", self.A, None)
        N, n, n2 = A.shape
        if n != n2:
            raise ValueError(f"A: expected square matrices (N, n, n), got shape {A.shape}")
        if n < 1:
            raise ValueError("A: the state dimension n must be at least 1")
        stacks = {
            name: _as_stack(name, getattr(self, name), N)
            for name in ("B", "C", "C_d", "D", "D_d", "E_d", "W", "V")
        }
        B, C, C_d = stacks["B"], stacks["C"], stacks["C_d"]
        D, D_d, E_d = stacks["D"], stacks["D_d"], stacks["E_d"]
        W, V = stacks["W"], stacks["V"]
        p, p_h, p_d = B.shape[2], C.shape[2], C_d.shape[2]
        n_y, n_d, q = D.shape[1], D_d.shape[1], W.shape[1]
        _check_shape("B", B, (N, n, p))
        _check_shape("C", C, (N, n, p_h))
        _check_shape("C_d", C_d, (N, n, p_d))
        _check_shape("D", D, (N, n_y, n))
        _check_shape("D_d", D_d, (N, n_d, n))
        _check_shape("E_d", E_d, (N, n_d, p_d))
        _check_shape("W", W, (N, q, q))
        _check_shape("V", V, (N, p_h, q))
        Pi = validate_generator(self.Pi)
        if Pi.shape != (N, N):
            raise ValueError(
                f"Pi: expected shape ({N}, {N}) to match the {N} modes of A, got {Pi.shape}"
            )
        x0 = _as_vector("x0", self.x0, n)
        sigma0 = _as_vector("sigma0", self.sigma0, q)
        y_h = _as_vector("y_h", self.y_h, n_y)
        mode0 = self.mode0
        if isinstance(mode0, bool) or not isinstance(mode0, (int, np.integer)):
            raise TypeError(f"mode0: expected an int in [0, {N}), got {mode0!r}")
        if not 0 <= int(mode0) < N:
            raise ValueError(f"mode0: expected an int in [0, {N}), got {mode0!r}")
        for name, value in {**stacks, "A": A, "Pi": Pi, "x0": x0, "sigma0": sigma0,
                            "y_h": y_h, "mode0": int(mode0)}.items():
            object.__setattr__(self, name, value)

    # ----------------------------------------------------------------- sizes
    @property
    def n_modes(self) -> int:
        """Number of modes N."""
        return int(self.A.shape[0])

    @property
    def n_states(self) -> int:
        """Plant state dimension n."""
        return int(self.A.shape[1])

    @property
    def n_inputs(self) -> int:
        """Control input dimension p."""
        return int(self.B.shape[2])

    @property
    def n_outputs(self) -> int:
        """Tracked output dimension n_y (also the size of the error integral)."""
        return int(self.D.shape[1])

    @property
    def n_exo(self) -> int:
        """Exosystem state dimension q."""
        return int(self.W.shape[1])

    @property
    def n_h(self) -> int:
        """Dimension p_h of the exosystem disturbance h."""
        return int(self.C.shape[2])

    @property
    def n_d(self) -> int:
        """Dimension p_d of the bounded disturbance d."""
        return int(self.C_d.shape[2])

    @property
    def n_aug(self) -> int:
        """Augmented state dimension n + n_y of x_bar."""
        return self.n_states + self.n_outputs

    # ------------------------------------------------- augmented system (5)
    @property
    def A_bar(self) -> FloatArray:
        """A-bar_i = [[A_i, 0], [D_i, 0]] (ERRATA 1: the printed C_i is D_i), shape (N, n+n_y, n+n_y)."""
        N, n, ny = self.n_modes, self.n_states, self.n_outputs
        out = np.zeros((N, n + ny, n + ny))
        out[:, :n, :n] = self.A
        out[:, n:, :n] = self.D
        return out

    @property
    def B_bar(self) -> FloatArray:
        """B-bar_i = [B_i; 0], shape (N, n+n_y, p)."""
        return self._pad_rows(self.B)

    @property
    def C_bar(self) -> FloatArray:
        """C-bar_i = [C_i; 0], shape (N, n+n_y, p_h)."""
        return self._pad_rows(self.C)

    @property
    def C_d_bar(self) -> FloatArray:
        """C-bar_d,i = [C_d,i; 0], shape (N, n+n_y, p_d)."""
        return self._pad_rows(self.C_d)

    @property
    def H_bar(self) -> FloatArray:
        """H-bar_i = [0; -I], the reference input of (5), shape (N, n+n_y, n_y)."""
        N, n, ny = self.n_modes, self.n_states, self.n_outputs
        out = np.zeros((N, n + ny, ny))
        out[:, n:, :] = -np.eye(ny)
        return out

    @property
    def D_bar(self) -> FloatArray:
        """D-bar_i = [D_i, 0], shape (N, n_y, n+n_y)."""
        return self._pad_cols(self.D)

    @property
    def D_d_bar(self) -> FloatArray:
        """D-bar_d,i = [D_d,i, 0], shape (N, n_d, n+n_y)."""
        return self._pad_cols(self.D_d)

    def _pad_rows(self, M: FloatArray) -> FloatArray:
        return np.concatenate([M, np.zeros((self.n_modes, self.n_outputs, M.shape[2]))], axis=1)

    def _pad_cols(self, M: FloatArray) -> FloatArray:
        return np.concatenate([M, np.zeros((self.n_modes, M.shape[1], self.n_outputs))], axis=2)

    # ------------------------------------------------------------ utilities
    def replace(self, **changes: object) -> MJSPlant:
        """Return a validated copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def stationary_distribution(self) -> FloatArray:
        """Long-run occupation probabilities of the modes."""
        return stationary_distribution(self.Pi)

    def steady_state(self, mode: int, y_h: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """Equilibrium ``(x_ss, u_ss)`` of mode ``mode`` with ``D x_ss = y_h`` and no disturbance.

        Solves ``[[A, B], [D, 0]] [x; u] = [0; y_h]`` in the least-squares sense (exact when the
        matrix is square and invertible, as for the paper's plant).
        """
        i = self._mode_index(mode)
        yh = self.y_h if y_h is None else _as_vector("y_h", y_h, self.n_outputs)
        n, p = self.n_states, self.n_inputs
        M = np.block([[self.A[i], self.B[i]], [self.D[i], np.zeros((self.n_outputs, p))]])
        rhs = np.concatenate([np.zeros(n), yh])
        sol, *_ = np.linalg.lstsq(M, rhs, rcond=None)
        return sol[:n], sol[n:]

    def _mode_index(self, mode: int) -> int:
        if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)):
            raise TypeError(f"mode: expected an int in [0, {self.n_modes}), got {mode!r}")
        if not 0 <= int(mode) < self.n_modes:
            raise ValueError(f"mode: expected an int in [0, {self.n_modes}), got {mode!r}")
        return int(mode)


def _as_vector(name: str, value: ArrayLike, size: int) -> FloatArray:
    try:
        arr = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected a numeric vector, got {type(value).__name__}") from exc
    if arr.shape != (size,):
        raise ValueError(f"{name}: expected shape ({size},), got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every entry must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


# Values of Section 6 that the paper omits (ERRATA 17) are our choices, documented here and in
# docs/plant.md: a bounded disturbance entering the attitude-rate and pitch channels, not in the range of
# B_i (so it is mismatched), and a measured output equal to x_1 plus a small direct feedthrough of d.
PAPER_C_D = np.array([[[0.2], [0.0], [0.5], [0.0]], [[0.2], [0.0], [0.5], [0.0]]])
PAPER_D_D = np.array([[[1.0, 0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0, 0.0]]])
PAPER_E_D = np.array([[[0.1]], [[0.1]]])


def paper_plant(
    C_d: ArrayLike | None = None,
    D_d: ArrayLike | None = None,
    E_d: ArrayLike | None = None,
    y_h: float = 30.0,
) -> MJSPlant:
    """The two-mode aircraft-like plant of Section 6 of Shen, Zhang and Yi (2021).

    Parameters
    ----------
    C_d, D_d, E_d : array_like, optional
        The bounded-disturbance matrices, which the paper does not give (ERRATA 17). Defaults are our
        choice: ``C_d,i = [0.2, 0, 0.5, 0]^T``, ``D_d,i = [1, 0, 0, 0]``, ``E_d,i = 0.1`` in both modes.
    y_h : float
        Reference for the output, 30 in the paper.

    Returns
    -------
    MJSPlant
        With the paper's ``x(0) = [20, -20, 40, -20]``, ``sigma(0) = [0.04, 0.98]``, initial mode 1
        (index 0) and ``Pi = [[-2, 2], [0.9, -0.9]]``.
    """
    A = np.array(
        [
            [
                [-0.0605, 32.37, 0.0, 1.0],
                [-0.00014, -1.475, 1.0, 0.0],
                [-0.0111, -34.72, -2.793, 0.0],
                [0.0, 0.0, 1.0, 0.0],
            ],
            [
                [-0.0088, -0.21, 0.0, -0.409],
                [-0.0915, -0.5917, 1.2, 0.0],
                [-0.0294, -2.5464, 0.897, 0.0],
                [0.0, 0.0, 1.0, 0.0],
            ],
        ]
    )
    B = np.array([[[0.0], [-0.1064], [-33.8], [0.0]], [[0.1], [-0.1011], [-7.7037], [0.1]]])
    C = np.array([[[0.1], [0.0], [-3.0], [0.1]], [[1.0], [0.1], [1.3], [0.1]]])
    D = np.array([[[1.0, 1.0, 1.0, 1.0]], [[1.0, 0.1, 1.3, 2.0]]])
    W = np.array([[[0.0, 6.0], [-6.0, -0.3]], [[0.0, 5.0], [-5.0, -0.1]]])
    V = np.array([[[3.0, 0.0]], [[0.1, 0.0]]])
    Pi = np.array([[-2.0, 2.0], [0.9, -0.9]])
    return MJSPlant(
        A=A,
        B=B,
        C=C,
        C_d=np.asarray(PAPER_C_D if C_d is None else C_d, dtype=np.float64),
        D=D,
        D_d=np.asarray(PAPER_D_D if D_d is None else D_d, dtype=np.float64),
        E_d=np.asarray(PAPER_E_D if E_d is None else E_d, dtype=np.float64),
        W=W,
        V=V,
        Pi=Pi,
        x0=np.array([20.0, -20.0, 40.0, -20.0]),
        sigma0=np.array([0.04, 0.98]),
        mode0=0,
        y_h=np.array([float(y_h)]),
    )


def plant_key(plant: MJSPlant, fields: Sequence[str] | None = None) -> str:
    """Content key of ``plant``: the sha256 (hex) of each field's name, shape and float64 bytes.

    Two plants with equal ``fields`` (default: every field, initial conditions, reference and
    ``mode0`` included) get the same key in any process, whatever their identity: the one key of
    "same plant", on which designs are cached and runs are matched to their training plant.
    """
    if not isinstance(plant, MJSPlant):
        raise TypeError(f"plant: expected an MJSPlant, got {type(plant).__name__}")
    names = [f.name for f in dataclasses.fields(MJSPlant)] if fields is None else list(fields)
    digest = hashlib.sha256()
    for name in names:
        value = np.ascontiguousarray(np.asarray(getattr(plant, name), dtype=np.float64))
        digest.update(f"{name}{value.shape}".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()
