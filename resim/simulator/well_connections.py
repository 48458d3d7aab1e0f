"""The connections of a 3D well: the particles its trajectory passes and their well indices.

A 3D well is completed along a polyline (:meth:`resim.scene.sources.Well.completion`). The
polyline is cut into pieces of at most :data:`PIECE_FRACTION` of the smallest particle width
and every piece is given to the particle nearest to it in the cloud's metric (the particle
whose cell it lies in); a connection is one particle with the lengths L_a [m] of the
trajectory inside it projected on the three axes, and the mean point of those pieces (its
depth gives the wellbore's hydrostatic head).

The index of a connection [m^3] follows the projection rule of deviated wells (Holmes;
Eclipse, MRST): WI = sqrt(WI_x^2 + WI_y^2 + WI_z^2), with for the axis a and the plane
(b, c) perpendicular to it::

    WI_a = 2 pi sqrt(det K_bc) L_a / (ln(r_e,a / r_w') + skin),

K_bc the (b, c) block of the particle's permeability, r_w' the wellbore's equivalent circle in
the isotropic coordinates of K_bc (:func:`resim.simulator.well_index.equivalent_wellbore`),
and r_e,a the equivalent radius of the particle for flow in that plane, *measured* on the
3D operator like Peaceman's 0.198 dx: a calibration lattice of the particle's cell shape
(widths w_b, w_c, three layers along a), a line source through the middle column of all
three layers, no flow along a, the exact radial solution prescribed outside a circle, and
r_e is where the radial solution equals the source particles' pressure. On a lattice the
conservative scheme's fluxes are the seven-point scheme's, so r_e = 0.1985 w for square
cells and isotropic K and ~0.14 sqrt(w_b^2 + w_c^2) for rectangular ones (Peaceman 1983).
Cell aspect ratios beyond :data:`MAX_CALIBRATED_ASPECT` (a horizontal well in a 50:1 layer)
take the measured radius at that aspect scaled by Peaceman's sqrt(w_b^2 + w_c^2) law, which
is exact in that limit for a two-point operator.

Particle widths w (3,): the widths of the operator's own cells, w_a = V / (the cell's area
projected across axis a) from the virtual faces of a flux form (exact for box cells: the
mean chord along a of a convex cell); without faces (the kernel schemes) the cloud's per-axis
spacing (``local_spacing * axis_scale``) scaled so that their product is the particle's
volume.
"""

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from ..meshless.generators import tensor_lattice
from ..pressure.solve import solve_pressure
from .well_index import _anisotropy, equivalent_wellbore

PIECE_FRACTION = 0.02
"""Longest piece of a trajectory given to one particle, a fraction of the smallest width."""

CALIBRATION_CELLS = 31
"""Cells of the calibration lattice across its narrower side (odd: the source column sits at
the middle)."""

MAX_CALIBRATED_ASPECT = 8.0
"""Largest cell aspect ratio w_c / w_b measured directly (see the module doc)."""

ASPECT_STEPS = 4
"""Calibrated aspect ratios per octave (2^(1/4) apart) between 1/8 and 8."""


@dataclass(frozen=True, eq=False)
class Connections:
    """particles (C,); lengths (C, 3) [m] of the trajectory in each, projected on the axes;
    points (C, 3) [m] the mean point of the trajectory in each; indices (C,) [m^3];
    path_lengths (C,) [m] the length of the trajectory in each."""

    particles: np.ndarray
    lengths: np.ndarray
    points: np.ndarray
    indices: np.ndarray
    path_lengths: np.ndarray


def well_connections(cloud, path, permeability, radius, skin, scheme, where="well", faces=None,
                     cells=None):
    """The :class:`Connections` of a well completed along ``path`` (P, 3) [m] in a 3D cloud
    (permeability (N, 3, 3) [m^2], radius r_w [m], skin [1], scheme: the operator's name;
    faces: its :class:`resim.meshless.faces.VirtualFaces`, or None). A point path (1, 3) is
    a vertical completion through the one particle there. ``cells`` (C,): the particles of a
    well given by grid cells, whose path runs through their centres (:func:`cell_pieces`)."""
    if cells is not None:
        particles, lengths, points, path_lengths = cell_pieces(path, cells)
    else:
        particles, lengths, points, path_lengths = trajectory_pieces(cloud, path, faces)
    widths = particle_widths(cloud, particles, faces)
    indices = np.array([connection_index(permeability[p], length, width, radius, skin,
                                         cloud.smoothing_ratio, scheme, f"{where}, particle {p}")
                        for p, length, width in zip(particles, lengths, widths)])
    return Connections(particles, lengths, points, indices, path_lengths)


def trajectory_pieces(cloud, path, faces=None):
    """(particles (C,), projected lengths (C, 3) [m], mean points (C, 3) [m], path lengths
    (C,) [m]) of a polyline (P, 3), in the order the trajectory meets them (faces: for a
    point path's cell height)."""
    path = np.asarray(path, dtype=float)
    tree = cKDTree(cloud.points / cloud.axis_scale)
    if path.shape[0] == 1:
        particle = int(tree.query(path[0] / cloud.axis_scale)[1])
        width = particle_widths(cloud, np.array([particle]), faces)[0]
        return np.array([particle]), np.array([[0.0, 0.0, width[2]]]), path.copy(), \
            np.array([width[2]])
    piece = PIECE_FRACTION * float(np.min(cloud.local_spacing * cloud.axis_scale.min()))
    starts, vectors = [], []
    for a, b in zip(path[:-1], path[1:]):
        count = max(1, math.ceil(np.linalg.norm(b - a) / piece))
        fractions = np.arange(count + 1) / count
        nodes = a + fractions[:, None] * (b - a)
        starts.append(nodes[:-1])
        vectors.append(np.diff(nodes, axis=0))
    starts, vectors = np.concatenate(starts), np.concatenate(vectors)
    middles = starts + 0.5 * vectors
    owner = tree.query(middles / cloud.axis_scale)[1]
    particles, first = np.unique(owner, return_index=True)
    order = np.argsort(first, kind="stable")
    particles = particles[order]
    slot = np.empty(int(owner.max()) + 1, dtype=np.int64)
    slot[particles] = np.arange(particles.size)
    rows = slot[owner]
    lengths = np.zeros((particles.size, 3))
    np.add.at(lengths, rows, np.abs(vectors))
    weight = np.linalg.norm(vectors, axis=1)
    points = np.zeros((particles.size, 3))
    np.add.at(points, rows, middles * weight[:, None])
    path_lengths = np.bincount(rows, weights=weight)
    points /= path_lengths[:, None]
    return particles.astype(np.int64), lengths, points, path_lengths


def cell_pieces(path, cells):
    """(particles (C,), projected lengths (C, 3) [m], points (C, 3) [m], path lengths (C,)
    [m]) of a path (C + 2, 3)
    from the first cell's outer face through the C cells' centres to the last one's outer
    face (:func:`resim.scene.grid_deck.well_cells`): cell n takes the path from the midpoint
    before its centre (the first: the outer face) to the midpoint after it (the last: the
    outer face)."""
    path = np.asarray(path, dtype=float)
    centres = path[1:-1]
    before = np.vstack([path[:1], 0.5 * (centres[:-1] + centres[1:])])
    after = np.vstack([0.5 * (centres[:-1] + centres[1:]), path[-1:]])
    lengths = np.abs(centres - before) + np.abs(after - centres)
    path_lengths = np.linalg.norm(centres - before, axis=1) + np.linalg.norm(after - centres,
                                                                                axis=1)
    return np.asarray(cells, dtype=np.int64), lengths, centres.copy(), path_lengths


def particle_widths(cloud, particles, faces=None):
    """(C, 3) [m] the widths of the particles' cells (module doc)."""
    if faces is not None:
        return _face_widths(faces, particles)
    widths = cloud.local_spacing[particles, None] * cloud.axis_scale[None, :]
    scale = (cloud.volumes[particles] / np.prod(widths, axis=1)) ** (1.0 / 3.0)
    return widths * scale[:, None]


def _face_widths(faces, particles):
    """(C, 3) [m] V / projected area per axis of the cells of ``particles`` (C,): the area
    vectors of a cell's faces, outward, sum to its box pieces' opposite; the larger of the
    positive and negative sums per axis is its projected area with or without them."""
    slot = np.full(faces.volumes.size, -1, dtype=np.int64)
    slot[particles] = np.arange(particles.size)
    positive = np.zeros((particles.size, 3))
    negative = np.zeros((particles.size, 3))
    for ends, sign in ((faces.left, 1.0), (faces.right, -1.0)):
        rows = slot[ends]
        mine = rows >= 0
        outward = sign * faces.area[mine]
        np.add.at(positive, rows[mine], np.maximum(outward, 0.0))
        np.add.at(negative, rows[mine], np.maximum(-outward, 0.0))
    projected = np.maximum(positive, negative)
    return faces.volumes[particles, None] / projected


def connection_index(permeability, lengths, widths, radius, skin, smoothing_ratio, scheme,
                     where):
    """WI [m^3] of one connection: permeability (3, 3) [m^2], projected lengths (3,) [m],
    cell widths (3,) [m] (see the module doc). Raises ValueError naming ``where`` when the
    wellbore is not smaller than the particle's equivalent radius."""
    total = 0.0
    for axis in range(3):
        if lengths[axis] <= 0.0:
            continue
        b, c = [k for k in range(3) if k != axis]
        plane = permeability[np.ix_([b, c], [b, c])]
        wellbore = equivalent_wellbore(plane, radius)
        equivalent = widths[b] * plane_equivalent_radius(plane, widths[c] / widths[b],
                                                         smoothing_ratio, scheme)
        denominator = math.log(equivalent / wellbore) + skin
        if denominator <= 0:
            raise ValueError(
                f"{where}: ln(r_e / r_w') + skin = {denominator:.4g} must be positive (r_e = "
                f"{equivalent:.4g} m, the equivalent radius of a particle of widths "
                f"{np.round(widths, 4).tolist()} m across axis {'xyz'[axis]}; r_w' = "
                f"{wellbore:.4g} m, the wellbore radius {radius:g} m in the isotropic "
                f"coordinates of K, skin {skin:g}): the wellbore is as large as the particle; "
                "use larger particles, a smaller radius or a less negative skin")
        index = 2 * math.pi * math.sqrt(float(np.linalg.det(plane))) * lengths[axis] / denominator
        total += index * index
    return math.sqrt(total)


def plane_equivalent_radius(plane, aspect, smoothing_ratio, scheme):
    """r_e / w_b of a cell of widths (w_b, aspect w_b) with the permeability block plane
    (2, 2) (only its anisotropy matters): measured (cached) at the aspects of a geometric
    ladder of :data:`ASPECT_STEPS` per octave and interpolated between them in
    ln(r_e / sqrt(1 + aspect^2)), which varies by < 1 % over the whole range; beyond
    :data:`MAX_CALIBRATED_ASPECT`, Peaceman's law (module doc)."""
    scaled = plane / math.sqrt(float(np.linalg.det(plane)))
    ratio, angle = _anisotropy(scaled)
    key = (scheme, round(smoothing_ratio, 6), round(ratio, 6), round(angle, 4))
    limited = min(max(aspect, 1.0 / MAX_CALIBRATED_ASPECT), MAX_CALIBRATED_ASPECT)
    position = math.log2(limited) * ASPECT_STEPS
    low = math.floor(position + 1e-9)
    weight = position - low
    values = []
    for node in (low, low + 1) if weight > 1e-9 else (low,):
        node_aspect = 2.0 ** (node / ASPECT_STEPS)
        radius = unit_plane_radius(key[0], key[1], node_aspect, key[2], key[3])
        values.append(math.log(radius / math.sqrt(1.0 + node_aspect**2)))
    shape = values[0] if len(values) == 1 else (1 - weight) * values[0] + weight * values[1]
    return math.exp(shape) * math.sqrt(1.0 + aspect**2)


@lru_cache(maxsize=64)
def unit_plane_radius(scheme, smoothing_ratio, aspect, ratio, angle):
    """r_e / w_b measured on a 3D calibration lattice (module doc): cells 1 x aspect x 1, the
    normalised in-plane permeability of the given anisotropy ratio and angle [rad]."""
    counts = [_odd(CALIBRATION_CELLS * max(1.0, 1.0 / aspect)),
              _odd(CALIBRATION_CELLS * max(1.0, aspect))]
    widths = [1.0, aspect]
    edges = [w * (np.arange(n + 1) - n / 2) for w, n in zip(widths, counts)]
    cloud = tensor_lattice([*edges, np.arange(4.0)], smoothing_ratio=smoothing_ratio)
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    plane = rotation @ np.diag([math.sqrt(ratio), 1 / math.sqrt(ratio)]) @ rotation.T
    permeability = np.eye(3)
    permeability[:2, :2] = plane
    offsets = cloud.points[:, :2]
    rho = np.sqrt(np.einsum("ka,ab,kb->k", offsets, np.linalg.inv(plane), offsets))
    column = rho <= 1e-9 * min(widths)
    half = np.array([counts[0] * widths[0], counts[1] * widths[1]]) / 2
    near_edge = np.any(np.abs(offsets) >= half - 1.01 * np.array(widths), axis=1)
    outer = 0.95 * rho[near_edge].min()
    fixed = rho >= outer
    exact = np.log(outer / np.maximum(rho, 1e-300)) / (2 * math.pi)
    source = np.zeros(cloud.n_particles)
    source[column] = 1.0 / cloud.volumes[column]       # unit rate per unit length of well
    pressure = solve_pressure(cloud, permeability, dirichlet=(fixed, exact[fixed]),
                              source=source, scheme=scheme)
    return float(outer * math.exp(-2 * math.pi * pressure[column].mean()))


def _odd(value):
    n = math.ceil(value)
    return n if n % 2 else n + 1
