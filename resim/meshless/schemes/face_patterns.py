"""Sparsity patterns of the face-flux forms: the flux matrix (faces x particles) and the
system matrix, with the positions of every flux entry in the system's rows.

Every array is of :func:`resim.meshless.sparsity.index_dtype` for the largest value it can
hold (int32 below 2^31 entries), indptr and indices of one pattern alike (scipy.sparse
takes them as they are)."""

import numba
import numpy as np

from ..sparsity import index_dtype


def flux_pattern(left, right, offsets, neighbours):
    """CSR (indptr (F+1,), indices) of every face's columns, ascending: a, b and their face
    neighbours (each particle's neighbours are ascending; the two lists are merged)."""
    return _flux_pattern(left, right, offsets, neighbours,
                         index_dtype(flux_entries_bound(left, right, offsets)))


def flux_entries_bound(left, right, offsets):
    """The most entries the flux matrix can have: 2 + both particles' neighbour counts per
    face."""
    counts = np.diff(offsets)
    return 2 * left.size + int(counts[left].sum()) + int(counts[right].sum())


@numba.njit(cache=True)
def _flux_pattern(left, right, offsets, neighbours, index_type):
    nf = left.shape[0]
    indptr = np.zeros(nf + 1, dtype=index_type)
    total = 0
    for f in range(nf):
        total += 2 + (offsets[left[f] + 1] - offsets[left[f]]) + \
            (offsets[right[f] + 1] - offsets[right[f]])
    columns = np.empty(total, dtype=index_type)
    kept = 0
    for f in range(nf):
        a, b = left[f], right[f]
        i, i_end = offsets[a], offsets[a + 1]
        j, j_end = offsets[b], offsets[b + 1]
        last = -1
        extra_a, extra_b = True, True        # a and b themselves, in order
        while True:
            best = -1
            if i < i_end:
                best = neighbours[i]
            if j < j_end and (best < 0 or neighbours[j] < best):
                best = neighbours[j]
            if extra_a and (best < 0 or a < best):
                best = a
            if extra_b and (best < 0 or b < best):
                best = b
            if best < 0:
                break
            if best != last:
                columns[kept] = best
                kept += 1
                last = best
            if i < i_end and neighbours[i] == best:
                i += 1
            if j < j_end and neighbours[j] == best:
                j += 1
            if extra_a and a == best:
                extra_a = False
            if extra_b and b == best:
                extra_b = False
        indptr[f + 1] = kept
    return indptr, columns[:kept].copy()


def system_pattern(n, left, right, flux_indptr, flux_indices):
    """The system matrix pattern (indptr (N+1,), indices; row I: the columns of every face of
    I, and I) and where every flux-matrix entry goes in it for the face's left and right rows
    (nnz_F,) each: its offset from the start of that row, of the smallest unsigned type that
    holds the longest row (uint8 on any 2D cloud)."""
    ends = np.concatenate([left, right])
    order = np.argsort(ends, kind="stable")
    starts = np.searchsorted(ends[order], np.arange(n + 1)).astype(np.int64)
    del ends
    faces_of = (order % max(left.size, 1)).astype(index_dtype(left.size))
    del order
    counts = _row_lengths(n, starts, faces_of, flux_indptr, flux_indices)
    index_type = index_dtype(int(counts.sum()))
    indptr = np.zeros(n + 1, dtype=index_type)
    np.cumsum(counts, out=indptr[1:])
    offset_type = smallest_unsigned(int(counts.max(initial=0)))
    return (indptr, *_fill_system_pattern(n, left, starts, faces_of, flux_indptr, flux_indices,
                                          indptr, offset_type))


def smallest_unsigned(largest):
    """The smallest of uint8, uint16, uint32 that holds ``largest``."""
    return next(kind for kind in (np.uint8, np.uint16, np.uint32)
                if largest <= np.iinfo(kind).max)


@numba.njit(cache=True)
def _row_lengths(n, starts, faces_of, flux_indptr, flux_indices):
    """(N,) the length of every system row: I and the columns of I's faces."""
    seen = -np.ones(n, dtype=np.int64)
    counts = np.zeros(n, dtype=np.int64)
    for i in range(n):
        seen[i] = i
        count = 1
        for slot in range(starts[i], starts[i + 1]):
            f = faces_of[slot]
            for k in range(flux_indptr[f], flux_indptr[f + 1]):
                column = flux_indices[k]
                if seen[column] != i:
                    seen[column] = i
                    count += 1
        counts[i] = count
    return counts


@numba.njit(cache=True)
def _fill_system_pattern(n, left, starts, faces_of, flux_indptr, flux_indices, indptr,
                         offset_type):
    """(indices, left_offset, right_offset) of :func:`system_pattern` on its indptr."""
    seen = -np.ones(n, dtype=np.int64)
    position = np.zeros(n, dtype=np.int64)
    indices = np.empty(indptr[-1], dtype=indptr.dtype)
    left_offset = np.empty(flux_indices.shape[0], dtype=offset_type)
    right_offset = np.empty(flux_indices.shape[0], dtype=offset_type)
    for i in range(n):                          # sorted rows, then the offsets in them
        m = indptr[i]
        seen[i] = i
        indices[m] = i
        m += 1
        for slot in range(starts[i], starts[i + 1]):
            f = faces_of[slot]
            for k in range(flux_indptr[f], flux_indptr[f + 1]):
                column = flux_indices[k]
                if seen[column] != i:
                    seen[column] = i
                    indices[m] = column
                    m += 1
        row = np.sort(indices[indptr[i]:indptr[i + 1]])
        indices[indptr[i]:indptr[i + 1]] = row
        for q in range(row.shape[0]):
            position[row[q]] = q
        for slot in range(starts[i], starts[i + 1]):
            f = faces_of[slot]
            target = left_offset if left[f] == i else right_offset
            for k in range(flux_indptr[f], flux_indptr[f + 1]):
                target[k] = position[flux_indices[k]]
    return indices, left_offset, right_offset


@numba.njit(cache=True)
def diagonal_positions(indptr, indices):
    n = indptr.shape[0] - 1
    out = np.empty(n, dtype=indptr.dtype)
    for i in range(n):
        out[i] = indptr[i] + np.searchsorted(indices[indptr[i]:indptr[i + 1]], i)
    return out
