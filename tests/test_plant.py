"""The plant description: the paper's numbers, the augmented system (5) and validation errors."""

from __future__ import annotations

import numpy as np
import pytest

from mjs_env import MJSPlant, paper_plant, stationary_distribution, validate_generator


def _fields(plant: MJSPlant) -> dict[str, object]:
    names = ("A", "B", "C", "C_d", "D", "D_d", "E_d", "W", "V", "Pi", "x0", "sigma0", "mode0", "y_h")
    return {k: getattr(plant, k) for k in names}


def test_paper_numbers(plant: MJSPlant) -> None:
    assert plant.n_modes == 2 and plant.n_states == 4 and plant.n_inputs == 1
    assert plant.n_exo == 2 and plant.n_aug == 5
    assert plant.A[0, 0, 1] == 32.37 and plant.A[1, 1, 2] == 1.2
    assert plant.B[0, 2, 0] == -33.8 and plant.B[1, 2, 0] == -7.7037
    np.testing.assert_array_equal(plant.Pi, [[-2.0, 2.0], [0.9, -0.9]])
    np.testing.assert_array_equal(plant.x0, [20, -20, 40, -20])
    np.testing.assert_array_equal(plant.sigma0, [0.04, 0.98])
    assert plant.y_h[0] == 30.0 and plant.mode0 == 0


def test_augmented_system_uses_D_in_A_bar(plant: MJSPlant) -> None:
    # ERRATA 1: the bottom-left block of A-bar is D_i (e = D_i x - y_h), not C_i.
    Ab = plant.A_bar
    for i in range(2):
        np.testing.assert_array_equal(Ab[i, :4, :4], plant.A[i])
        np.testing.assert_array_equal(Ab[i, 4:, :4], plant.D[i])
        np.testing.assert_array_equal(Ab[i, :, 4:], 0.0)
    np.testing.assert_array_equal(plant.H_bar[0], [[0], [0], [0], [0], [-1]])
    np.testing.assert_array_equal(plant.B_bar[1, :4], plant.B[1])
    assert plant.B_bar[1, 4, 0] == 0.0
    np.testing.assert_array_equal(plant.D_bar[1], [[1.0, 0.1, 1.3, 2.0, 0.0]])


def test_steady_state_solves_equilibrium(plant: MJSPlant) -> None:
    for i in range(2):
        x, u = plant.steady_state(i)
        np.testing.assert_allclose(plant.A[i] @ x + plant.B[i] @ u, 0.0, atol=1e-10)
        np.testing.assert_allclose(plant.D[i] @ x, plant.y_h, atol=1e-10)
    # DESIGN-NOTES 1: the steady-state input changes sign between the modes.
    assert plant.steady_state(0)[1][0] < 0 < plant.steady_state(1)[1][0]


def test_stationary_distribution() -> None:
    p = stationary_distribution([[-2.0, 2.0], [0.9, -0.9]])
    np.testing.assert_allclose(p, [0.9 / 2.9, 2.0 / 2.9], rtol=1e-12)


def test_plant_is_immutable(plant: MJSPlant) -> None:
    with pytest.raises(ValueError):
        plant.A[0, 0, 0] = 1.0  # read-only array
    with pytest.raises(AttributeError):
        plant.A = plant.A  # type: ignore[misc]


def test_one_matrix_for_all_modes_is_broadcast(plant: MJSPlant) -> None:
    p = plant.replace(C_d=np.zeros((4, 1)))
    assert p.C_d.shape == (2, 4, 1)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("A", np.zeros((2, 4, 3)), r"A: expected square matrices \(N, n, n\), got shape \(2, 4, 3\)"),
        ("B", np.zeros((2, 3, 1)), r"B: expected shape \(2, 4, 1\), got \(2, 3, 1\)"),
        ("B", np.zeros((3, 4, 1)), r"B: expected 2 modes \(leading axis\), got shape \(3, 4, 1\)"),
        ("C", np.zeros(4), r"C: expected a stack of matrices of shape \(N, rows, cols\), got shape \(4,\)"),
        ("D", np.zeros((2, 1, 5)), r"D: expected shape \(2, 1, 4\), got \(2, 1, 5\)"),
        ("V", np.zeros((2, 1, 3)), r"V: expected shape \(2, 1, 2\), got \(2, 1, 3\)"),
        ("W", np.full((2, 2, 2), np.nan), r"W: every entry must be finite"),
        ("E_d", np.zeros((2, 1, 2)), r"E_d: expected shape \(2, 1, 1\), got \(2, 1, 2\)"),
        ("x0", np.zeros(3), r"x0: expected shape \(4,\), got \(3,\)"),
        ("sigma0", [np.inf, 0.0], r"sigma0: every entry must be finite"),
        ("Pi", [[-1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 0.0, 0.0]],
         r"Pi: expected shape \(2, 2\) to match the 2 modes of A, got \(3, 3\)"),
        ("Pi", [[1.0, -1.0], [0.9, -0.9]], r"Pi: off-diagonal rates must be >= 0, got Pi\[0,1\] = -1.0"),
        ("Pi", [[-2.0, 1.0], [0.9, -0.9]], r"Pi: every row must sum to zero, row 0 sums to -1.0"),
        ("Pi", [[-2.0, 2.0]], r"Pi: expected a square \(N, N\) generator, got shape \(1, 2\)"),
        ("mode0", 2, r"mode0: expected an int in \[0, 2\), got 2"),
        ("y_h", [1.0, 2.0], r"y_h: expected shape \(1,\), got \(2,\)"),
    ],
)
def test_validation_errors_name_the_field(
    plant: MJSPlant, field: str, value: object, match: str
) -> None:
    kwargs = _fields(plant)
    kwargs[field] = value
    with pytest.raises(ValueError, match=match):
        MJSPlant(**kwargs)  # type: ignore[arg-type]


def test_type_errors(plant: MJSPlant) -> None:
    kwargs = _fields(plant)
    kwargs["mode0"] = 0.5
    with pytest.raises(TypeError, match=r"mode0: expected an int"):
        MJSPlant(**kwargs)  # type: ignore[arg-type]
    kwargs = _fields(plant)
    kwargs["A"] = "not a matrix"
    with pytest.raises(TypeError, match=r"A: expected a numeric array, got str"):
        MJSPlant(**kwargs)  # type: ignore[arg-type]


def test_generator_with_nonfinite_rate() -> None:
    with pytest.raises(ValueError, match="Pi: every rate must be finite"):
        validate_generator([[-np.inf, np.inf], [1.0, -1.0]])


def test_paper_plant_accepts_our_choices_as_parameters() -> None:
    p = paper_plant(C_d=np.zeros((2, 4, 2)), D_d=np.zeros((2, 3, 4)), E_d=np.zeros((2, 3, 2)), y_h=10.0)
    assert p.n_d == 2 and p.D_d.shape == (2, 3, 4) and p.y_h[0] == 10.0
