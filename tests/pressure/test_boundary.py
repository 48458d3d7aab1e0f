"""Boundary conditions: argument parsing, and Neumann / no-flow problems solved end to end."""

import numpy as np
import pytest

from resim import lattice, perturbed_lattice, solve_pressure
from resim.meshless.schemes import SCHEMES
from resim.meshless.schemes.consistent import first_moment_targets
from resim.pressure.boundary import parse_dirichlet, parse_flux_boundary

from manufactured import CosExp, fitted_rate, on_face, relative_l2_error

C = 1.5
"""Smoothing ratio h/dx of the measured thresholds below (pinned: the default may change)."""


@pytest.fixture(scope="module")
def small_cloud():
    return lattice([0, 0], [1, 1], 0.25)


# ---------------------------------------------------------------- parsing

def test_parse_dirichlet_accepts_masked_or_full_length_values(small_cloud):
    n = small_cloud.n_particles
    mask = small_cloud.boundary_mask
    short = parse_dirichlet((mask, np.arange(mask.sum(), dtype=float)), n)
    np.testing.assert_array_equal(short.values[mask], np.arange(mask.sum()))
    np.testing.assert_array_equal(short.values[~mask], 0.0)
    np.testing.assert_array_equal(short.rows, np.flatnonzero(mask))
    full = parse_dirichlet((mask, np.arange(n, dtype=float)), n)
    np.testing.assert_array_equal(full.values[mask], np.flatnonzero(mask))
    empty = parse_dirichlet(None, n)
    assert not empty.mask.any() and empty.rows.size == 0


def test_parse_flux_boundary_normalises_and_scales(small_cloud):
    cloud = small_cloud
    mask = on_face(cloud, 0, 1)  # x = 1 face, corners included
    k = int(mask.sum())
    normals = np.tile([3.0, 0.0], (k, 1))
    flux = parse_flux_boundary((mask, normals, 2.5), cloud)  # scalar flux broadcasts
    np.testing.assert_allclose(flux.normals[mask], [[1.0, 0.0]] * k, rtol=1e-15)
    np.testing.assert_array_equal(flux.flux[mask], 2.5)
    np.testing.assert_array_equal(flux.flux[~mask], 0.0)
    expected = cloud.boundary_areas[mask] / cloud.volumes[mask]
    np.testing.assert_allclose(flux.area_per_volume[mask], expected, rtol=1e-15)
    assert np.all(flux.area_per_volume[~mask] == 0.0)
    # edge particles: area 0.25 / volume 0.25*0.125 = 8; corners: (0.125*sqrt 2)/(0.125^2)
    np.testing.assert_allclose(np.sort(flux.area_per_volume[mask]),
                               [8.0] * 3 + [np.sqrt(2) / 0.125] * 2, rtol=1e-14)
    np.testing.assert_allclose(flux.rhs_terms(), flux.area_per_volume * flux.flux, rtol=1e-15)
    tensor = np.broadcast_to(np.array([[2.0, 1.0], [1.0, 3.0]]), (cloud.n_particles, 2, 2))
    targets = first_moment_targets(tensor, flux)
    np.testing.assert_allclose(targets[mask], -flux.area_per_volume[mask, None] * [2.0, 1.0],
                               rtol=1e-15)
    assert np.all(targets[~mask] == 0.0)


@pytest.mark.parametrize("make, match", [
    (lambda c: parse_dirichlet((c.boundary_mask,), c.n_particles), r"dirichlet must be a tuple"),
    (lambda c: parse_dirichlet((c.boundary_mask.astype(int), np.zeros(16)), c.n_particles),
     r"dirichlet mask must be a boolean array of shape \(25,\)"),
    (lambda c: parse_dirichlet((c.boundary_mask, np.zeros(3)), c.n_particles),
     r"dirichlet values must have shape \(16,\)"),
    (lambda c: parse_dirichlet((c.boundary_mask, np.full(16, np.nan)), c.n_particles),
     r"dirichlet values must be finite"),
    (lambda c: parse_flux_boundary((c.boundary_mask, np.ones((16, 2))), c),
     r"neumann must be a tuple \(mask, normals, flux\)"),
    (lambda c: parse_flux_boundary((c.boundary_mask, np.ones((16, 3)), 0.0), c),
     r"neumann normals must have shape \(16, 2\)"),
    (lambda c: parse_flux_boundary((c.boundary_mask, np.zeros((16, 2)), 0.0), c),
     r"neumann normal of particle \d+ is zero"),
    (lambda c: parse_flux_boundary((c.boundary_mask, np.ones((16, 2)), np.ones(5)), c),
     r"neumann flux must have shape \(16,\)"),
    (lambda c: parse_flux_boundary((c.boundary_mask, np.ones((16, 2)), np.inf), c),
     r"neumann flux must be finite"),
])
def test_parse_errors(small_cloud, make, match):
    with pytest.raises(ValueError, match=match):
        make(small_cloud)


# ---------------------------------------------------------------- solved problems

def walls_and_ends(cloud):
    """No-flow (or flux) particles on the x faces, Dirichlet on the y faces (corners Dirichlet)."""
    y_faces = on_face(cloud, 1, 0) | on_face(cloud, 1, 1)
    x_faces = (on_face(cloud, 0, 0) | on_face(cloud, 0, 1)) & ~y_faces
    return x_faces, y_faces


def solution_tolerance(scheme):
    # The tensor scheme's odd-even decoupled matrix is badly conditioned: its exact-field
    # residual is round-off but the solve loses ~5 digits (measured 3.9e-10; others <= 1e-14).
    return 1e-8 if scheme == "tensor" else 1e-12


@pytest.mark.parametrize("jitter", [0.0, 0.2])
@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_linear_field_parallel_to_no_flow_walls_is_exact(scheme, jitter):
    cloud = lattice([0, 0], [1, 1], 0.05, smoothing_ratio=C) if not jitter else \
        perturbed_lattice([0, 0], [1, 1], 0.05, jitter, seed=5, smoothing_ratio=C)
    walls, ends = walls_and_ends(cloud)
    pressure_exact = 3.0 + 7.0 * cloud.points[:, 1]
    mobilities = [2.0 * np.eye(2)] + ([] if scheme == "scalar" else [np.diag([3.0, 2.0])])
    for mobility in mobilities:
        pressure = solve_pressure(
            cloud, mobility, dirichlet=(ends, pressure_exact[ends]),
            neumann=(walls, cloud.boundary_normals[walls], np.zeros(walls.sum())), scheme=scheme)
        error = np.abs(pressure - pressure_exact).max() / np.abs(pressure_exact).max()
        assert error < solution_tolerance(scheme)


@pytest.mark.parametrize("jitter", [0.0, 0.2])
@pytest.mark.parametrize("scheme", ["split", "tensor", "consistent"])
def test_linear_field_with_prescribed_oblique_flux_is_exact(scheme, jitter):
    # Anisotropic M: the normal flux of p = 11x + 5y + 17 through the x faces is non-zero.
    cloud = lattice([0, 0], [1, 1], 0.05, smoothing_ratio=C) if not jitter else \
        perturbed_lattice([0, 0], [1, 1], 0.05, jitter, seed=5, smoothing_ratio=C)
    walls, ends = walls_and_ends(cloud)
    mobility = np.array([[12.0, 5.0], [5.0, 12.0]])
    gradient = np.array([11.0, 5.0])
    pressure_exact = cloud.points @ gradient + 17.0
    normals = cloud.boundary_normals[walls]
    outward_flux = -normals @ (mobility @ gradient)
    pressure = solve_pressure(cloud, mobility, dirichlet=(ends, pressure_exact[ends]),
                              neumann=(walls, normals, outward_flux), scheme=scheme)
    error = np.abs(pressure - pressure_exact).max() / np.abs(pressure_exact).max()
    assert error < solution_tolerance(scheme)


def flux_problem(cloud, mobility, all_neumann):
    solution = CosExp()
    x = cloud.points
    if all_neumann:
        walls, ends = cloud.boundary_mask, np.zeros(cloud.n_particles, bool)
    else:
        walls, ends = walls_and_ends(cloud)
    normals = cloud.boundary_normals[walls]
    outward_flux = -np.einsum("ka,ab,kb->k", normals, mobility, solution.gradient(x[walls]))
    source = -np.einsum("ab,nab->n", mobility, solution.hessian(x))
    exact = solution.value(x)
    dirichlet = (ends, exact[ends]) if ends.any() else None
    return dict(dirichlet=dirichlet, neumann=(walls, normals, outward_flux), source=source), exact


@pytest.mark.parametrize("scheme, jitter, all_neumann, minimum_rate", [
    # measured rates on spacings 1/10, 1/20, 1/40 in the comments
    ("consistent", 0.25, False, 1.7),   # 1.84
    ("consistent", 0.0, False, 1.7),    # 1.89
    ("consistent", 0.25, True, 1.7),    # 1.91
    ("split", 0.0, False, 1.7),         # 1.83
    ("split", 0.0, True, 0.85),         # 1.00: the gradient flux rows make it first order
    ("scalar", 0.0, True, 0.85),        # 1.04
])
def test_prescribed_flux_manufactured_solution_converges(scheme, jitter, all_neumann,
                                                         minimum_rate):
    # p = cos(1.7x) exp(0.8y) on the unit square, M = [[3,1],[1,2]] (2I for 'scalar'),
    # flux q = -(M grad p).n prescribed on the x faces (or on the whole boundary).
    mobility = 2.0 * np.eye(2) if scheme == "scalar" else np.array([[3.0, 1.0], [1.0, 2.0]])
    spacings, errors, multipliers = [0.1, 0.05, 0.025], [], []
    for spacing in spacings:
        cloud = lattice([0, 0], [1, 1], spacing, smoothing_ratio=C) if not jitter else \
            perturbed_lattice([0, 0], [1, 1], spacing, jitter, seed=5, smoothing_ratio=C)
        problem, exact = flux_problem(cloud, mobility, all_neumann)
        # direct: the bordered all-Neumann systems are a linear-solver test of their own
        pressure, info = solve_pressure(cloud, mobility, scheme=scheme, return_info=True,
                                        solver="direct", **problem)
        if all_neumann:
            volumes = cloud.volumes
            assert abs(volumes @ pressure) < 1e-12 * volumes.sum() * np.abs(pressure).max()
            exact = exact - volumes @ exact / volumes.sum()  # the solution up to a constant
            multipliers.append(abs(info.datum_multiplier))
        errors.append(relative_l2_error(cloud, pressure, exact))
    rate = fitted_rate(spacings, errors)
    assert rate > minimum_rate
    assert errors[-1] < 0.02
    if all_neumann:
        # the datum multiplier absorbs the quadrature imbalance of sum V g against sum A q,
        # O(h^2) or better (measured ratios >= 7.8 per halving)
        assert multipliers[1] < multipliers[0] / 4 and multipliers[2] < multipliers[1] / 4


@pytest.mark.parametrize("scheme, minimum_rate", [
    # measured L2 rates on 1/10, 1/20, 1/40: 2.07, 0.97, 0.97, 1.26
    ("consistent", 1.8), ("scalar", 0.85), ("split", 0.85), ("tensor", 0.9)])
def test_all_neumann_no_flow_problem_gives_the_zero_mean_solution(scheme, minimum_rate):
    # p = cos(pi x) cos(pi y), M = 2I: zero normal flux everywhere and sum V g = 0 exactly
    # (trapezoidal volumes), so the zero-mean discrete solution approximates p itself.
    spacings, errors = [0.1, 0.05, 0.025], []
    for spacing in spacings:
        cloud = lattice([0, 0], [1, 1], spacing, smoothing_ratio=C)
        x, y = cloud.points.T
        exact = np.cos(np.pi * x) * np.cos(np.pi * y)
        walls = cloud.boundary_mask
        pressure = solve_pressure(
            cloud, 2.0 * np.eye(2), source=2.0 * 2 * np.pi**2 * exact, scheme=scheme,
            neumann=(walls, cloud.boundary_normals[walls], np.zeros(walls.sum())),
            solver="direct")
        volumes = cloud.volumes
        assert abs(volumes @ exact) < 1e-13
        assert abs(volumes @ pressure) < 1e-12
        assert np.all(np.isfinite(pressure))
        errors.append(np.sqrt(volumes @ (pressure - exact) ** 2))
    assert fitted_rate(spacings, errors) > minimum_rate
    assert errors[-1] < 0.08  # measured 0.0015 (consistent) to 0.054 (tensor)


@pytest.mark.parametrize("scheme", [name for name, cls in SCHEMES.items() if not cls.nonlinear])
def test_all_neumann_unbalanced_source_is_rejected(scheme):
    cloud = lattice([0, 0], [1, 1], 0.1)
    walls = cloud.boundary_mask
    with pytest.raises(ValueError, match=r"sources must balance the boundary outflow: "
                                         r"sum V g = 1 but the outward boundary flux is 0"):
        solve_pressure(cloud, np.eye(2), source=np.ones(cloud.n_particles), scheme=scheme,
                       neumann=(walls, cloud.boundary_normals[walls], np.zeros(walls.sum())))
    # a balancing outflow makes the same source acceptable: q = sum V g / sum A
    outflow = np.full(walls.sum(), 1.0 / cloud.boundary_areas.sum())
    pressure = solve_pressure(cloud, np.eye(2), source=np.ones(cloud.n_particles), scheme=scheme,
                              neumann=(walls, cloud.boundary_normals[walls], outflow))
    assert np.all(np.isfinite(pressure))
    assert abs(cloud.volumes @ pressure) < 1e-12


def test_dirichlet_and_flux_on_the_same_particle_is_rejected(small_cloud):
    cloud = small_cloud
    mask = cloud.boundary_mask
    with pytest.raises(ValueError, match=r"has both a prescribed pressure and a prescribed flux"):
        solve_pressure(cloud, np.eye(2), dirichlet=(mask, np.zeros(mask.sum())),
                       neumann=(mask, cloud.boundary_normals[mask], np.zeros(mask.sum())))
