"""Mobility tensor fields: evaluation and validation."""

import numpy as np
import pytest

from resim.pressure.tensor_field import (check_isotropic, check_spd, is_pressure_dependent,
                                         tensor_field)

POINTS = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])


def test_constant_tensor_is_broadcast():
    field = tensor_field(np.array([[2.0, 0.5], [0.5, 1.0]]), POINTS)
    assert field.shape == (4, 2, 2) and field.flags.c_contiguous
    np.testing.assert_array_equal(field[3], [[2.0, 0.5], [0.5, 1.0]])


def test_per_particle_field_is_kept():
    values = np.arange(1, 5)[:, None, None] * np.eye(2)
    np.testing.assert_array_equal(tensor_field(values, POINTS), values)


def test_callable_mobility_gets_points_and_pressure():
    calls = []

    def mobility(points, pressure):
        calls.append(pressure.copy())
        return (1.0 + points[:, 0] + pressure ** 2)[:, None, None] * np.eye(2)

    assert is_pressure_dependent(mobility) and not is_pressure_dependent(np.eye(2))
    field = tensor_field(mobility, POINTS, np.array([0.0, 1.0, 2.0, 3.0]))
    np.testing.assert_allclose(field[:, 0, 0], [1.0, 3.0, 5.0, 11.0])
    tensor_field(mobility, POINTS)  # no pressure given: evaluated at p = 0
    np.testing.assert_array_equal(calls[-1], 0.0)


@pytest.mark.parametrize("mobility, match", [
    (np.eye(3), r"mobility must have shape \(2, 2\) or \(4, 2, 2\); got \(3, 3\)"),
    (np.ones((3, 2, 2)), r"mobility must have shape \(2, 2\) or \(4, 2, 2\); got \(3, 2, 2\)"),
    (np.array([[1.0, 0.5], [0.4, 1.0]]), r"mobility of particle 0 is not symmetric"),
    (np.array([[1.0, 2.0], [2.0, 1.0]]),
     r"mobility of particle 0 is not positive definite \(smallest eigenvalue -1\)"),
    (-np.eye(2), r"not positive definite"),
    (np.zeros((2, 2)), r"not positive definite"),
    (np.array([[1.0, np.nan], [np.nan, 1.0]]), r"mobility of particle 0 is not finite"),
    (lambda points, pressure: np.eye(3), r"the mobility callable's result must have shape"),
    (lambda points, pressure: -np.ones((4, 1, 1)) * np.eye(2),
     r"the mobility callable's result of particle 0 is not positive definite"),
])
def test_invalid_mobility(mobility, match):
    with pytest.raises(ValueError, match=match):
        tensor_field(mobility, POINTS)


def test_first_bad_particle_is_named():
    values = np.broadcast_to(np.eye(2), (4, 2, 2)).copy()
    values[2, 0, 1] = 0.3
    with pytest.raises(ValueError, match=r"particle 2 is not symmetric"):
        check_spd(values)
    values[2, 0, 1] = 0.0
    values[3, 1, 1] = -1e-3
    with pytest.raises(ValueError, match=r"particle 3 is not positive definite"):
        check_spd(values)


def test_round_off_asymmetry_is_accepted_and_3d_is_checked():
    tensor = np.array([[2.0, 1.0 + 1e-14], [1.0, 3.0]])[None]
    check_spd(tensor)  # asymmetry 1e-14 << 1e-10 * scale
    indefinite_3d = np.diag([1.0, 1.0, -1.0])[None]
    with pytest.raises(ValueError, match="not positive definite"):
        check_spd(indefinite_3d)
    # 3D tensor with positive diagonal and leading 2x2 minor but negative determinant
    tricky = np.array([[[1.0, 0.0, 0.9], [0.0, 1.0, 0.9], [0.9, 0.9, 1.0]]])
    assert np.linalg.eigvalsh(tricky[0])[0] < 0
    with pytest.raises(ValueError, match="not positive definite"):
        check_spd(tricky)


def test_check_isotropic():
    check_isotropic(np.array([2.0, 5.0])[:, None, None] * np.eye(3), "scalar")
    anisotropic = np.array([np.eye(2), np.diag([1.0, 1.5])])
    with pytest.raises(ValueError, match=r"scheme 'scalar' takes an isotropic mobility m\*I only; "
                                         r"particle 1"):
        check_isotropic(anisotropic, "scalar")
