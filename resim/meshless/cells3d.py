"""The Voronoi cells of a 3D cloud clipped to its box, one particle at a time (numba kernel).

As :mod:`resim.meshless.cells2d`, with a convex polyhedron stored as its face polygons (each
counter-clockwise seen from outside, coordinates local to x_I). Cutting by the half-space
``n . x <= c`` clips every face polygon (Sutherland-Hodgman) and closes the cut with a cap
polygon: the vertices on the plane, ordered by angle around their centre (counter-clockwise
about n, the cap's outward normal). Labels as in 2D, box sides s = 0..5 for x, y, z lower and
upper.
"""

import numba
import numpy as np

from .cells2d import ARTIFICIAL

MAX_FACES = 72
MAX_FACE_VERTICES = 40


@numba.njit(cache=True)
def _start_box(xi, half_width, lower, upper, fv, fcount, flabel):
    """The starting cube around xi (3,) clipped to the box, as six quadrilaterals."""
    lo = np.empty(3)
    hi = np.empty(3)
    side_lo = np.empty(3, dtype=np.int64)
    side_hi = np.empty(3, dtype=np.int64)
    for a in range(3):
        lo[a] = max(lower[a], xi[a] - half_width) - xi[a]
        hi[a] = min(upper[a], xi[a] + half_width) - xi[a]
        side_lo[a] = -(2 * a) - 1 if xi[a] - half_width <= lower[a] else ARTIFICIAL
        side_hi[a] = -(2 * a) - 2 if xi[a] + half_width >= upper[a] else ARTIFICIAL
    corners = np.empty((8, 3))
    for c in range(8):
        corners[c, 0] = hi[0] if c & 1 else lo[0]
        corners[c, 1] = hi[1] if c & 2 else lo[1]
        corners[c, 2] = hi[2] if c & 4 else lo[2]
    # faces counter-clockwise seen from outside: -x, +x, -y, +y, -z, +z
    quads = ((0, 4, 6, 2), (1, 3, 7, 5), (0, 1, 5, 4), (2, 6, 7, 3), (0, 2, 3, 1), (4, 5, 7, 6))
    labels = (side_lo[0], side_hi[0], side_lo[1], side_hi[1], side_lo[2], side_hi[2])
    for f in range(6):
        for k in range(4):
            for a in range(3):
                fv[f, k, a] = corners[quads[f][k], a]
        fcount[f] = 4
        flabel[f] = labels[f]
    return 6


@numba.njit(cache=True)
def _cut(fv, fcount, flabel, nfaces, normal, offset, label, tolerance, gv, gcount, glabel, cap):
    """Cut the polyhedron by normal . x <= offset; the result goes to (gv, gcount, glabel);
    returns its face count (the cap included when it has three or more vertices)."""
    out = 0
    ncap = 0
    for f in range(nfaces):
        m = fcount[f]
        count = 0
        for k in range(m):
            k1 = k + 1 if k + 1 < m else 0
            dk = normal[0] * fv[f, k, 0] + normal[1] * fv[f, k, 1] + normal[2] * fv[f, k, 2] - offset
            dk1 = normal[0] * fv[f, k1, 0] + normal[1] * fv[f, k1, 1] + normal[2] * fv[f, k1, 2] \
                - offset
            inside, next_inside = dk <= tolerance, dk1 <= tolerance
            if inside:
                for a in range(3):
                    gv[out, count, a] = fv[f, k, a]
                count += 1
                if dk >= -tolerance and ncap < cap.shape[0]:
                    for a in range(3):
                        cap[ncap, a] = fv[f, k, a]
                    ncap += 1
            if inside != next_inside:
                t = dk / (dk - dk1)
                for a in range(3):
                    value = fv[f, k, a] + t * (fv[f, k1, a] - fv[f, k, a])
                    gv[out, count, a] = value
                    if ncap < cap.shape[0]:
                        cap[ncap, a] = value
                count += 1
                ncap += 1 if ncap < cap.shape[0] else 0
        if count >= 3:
            gcount[out] = count
            glabel[out] = flabel[f]
            out += 1
    if ncap >= 3 and out < MAX_FACES:
        count = _order_cap(cap, ncap, normal, tolerance, gv[out])
        if count >= 3:
            gcount[out] = count
            glabel[out] = label
            out += 1
    return out


@numba.njit(cache=True)
def _order_cap(cap, ncap, normal, tolerance, out):
    """The distinct points of cap[:ncap] counter-clockwise about ``normal`` into out; count."""
    centre = np.zeros(3)
    for k in range(ncap):
        for a in range(3):
            centre[a] += cap[k, a] / ncap
    u = np.empty(3)
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u[0] = normal[1] * helper[2] - normal[2] * helper[1]
    u[1] = normal[2] * helper[0] - normal[0] * helper[2]
    u[2] = normal[0] * helper[1] - normal[1] * helper[0]
    u /= np.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
    v = np.array([normal[1] * u[2] - normal[2] * u[1], normal[2] * u[0] - normal[0] * u[2],
                  normal[0] * u[1] - normal[1] * u[0]])
    angle = np.empty(ncap)
    for k in range(ncap):
        du = (cap[k, 0] - centre[0]) * u[0] + (cap[k, 1] - centre[1]) * u[1] + \
            (cap[k, 2] - centre[2]) * u[2]
        dv = (cap[k, 0] - centre[0]) * v[0] + (cap[k, 1] - centre[1]) * v[1] + \
            (cap[k, 2] - centre[2]) * v[2]
        angle[k] = np.arctan2(dv, du)
    order = np.argsort(angle)
    count = 0
    for q in range(ncap):
        k = order[q]
        if count > 0 and abs(cap[k, 0] - out[count - 1, 0]) + abs(cap[k, 1] - out[count - 1, 1]) \
                + abs(cap[k, 2] - out[count - 1, 2]) < tolerance:
            continue
        for a in range(3):
            out[count, a] = cap[k, a]
        count += 1
    while count > 1 and abs(out[count - 1, 0] - out[0, 0]) + abs(out[count - 1, 1] - out[0, 1]) \
            + abs(out[count - 1, 2] - out[0, 2]) < tolerance:
        count -= 1
    return count


@numba.njit(cache=True)
def _polygon(fv, m, area, centroid):
    """Area vector (3,) and centroid (3,) of the polygon fv[:m] (fan triangulation)."""
    area[:] = 0.0
    centroid[:] = 0.0
    total = 0.0
    for k in range(1, m - 1):
        e1 = fv[k] - fv[0]
        e2 = fv[k + 1] - fv[0]
        cross = np.array([e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                          e1[0] * e2[1] - e1[1] * e2[0]])
        area += 0.5 * cross
        weight = 0.5 * np.sqrt(cross[0] ** 2 + cross[1] ** 2 + cross[2] ** 2)
        centroid += weight * (fv[0] + fv[k] + fv[k + 1]) / 3.0
        total += weight
    if total > 0.0:
        centroid /= total
    else:
        centroid[:] = fv[0]
    return total


@numba.njit(cache=True)
def clip_cells(points, selected, offsets, indices, half_width, lower, upper, tolerance):
    """Cells of the ``selected`` of the particles (N, 3): the arguments and outputs of
    :func:`resim.meshless.cells2d.clip_cells`, with 3 components and six box sides."""
    n = selected.shape[0]
    slot_area = np.zeros((indices.shape[0], 3))
    slot_centroid = np.zeros((indices.shape[0], 3))
    volume = np.zeros(n)
    side_area = np.zeros((n, 6))
    side_centroid = np.zeros((n, 6, 3))
    radius = np.zeros(n)
    complete = np.ones(n, dtype=np.bool_)
    fv = np.empty((MAX_FACES, MAX_FACE_VERTICES, 3))
    gv = np.empty((MAX_FACES, MAX_FACE_VERTICES, 3))
    fcount = np.empty(MAX_FACES, dtype=np.int64)
    gcount = np.empty(MAX_FACES, dtype=np.int64)
    flabel = np.empty(MAX_FACES, dtype=np.int64)
    glabel = np.empty(MAX_FACES, dtype=np.int64)
    cap = np.empty((2 * MAX_FACES * 2, 3))
    normal = np.empty(3)
    area = np.empty(3)
    centroid = np.empty(3)
    largest = 1
    for i in range(n):
        largest = max(largest, offsets[i + 1] - offsets[i])
    distance2 = np.empty(largest)
    order = np.empty(largest, dtype=np.int64)
    for i in range(n):
        particle = selected[i]
        nfaces = _start_box(points[particle], half_width[i], lower, upper, fv, fcount, flabel)
        start, count = offsets[i], offsets[i + 1] - offsets[i]
        for s in range(count):
            j = indices[start + s]
            d2 = (points[j, 0] - points[particle, 0]) ** 2 + \
                (points[j, 1] - points[particle, 1]) ** 2 + (points[j, 2] - points[particle, 2]) ** 2
            k = s
            while k > 0 and distance2[k - 1] > d2:
                distance2[k], order[k] = distance2[k - 1], order[k - 1]
                k -= 1
            distance2[k], order[k] = d2, s
        far = _largest(fv, fcount, nfaces)
        for o in range(count):
            r = np.sqrt(distance2[o])
            if 0.5 * r > far + tolerance:
                break
            slot = start + order[o]
            j = indices[slot]
            for a in range(3):
                normal[a] = (points[j, a] - points[particle, a]) / r
            nfaces = _cut(fv, fcount, flabel, nfaces, normal, 0.5 * r, slot, tolerance, gv,
                          gcount, glabel, cap)
            fv, gv = gv, fv
            fcount, gcount = gcount, fcount
            flabel, glabel = glabel, flabel
            far = _largest(fv, fcount, nfaces)
        radius[i] = far
        complete[i] = far < half_width[i] * (1.0 - 1e-9)
        total = 0.0
        for f in range(nfaces):
            size = _polygon(fv[f], fcount[f], area, centroid)
            if size <= tolerance * tolerance:
                continue
            total += (area[0] * centroid[0] + area[1] * centroid[1] + area[2] * centroid[2]) / 3.0
            label = flabel[f]
            if label >= 0:
                for a in range(3):
                    slot_area[label, a] = area[a]
                    slot_centroid[label, a] = centroid[a] + points[particle, a]
            elif label == ARTIFICIAL:
                complete[i] = False
            else:
                side = -label - 1
                previous = side_area[i, side]
                for a in range(3):
                    side_centroid[i, side, a] = (side_centroid[i, side, a] * previous +
                                                 (centroid[a] + points[particle, a]) * size) / \
                        (previous + size)
                side_area[i, side] = previous + size
        volume[i] = total
    return slot_area, slot_centroid, volume, side_area, side_centroid, radius, complete


@numba.njit(cache=True)
def _largest(fv, fcount, nfaces):
    largest = 0.0
    for f in range(nfaces):
        for k in range(fcount[f]):
            largest = max(largest, fv[f, k, 0] ** 2 + fv[f, k, 1] ** 2 + fv[f, k, 2] ** 2)
    return np.sqrt(largest)
