"""The faces of a corner-point grid's cells, as the conservative operator's faces.

A corner-point cell has eight corners on the four pillars of its column (straight lines,
COORD), at the depths ZCORN gives. Two cells touch where their faces on a shared pair of
pillars overlap, or where one sits on the other in a column. The faces here are those
overlaps, from the grid's own geometry (numba kernels over the column pairs):

* **lateral** (i to i + 1, j to j + 1): the face of a cell on a pillar pair is, in the
  coordinates (s, z) of that curtain (s from 0 at the first pillar to 1 at the second,
  z the elevation), the quadrilateral between its top edge and its bottom edge. The
  connection of cell a with cell b of the next column is the intersection of the two
  quadrilaterals (two Sutherland-Hodgman cuts of a's by b's top and bottom lines), mapped
  to space along the pillars (a point at elevation z on a pillar, interpolated linearly in
  s between the two). Across a fault (the cells of one side displaced along the pillars)
  a cell thereby connects to every cell of the other side it overlaps, each with its
  overlap area: the fault's non-neighbour connections, and only the part of a face that
  meets rock passes flow (the rest is closed, as are faces towards inactive cells). On
  vertical pillars the map is affine, so the area vectors and centroids are exact; on
  slanted pillars the curtain is a ruled surface and each overlap is taken as the polygon
  through its mapped vertices;
* **vertical** (k to the next active cell below in the column): the quadrilateral between
  the two (the mean of the upper cell's bottom and the lower cell's top corners); cells
  separated only by inactive cells thinner than the pinch thickness (Eclipse's PINCH)
  connect through it, across the pinched-out layer;
* **boundary**: the faces of the active cells on the grid's outer sides (i = 0 and
  i = ncol - 1, j = 0 and j = nrow - 1, the top of layer 0 and the bottom of the last) are
  the box-side pieces of :class:`resim.meshless.faces.VirtualFaces`, by the grid
  direction: west (x lower), east, south, north, bottom (z lower), top (z upper).

Every face also has its fraction t = (x_s - x_a) . A / ((x_b - x_a) . A): where its plane
cuts the segment between the two cell centres (1/2 for a Voronoi face, anything for a
grid's: a thick cell against a thin one). The conservative scheme weighs the two cells'
tensors by it (:mod:`resim.meshless.schemes.pair_means`), the harmonic mean of its jumps
being then the two-point flux's half-transmissibility sum.
"""

import numba
import numpy as np

from .faces import VirtualFaces, _with_sides
from .sparsity import index_dtype

AREA_TOLERANCE = 1e-9
"""Faces of less than this fraction of the largest cell face's area are dropped (the
zero-area edges of pinched-out cells and of overlaps that only touch)."""

# corners of a cell (xtgeo's order): 0 (i, j), 1 (i+1, j), 2 (i, j+1), 3 (i+1, j+1) on its
# top, 4..7 the same on its bottom. A lateral face's pillars and its corners on them:
# axis 0, the east face of column i (pillars (i+1, j), (i+1, j+1)): corners 1, 3 (top) and
# 5, 7 (bottom); the west face of column i + 1: 0, 2 and 4, 6. Axis 1, the north face of
# column j (pillars (i, j+1), (i+1, j+1)): 2, 3 and 6, 7; the south face of j + 1: 0, 1, 4, 5.
_HIGH_SIDE = np.array([[1, 3, 5, 7], [2, 3, 6, 7]], dtype=np.int64)
_LOW_SIDE = np.array([[0, 2, 4, 6], [0, 1, 4, 5]], dtype=np.int64)
_MAX_VERTICES = 12
MATCH_TOLERANCE = 1e-9
"""A lateral connection whose overlap falls short of the larger of its two cells' faces by
more than this fraction is across a throw (not regular)."""
FACES_PER_CELL = 4
"""Lateral connections per cell along an axis first made room for (a cell meets one cell
of the next column, or a few across a fault); a deck with more is counted and redone."""


def grid_faces(corners, pillars, number, points, volumes, bypass):
    """The :class:`VirtualFaces` (with ``fractions``) of a corner-point grid's active cells.

    corners (ni, nj, nk, 8, 3) [m] every cell's corners, z up; pillars (ni + 1, nj + 1, 2,
    3) [m] two points on each pillar line (its highest and lowest corner); number (ni, nj,
    nk) the particle of each cell, -1 for a cell that is not one; points (N, 3) [m] the
    particles (cell centres); volumes (N,) [m^3] their bulk volumes; bypass (ni, nj, nk)
    True for the inactive cells a vertical connection may cross (pinched out).
    """
    corners = np.ascontiguousarray(corners, dtype=float)
    pillars = np.ascontiguousarray(pillars, dtype=float)
    number = np.ascontiguousarray(number, dtype=np.int64)
    bypass = np.ascontiguousarray(bypass, dtype=np.bool_)
    n = points.shape[0]
    vertical = _vertical_faces(corners, number, bypass)
    pieces = [(*vertical, np.ones(vertical[0].size, dtype=np.bool_))]
    for axis in (0, 1):
        capacity = int(FACES_PER_CELL * number.size)
        while True:
            found = _lateral_faces(corners, pillars, number, axis, _HIGH_SIDE[axis],
                                   _LOW_SIDE[axis], capacity)
            if found[0] <= capacity:
                break
            capacity = found[0]
        pieces.append(found[1:])
    a = np.concatenate([p[0] for p in pieces])
    b = np.concatenate([p[1] for p in pieces])
    area = np.concatenate([p[2] for p in pieces])
    centroid = np.concatenate([p[3] for p in pieces])
    matched = np.concatenate([p[4] for p in pieces])
    side_area, side_centroid = _boundary_pieces(corners, pillars, number, n)
    size = np.linalg.norm(area, axis=1)
    largest = max(float(size.max(initial=0.0)), float(side_area.max(initial=0.0)))
    keep = size > AREA_TOLERANCE * largest
    a, b, area, centroid, matched = a[keep], b[keep], area[keep], centroid[keep], matched[keep]
    swap = a > b
    left, right = np.where(swap, b, a), np.where(swap, a, b)
    area = np.where(swap[:, None], -area, area)
    order = np.lexsort((right, left))
    left, right, area, centroid = left[order], right[order], area[order], centroid[order]
    matched = matched[order]
    r = points[right] - points[left]
    fractions = np.einsum("fa,fa->f", centroid - points[left], area) / \
        np.einsum("fa,fa->f", r, area)
    tiny = side_area <= AREA_TOLERANCE * largest
    side_area[tiny] = 0.0
    side_centroid[tiny] = 0.0
    cell = np.empty((n, 3), dtype=np.int64)
    cell[number[number >= 0]] = np.argwhere(number >= 0)
    regular = matched & (np.abs(cell[left] - cell[right]).sum(axis=1) == 1)
    index_type = index_dtype(n)
    faces = _with_sides(left.astype(index_type), right.astype(index_type), area, centroid,
                        np.ascontiguousarray(volumes, dtype=float), side_area, side_centroid)
    return VirtualFaces(faces.left, faces.right, faces.area, faces.centroid, faces.volumes,
                        faces.side_cells, faces.side_cell_area, faces.side_cell_centroid,
                        np.clip(fractions, 0.0, 1.0), regular)


@numba.njit(cache=True)
def _quad(p0, p1, p3, p2, area, centroid):
    """Vector area (3,) and centroid (3,) of the quadrilateral p0 p1 p3 p2 (as two
    triangles); returns its size."""
    total = 0.0
    area[:] = 0.0
    centroid[:] = 0.0
    for t in range(2):
        q1 = p1 if t == 0 else p3
        q2 = p3 if t == 0 else p2
        e1 = q1 - p0
        e2 = q2 - p0
        cross = np.array([e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                          e1[0] * e2[1] - e1[1] * e2[0]])
        weight = 0.5 * np.sqrt(cross[0] ** 2 + cross[1] ** 2 + cross[2] ** 2)
        area += 0.5 * cross
        centroid += weight * (p0 + q1 + q2) / 3.0
        total += weight
    if total > 0.0:
        centroid /= total
    else:
        centroid[:] = 0.25 * (p0 + p1 + p2 + p3)
    return total


@numba.njit(cache=True)
def _vertical_faces(corners, number, bypass):
    """(a, b, area (F, 3) from a to b, centroid (F, 3)) of the vertical connections: each
    active cell with the next active one below it, across bypassed cells only."""
    ni, nj, nk = number.shape
    count = ni * nj * nk
    a = np.empty(count, dtype=np.int64)
    b = np.empty(count, dtype=np.int64)
    area = np.empty((count, 3))
    centroid = np.empty((count, 3))
    quad = np.empty((4, 3))
    vector = np.empty(3)
    middle = np.empty(3)
    f = 0
    for i in range(ni):
        for j in range(nj):
            above = -1
            for k in range(nk):
                cell = number[i, j, k]
                if cell < 0:
                    if not bypass[i, j, k]:
                        above = -1
                    continue
                if above >= 0:
                    for c in range(4):
                        quad[c] = 0.5 * (corners[i, j, above, 4 + c] + corners[i, j, k, c])
                    _quad(quad[0], quad[1], quad[3], quad[2], vector, middle)
                    a[f] = number[i, j, above]
                    b[f] = cell
                    for u in range(3):
                        area[f, u] = -vector[u]          # downwards, from above to below
                        centroid[f, u] = middle[u]
                    f += 1
                above = k
    return a[:f], b[:f], area[:f], centroid[:f]


@numba.njit(cache=True)
def _on_pillar(pillars, i, j, z, out):
    """The point at elevation z on pillar (i, j) into out (3,) (a horizontal pillar, or one
    of zero length, taken vertical)."""
    top = pillars[i, j, 0]
    bottom = pillars[i, j, 1]
    span = top[2] - bottom[2]
    if abs(span) > 1e-12 * (1.0 + abs(top[2])):
        t = (top[2] - z) / span
        for u in range(2):
            out[u] = top[u] + t * (bottom[u] - top[u])
    else:
        out[0], out[1] = top[0], top[1]
    out[2] = z


@numba.njit(cache=True)
def _cut(s, z, m, c0, c1, sign, qs, qz):
    """Keep sign * (z - (c0 + s (c1 - c0))) >= 0 of the polygon (s, z)[:m]; into (qs, qz)."""
    count = 0
    for k in range(m):
        k1 = k + 1 if k + 1 < m else 0
        dk = sign * (z[k] - c0 - s[k] * (c1 - c0))
        dk1 = sign * (z[k1] - c0 - s[k1] * (c1 - c0))
        if dk >= 0.0:
            qs[count], qz[count] = s[k], z[k]
            count += 1
        if (dk >= 0.0) != (dk1 >= 0.0):
            t = dk / (dk - dk1)
            qs[count] = s[k] + t * (s[k1] - s[k])
            qz[count] = z[k] + t * (z[k1] - z[k])
            count += 1
    return count


@numba.njit(cache=True)
def _mapped_polygon(s, z, m, pillars, p0i, p0j, p1i, p1j, area, centroid):
    """Area vector (3,) (along (pillar 1 - pillar 0) x up) and centroid (3,) of the (s, z)
    polygon (counter-clockwise) mapped onto the curtain of two pillars; returns its size."""
    vertices = np.empty((_MAX_VERTICES, 3))
    a = np.empty(3)
    b = np.empty(3)
    for k in range(m):
        _on_pillar(pillars, p0i, p0j, z[k], a)
        _on_pillar(pillars, p1i, p1j, z[k], b)
        for u in range(3):
            vertices[k, u] = (1.0 - s[k]) * a[u] + s[k] * b[u]
    area[:] = 0.0
    centroid[:] = 0.0
    total = 0.0
    for k in range(1, m - 1):
        e1 = vertices[k] - vertices[0]
        e2 = vertices[k + 1] - vertices[0]
        cross = np.array([e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                          e1[0] * e2[1] - e1[1] * e2[0]])
        weight = 0.5 * np.sqrt(cross[0] ** 2 + cross[1] ** 2 + cross[2] ** 2)
        area += 0.5 * cross
        centroid += weight * (vertices[0] + vertices[k] + vertices[k + 1]) / 3.0
        total += weight
    if total > 0.0:
        centroid /= total
    return total


@numba.njit(cache=True)
def _lateral_faces(corners, pillars, number, axis, high, low, capacity):
    """(F, a, b, area (F, 3) from a to b, centroid (F, 3), matched (F,)) of the F
    connections (matched: the two cells' whole faces, no throw between them) of every
    active cell a of column (i, j) with the active cells b of the next column along ``axis``
    whose faces on the shared pillars overlap a's (module docstring). At most ``capacity``
    are written: call again with capacity F when F exceeds it."""
    ni, nj, nk = number.shape
    di, dj = (1, 0) if axis == 0 else (0, 1)
    a_out = np.empty(capacity, dtype=np.int64)
    b_out = np.empty(capacity, dtype=np.int64)
    area_out = np.empty((capacity, 3))
    centroid_out = np.empty((capacity, 3))
    matched = np.empty(capacity, dtype=np.bool_)
    s = np.empty(_MAX_VERTICES)
    z = np.empty(_MAX_VERTICES)
    qs = np.empty(_MAX_VERTICES)
    qz = np.empty(_MAX_VERTICES)
    area = np.empty(3)
    centroid = np.empty(3)
    qs_area = np.empty(3)
    qs_centroid = np.empty(3)
    sign = 1.0 if axis == 0 else -1.0      # (pillar 1 - pillar 0) x up: +x, or -y
    f = 0
    for i in range(ni - di):
        for j in range(nj - dj):
            p0i, p0j = (i + 1, j) if axis == 0 else (i, j + 1)
            p1i, p1j = (i + 1, j + 1)
            for k in range(nk):
                cell_a = number[i, j, k]
                if cell_a < 0:
                    continue
                ca = corners[i, j, k]
                top0, top1 = ca[high[0], 2], ca[high[1], 2]
                bottom0, bottom1 = ca[high[2], 2], ca[high[3], 2]
                for k2 in range(nk):
                    cell_b = number[i + di, j + dj, k2]
                    if cell_b < 0:
                        continue
                    cb = corners[i + di, j + dj, k2]
                    btop0, btop1 = cb[low[0], 2], cb[low[1], 2]
                    bbottom0, bbottom1 = cb[low[2], 2], cb[low[3], 2]
                    if min(top0, btop0) <= max(bottom0, bbottom0) and \
                            min(top1, btop1) <= max(bottom1, bbottom1):
                        continue             # apart at both pillars (faces are convex)
                    s[0], z[0] = 0.0, bottom0
                    s[1], z[1] = 1.0, bottom1
                    s[2], z[2] = 1.0, top1
                    s[3], z[3] = 0.0, top0
                    m = _cut(s, z, 4, bbottom0, bbottom1, 1.0, qs, qz)
                    if m < 3:
                        continue
                    m = _cut(qs, qz, m, btop0, btop1, -1.0, s, z)
                    if m < 3:
                        continue
                    size = _mapped_polygon(s, z, m, pillars, p0i, p0j, p1i, p1j, area,
                                           centroid)
                    if size <= 0.0:
                        continue
                    if f >= capacity:
                        f += 1
                        continue
                    a_out[f] = cell_a
                    b_out[f] = cell_b
                    # the whole faces of both: a connection without a throw
                    s[0], z[0], s[1], z[1] = 0.0, bottom0, 1.0, bottom1
                    s[2], z[2], s[3], z[3] = 1.0, top1, 0.0, top0
                    whole = _mapped_polygon(s, z, 4, pillars, p0i, p0j, p1i, p1j, qs_area,
                                            qs_centroid)
                    s[0], z[0], s[1], z[1] = 0.0, bbottom0, 1.0, bbottom1
                    s[2], z[2], s[3], z[3] = 1.0, btop1, 0.0, btop0
                    whole = max(whole, _mapped_polygon(s, z, 4, pillars, p0i, p0j, p1i, p1j,
                                                       qs_area, qs_centroid))
                    matched[f] = size >= (1.0 - MATCH_TOLERANCE) * whole
                    for u in range(3):
                        area_out[f, u] = sign * area[u]
                        centroid_out[f, u] = centroid[u]
                    f += 1
    written = min(f, capacity)
    return (f, a_out[:written], b_out[:written], area_out[:written], centroid_out[:written],
            matched[:written])


def _boundary_pieces(corners, pillars, number, n):
    """(side_area (N, 6), side_centroid (N, 6, 3)) of the active cells' faces on the grid's
    outer sides (module docstring)."""
    side_area = np.zeros((n, 6))
    side_centroid = np.zeros((n, 6, 3))
    _outer_faces(corners, pillars, number, side_area, side_centroid)
    return side_area, side_centroid


@numba.njit(cache=True)
def _outer_faces(corners, pillars, number, side_area, side_centroid):
    """Fill the box-side pieces: lateral faces on i = 0, ncol - 1, j = 0, nrow - 1 (sides 0,
    1, 2, 3), the top of layer 0 (side 5) and the bottom of the last layer (side 4)."""
    ni, nj, nk = number.shape
    s = np.empty(_MAX_VERTICES)
    z = np.empty(_MAX_VERTICES)
    area = np.empty(3)
    centroid = np.empty(3)
    for i in range(ni):
        for j in range(nj):
            for k in range(nk):
                cell = number[i, j, k]
                if cell < 0:
                    continue
                c = corners[i, j, k]
                for side in range(4):
                    if (side == 0 and i != 0) or (side == 1 and i != ni - 1) or \
                            (side == 2 and j != 0) or (side == 3 and j != nj - 1):
                        continue
                    if side < 2:
                        pi = i if side == 0 else i + 1
                        p0i, p0j, p1i, p1j = pi, j, pi, j + 1
                        ids = (0, 2, 4, 6) if side == 0 else (1, 3, 5, 7)
                    else:
                        pj = j if side == 2 else j + 1
                        p0i, p0j, p1i, p1j = i, pj, i + 1, pj
                        ids = (0, 1, 4, 5) if side == 2 else (2, 3, 6, 7)
                    s[0], z[0] = 0.0, c[ids[2], 2]
                    s[1], z[1] = 1.0, c[ids[3], 2]
                    s[2], z[2] = 1.0, c[ids[1], 2]
                    s[3], z[3] = 0.0, c[ids[0], 2]
                    size = _mapped_polygon(s, z, 4, pillars, p0i, p0j, p1i, p1j, area,
                                           centroid)
                    side_area[cell, side] = size
                    for u in range(3):
                        side_centroid[cell, side, u] = centroid[u]
                for side in (4, 5):
                    if (side == 5 and k != 0) or (side == 4 and k != nk - 1):
                        continue
                    base = 0 if side == 5 else 4
                    size = _quad(c[base], c[base + 1], c[base + 3], c[base + 2], area,
                                 centroid)
                    side_area[cell, side] = size
                    for u in range(3):
                        side_centroid[cell, side, u] = centroid[u]


__all__ = ["AREA_TOLERANCE", "grid_faces"]
