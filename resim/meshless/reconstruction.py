"""Least-squares gradients over the face neighbours of a cloud's virtual faces.

For particle I with face neighbours K (weights w_IK = |A_IK| / |r_IK|, area over distance),
the gradient ``G_I = sum_K c_IK (p_K - p_I)`` minimises sum_K w_IK (p_K - p_I - G.r_IK)^2:
``c_IK = B_I^-1 w_IK r_IK`` with ``B_I = sum_K w_IK r_IK r_IK^T``. It is exact for linear
fields whenever the neighbours span the d directions. A ``mask`` (P,) leaves neighbours out
(across a jump in the coefficient the field has a kink); a particle whose masked neighbours
no longer span d directions keeps all of them (on a grid's faces: all those of its regular
faces, :func:`stencil_mask`).
"""

import numba
import numpy as np

from .small_linalg import CONDITION_LIMIT, invert_in_place
from .sparsity import index_dtype


def face_stencils(faces, n_particles, points, axis_scale=None):
    """CSR (offsets (N+1,), neighbours (Q,), weights (Q,)) of every particle's face
    neighbours, ascending, with the weights |A| / |r| of :mod:`resim.meshless.reconstruction`
    taken in the cloud's metric (coordinates divided by ``axis_scale`` (d,)), where the cells
    are Voronoi cells: a layered cloud weighs its lateral and vertical neighbours alike.
    The neighbours are of :func:`resim.meshless.sparsity.index_dtype` (int32 below 2^31
    particles)."""
    left, right = faces.left, faces.right
    rows = np.concatenate([left, right])
    columns = np.concatenate([right, left])
    scale = np.ones(points.shape[1]) if axis_scale is None else np.asarray(axis_scale, float)
    size = np.linalg.norm(faces.area * scale, axis=1) / np.prod(scale)
    weights = np.concatenate([size, size]) / np.linalg.norm(
        (points[columns] - points[rows]) / scale, axis=1)
    order = np.lexsort((columns, rows))
    rows, columns, weights = rows[order], columns[order], weights[order]
    offsets = np.zeros(n_particles + 1, dtype=np.int64)
    np.add.at(offsets, rows + 1, 1)
    return np.cumsum(offsets), columns.astype(index_dtype(n_particles)), weights


def stencil_mask(faces, n_particles):
    """(Q,) True for the slots of :func:`face_stencils` whose neighbour may enter the
    particle's gradient: those of the faces ``faces.regular`` marks (a grid's connections
    between grid neighbours), every slot when the faces have no such marks."""
    left, right = faces.left, faces.right
    if faces.regular is None:
        return np.ones(2 * left.shape[0], dtype=np.bool_)
    rows = np.concatenate([left, right])
    columns = np.concatenate([right, left])
    order = np.lexsort((columns, rows))
    return np.ascontiguousarray(np.concatenate([faces.regular, faces.regular])[order],
                                dtype=np.bool_)


OPEN_SHARE = 0.01
"""A grid cell whose regular neighbours miss a direction takes its other (fault, pinch-out)
neighbours into its gradient when more than this share of its face area faces that way."""


def grid_fallback(faces, stencil, points, regular):
    """(Q,) the neighbours a grid cell falls back on when its masked ones do not span d
    directions: its regular ones (``regular``, :func:`stencil_mask`), and all of them for a
    cell whose regular ones miss a direction through which it has faces (a cell whose only
    neighbours that way are across a fault). A direction without faces (the vertical of a
    one-layer deck) is no flow direction: the cell's gradient there stays of least norm
    (:func:`gradient_coefficients`), not one fitted to a neighbour across a fault."""
    offsets, neighbours, weights = stencil
    n, d = points.shape
    _, deficient = gradient_coefficients(points, offsets, neighbours, weights, regular,
                                         regular, False)
    if not deficient.any():
        return regular
    rows = np.repeat(np.arange(n), np.diff(offsets))
    r = points[neighbours] - points[rows]
    moments = np.zeros((n, d, d))
    np.add.at(moments, rows, (weights * regular)[:, None, None] * r[:, :, None] * r[:, None, :])
    missing = np.linalg.eigh(moments[deficient])[1][:, :, 0]          # (D, d) least spanned
    size = np.linalg.norm(faces.area, axis=1)
    normals = np.zeros((n, d, d))
    face_moment = faces.area[:, :, None] * faces.area[:, None, :] / size[:, None, None]
    np.add.at(normals, faces.left, face_moment)
    np.add.at(normals, faces.right, face_moment)
    facing = np.einsum("ia,iab,ib->i", missing, normals[deficient], missing)
    open_cells = np.zeros(n, dtype=np.bool_)
    open_cells[deficient] = facing > OPEN_SHARE * np.trace(normals[deficient], axis1=1, axis2=2)
    return regular | open_cells[rows]


@numba.njit(cache=True)
def gradient_coefficients(points, offsets, neighbours, weights, mask, fallback, least_norm):
    """(coefficients (Q, d), deficient (N,)): c_IK of the module docstring over the neighbours
    of ``mask`` (Q,), or of ``fallback`` (Q,) (every neighbour on a Voronoi cloud, a grid's
    regular ones) for a particle whose masked neighbours do not span d directions;
    ``deficient`` flags the particles whose fallback neighbours do not span them either.
    With ``least_norm`` those get the least-squares gradient of least norm over them (B_I's
    pseudo-inverse: the gradient within the directions their neighbours span, none across,
    as the one layer of a grid deck needs); without it, no gradient (zeros)."""
    n, d = points.shape
    coefficients = np.zeros((neighbours.shape[0], d))
    deficient = np.zeros(n, dtype=np.bool_)
    b = np.empty((d, d))
    work = np.empty((d, d))
    inverse = np.empty((d, d))
    r = np.empty(d)
    for i in range(n):
        use = mask
        for attempt in range(2):
            b[:, :] = 0.0
            for slot in range(offsets[i], offsets[i + 1]):
                if not use[slot]:
                    continue
                k = neighbours[slot]
                for a in range(d):
                    r[a] = points[k, a] - points[i, a]
                for a in range(d):
                    for c in range(d):
                        b[a, c] += weights[slot] * r[a] * r[c]
            work[:, :] = b
            if invert_in_place(work, inverse) < CONDITION_LIMIT:
                break
            if attempt == 1:
                deficient[i] = True
                break
            use = fallback
        if deficient[i]:
            if not least_norm:
                continue
            inverse[:, :] = np.linalg.pinv(b, rcond=1e-10)
        for slot in range(offsets[i], offsets[i + 1]):
            if not use[slot]:
                continue
            k = neighbours[slot]
            for a in range(d):
                r[a] = points[k, a] - points[i, a]
            for a in range(d):
                value = 0.0
                for c in range(d):
                    value += inverse[a, c] * r[c]
                coefficients[slot, a] = weights[slot] * value
    return coefficients, deficient


@numba.njit(cache=True)
def tensor_gradients(offsets, neighbours, coefficients, tensor):
    """(N, d, d, d) gradient of a tensor field (N, d, d): [I, c, a, b] = d M_ab / d x_c at I."""
    n, d = tensor.shape[0], tensor.shape[1]
    out = np.zeros((n, d, d, d))
    for i in range(n):
        for slot in range(offsets[i], offsets[i + 1]):
            k = neighbours[slot]
            for c in range(d):
                for a in range(d):
                    for b in range(d):
                        out[i, c, a, b] += coefficients[slot, c] * (tensor[k, a, b] - tensor[i, a, b])
    return out
