"""Virtual faces of a cloud: its Voronoi cells clipped to the cloud's box, as a face list.

Each particle's cell is the set of points nearer to it than to any other particle (in the
cloud's metric: coordinates scaled per axis by ``cloud.axis_scale``, the Voronoi diagram
computed there and mapped back), clipped to the box. The cells tile the box, so the face
between I and J is the same seen from either side: its area vector ``A_IJ = -A_JI`` and its
centroid. That gives, to round-off,

* closure: ``sum_J A_IJ + (boundary pieces of I) = 0`` (the divergence theorem for constants);
* the volume identity: ``sum_J A_IJ (x_IJ - x_I)^T + (boundary) = V_I Id`` (for linear fields),

with ``V_I`` the cell volume. A conservative flux form built on these faces is exact for
linear fields. The cells are computed locally (:mod:`resim.meshless.cells2d`, ``cells3d``)
from the cloud's neighbour lists; a cell that the neighbour lists cannot certify complete is
redone with the neighbours a k-d tree finds within twice its radius.
"""

from dataclasses import dataclass

import numba
import numpy as np
from scipy.spatial import cKDTree

from . import cells2d, cells3d
from .sparsity import index_dtype

TOLERANCE = 1e-10
"""Faces and edges shorter than this fraction of the spacing are degenerate (dropped)."""

MAX_RETRIES = 6

CHUNK_PARTICLES = 65536
"""Particles clipped per call of the cell kernel in its first pass: its slot arrays, 20 or
so slots per particle and 2 d floats per slot, stay at ~40 MB (2D) instead of ~650 MB for
10^6 particles (:func:`_clipped_in_chunks`)."""


@dataclass(frozen=True, eq=False)
class VirtualFaces:
    """The faces (F of them) and cells of a cloud, in physical coordinates.

    left, right (F,): the particles of each face, left < right (int32 below 2^31
    particles, :func:`resim.meshless.sparsity.index_dtype`); area (F, d): area vector
    |s| n from left to right [m^(d-1)]; centroid (F, d) [m]; volumes (N,) cell volumes [m^d];
    the pieces of the cells on the box sides (lower x, upper x, lower y, ...; outward
    normals :meth:`side_normals`) only for the B cells that have any: side_cells (B,),
    side_cell_area (B, 2d) [m^(d-1)] and side_cell_centroid (B, 2d, d) [m]; the
    :attr:`side_area` and :attr:`side_centroid` of every cell are made from them on access.
    """

    left: np.ndarray
    right: np.ndarray
    area: np.ndarray
    centroid: np.ndarray
    volumes: np.ndarray
    side_cells: np.ndarray
    side_cell_area: np.ndarray
    side_cell_centroid: np.ndarray
    fractions: np.ndarray = None
    regular: np.ndarray = None

    @property
    def side_area(self):
        """(N, 2d) the area of each cell's piece on each box side, zero for none [m^(d-1)]."""
        out = np.zeros((self.volumes.size, self.side_cell_area.shape[1]))
        out[self.side_cells] = self.side_cell_area
        return out

    @property
    def side_centroid(self):
        """(N, 2d, d) the centroid of each cell's piece on each box side, zero for none [m]."""
        out = np.zeros((self.volumes.size, *self.side_cell_centroid.shape[1:]))
        out[self.side_cells] = self.side_cell_centroid
        return out

    @property
    def n_faces(self):
        return self.left.shape[0]

    @property
    def dimension(self):
        return self.area.shape[1]

    def side_normals(self):
        """(2d, d) outward unit normals of the box sides."""
        d = self.dimension
        normals = np.zeros((2 * d, d))
        for axis in range(d):
            normals[2 * axis, axis], normals[2 * axis + 1, axis] = -1.0, 1.0
        return normals

    def boundary_area_vectors(self):
        """(N, d) sum of the outward area vectors of each cell's box pieces [m^(d-1)]."""
        return self.side_area @ self.side_normals()

    def closure(self):
        """(N, d) sum of each cell's area vectors, boundary included: zero to round-off."""
        total = self.boundary_area_vectors().copy()
        np.add.at(total, self.left, self.area)
        np.add.at(total, self.right, -self.area)
        return total


def virtual_faces(cloud):
    """The :class:`VirtualFaces` of a cloud (2D or 3D, with a box ``cloud.lower .. upper``):
    the cloud's own ``faces`` when it has them (a corner-point grid's cells), else its
    Voronoi cells."""
    if cloud.faces is not None:
        return cloud.faces
    d = cloud.dimension
    if d == 1:
        return _faces_1d(cloud)
    scale = cloud.axis_scale
    points = np.ascontiguousarray(cloud.points / scale)
    lower, upper = cloud.lower / scale, cloud.upper / scale
    kernel = cells2d.clip_cells if d == 2 else cells3d.clip_cells
    tolerance = TOLERANCE * cloud.spacing
    width = cloud.smoothing_ratio * cloud.local_spacing
    volumes, side_area, side_centroid, radius, complete, slots = _clipped_in_chunks(
        kernel, points, cloud, width, lower, upper, tolerance)
    redo = np.flatnonzero(~complete)
    tree = cKDTree(points) if redo.size else None
    for _ in range(MAX_RETRIES):
        if redo.size == 0:
            break
        width[redo] = 2.0 * np.maximum(radius[redo], width[redo])
        offsets, indices = _candidates(tree, points, redo, 2.0 * width[redo])
        found = kernel(points, redo, offsets, indices, width[redo], lower, upper, tolerance)
        slots = [_without(piece, redo) for piece in slots]
        slots.append((np.repeat(redo, np.diff(offsets)), indices, found[0], found[1]))
        volumes[redo], side_area[redo], side_centroid[redo], radius[redo] = found[2:6]
        redo = redo[~found[6]]
    if redo.size:
        raise ValueError(f"the cells of particles {redo[:10].tolist()} cannot be closed: their "
                         "neighbourhoods are empty or degenerate (isolated or collinear points)")
    left, right, area, centroid = _matched_faces(slots, tolerance, cloud)
    factor = float(np.prod(scale))
    return _with_sides(left, right, factor * area / scale, centroid * scale, factor * volumes,
                       factor * side_area / np.repeat(scale, 2), side_centroid * scale)


def _with_sides(left, right, area, centroid, volumes, side_area, side_centroid):
    """:class:`VirtualFaces` from the side pieces of every cell (N, 2d) and (N, 2d, d), kept
    for the cells with any (a few per cent of a large cloud's)."""
    n = volumes.size
    cells = np.flatnonzero(_any_bit(side_area.reshape(n, -1)) |
                           _any_bit(side_centroid.reshape(n, -1)))
    return VirtualFaces(left, right, area, centroid, volumes, cells, side_area[cells],
                        side_centroid[cells])


def _clipped_in_chunks(kernel, points, cloud, width, lower, upper, tolerance):
    """The first pass of the cell kernel over every particle, :data:`CHUNK_PARTICLES` at a time:
    (volumes (N,), side_area, side_centroid, radius (N,), complete (N,), [slot piece]), the
    slot piece (rows, columns, area, centroid) holding only the slots with a face
    (:func:`_real`), in slot order: the kernel's values, each cell computed alone, as one
    pass over all particles gives them, without its (P, d) slot arrays (P ~ 20 N)."""
    n, d = cloud.n_particles, cloud.dimension
    offsets, indices = cloud.neighbour_offsets, cloud.neighbour_indices
    volumes, radius = np.empty(n), np.empty(n)
    side_area, side_centroid = np.empty((n, 2 * d)), np.empty((n, 2 * d, d))
    complete = np.empty(n, dtype=np.bool_)
    pieces = []
    threshold = TOLERANCE * cloud.spacing ** (d - 1)
    chunk = CHUNK_PARTICLES
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        first, last = offsets[start], offsets[stop]
        particles = np.arange(start, stop, dtype=np.int64)
        found = kernel(points, particles, offsets[start:stop + 1] - first,
                       indices[first:last], width[start:stop], lower, upper, tolerance)
        volumes[start:stop], side_area[start:stop], side_centroid[start:stop] = found[2:5]
        radius[start:stop], complete[start:stop] = found[5:7]
        real = np.flatnonzero(_real(found[0], threshold))
        rows = np.repeat(particles, np.diff(offsets[start:stop + 1]))
        pieces.append((rows[real], indices[first + real], found[0][real], found[1][real]))
    merged = tuple(np.concatenate([piece[k] for piece in pieces]) for k in range(4))
    return volumes, side_area, side_centroid, radius, complete, [merged]


def _any_bit(values):
    """(rows,) True where a row of ``values`` (rows, k) holds anything but +0.0."""
    return ((values != 0) | np.signbit(values)).any(axis=1)


def _faces_1d(cloud):
    """1D: a face (area 1) between consecutive particles at their midpoint; the cells reach
    the box ends."""
    x = cloud.points[:, 0]
    order = np.argsort(x, kind="stable")
    sorted_x = x[order]
    middle = 0.5 * (sorted_x[1:] + sorted_x[:-1])
    left, right = order[:-1], order[1:]
    swap = left > right
    area = np.where(swap, -1.0, 1.0)[:, None]
    low, high = np.where(swap, right, left), np.where(swap, left, right)
    edges = np.concatenate([[cloud.lower[0]], middle, [cloud.upper[0]]])
    volumes = np.empty(x.size)
    volumes[order] = np.diff(edges)
    side_area = np.zeros((x.size, 2))
    side_centroid = np.zeros((x.size, 2, 1))
    side_area[order[0], 0], side_area[order[-1], 1] = 1.0, 1.0
    side_centroid[order[0], 0, 0], side_centroid[order[-1], 1, 0] = edges[0], edges[-1]
    return _with_sides(low.astype(np.int64), high.astype(np.int64), area, middle[:, None],
                        volumes, side_area, side_centroid)


def _candidates(tree, points, particles, radii):
    """CSR (offsets, indices) of the points within ``radii`` of each particle (itself left out)."""
    lists = tree.query_ball_point(points[particles], radii)
    found = [np.asarray([j for j in near if j != i], dtype=np.int64)
             for i, near in zip(particles, lists)]
    offsets = np.concatenate([[0], np.cumsum([f.size for f in found])]).astype(np.int64)
    return offsets, np.concatenate(found) if found else np.zeros(0, np.int64)


def _without(piece, particles):
    """A slot piece (rows, columns, area, centroid) without the rows of ``particles``."""
    rows, columns, area, centroid = piece
    keep = ~np.isin(rows, particles)
    return rows[keep], columns[keep], area[keep], centroid[keep]


@numba.njit(cache=True)
def _real(area, tolerance):
    """(S,) True for the slots whose face area exceeds ``tolerance`` (most neighbour pairs of
    a cloud share no face)."""
    out = np.empty(area.shape[0], dtype=np.bool_)
    limit = tolerance * tolerance
    for k in range(area.shape[0]):
        total = 0.0
        for a in range(area.shape[1]):
            total += area[k, a] * area[k, a]
        out[k] = total > limit
    return out


def _matched_faces(slots, tolerance, cloud):
    """(left, right, area, centroid) of the faces: each seen from both sides, matched, the two
    views averaged (A = (A_IJ - A_JI) / 2); degenerate faces dropped, one-sided ones refused."""
    real = [_real(piece[2], TOLERANCE * cloud.spacing ** (piece[2].shape[1] - 1))
            for piece in slots]
    rows = np.concatenate([piece[0][keep] for piece, keep in zip(slots, real)])
    columns = np.concatenate([piece[1][keep] for piece, keep in zip(slots, real)])
    area = np.concatenate([piece[2][keep] for piece, keep in zip(slots, real)])
    centroid = np.concatenate([piece[3][keep] for piece, keep in zip(slots, real)])
    low, high = np.minimum(rows, columns), np.maximum(rows, columns)
    key = low * np.int64(cloud.n_particles) + high
    order = np.argsort(key, kind="stable")
    from_low, from_high, bad = _pair_views(key[order], rows[order], low[order])
    if bad >= 0:
        a, b = int(low[order][bad]), int(high[order][bad])
        raise ValueError(f"the cells of particles {a} and {b} do not share their face (a "
                         "one-sided face): the cloud is too irregular for its support; "
                         "increase the smoothing ratio")
    from_low, from_high = order[from_low], order[from_high]
    face_area = 0.5 * (area[from_low] - area[from_high])
    face_centroid = 0.5 * (centroid[from_low] + centroid[from_high])
    index_type = index_dtype(cloud.n_particles)
    return (low[from_low].astype(index_type), high[from_low].astype(index_type), face_area,
            face_centroid)


@numba.njit(cache=True)
def _pair_views(key, rows, low):
    """(from_low, from_high (F,), bad): the positions in the sorted slots of each face's two
    views, the low particle's first; ``bad`` the first slot of a face not seen exactly twice
    (-1 if none)."""
    count = key.shape[0] // 2
    from_low = np.empty(count, dtype=np.int64)
    from_high = np.empty(count, dtype=np.int64)
    k = 0
    f = 0
    while k < key.shape[0]:
        if k + 1 >= key.shape[0] or key[k + 1] != key[k] or \
                (k + 2 < key.shape[0] and key[k + 2] == key[k]):
            return from_low[:f], from_high[:f], k
        if rows[k] == low[k]:
            from_low[f], from_high[f] = k, k + 1
        else:
            from_low[f], from_high[f] = k + 1, k
        f += 1
        k += 2
    return from_low[:f], from_high[:f], -1
