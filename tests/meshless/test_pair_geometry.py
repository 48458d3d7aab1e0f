"""Pair geometry, eqs. (4)-(9): numba kernel against a dense numpy twin, and its properties."""

import numpy as np
import pytest

from resim import cloud_from_points, lattice, perturbed_lattice
from resim.meshless.pair_geometry import pair_geometry

import reference


def pair_rows(cloud):
    return np.repeat(np.arange(cloud.n_particles), cloud.neighbour_counts())


def small_clouds():
    return {
        "1d-jittered": perturbed_lattice([0.0], [1.0], 0.1, 0.3, seed=2),
        "2d-jittered": perturbed_lattice([0.0, 0.0], [1.0, 0.8], 0.1, 0.25, seed=3,
                                         smoothing_ratio=1.3),
        "3d-jittered": perturbed_lattice([0, 0, 0], [1, 1, 1], 0.25, 0.2, seed=4),
    }


@pytest.mark.parametrize("name", list(small_clouds()))
def test_geometry_kernel_matches_dense_twin(name):
    cloud = small_clouds()[name]
    geometry = pair_geometry(cloud)
    twin = reference.dense_geometry(cloud.points, cloud.volumes, cloud.smoothing)
    rows, cols = pair_rows(cloud), cloud.neighbour_indices
    # the neighbour lists are exactly the pairs 0 < r < 2h
    assert np.array_equal(np.sort(np.flatnonzero(twin["near"].ravel())),
                          np.sort(rows * cloud.n_particles + cols))
    scale_a = np.abs(twin["A"]).max()
    np.testing.assert_allclose(geometry.correction, twin["A"], rtol=0, atol=1e-13 * scale_a)
    np.testing.assert_allclose(geometry.correction_inverse, twin["Ainv"], rtol=1e-10,
                               atol=1e-12 * np.abs(twin["Ainv"]).max())
    np.testing.assert_allclose(geometry.kernel_sum, twin["N"], rtol=0,
                               atol=1e-12 * np.abs(twin["gradW"]).max() * cloud.volumes.max())
    np.testing.assert_allclose(geometry.brookshaw, twin["B"][rows, cols], rtol=1e-12)
    np.testing.assert_allclose(geometry.gradient, twin["G"][rows, cols], rtol=1e-10,
                               atol=1e-12 * np.abs(twin["G"]).max())
    np.testing.assert_allclose(geometry.gradient_sum, twin["G"].sum(axis=1), rtol=1e-10,
                               atol=1e-12 * np.abs(twin["G"]).max())
    np.testing.assert_allclose(geometry.trace_factor, twin["tau"], rtol=1e-10)
    assert not geometry.singular.any()


@pytest.mark.parametrize("dimension, spacing", [(1, 1 / 40), (2, 1 / 20), (3, 1 / 12)])
def test_correction_tensor_is_near_identity_for_full_supports(dimension, spacing):
    # Gamma = A ~ delta for a particle with entire support (paper, after eq. 7).
    # Measured max |A - I| at c = 1.5: 1.2e-2 (1D), 6.7e-3 (2D), 1.0e-2 (3D); N_I ~ 1e-14.
    cloud = lattice([0.0] * dimension, [1.0] * dimension, spacing, smoothing_ratio=1.5)
    geometry = pair_geometry(cloud)
    reach = 2 * cloud.smoothing
    full = np.all((cloud.points >= reach - 1e-12) & (cloud.points <= 1 - reach + 1e-12), axis=1)
    assert full.sum() >= 5
    A = geometry.correction[full]
    assert np.abs(A - np.eye(dimension)).max() < 0.03
    np.testing.assert_allclose(A, np.swapaxes(A, 1, 2), atol=1e-14)  # Gamma = A is symmetric
    assert np.abs(geometry.trace_factor[full] - 1.0).max() < 0.03
    assert np.abs(geometry.kernel_sum[full]).max() < 1e-11 / spacing  # N_I = 0 by symmetry
    # a boundary particle's support is cut in half: A is far from the identity there
    assert np.abs(geometry.correction[cloud.boundary_mask] - np.eye(dimension)).max() > 0.3


@pytest.mark.parametrize("name", list(small_clouds()))
def test_corrected_gradient_is_exact_for_linear_fields(name):
    cloud = small_clouds()[name]
    geometry = pair_geometry(cloud)
    d = cloud.dimension
    slope = np.array([3.0, -7.0, 2.5])[:d]
    pressure = 11.0 + cloud.points @ slope
    rows, cols = pair_rows(cloud), cloud.neighbour_indices
    differences = pressure[cols] - pressure[rows]
    gradient = np.zeros((cloud.n_particles, d))
    np.add.at(gradient, rows, geometry.gradient * differences[:, None])
    # every particle, boundary ones included (eq. 18)
    error = np.abs(gradient - slope).max() / np.abs(slope).max()
    assert error < 1e-12
    # and the moment identity behind it: sum_J g_IJ x_IJ^T = I
    x = cloud.points[cols] - cloud.points[rows]
    moment = np.zeros((cloud.n_particles, d, d))
    np.add.at(moment, rows, geometry.gradient[:, :, None] * x[:, None, :])
    assert np.abs(moment - np.eye(d)).max() < 1e-12


def test_gradient_sum_is_the_row_sum_of_the_weights():
    cloud = small_clouds()["2d-jittered"]
    geometry = pair_geometry(cloud)
    total = np.zeros_like(geometry.gradient_sum)
    np.add.at(total, pair_rows(cloud), geometry.gradient)
    np.testing.assert_allclose(geometry.gradient_sum, total, rtol=0,
                               atol=1e-12 * np.abs(geometry.gradient).max())


def test_collinear_neighbourhood_is_flagged_singular_with_pseudo_inverse():
    # A line of particles sticking out of a lattice: the last ones only see the line.
    base = lattice([0.0, 0.0], [1.0, 1.0], 0.1, smoothing_ratio=1.5)
    tail = np.column_stack([1.0 + 0.1 * np.arange(1, 5), np.full(4, 0.5)])
    cloud = cloud_from_points(np.vstack([base.points, tail]), spacing=0.1, smoothing_ratio=1.5,
                              volumes=np.concatenate([base.volumes, np.full(4, 0.01)]))
    geometry = pair_geometry(cloud)
    n = base.n_particles
    assert np.array_equal(np.flatnonzero(geometry.singular), [n + 2, n + 3])
    for i in (n + 2, n + 3):
        A = geometry.correction[i]
        np.testing.assert_allclose(geometry.correction_inverse[i], np.linalg.pinv(A, rcond=1e-10),
                                   rtol=1e-8, atol=1e-12 * np.abs(np.linalg.pinv(A)).max())
        assert np.all(np.isfinite(geometry.gradient[cloud.neighbour_offsets[i]:
                                                    cloud.neighbour_offsets[i + 1]]))
    # along the line the pseudo-inverse gradient is still exact for a linear field
    pressure = 2.0 + 3.0 * cloud.points[:, 0] - cloud.points[:, 1]
    i = n + 3
    slots = slice(cloud.neighbour_offsets[i], cloud.neighbour_offsets[i + 1])
    neighbours = cloud.neighbour_indices[slots]
    along = (geometry.gradient[slots] * (pressure[neighbours] - pressure[i])[:, None]).sum(axis=0)
    assert along == pytest.approx([3.0, 0.0], abs=1e-10)
    assert np.all(np.isfinite(geometry.trace_factor))
