"""Sparsity patterns of the meshless operators, built once per cloud.

A pattern is a CSR structure ``(indptr (N+1,), indices (nnz,))`` with sorted
column indices. Schemes refill only the values (``data (nnz,)``) when the
coefficient tensor changes.

* one-ring: row I holds I and its neighbours (the Brookshaw and
  transmissibility schemes);
* two-ring: row I holds every neighbour of a neighbour (products of two
  gradient operators, eqs. (31)-(32)).

Index arrays are int32 when their values fit (:func:`index_dtype`): half the memory of
int64, and scipy.sparse keeps int32 patterns as they are where it would copy int64 ones
down to int32 for every matrix built on them.
"""

import numba
import numpy as np
import scipy.sparse as sp

INT32_LIMIT = np.iinfo(np.int32).max
"""Largest value an int32 index array may hold."""


def index_dtype(largest):
    """np.int32 for index arrays whose values (and counts) are at most ``largest``, when that
    fits (<= :data:`INT32_LIMIT`), else np.int64."""
    return np.int32 if largest <= INT32_LIMIT else np.int64


def one_ring_pattern(cloud):
    """CSR pattern of I together with its neighbours: (indptr, indices)."""
    return _insert_diagonal(cloud.neighbour_offsets, cloud.neighbour_indices)


@numba.njit(cache=True)
def _insert_diagonal(offsets, neighbours):
    n = offsets.shape[0] - 1
    indptr = offsets + np.arange(n + 1)
    indices = np.empty(neighbours.shape[0] + n, dtype=np.int64)
    for i in range(n):
        position = indptr[i]
        placed = False
        for slot in range(offsets[i], offsets[i + 1]):
            j = neighbours[slot]
            if not placed and j > i:
                indices[position] = i
                position += 1
                placed = True
            indices[position] = j
            position += 1
        if not placed:
            indices[position] = i
    return indptr, indices


def two_ring_pattern(cloud):
    """CSR pattern of the neighbours of the neighbours of I: (indptr, indices)."""
    adjacency = _adjacency(cloud)
    square = (adjacency @ adjacency).tocsr()
    square.sort_indices()
    return square.indptr.astype(np.int64), square.indices.astype(np.int64)


def _adjacency(cloud):
    n = cloud.n_particles
    data = np.ones(cloud.n_pairs + n, dtype=np.float64)
    rows = np.concatenate([np.repeat(np.arange(n), cloud.neighbour_counts()), np.arange(n)])
    cols = np.concatenate([cloud.neighbour_indices, np.arange(n)])
    matrix = sp.csr_matrix((data, (rows, cols)), shape=(n, n))
    matrix.sort_indices()
    return matrix


@numba.njit(cache=True)
def locate_one_ring(indptr, indices, offsets, neighbours):
    """Positions in a pattern of every pair (I, J) and of every diagonal (I, I).

    Returns pair_position (P,) and diagonal_position (N,) into the pattern's data.
    The pattern must contain the one-ring of every particle.
    """
    n = offsets.shape[0] - 1
    pair_position = np.empty(neighbours.shape[0], dtype=np.int64)
    diagonal_position = np.empty(n, dtype=np.int64)
    for i in range(n):
        start, stop = indptr[i], indptr[i + 1]
        row = indices[start:stop]
        diagonal_position[i] = start + np.searchsorted(row, i)
        for slot in range(offsets[i], offsets[i + 1]):
            pair_position[slot] = start + np.searchsorted(row, neighbours[slot])
    return pair_position, diagonal_position
