"""The reused AMG preconditioner of a time loop: refreshed operators, a structure rebuilt only
when it stops working, every solve at its tolerance; its kernels against plain twins."""

import numpy as np
import pytest
import scipy.sparse as sp

from resim import perturbed_lattice
from resim.pressure.amg import (
    AMGHierarchy,
    _ones,
    _product,
    _structural_product,
    _transposed_product,
    right_gmres,
)
from resim.pressure.boundary import parse_dirichlet
from resim.pressure.linear_solvers import ReusedPreconditioner
from resim.pressure.system import PressureSystem

RTOL = 1e-12
STEPS = 30


@pytest.fixture(scope="module")
def flood():
    """A jittered 45 x 45 cloud (conservative scheme, a non-symmetric matrix), its left side
    held at a pressure, and the matrices of a front of mobility 5:1 crossing it in STEPS
    steps (the total mobility of a waterflood, smoothed over a few spacings)."""
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 44, 0.25, seed=7)
    fixed = cloud.points[:, 0] < 1e-9
    system = PressureSystem(cloud, "conservative",
                            parse_dirichlet((fixed, np.zeros(fixed.sum())), cloud.n_particles))
    source = np.where(cloud.points[:, 0] > 1 - 1e-9, 1.0, 0.0)
    permeability = np.array([[2.0, 0.3], [0.3, 1.0]])
    systems = []
    for step in range(STEPS):
        front = (step + 1) / STEPS
        mobility = 0.2 + 0.8 / (1 + np.exp((cloud.points[:, 0] - front) / 0.03))
        systems.append(system.reduced(permeability * mobility[:, None, None], source))
    return systems


def test_a_moving_front_keeps_one_structure_and_every_tolerance(flood):
    solver = ReusedPreconditioner("gmres-amg", RTOL)
    iterations = []
    for matrix, rhs in flood:
        x, info = solver.solve(matrix, rhs)
        assert np.linalg.norm(matrix @ x - rhs) <= RTOL * np.linalg.norm(rhs)
        assert info.residual <= RTOL
        iterations.append(info.iterations)
    assert solver.solves == STEPS
    assert solver.builds == 1      # measured 1; the old 2x+5 rule rebuilt at every one of the 30
    assert solver.refreshes == STEPS - 1
    assert max(iterations) <= 15   # measured 14, as many as a structure built for each matrix


def test_a_structure_that_stops_working_is_rebuilt_and_the_solve_goes_on(flood):
    """A structure built for a 1e4 mobility contrast across the middle, reused for the flood:
    its trial overruns, the structure is rebuilt at once and the solve finishes from its
    iterate; the next solves reuse the new structure."""
    matrix, rhs = flood[0]
    solver = ReusedPreconditioner("gmres-amg", RTOL)
    scale = sp.diags(np.where(np.arange(matrix.shape[0]) % 2 == 0, 1e4, 1.0))
    solver.solve((scale @ matrix).tocsr(), scale @ rhs)
    assert solver.builds == 1
    for matrix, rhs in flood[:5]:
        x, _ = solver.solve(matrix, rhs)
        assert np.linalg.norm(matrix @ x - rhs) <= RTOL * np.linalg.norm(rhs)
    assert solver.builds == 2


def test_a_new_pattern_builds_a_new_structure(flood):
    solver = ReusedPreconditioner("gmres-amg", RTOL)
    matrix, rhs = flood[0]
    solver.solve(matrix, rhs)
    bigger = sp.block_diag([matrix, matrix], format="csr")
    _, info = solver.solve(bigger, np.concatenate([rhs, rhs]))
    assert solver.builds == 2 and info.residual <= RTOL


def test_the_previous_solution_starts_the_next_solve(flood):
    """The same system twice: the second solve starts at the solution and takes no step."""
    solver = ReusedPreconditioner("gmres-amg", RTOL)
    matrix, rhs = flood[10]
    solver.solve(matrix, rhs)
    _, info = solver.solve(matrix, rhs)
    assert info.iterations == 0


def test_refreshed_operators_are_the_galerkin_products(flood):
    """The compiled product on the structural pattern against scipy's R (A P)."""
    hierarchy = AMGHierarchy(flood[0][0])
    matrix = flood[-1][0]
    hierarchy.refresh(matrix)
    fine = hierarchy.compress(matrix)
    assert abs(fine - matrix).max() <= 1e-13 * abs(matrix).max()
    for level, (interpolation, restriction) in enumerate(hierarchy.transfers):
        reference = restriction @ (hierarchy.operators[level] @ interpolation)
        difference = abs(hierarchy.operators[level + 1] - reference).max()
        assert difference <= 1e-13 * abs(reference).max()


def test_the_restriction_from_the_interpolation_gives_the_explicit_one_bit_for_bit(flood):
    """R A P with R = P^T taken from P gives the product with R stored as CSR, and the
    cycle's restriction (P's transposed view) the same values."""
    hierarchy = AMGHierarchy(flood[0][0])
    fine = hierarchy.operators[0]
    vector = np.random.default_rng(5).normal(size=fine.shape[0])
    for level, (interpolation, restriction) in enumerate(hierarchy.transfers):
        operator = hierarchy.operators[level]
        explicit = interpolation.T.tocsr()
        left, product = hierarchy._patterns[level]
        middle = _product(operator, interpolation, left)
        ours = _transposed_product(interpolation, middle, product)
        theirs = _product(explicit, middle, product)
        assert np.array_equal(ours.data, theirs.data)
        assert np.array_equal(ours.data, hierarchy.operators[level + 1].data)
        assert np.array_equal(restriction @ vector, explicit @ vector)
        vector = explicit @ vector


def test_the_product_kernel_holds_every_structural_entry():
    """Entries that cancel for one set of values are kept in the pattern."""
    left = sp.csr_matrix(np.array([[1.0, 1.0], [0.0, 2.0]]))
    right = sp.csr_matrix(np.array([[1.0], [-1.0]]))
    pattern = _structural_product(_ones(left), _ones(right))
    assert pattern[1].size == 2
    product = _product(left, right, pattern)
    assert np.array_equal(product.toarray(), (left @ right).toarray())


def test_right_gmres_stops_at_the_true_residual():
    rng = np.random.default_rng(3)
    matrix = sp.csr_matrix(np.eye(40) * 4 + rng.normal(size=(40, 40)) * 0.3)
    rhs = rng.normal(size=40)
    for restart in (5, 50):
        x, iterations = right_gmres(matrix, rhs, lambda v: v / 4, None, 1e-12, 500, restart)
        assert np.linalg.norm(matrix @ x - rhs) <= 1e-12
        assert np.allclose(x, np.linalg.solve(matrix.toarray(), rhs), rtol=0, atol=1e-11)
    _, iterations = right_gmres(matrix, rhs, lambda v: v / 4, None, 1e-12, 3, 50)
    assert iterations == 3


def test_a_pattern_that_cannot_change_is_kept_by_reference_any_other_copied(flood):
    matrix, _ = flood[0]
    indptr, indices = matrix.indptr.copy(), matrix.indices.copy()
    writeable = sp.csr_matrix((matrix.data, indices, indptr), shape=matrix.shape)
    copied = AMGHierarchy(writeable)
    assert not np.shares_memory(copied.pattern[1], indices)
    indices[[0, 1]] = indices[[1, 0]]            # the caller changes its pattern afterwards
    assert not copied.fits(writeable) and copied.fits(matrix)
    frozen_indptr, frozen_indices = matrix.indptr.copy(), matrix.indices.copy()
    frozen_indptr.flags.writeable = frozen_indices.flags.writeable = False
    frozen = sp.csr_matrix((matrix.data, frozen_indices, frozen_indptr), shape=matrix.shape)
    kept = AMGHierarchy(frozen)
    assert np.shares_memory(kept.pattern[1], frozen_indices)
    assert kept.fits(matrix) and kept.fits(frozen)
    for ours, theirs in zip(kept.operators, copied.operators):
        assert np.array_equal(ours.data, theirs.data)
