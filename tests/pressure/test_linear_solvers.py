"""Linear solvers: every named method agrees with the direct solve."""

import numpy as np
import pytest
import scipy.sparse as sp

from resim import lattice, perturbed_lattice, solve_pressure
from resim.pressure.system import PressureSystem
from resim.pressure.boundary import parse_dirichlet
from resim.pressure.linear_solvers import (DIRECT_LIMIT, SOLVERS, LinearSolverError, choose_solver,
                                  make_preconditioner, solve_linear)

ITERATIVE = tuple(name for name in SOLVERS if name not in ("auto", "direct"))


@pytest.fixture(scope="module")
def pressure_problem():
    """A 71 x 71 jittered cloud (5041 particles, 4761 free unknowns), anisotropic M."""
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 70, 0.2, seed=4, smoothing_ratio=1.5)
    boundary = cloud.boundary_mask
    x = cloud.points
    values = np.sin(2 * x[:, 0]) * np.exp(x[:, 1])
    mobility = np.array([[3.0, 1.0], [1.0, 2.0]])
    source = np.full(cloud.n_particles, 5.0)
    reference = solve_pressure(cloud, mobility, dirichlet=(boundary, values[boundary]),
                               source=source, solver="direct")
    return cloud, mobility, (boundary, values[boundary]), source, reference


def test_the_registry():
    assert set(SOLVERS) == {"auto", "direct", "gmres-amg", "bicgstab-amg", "gmres-ilu",
                            "bicgstab-ilu"}


@pytest.mark.parametrize("solver", ITERATIVE + ("auto",))
def test_every_solver_matches_direct(pressure_problem, solver):
    cloud, mobility, dirichlet, source, reference = pressure_problem
    assert cloud.n_particles >= 5000
    pressure, info = solve_pressure(cloud, mobility, dirichlet=dirichlet, source=source,
                                    solver=solver, return_info=True)
    # measured: <= 8.8e-10 relative (bicgstab-amg), others ~1e-11
    assert np.abs(pressure - reference).max() < 1e-8 * np.abs(reference).max()
    assert info.linear.residual <= 1e-9
    if solver != "auto":
        assert info.linear.method == solver
        assert info.linear.iterations >= 1


def test_solve_linear_on_a_matrix_reports_what_it_did():
    rng = np.random.default_rng(0)
    n = 400
    matrix = sp.diags([-1.0, 2.5, -1.2], [-1, 0, 1], shape=(n, n), format="csr") \
        + sp.random(n, n, density=0.005, random_state=1) * 0.1
    rhs = rng.normal(size=n)
    x_direct, info_direct = solve_linear(matrix, rhs, "direct")
    assert info_direct.method == "direct" and info_direct.residual < 1e-13
    for solver in ITERATIVE:
        x, info = solve_linear(matrix, rhs, solver, rtol=1e-11)
        assert info.residual <= 1e-10
        assert np.abs(x - x_direct).max() < 1e-8 * np.abs(x_direct).max()
        assert info.setup_seconds >= 0 and info.solve_seconds >= 0


def test_auto_picks_direct_for_small_systems():
    matrix = sp.identity(50, format="csr") * 4.0
    x, info = solve_linear(matrix, np.ones(50), "auto")
    assert info.method == "direct"
    np.testing.assert_allclose(x, 0.25, rtol=1e-15)
    assert choose_solver("auto", 1000) == "direct"
    assert choose_solver("auto", DIRECT_LIMIT + 1) == "gmres-amg"
    assert choose_solver("gmres-ilu", 10) == "gmres-ilu"


def test_unknown_solver_name_lists_the_valid_ones():
    listing = r"valid solvers: auto, direct, gmres-amg, bicgstab-amg, gmres-ilu, bicgstab-ilu"
    with pytest.raises(ValueError, match=r"unknown linear solver 'cg'; " + listing):
        solve_linear(sp.identity(3, format="csr"), np.ones(3), "cg")
    with pytest.raises(ValueError, match=r"unknown linear solver 'superlu'"):
        solve_pressure(np.eye(3)[:, :2] * [1, 1], np.eye(2), solver="superlu")
    with pytest.raises(ValueError, match=r"unknown preconditioner 'jacobi'"):
        make_preconditioner(sp.identity(3, format="csr"), "jacobi")


def test_an_iterative_solve_that_misses_its_tolerance_raises(pressure_problem):
    cloud, mobility, dirichlet, source, _ = pressure_problem
    system = PressureSystem(cloud, "consistent", parse_dirichlet(dirichlet, cloud.n_particles))
    matrix, rhs = system.reduced(np.broadcast_to(mobility, (cloud.n_particles, 2, 2)), source)
    with pytest.raises(LinearSolverError, match=r"bicgstab-amg stopped at relative residual"):
        solve_linear(matrix, rhs, "bicgstab-amg", rtol=1e-15, max_iterations=1)


@pytest.mark.parametrize("scheme", ["scalar", "split", "tensor", "consistent"])
def test_auto_solves_every_scheme_on_a_moderate_lattice(scheme):
    # The default solver must work for every registered scheme on a 49 x 49 lattice
    # (2401 particles; 57k non-zeros for scalar, 177k for split and tensor at c = 1.5), where
    # `auto` picks gmres-amg. Measured: scalar, split, consistent agree with direct to 3e-11.
    cloud = lattice([0, 0], [1, 1], 1 / 48, smoothing_ratio=1.5)
    boundary = cloud.boundary_mask
    values = np.sin(3 * cloud.points[:, 0])[boundary]
    problem = dict(dirichlet=(boundary, values), source=np.ones(cloud.n_particles), scheme=scheme)
    reference = solve_pressure(cloud, np.eye(2), solver="direct", **problem)
    pressure = solve_pressure(cloud, np.eye(2), solver="auto", **problem)
    assert np.abs(pressure - reference).max() < 1e-8 * np.abs(reference).max()


@pytest.mark.parametrize("scheme", ["scalar", "split", "tensor", "consistent"])
def test_auto_solves_the_bordered_all_neumann_system(scheme):
    # No Dirichlet particle: the system is bordered by the zero-mean datum (a zero diagonal
    # entry). 41 x 41 lattice at c = 1.5: 28.5k non-zeros (split, tensor: 122k).
    cloud = lattice([0, 0], [1, 1], 1 / 40, smoothing_ratio=1.5)
    x, y = cloud.points.T
    walls = cloud.boundary_mask
    problem = dict(source=2.0 * np.pi**2 * np.cos(np.pi * x) * np.cos(np.pi * y), scheme=scheme,
                   neumann=(walls, cloud.boundary_normals[walls], np.zeros(walls.sum())))
    reference = solve_pressure(cloud, np.eye(2), solver="direct", **problem)
    pressure = solve_pressure(cloud, np.eye(2), solver="auto", **problem)
    assert np.abs(pressure - reference).max() < 1e-8 * np.abs(reference).max()
