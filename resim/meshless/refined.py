"""Locally refined lattices: cells halved near given points (wells), 2:1 balanced.

The box is tiled by cells of ``spacing``; a cell of size s is split into 2**d children
while it is larger than ``spacing / 2**levels`` and its centre lies closer than
``radius * s / spacing`` to one of the ``centres`` (nested zones: radius for the first
halving, radius/2 for the second, ...; the same radius with half the spacing gives the same
zones with every cell halved); then every cell with a neighbour (a cell it touches, corners
included) less than half its size is split too, so that sizes change by at most 2:1
between touching cells. A particle sits at every cell centre, moved by up to ``jitter``
times its cell size per axis unless the cell touches the box; its volume is the cell's, its
local spacing the cell size. The spacing of the cloud varies by ``2**levels`` (16:1 with
four levels), with locally isotropic cells: the cloud of a near-well refinement.
"""

import numpy as np
from scipy.spatial import cKDTree

from .cloud import build_cloud
from .generators import DEFAULT_SMOOTHING_RATIO, _box


def refined_lattice(lower, upper, spacing, centres, levels, radius, *, jitter=0.0, seed=0,
                    smoothing_ratio=DEFAULT_SMOOTHING_RATIO):
    """Cloud of the refined cells (see the module docstring). centres (k, d) [m]; levels >= 0
    halvings; radius [m] of the first refined zone; jitter in [0, 0.5)."""
    lower, upper, counts = _box(lower, upper, spacing)
    d = lower.size
    centres = np.atleast_2d(np.asarray(centres, dtype=float))
    if centres.ndim != 2 or centres.shape[1] != d or not np.all(np.isfinite(centres)):
        raise ValueError(f"centres must have shape (k, {d}) with finite coordinates, got "
                         f"{centres.shape}")
    if int(levels) != levels or levels < 0:
        raise ValueError(f"levels must be a whole number >= 0, got {levels}")
    if not radius > 0:
        raise ValueError(f"radius must be a positive length, got {radius}")
    if not 0.0 <= jitter < 0.5:
        raise ValueError(f"jitter must lie in [0, 0.5) (fraction of the cell size), got {jitter}")
    corner = lower + spacing * np.indices(counts).reshape(d, -1).T
    size = np.full(corner.shape[0], float(spacing))
    finest = spacing / 2 ** int(levels)
    near = cKDTree(centres)
    for _ in range(int(levels)):
        distance = near.query(corner + 0.5 * size[:, None])[0]
        corner, size = _split(corner, size, (size > 1.5 * finest) & (distance < radius * size / spacing))
    while True:
        unbalanced = _unbalanced(corner, size)
        if not unbalanced.any():
            break
        corner, size = _split(corner, size, unbalanced)
    return _cloud(corner, size, lower, upper, jitter, seed, smoothing_ratio)


def _split(corner, size, selected):
    """Cells (corner (M, d), size (M,)) with the selected ones replaced by their 2**d children."""
    d = corner.shape[1]
    offsets = np.indices((2,) * d).reshape(d, -1).T
    half = 0.5 * size[selected]
    children = (corner[selected][:, None, :] + offsets[None, :, :] * half[:, None, None])
    return (np.vstack([corner[~selected], children.reshape(-1, d)]),
            np.concatenate([size[~selected], np.repeat(half, offsets.shape[0])]))


def _unbalanced(corner, size):
    """(M,) True for the cells that touch a cell less than half their size."""
    middle = corner + 0.5 * size[:, None]
    reach = float(size.max()) * np.sqrt(corner.shape[1])
    pairs = cKDTree(middle).query_pairs(reach, output_type="ndarray")
    a, b = pairs[:, 0], pairs[:, 1]
    gap = np.abs(middle[a] - middle[b]) - 0.5 * (size[a] + size[b])[:, None]
    touching = np.all(gap <= 1e-9 * size.min(), axis=1)
    a, b = a[touching], b[touching]
    out = np.zeros(size.size, bool)
    out[a[size[b] < 0.5 * size[a] * (1 - 1e-9)]] = True
    out[b[size[a] < 0.5 * size[b] * (1 - 1e-9)]] = True
    return out


def _cloud(corner, size, lower, upper, jitter, seed, smoothing_ratio):
    d = corner.shape[1]
    points = corner + 0.5 * size[:, None]
    tolerance = 1e-9 * size.min()
    at_low = corner - lower <= tolerance
    at_high = upper - (corner + size[:, None]) <= tolerance
    face = size ** (d - 1)
    area_vector = face[:, None] * (at_high.astype(float) - at_low)
    areas = np.linalg.norm(area_vector, axis=1)
    normals = np.divide(area_vector, areas[:, None], out=np.zeros_like(area_vector),
                        where=areas[:, None] > 0)
    if jitter:
        interior = ~(at_low | at_high).any(axis=1)
        moves = np.random.default_rng(seed).uniform(-jitter, jitter, points.shape) * size[:, None]
        points[interior] += moves[interior]
    return build_cloud(points, size ** d, float(size.min()), smoothing_ratio,
                       boundary_normals=normals, boundary_areas=areas, lower=lower, upper=upper,
                       local_spacing=size)


__all__ = ["refined_lattice"]
