"""Small dense linear algebra kernels against numpy."""

import numpy as np
import pytest

from resim.meshless.small_linalg import (CONDITION_LIMIT, invert_in_place, robust_inverse,
                                symmetric_inverse_small)


def random_matrices(size, count, seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(count, size, size)) + size * np.eye(size)


@pytest.mark.parametrize("size", [1, 2, 3, 5, 9])
def test_invert_in_place_matches_numpy_and_reports_the_condition_number(size):
    for matrix in random_matrices(size, 20, seed=size):
        work = matrix.copy()
        inverse = np.empty_like(matrix)
        condition = invert_in_place(work, inverse)
        np.testing.assert_allclose(inverse, np.linalg.inv(matrix), rtol=1e-10, atol=1e-12)
        assert condition == pytest.approx(np.linalg.cond(matrix, 1), rel=1e-10)


def test_invert_in_place_needs_pivoting_and_flags_a_zero_pivot():
    matrix = np.array([[0.0, 2.0], [3.0, 1.0]])  # zero leading pivot
    inverse = np.empty((2, 2))
    invert_in_place(matrix.copy(), inverse)
    np.testing.assert_allclose(inverse, np.linalg.inv(matrix), rtol=1e-14)
    singular = np.array([[1.0, 2.0], [2.0, 4.0]])
    assert invert_in_place(singular.copy(), np.empty((2, 2))) == np.inf


@pytest.mark.parametrize("size", [2, 3, 5, 9])
def test_robust_inverse_regular(size):
    for matrix in random_matrices(size, 10, seed=10 + size):
        inverse = np.empty_like(matrix)
        kept = matrix.copy()
        assert not robust_inverse(matrix, inverse)
        np.testing.assert_array_equal(matrix, kept)  # the input is kept
        np.testing.assert_allclose(inverse @ matrix, np.eye(size), atol=1e-12)


def test_robust_inverse_refines_a_badly_conditioned_matrix():
    # condition 1.6e8: below CONDITION_LIMIT, so a true inverse. Measured |X Q - I| = 3.6e-9
    # (numpy's inv: 1.9e-9).
    rng = np.random.default_rng(7)
    q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    matrix = q @ np.diag([1.0, 0.3, 1e-2, 1e-5, 1e-8]) @ q.T
    inverse = np.empty((5, 5))
    assert not robust_inverse(matrix, inverse)
    assert np.linalg.cond(matrix, 1) < CONDITION_LIMIT
    residual = np.abs(inverse @ matrix - np.eye(5)).max()
    assert residual < 1e-7


@pytest.mark.parametrize("size", [2, 3, 5])
def test_robust_inverse_falls_back_to_the_pseudo_inverse(size):
    rng = np.random.default_rng(size)
    vectors = rng.normal(size=(size, 1))
    matrix = vectors @ vectors.T  # rank one
    inverse = np.empty((size, size))
    assert robust_inverse(matrix, inverse)
    np.testing.assert_allclose(inverse, np.linalg.pinv(matrix, rcond=1e-10), rtol=1e-8, atol=1e-12)
    assert np.all(np.isfinite(inverse))


@pytest.mark.parametrize("size", [1, 2, 3])
def test_symmetric_inverse_small_matches_numpy(size):
    rng = np.random.default_rng(20 + size)
    for _ in range(20):
        root = rng.normal(size=(size, size))
        matrix = root @ root.T + 0.1 * np.eye(size)
        inverse = np.empty((size, size))
        determinant = symmetric_inverse_small(matrix, inverse)
        np.testing.assert_allclose(inverse, np.linalg.inv(matrix), rtol=1e-10,
                                   atol=1e-12 * np.abs(np.linalg.inv(matrix)).max())
        assert determinant == pytest.approx(np.linalg.det(matrix), rel=1e-12)
