"""The Voronoi cells of a 2D cloud clipped to its box, one particle at a time (numba kernel).

Particle I's cell starts as the square of half-width ``w_I`` around it, clipped to the box,
and is cut by the bisector half-planes ``r_IJ . (x - x_I) <= |r_IJ|^2 / 2`` of its candidate
neighbours J, nearest first (Sutherland-Hodgman on a convex polygon, coordinates local to
x_I). A neighbour farther than twice the largest vertex distance R_I cannot cut, nor can any
farther one. The cell is *complete* when R_I < w_I: every point that could cut it lies within
2 R_I < 2 w_I, so among the candidates if they hold every point within 2 w_I.

Edge labels: the candidate's slot (>= 0) for a face between particles, -1 - s for box side s
(0: x = lower, 1: x = upper, 2: y = lower, 3: y = upper), ARTIFICIAL for a side of the
starting square (an incomplete cell). Degeneracies (four cocircular points of a lattice):
a vertex within ``tolerance`` of a bisector counts as inside it, and edges shorter than
``tolerance`` are merged away, so the zero-length diagonal faces of a lattice disappear.
"""

import numba
import numpy as np

MAX_VERTICES = 96
ARTIFICIAL = -100


@numba.njit(cache=True)
def _clip(px, py, labels, m, nx, ny, offset, label, tolerance, qx, qy, ql):
    """Keep n.x <= offset of the polygon (px, py, labels)[:m]; the result goes to (qx, qy, ql),
    its vertex count is returned. labels[k] is the label of the edge from vertex k to k+1."""
    count = 0
    for k in range(m):
        k1 = k + 1 if k + 1 < m else 0
        dk = nx * px[k] + ny * py[k] - offset
        dk1 = nx * px[k1] + ny * py[k1] - offset
        inside, next_inside = dk <= tolerance, dk1 <= tolerance
        if inside:
            qx[count], qy[count], ql[count] = px[k], py[k], labels[k]
            count += 1
            if not next_inside:
                t = dk / (dk - dk1)
                qx[count] = px[k] + t * (px[k1] - px[k])
                qy[count] = py[k] + t * (py[k1] - py[k])
                ql[count] = label
                count += 1
        elif next_inside:
            t = dk / (dk - dk1)
            qx[count] = px[k] + t * (px[k1] - px[k])
            qy[count] = py[k] + t * (py[k1] - py[k])
            ql[count] = labels[k]
            count += 1
    return count


@numba.njit(cache=True)
def _largest_distance(px, py, m):
    largest = 0.0
    for k in range(m):
        largest = max(largest, px[k] * px[k] + py[k] * py[k])
    return np.sqrt(largest)


@numba.njit(cache=True)
def _start_square(xi, yi, half_width, lower, upper, px, py, labels):
    """The starting square around (xi, yi) clipped to the box, counter-clockwise from its
    bottom edge; returns the vertex count (4)."""
    x0, x1 = max(lower[0], xi - half_width) - xi, min(upper[0], xi + half_width) - xi
    y0, y1 = max(lower[1], yi - half_width) - yi, min(upper[1], yi + half_width) - yi
    px[0], py[0] = x0, y0
    px[1], py[1] = x1, y0
    px[2], py[2] = x1, y1
    px[3], py[3] = x0, y1
    labels[0] = -3 if yi - half_width <= lower[1] else ARTIFICIAL
    labels[1] = -2 if xi + half_width >= upper[0] else ARTIFICIAL
    labels[2] = -4 if yi + half_width >= upper[1] else ARTIFICIAL
    labels[3] = -1 if xi - half_width <= lower[0] else ARTIFICIAL
    return 4


@numba.njit(cache=True)
def clip_cells(points, selected, offsets, indices, half_width, lower, upper, tolerance):
    """Cells of the ``selected`` (S,) of the particles (N, 2), with candidate neighbours
    (offsets (S+1,), indices (P,) into points) and starting half-widths (S,).

    Returns slot_area (P, 2) (outward area vector of the face towards each candidate, zero if
    it is not a Voronoi neighbour), slot_centroid (P, 2), volume (S,), side_area (S, 4) and
    side_centroid (S, 4, 2) of the pieces on the box sides, radius (S,) (largest vertex
    distance) and complete (S,) bool.
    """
    n = selected.shape[0]
    slot_area = np.zeros((indices.shape[0], 2))
    slot_centroid = np.zeros((indices.shape[0], 2))
    volume = np.zeros(n)
    side_area = np.zeros((n, 4))
    side_centroid = np.zeros((n, 4, 2))
    radius = np.zeros(n)
    complete = np.ones(n, dtype=np.bool_)
    px, py = np.empty(MAX_VERTICES), np.empty(MAX_VERTICES)
    qx, qy = np.empty(MAX_VERTICES), np.empty(MAX_VERTICES)
    labels = np.empty(MAX_VERTICES, dtype=np.int64)
    ql = np.empty(MAX_VERTICES, dtype=np.int64)
    largest = 1
    for i in range(n):
        largest = max(largest, offsets[i + 1] - offsets[i])
    distance2 = np.empty(largest)
    order = np.empty(largest, dtype=np.int64)
    for i in range(n):
        particle = selected[i]
        xi, yi = points[particle, 0], points[particle, 1]
        m = _start_square(xi, yi, half_width[i], lower, upper, px, py, labels)
        start, count = offsets[i], offsets[i + 1] - offsets[i]
        for s in range(count):       # candidates by distance (insertion sort)
            j = indices[start + s]
            d2 = (points[j, 0] - xi) ** 2 + (points[j, 1] - yi) ** 2
            k = s
            while k > 0 and distance2[k - 1] > d2:
                distance2[k], order[k] = distance2[k - 1], order[k - 1]
                k -= 1
            distance2[k], order[k] = d2, s
        far = _largest_distance(px, py, m)
        for o in range(count):
            r = np.sqrt(distance2[o])
            if 0.5 * r > far + tolerance:
                break
            slot = start + order[o]
            j = indices[slot]
            nx, ny = (points[j, 0] - xi) / r, (points[j, 1] - yi) / r
            m = _clip(px, py, labels, m, nx, ny, 0.5 * r, slot, tolerance, qx, qy, ql)
            for k in range(m):
                px[k], py[k], labels[k] = qx[k], qy[k], ql[k]
            far = _largest_distance(px, py, m)
        m = _merge_short_edges(px, py, labels, m, tolerance)
        radius[i] = far
        complete[i] = far < half_width[i] * (1.0 - 1e-9)
        volume[i] = _record_edges(i, xi, yi, px, py, labels, m, slot_area, slot_centroid,
                                  side_area, side_centroid, complete)
    return slot_area, slot_centroid, volume, side_area, side_centroid, radius, complete


@numba.njit(cache=True)
def _merge_short_edges(px, py, labels, m, tolerance):
    """Drop vertices closer than ``tolerance`` to the previous one (degenerate edges); the kept
    vertex takes the label of the edge that leaves the dropped one."""
    count = 0
    for k in range(m):
        if count > 0 and abs(px[k] - px[count - 1]) + abs(py[k] - py[count - 1]) < tolerance:
            labels[count - 1] = labels[k]
            continue
        px[count], py[count], labels[count] = px[k], py[k], labels[k]
        count += 1
    while count > 1 and abs(px[count - 1] - px[0]) + abs(py[count - 1] - py[0]) < tolerance:
        count -= 1
    return count


@numba.njit(cache=True)
def _record_edges(i, xi, yi, px, py, labels, m, slot_area, slot_centroid, side_area,
                  side_centroid, complete):
    """Write the edges of cell i (area vectors, centroids); returns its area (shoelace)."""
    area = 0.0
    for k in range(m):
        k1 = k + 1 if k + 1 < m else 0
        ax, ay, bx, by = px[k], py[k], px[k1], py[k1]
        area += 0.5 * (ax * by - bx * ay)
        vx, vy = by - ay, -(bx - ax)           # outward normal times length (CCW polygon)
        cx, cy = 0.5 * (ax + bx) + xi, 0.5 * (ay + by) + yi
        label = labels[k]
        if label >= 0:
            slot_area[label, 0], slot_area[label, 1] = vx, vy
            slot_centroid[label, 0], slot_centroid[label, 1] = cx, cy
        elif label == ARTIFICIAL:
            complete[i] = False
        else:
            side = -label - 1
            length = np.sqrt(vx * vx + vy * vy)
            total = side_area[i, side] + length
            if total > 0.0:
                side_centroid[i, side, 0] = (side_centroid[i, side, 0] * side_area[i, side]
                                             + cx * length) / total
                side_centroid[i, side, 1] = (side_centroid[i, side, 1] * side_area[i, side]
                                             + cy * length) / total
            side_area[i, side] = total
    return area
