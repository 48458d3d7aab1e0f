"""Sparsity patterns of the operators against sets built by brute force."""

import numpy as np
import pytest

from resim import perturbed_lattice
from resim.meshless.sparsity import locate_one_ring, one_ring_pattern, two_ring_pattern


@pytest.fixture(scope="module")
def cloud():
    return perturbed_lattice([0, 0], [1, 0.7], 0.1, 0.25, seed=5, smoothing_ratio=1.3)


def rows_of(indptr, indices):
    return [indices[indptr[i]:indptr[i + 1]] for i in range(indptr.size - 1)]


def neighbour_sets(cloud):
    offsets, indices = cloud.neighbour_offsets, cloud.neighbour_indices
    return [set(indices[offsets[i]:offsets[i + 1]].tolist()) for i in range(cloud.n_particles)]


def test_one_ring_pattern_is_self_plus_neighbours_sorted(cloud):
    indptr, indices = one_ring_pattern(cloud)
    assert indptr.dtype == np.int64 and indices.dtype == np.int64
    assert indptr.size == cloud.n_particles + 1 and indices.size == cloud.n_pairs + cloud.n_particles
    for i, (row, near) in enumerate(zip(rows_of(indptr, indices), neighbour_sets(cloud))):
        assert np.array_equal(row, sorted(near | {i}))


def test_two_ring_pattern_is_neighbours_of_neighbours(cloud):
    indptr, indices = two_ring_pattern(cloud)
    near = neighbour_sets(cloud)
    for i, row in enumerate(rows_of(indptr, indices)):
        ring = {i} | near[i]
        expected = set().union(*({k} | near[k] for k in ring))
        assert np.array_equal(row, sorted(expected))


@pytest.mark.parametrize("pattern", [one_ring_pattern, two_ring_pattern])
def test_locate_one_ring_finds_every_pair_and_diagonal(cloud, pattern):
    indptr, indices = pattern(cloud)
    pair_position, diagonal_position = locate_one_ring(indptr, indices, cloud.neighbour_offsets,
                                                       cloud.neighbour_indices)
    rows = np.repeat(np.arange(cloud.n_particles), cloud.neighbour_counts())
    # the located position holds the right column and lies in the right row
    np.testing.assert_array_equal(indices[pair_position], cloud.neighbour_indices)
    assert np.all((pair_position >= indptr[rows]) & (pair_position < indptr[rows + 1]))
    np.testing.assert_array_equal(indices[diagonal_position], np.arange(cloud.n_particles))
    assert np.all((diagonal_position >= indptr[:-1]) & (diagonal_position < indptr[1:]))
    assert np.unique(pair_position).size == pair_position.size
