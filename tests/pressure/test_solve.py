"""solve_pressure end to end: the public contract and fitted convergence rates."""

import numpy as np
import pytest

from resim import lattice, perturbed_lattice, solve_pressure
from resim.meshless.schemes import DEFAULT_SCHEME
from resim.pressure.solve import PressureSolveInfo
from resim.pressure.system import PressureSystem
from resim.pressure.boundary import parse_dirichlet

from manufactured import SinCosh, fitted_rate, relative_l2_error, source_for

PAPER_MOBILITY = np.array([[12.0, 5.0], [5.0, 12.0]])
MOBILITY = {1: np.array([[2.0]]), 2: PAPER_MOBILITY,
            3: np.array([[3.0, 1.0, 0.5], [1.0, 4.0, 0.2], [0.5, 0.2, 5.0]])}


def manufactured_error(cloud, scheme, length):
    """Relative L2 error of the Dirichlet problem for SinCosh(length) with constant M."""
    d = cloud.dimension
    solution = SinCosh(length, d)
    boundary = cloud.boundary_mask
    exact = solution.value(cloud.points)
    pressure = solve_pressure(cloud, MOBILITY[d], dirichlet=(boundary, exact[boundary]),
                              source=source_for(MOBILITY[d], solution.hessian(cloud.points)),
                              scheme=scheme)
    return relative_l2_error(cloud, pressure, exact)


# ---------------------------------------------------------------- convergence

@pytest.mark.parametrize("smoothing_ratio", [1.2, 1.5])
def test_consistent_scheme_converges_at_second_order_on_jittered_clouds(smoothing_ratio):
    # NUMERICS.md item 4: L = 4.9, p = sin(1.3 pi x/L) cosh(0.9 pi y/L)/10, M = [[12,5],[5,12]],
    # jitter 0.25, dx = 0.245, 0.1225, 0.06125. Measured rate 2.06 (c = 1.5), 1.92 (c = 1.2);
    # errors 2.2e-3 .. 1.3e-4 (c = 1.5).
    length = 4.9
    spacings = [length / n for n in (20, 40, 80)]
    errors = [manufactured_error(perturbed_lattice([0, 0], [length, length], dx, 0.25, seed=3,
                                                   smoothing_ratio=smoothing_ratio),
                                 "consistent", length) for dx in spacings]
    assert fitted_rate(spacings, errors) >= 1.8
    assert errors[-1] < 3e-4


def test_split_scheme_converges_at_second_order_on_the_lattice():
    # Paper Table 1 (alpha = 1.99). Measured 1.87 on dx = L/40, L/60, L/90 at c = 1.5
    # (the coarsest levels L/20..L/80 are pre-asymptotic: 1.77).
    length = 4.9
    spacings = [length / n for n in (40, 60, 90)]
    errors = [manufactured_error(lattice([0, 0], [length, length], dx, smoothing_ratio=1.5),
                                 "split", length) for dx in spacings]
    assert fitted_rate(spacings, errors) >= 1.8


@pytest.mark.parametrize("jitter", [0.0, 0.25])
def test_consistent_scheme_converges_in_1d(jitter):
    # p = sin(1.3 pi x)/10 on [0, 1], M = 2. Measured rates 1.92 (lattice), 1.93 (jitter 0.25).
    spacings = [1 / 40, 1 / 80, 1 / 160]
    clouds = [lattice([0.0], [1.0], dx, smoothing_ratio=1.5) if not jitter else
              perturbed_lattice([0.0], [1.0], dx, jitter, seed=3, smoothing_ratio=1.5)
              for dx in spacings]
    errors = [manufactured_error(cloud, "consistent", 1.0) for cloud in clouds]
    assert fitted_rate(spacings, errors) >= 1.8
    assert errors[-1] < 5e-4


def test_consistent_scheme_converges_in_3d():
    # p = sin(1.3 pi x) cosh(0.9 pi y) cos(0.7 pi z)/10 on the unit cube, anisotropic M,
    # jitter 0.2, dx = 1/6, 1/9, 1/12 (up to 2197 particles). Measured rate 2.04 (c = 1.5).
    spacings = [1 / 6, 1 / 9, 1 / 12]
    errors = [manufactured_error(perturbed_lattice([0, 0, 0], [1, 1, 1], dx, 0.2, seed=3,
                                                   smoothing_ratio=1.5), "consistent", 1.0)
              for dx in spacings]
    assert fitted_rate(spacings, errors) >= 1.8
    assert errors[-1] < 5e-3


# ---------------------------------------------------------------- the public contract

def test_info_describes_the_solve():
    cloud = perturbed_lattice([0, 0], [1, 1], 0.1, 0.2, seed=1)
    boundary = cloud.boundary_mask
    pressure, info = solve_pressure(cloud, np.eye(2), dirichlet=(boundary, np.zeros(boundary.sum())),
                                    source=np.ones(cloud.n_particles), return_info=True)
    assert isinstance(info, PressureSolveInfo)
    assert info.scheme == DEFAULT_SCHEME == "conservative"
    assert info.n_particles == cloud.n_particles == pressure.shape[0]
    system = PressureSystem(cloud)
    # the face neighbours of the face neighbours: 13 per row on a lattice, ~18 jittered
    assert info.nnz == system.scheme.nnz and 12 * cloud.n_particles < info.nnz < 20 * cloud.n_particles
    assert info.fluxes.shape == (cloud.n_particles,) * 2 and info.balance_error < 1e-12
    assert info.dirichlet_rates.sum() == pytest.approx(1.0, rel=1e-12)   # the source, V = 1
    assert info.linear.method == "direct" and info.linear.residual < 1e-12
    assert info.nonlinear is None and info.fallback_particles.size == 0
    assert min(info.setup_seconds, info.assembly_seconds, info.solve_seconds) >= 0
    # -div grad p = 1, p = 0 on the boundary: p > 0 inside, max near 0.0737 (unit square)
    assert np.all(pressure[~boundary] > 0)
    assert pressure.max() == pytest.approx(0.0737, rel=0.03)
    assert solve_pressure(cloud, np.eye(2), dirichlet=(boundary, np.zeros(boundary.sum())),
                          source=1.0).shape == (cloud.n_particles,)  # scalar source broadcasts


def test_reduced_system_eliminates_dirichlet_particles_consistently():
    cloud = perturbed_lattice([0, 0], [1, 1], 0.1, 0.2, seed=1)
    boundary = cloud.boundary_mask
    values = 1.0 + cloud.points[:, 0] ** 2
    system = PressureSystem(cloud, "split", parse_dirichlet((boundary, values[boundary]),
                                                            cloud.n_particles))
    tensor = np.broadcast_to(PAPER_MOBILITY, (cloud.n_particles, 2, 2))
    source = np.linspace(0, 1, cloud.n_particles)
    matrix, rhs = system.reduced(tensor, source)
    assert matrix.shape == ((~boundary).sum(),) * 2
    pressure = np.where(boundary, values, 0.3)
    full = system.full_matrix(tensor)
    # A p_free - b equals the full residual restricted to the free rows
    residual_reduced = matrix @ system.reduce(pressure) - rhs
    residual_full = full @ pressure - system.full_rhs(source)
    np.testing.assert_allclose(residual_reduced, residual_full[~boundary], rtol=1e-12,
                               atol=1e-12 * np.abs(residual_full).max())
    np.testing.assert_array_equal(system.expand(system.reduce(pressure)), pressure)


def test_raw_points_are_accepted_with_shepard_volumes():
    base = perturbed_lattice([0, 0], [1, 1], 0.05, 0.2, seed=2)
    boundary = base.boundary_mask
    exact = 3.0 - 2.0 * base.points[:, 0] + 4.0 * base.points[:, 1]
    pressure, info = solve_pressure(base.points, PAPER_MOBILITY,
                                    dirichlet=(boundary, exact[boundary]), return_info=True)
    assert info.n_particles == base.n_particles
    assert np.abs(pressure - exact).max() < 1e-12 * np.abs(exact).max()


def test_smoothing_and_volumes_arguments_rebuild_the_cloud():
    cloud = lattice([0, 0], [1, 1], 0.1, smoothing_ratio=1.2)
    boundary = cloud.boundary_mask
    dirichlet = (boundary, np.zeros(boundary.sum()))
    options = dict(dirichlet=dirichlet, source=1.0, scheme="consistent")
    _, narrow = solve_pressure(cloud, np.eye(2), return_info=True, **options)
    _, wide = solve_pressure(cloud, np.eye(2), smoothing=2.0, return_info=True, **options)
    assert wide.nnz == cloud.with_smoothing_ratio(2.0).n_pairs + cloud.n_particles > narrow.nnz
    # doubling every volume leaves the consistent operator unchanged (T_IJ ~ V_J / sum V_J)
    p1 = solve_pressure(cloud, np.eye(2), **options)
    p2 = solve_pressure(cloud, np.eye(2), volumes=2 * cloud.volumes, **options)
    np.testing.assert_allclose(p2, p1, rtol=1e-12, atol=1e-14)


def test_the_conservative_scheme_needs_no_smoothing_ratio_and_no_volumes():
    """Its cells are the Voronoi cells: the same solution at any smoothing ratio (the
    neighbour lists only seed the cell search) and whatever volumes are passed."""
    cloud = perturbed_lattice([0, 0], [1, 1], 0.1, 0.3, seed=4)
    boundary = cloud.boundary_mask
    options = dict(dirichlet=(boundary, np.zeros(boundary.sum())), source=1.0)
    reference = solve_pressure(cloud, np.eye(2), **options)
    for extra in ({"smoothing": 0.6}, {"smoothing": 2.5}, {"volumes": 2 * cloud.volumes}):
        np.testing.assert_allclose(solve_pressure(cloud, np.eye(2), **extra, **options),
                                   reference, rtol=1e-11, atol=1e-14)


def test_initial_guess_at_the_solution_needs_no_iteration():
    cloud = lattice([0, 0], [1, 1], 0.125, smoothing_ratio=1.5)
    boundary = cloud.boundary_mask
    values = cloud.points[:, 0]
    mobility = lambda points, pressure: (1.0 + pressure**2)[:, None, None] * np.eye(2)  # noqa: E731
    first, info = solve_pressure(cloud, mobility, dirichlet=(boundary, values[boundary]),
                                 return_info=True)
    assert info.nonlinear.iterations >= 2
    again, info = solve_pressure(cloud, mobility, dirichlet=(boundary, values[boundary]),
                                 initial=first, return_info=True)
    assert info.nonlinear.iterations <= 1
    np.testing.assert_allclose(again, first, atol=1e-9)
