"""The values of the conservative scheme's face-flux matrix, filled whole or refilled only
where the tensor changed.

The outflow coefficients of a face (a, b) depend on the tensor M at a and b (the pair
tensor, its scales and inverses) and on the gradients of M at a and b, that is on M at a, b
and their face neighbours; everything else they use (geometry, the material's masked
gradient coefficients, smooth particles and side weights) is fixed once the material is.
A refill (:func:`changed_faces`) therefore recomputes the faces with a particle whose face
neighbourhood (the particle included) saw M change, and computes every such face whole, by
the same operations in the same order as a full fill: the values are bit-identical to a
full fill's. The position of every entry in its face row is looked up once
(:func:`flux_positions`), not searched for every entry.
"""

import numba
import numpy as np

from .face_patterns import smallest_unsigned
from .pair_means import face_pair_mean, normalised_inverse

CENTROID_SHIFT_LIMIT = 0.5
"""Largest relative change (Frobenius) of a face tensor by its move to the centroid: a
linear M on a reasonable cloud moves it by a few per cent; a steep front is cut back
(continuously) so that the face tensor stays positive definite."""


def flux_positions(left, right, offsets, neighbours, flux_indptr, flux_indices):
    """CSR (indptr (F+1,), positions) of every face's entries of the flux matrix, relative to
    the start of its row: a, b, then a's face neighbours and b's in stencil order. The indptr
    has the flux pattern's dtype (its last value is the bound that pattern was typed by), the
    positions the smallest unsigned type that holds the longest row (uint8 on any 2D cloud:
    a quarter of int32's memory)."""
    position_type = smallest_unsigned(int(np.diff(flux_indptr).max(initial=0)))
    return _flux_positions(left, right, offsets, neighbours, flux_indptr, flux_indices,
                           position_type)


@numba.njit(cache=True)
def _flux_positions(left, right, offsets, neighbours, flux_indptr, flux_indices, position_type):
    n_faces = left.shape[0]
    indptr = np.zeros(n_faces + 1, dtype=flux_indptr.dtype)
    for f in range(n_faces):
        a, b = left[f], right[f]
        indptr[f + 1] = indptr[f] + 2 + (offsets[a + 1] - offsets[a]) + \
            (offsets[b + 1] - offsets[b])
    positions = np.empty(indptr[-1], dtype=position_type)
    for f in range(n_faces):
        a, b = left[f], right[f]
        row = flux_indices[flux_indptr[f]:flux_indptr[f + 1]]
        q = indptr[f]
        positions[q] = np.searchsorted(row, a)
        positions[q + 1] = np.searchsorted(row, b)
        q += 2
        for owner in (a, b):
            for slot in range(offsets[owner], offsets[owner + 1]):
                positions[q] = np.searchsorted(row, neighbours[slot])
                q += 1
    return indptr, positions


@numba.njit(cache=True)
def changed_faces(previous, tensor, offsets, neighbours, left, right):
    """(faces (k,), needed (N,)): the faces whose values differ between the tensor fields
    ``previous`` and ``tensor`` (N, d, d) (a particle of theirs has a face neighbour, or is
    one, whose M changed in any bit), and their particles."""
    n, d = tensor.shape[0], tensor.shape[1]
    changed = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        for u in range(d):
            for v in range(d):
                if previous[i, u, v] != tensor[i, u, v]:
                    changed[i] = True
    touched = changed.copy()
    for i in range(n):
        for slot in range(offsets[i], offsets[i + 1]):
            if changed[neighbours[slot]]:
                touched[i] = True
                break
    faces = np.empty(left.shape[0], dtype=np.int64)
    needed = np.zeros(n, dtype=np.bool_)
    count = 0
    for f in range(left.shape[0]):
        if touched[left[f]] or touched[right[f]]:
            faces[count] = f
            count += 1
            needed[left[f]] = True
            needed[right[f]] = True
    return faces[:count], needed


@numba.njit(cache=True)
def particle_terms(tensor, needed, offsets, neighbours, coefficients):
    """(scales (N,), inverses (N, d, d), gradient (N, d, d, d)) of the tensor field at the
    ``needed`` particles (N,) (elsewhere undefined): those of
    :func:`resim.meshless.schemes.pair_means.normalised_inverses` and
    :func:`resim.meshless.reconstruction.tensor_gradients`, computed alike."""
    n, d = tensor.shape[0], tensor.shape[1]
    scales = np.empty(n)
    inverses = np.empty((n, d, d))
    gradient = np.empty((n, d, d, d))
    work = np.empty((d, d))
    for i in range(n):
        if not needed[i]:
            continue
        normalised_inverse(tensor, i, scales, inverses, work)
        for c in range(d):
            for a in range(d):
                for b in range(d):
                    gradient[i, c, a, b] = 0.0
        for slot in range(offsets[i], offsets[i + 1]):
            k = neighbours[slot]
            for c in range(d):
                for a in range(d):
                    for b in range(d):
                        gradient[i, c, a, b] += coefficients[slot, c] * (tensor[k, a, b] -
                                                                         tensor[i, a, b])
    return scales, inverses, gradient


@numba.njit(cache=True)
def fill_faces(faces, points, left, right, area, centroid, tensor, scales, inverses, interface,
               gradient, smooth, side_weights, offsets, neighbours, coefficients, indptr,
               position_indptr, positions, data, tau_out, fractions):
    """Write the outflow coefficients of each of ``faces`` (k,) into its row of the flux
    matrix (``data``, rows ``indptr``; entry positions of :func:`flux_positions`) and its
    two-point coefficient into ``tau_out`` (F,); the other faces are left as they are.
    ``side_weights`` (F, 2): the weights of the two gradients in halves (uint8).
    ``fractions`` (F,) where each face cuts the segment between its particles, or empty
    for faces midway (Voronoi): the pair tensor's weights and the point it is moved from."""
    d = points.shape[1]
    pair = np.empty((d, d))
    shift = np.empty((d, d))
    t = np.empty(d)
    r = np.empty(d)
    perp = np.empty(d)
    for f in faces:
        a, b = left[f], right[f]
        face_pair_mean(tensor, scales, inverses, interface, a, b, fractions, f, pair)
        t_face = 0.5 if fractions.shape[0] == 0 else fractions[f]
        if smooth[a] and smooth[b]:
            # move M_s to the face centroid with the mean gradient of M (written out here: a
            # call with this many arrays costs as much as the arithmetic)
            size = 0.0
            change = 0.0
            for u in range(d):
                for v in range(d):
                    value = 0.0
                    for c in range(d):
                        if fractions.shape[0] == 0:
                            offset = centroid[f, c] - 0.5 * (points[a, c] + points[b, c])
                        else:
                            offset = centroid[f, c] - (points[a, c] + t_face *
                                                       (points[b, c] - points[a, c]))
                        value += 0.5 * (gradient[a, c, u, v] + gradient[b, c, u, v]) * offset
                    shift[u, v] = value
                    size += pair[u, v] * pair[u, v]
                    change += value * value
            scale = 1.0
            if change > CENTROID_SHIFT_LIMIT * CENTROID_SHIFT_LIMIT * size:
                scale = CENTROID_SHIFT_LIMIT * np.sqrt(size / change)
            for u in range(d):
                for v in range(d):
                    pair[u, v] += scale * shift[u, v]
        normal_distance = 0.0
        for u in range(d):
            r[u] = points[b, u] - points[a, u]
            normal_distance += area[f, u] * r[u]
            value = 0.0
            for v in range(d):
                value += pair[u, v] * area[f, v]
            t[u] = value
        tau = 0.0
        for u in range(d):
            tau += t[u] * area[f, u]
        tau /= normal_distance
        tau_out[f] = tau
        for u in range(d):
            perp[u] = t[u] - tau * r[u]
        start = indptr[f]
        for k in range(start, indptr[f + 1]):
            data[k] = 0.0
        q = position_indptr[f]
        data[start + positions[q + 1]] -= tau
        data[start + positions[q]] += tau
        q += 2
        for side in range(2):
            owner = a if side == 0 else b
            weight = 0.5 * side_weights[f, side]      # stored in halves
            if weight == 0.0:
                q += offsets[owner + 1] - offsets[owner]
                continue
            total = 0.0
            for slot in range(offsets[owner], offsets[owner + 1]):
                value = 0.0
                for u in range(d):
                    value += perp[u] * coefficients[slot, u]
                value *= weight
                data[start + positions[q]] -= value
                q += 1
                total += value
            data[start + positions[position_indptr[f] + side]] += total
