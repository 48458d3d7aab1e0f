"""Cloud generators: lattices, perturbed and distorted lattices, inclusions, user points."""

import numpy as np
import pytest

from resim import (cloud_from_points, distorted_lattice, inclusion_lattice, lattice,
                   perturbed_lattice)
from resim.meshless.generators import estimated_spacing, shepard_volumes, sphere_points


@pytest.mark.parametrize("lower, upper, spacing, count", [
    ([0.0], [2.0], 0.25, 9),
    ([0.0, -1.0], [1.0, 1.0], 0.25, 5 * 9),
    ([1.0, 2.0, 3.0], [2.0, 2.5, 4.0], 0.25, 5 * 3 * 5),
])
def test_vertex_lattice_counts_volumes_and_boundary(lower, upper, spacing, count):
    cloud = lattice(lower, upper, spacing)
    d = len(lower)
    box = np.prod(np.subtract(upper, lower))
    assert cloud.n_particles == count
    assert cloud.volumes.sum() == pytest.approx(box, rel=1e-13)
    interior = ~cloud.boundary_mask
    np.testing.assert_allclose(cloud.volumes[interior], spacing**d, rtol=1e-14)
    on_boundary = np.any(np.isclose(cloud.points, lower) | np.isclose(cloud.points, upper), axis=1)
    np.testing.assert_array_equal(cloud.boundary_mask, on_boundary)
    area_vectors = cloud.boundary_areas[:, None] * cloud.boundary_normals
    # a closed surface: the area vectors add up to zero; each face has its full area
    np.testing.assert_allclose(area_vectors.sum(axis=0), 0.0, atol=1e-13)
    for axis in range(d):
        face_area = box / (upper[axis] - lower[axis])
        assert area_vectors[:, axis].clip(min=0).sum() == pytest.approx(face_area, rel=1e-13)
    # divergence theorem for F(r) = r: sum_I A_I n_I . r_I = d * |box| (vertex layout is exact)
    assert np.einsum("ia,ia->", area_vectors, cloud.points) == pytest.approx(d * box, rel=1e-13)
    norms = np.linalg.norm(cloud.boundary_normals[cloud.boundary_mask], axis=1)
    np.testing.assert_allclose(norms, 1.0, rtol=1e-14)
    assert np.all(cloud.boundary_normals[interior] == 0.0)


def test_cell_lattice_layout():
    cloud = lattice([0, 0], [1, 2], 0.25, layout="cell")
    assert cloud.n_particles == 4 * 8
    np.testing.assert_allclose(cloud.volumes, 0.0625, rtol=1e-14)
    assert cloud.points.min(axis=0) == pytest.approx([0.125, 0.125])
    area_vectors = cloud.boundary_areas[:, None] * cloud.boundary_normals
    np.testing.assert_allclose(area_vectors.sum(axis=0), 0.0, atol=1e-13)
    assert area_vectors[:, 0].clip(min=0).sum() == pytest.approx(2.0, rel=1e-13)
    assert cloud.boundary_mask.sum() == 2 * 4 + 2 * 8 - 4


def test_perturbed_lattice_moves_only_interior_particles_within_the_jitter():
    base = lattice([0, 0], [1, 1], 0.1)
    cloud = perturbed_lattice([0, 0], [1, 1], 0.1, 0.3, seed=11)
    moved = cloud.points - base.points
    np.testing.assert_array_equal(moved[base.boundary_mask], 0.0)
    assert np.abs(moved).max() <= 0.3 * 0.1 + 1e-15
    assert np.abs(moved[~base.boundary_mask]).max() > 0.25 * 0.1  # really jittered
    np.testing.assert_array_equal(cloud.volumes, base.volumes)
    again = perturbed_lattice([0, 0], [1, 1], 0.1, 0.3, seed=11)
    np.testing.assert_array_equal(again.points, cloud.points)  # deterministic by seed
    other = perturbed_lattice([0, 0], [1, 1], 0.1, 0.3, seed=12)
    assert np.abs(other.points - cloud.points).max() > 0.01
    with pytest.raises(ValueError, match=r"jitter must lie in \[0, 0.5\)"):
        perturbed_lattice([0, 0], [1, 1], 0.1, 0.5)


def test_distorted_lattice_is_smooth_and_keeps_the_boundary():
    base = lattice([0, 0], [2, 1], 0.1)
    cloud = distorted_lattice([0, 0], [2, 1], 0.1, amplitude=0.2)
    moved = cloud.points - base.points
    np.testing.assert_allclose(moved[base.boundary_mask], 0.0, atol=1e-15)
    # the map of the docstring at one interior point
    s = (base.points - [0, 0]) / [2.0, 1.0]
    expected_x = 0.2 * 2.0 / np.pi * np.sin(2 * np.pi * s[:, 0]) * np.sin(np.pi * s[:, 1])
    np.testing.assert_allclose(moved[:, 0], expected_x, atol=1e-14)
    # one-to-one: no two particles closer than half a spacing
    distance = np.linalg.norm(cloud.points[:, None] - cloud.points[None], axis=2)
    np.fill_diagonal(distance, np.inf)
    assert distance.min() > 0.05
    with pytest.raises(ValueError, match="distortion amplitude"):
        distorted_lattice([0, 0], [1, 1], 0.1, amplitude=0.6)


def test_inclusion_lattice_tags_and_volumes():
    centre, radius = np.array([0.5, 0.5]), 0.25
    cloud = inclusion_lattice([0, 0], [1, 1], 0.05, centre, radius)
    distance = np.linalg.norm(cloud.points - centre, axis=1)
    np.testing.assert_allclose(distance[cloud.interface], radius, rtol=1e-13)
    n_circle = int(round(2 * np.pi * radius / 0.05))
    assert cloud.interface.sum() == n_circle
    np.testing.assert_array_equal(cloud.region == 1, distance <= radius + 1e-12)
    # lattice points near the circle were removed: nobody else within dx/2 of it
    assert np.abs(distance[~cloud.interface] - radius).min() >= 0.5 * 0.05 - 1e-12
    assert cloud.volumes.sum() == pytest.approx(1.0, rel=1e-13)  # volume is conserved
    with pytest.raises(ValueError, match="inclusion must lie inside the box"):
        inclusion_lattice([0, 0], [1, 1], 0.05, centre, 0.49)


def test_sphere_points():
    points = sphere_points(np.zeros(3), 0.5, 0.1)
    np.testing.assert_allclose(np.linalg.norm(points, axis=1), 0.5, rtol=1e-14)
    assert points.shape == (int(round(4 * np.pi * 0.25 / 0.01)), 3)
    assert np.abs(points.mean(axis=0)).max() < 0.02  # evenly spread
    np.testing.assert_allclose(sphere_points(np.array([1.0]), 0.25, 0.1), [[0.75], [1.25]])


def test_cloud_from_points_uses_shepard_volumes():
    base = lattice([0, 0], [1, 1], 0.05)
    cloud = cloud_from_points(base.points, base.boundary_mask, spacing=0.05, smoothing_ratio=1.5,
                              boundary_normals=base.boundary_normals[base.boundary_mask])
    # Shepard volume 1/sum W ~ dx^2 for a full support (within 1% measured: 0.3%)
    interior = np.all((base.points > 0.2) & (base.points < 0.8), axis=1)
    np.testing.assert_allclose(cloud.volumes[interior], 0.05**2, rtol=0.01)
    np.testing.assert_allclose(shepard_volumes(cloud), cloud.volumes, rtol=1e-14)
    np.testing.assert_allclose(cloud.boundary_areas[base.boundary_mask], 0.05, rtol=1e-14)
    np.testing.assert_allclose(cloud.boundary_normals, base.boundary_normals, atol=1e-15)
    assert estimated_spacing(base.points) == pytest.approx(1 / 21, rel=1e-12)
    assert estimated_spacing(base.points, base.volumes) == pytest.approx(0.05, rel=1e-12)


@pytest.mark.parametrize("call, match", [
    (lambda: lattice([0, 0], [1, 1], 0.3), "must divide the box lengths"),
    (lambda: lattice([0, 0], [1, 1], 0.6), "must divide the box lengths"),
    (lambda: lattice([0, 0], [0, 1], 0.1), "must exceed the lower corner"),
    (lambda: lattice([0, 0], [1, 1, 1], 0.1), "two sequences of 1, 2 or 3"),
    (lambda: lattice([0, 0], [1, 1], -0.1), "spacing must be a positive length"),
    (lambda: lattice([0, 0], [1, 1], 0.1, layout="hex"), "layout must be 'vertex' or 'cell'"),
    (lambda: cloud_from_points(np.zeros((5, 2)) + np.arange(5)[:, None] * [1, 0]),
     "points span no volume"),
    (lambda: cloud_from_points(np.eye(3), np.ones(2, bool)), r"boundary_mask must have shape \(3,\)"),
])
def test_generator_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()
