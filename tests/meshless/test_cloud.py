"""The Cloud data object: validation and neighbour lists."""

import numpy as np
import pytest

from resim import lattice, perturbed_lattice
from resim.meshless.cloud import build_cloud
from resim.meshless.kernel import SUPPORT_RATIO


def brute_force_neighbours(points, radius):
    distance = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    near = (distance < radius) & (distance > 0)
    return [np.flatnonzero(row) for row in near]


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_neighbour_lists_match_brute_force(dimension):
    rng = np.random.default_rng(dimension)
    points = rng.uniform(0, 1, size=(150, dimension))
    cloud = build_cloud(points, np.full(150, 1.0 / 150), spacing=150 ** (-1 / dimension),
                        smoothing_ratio=1.4)
    expected = brute_force_neighbours(points, SUPPORT_RATIO * cloud.smoothing)
    offsets, indices = cloud.neighbour_offsets, cloud.neighbour_indices
    assert offsets[0] == 0 and offsets[-1] == indices.size == cloud.n_pairs
    for i in range(cloud.n_particles):
        row = indices[offsets[i]:offsets[i + 1]]
        assert np.array_equal(row, expected[i])  # ascending, self excluded
    assert np.array_equal(cloud.neighbour_counts(), [len(e) for e in expected])


def test_neighbour_lists_are_symmetric_and_exclude_the_support_radius():
    cloud = lattice([0, 0], [1, 1], 0.1, smoothing_ratio=1.5)  # 2h = 3 dx exactly
    rows = np.repeat(np.arange(cloud.n_particles), cloud.neighbour_counts())
    pairs = set(zip(rows.tolist(), cloud.neighbour_indices.tolist()))
    assert all((j, i) in pairs for i, j in pairs)
    distance = np.linalg.norm(cloud.points[cloud.neighbour_indices] - cloud.points[rows], axis=1)
    assert distance.max() < 3 * 0.1 * (1 - 1e-9)  # |r| = 2h is outside the open support
    # an interior lattice particle sees the lattice offsets with i^2 + j^2 < 9: the 5 x 5 block
    centre = int(np.argmin(np.linalg.norm(cloud.points - 0.5, axis=1)))
    assert cloud.neighbour_counts()[centre] == 24


def test_properties_and_derived_clouds():
    cloud = perturbed_lattice([0, 0], [2, 1], 0.25, 0.2, seed=1, smoothing_ratio=1.2)
    assert cloud.n_particles == 9 * 5 and cloud.dimension == 2
    assert cloud.smoothing == pytest.approx(0.3, rel=1e-15)
    assert cloud.smoothing_ratio == pytest.approx(1.2, rel=1e-15)
    wider = cloud.with_smoothing_ratio(2.0)
    assert wider.smoothing == pytest.approx(0.5, rel=1e-15)
    assert wider.n_pairs > cloud.n_pairs
    np.testing.assert_array_equal(wider.points, cloud.points)
    np.testing.assert_array_equal(wider.boundary_areas, cloud.boundary_areas)
    heavier = cloud.with_volumes(2 * cloud.volumes)
    np.testing.assert_array_equal(heavier.volumes, 2 * cloud.volumes)
    np.testing.assert_array_equal(heavier.neighbour_indices, cloud.neighbour_indices)
    np.testing.assert_array_equal(cloud.boundary_mask, cloud.boundary_areas > 0)


def test_duplicate_points_are_rejected():
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    with pytest.raises(ValueError, match=r"duplicate points: particles 1 and 3"):
        build_cloud(points, np.ones(4), 1.0, 1.5)


@pytest.mark.parametrize("points, match", [
    (np.zeros((3, 4)), r"points must have shape \(N, d\)"),
    (np.zeros((1, 2)), r"N >= 2"),
    (np.array([[0.0, 0.0], [np.nan, 1.0]]), r"points\[1\] is not finite"),
    (np.array([[0.0, 0.0], [np.inf, 1.0]]), r"points\[1\] is not finite"),
])
def test_bad_points(points, match):
    with pytest.raises(ValueError, match=match):
        build_cloud(points, np.ones(points.shape[0]), 1.0, 1.5)


@pytest.mark.parametrize("kwargs, match", [
    (dict(spacing=0.0), "spacing must be a positive length"),
    (dict(spacing=np.nan), "spacing must be a positive length"),
    (dict(smoothing_ratio=-1.0), "smoothing ratio"),
    (dict(volumes=np.array([1.0, -1.0, 1.0])), r"volumes must be positive and finite; volumes\[1\]"),
    (dict(volumes=np.ones(2)), r"volumes must have shape \(3,\)"),
    (dict(boundary_areas=np.ones(2)), r"boundary_areas must have shape \(3,\)"),
    (dict(boundary_normals=np.ones((3, 3))), r"boundary_normals must have shape \(3, 2\)"),
    (dict(region=np.ones(4)), r"region must have shape \(3,\)"),
])
def test_bad_cloud_arrays(kwargs, match):
    arguments = dict(points=np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), volumes=np.ones(3),
                     spacing=1.0, smoothing_ratio=1.5)
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=match):
        build_cloud(**arguments)
