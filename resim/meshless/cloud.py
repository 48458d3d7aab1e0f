"""The particle cloud: points, volumes, boundary tags and neighbour lists.

A :class:`Cloud` is immutable data. Generators live in :mod:`resim.meshless.generators`.

Data contract (N particles in d = 1, 2 or 3 dimensions):

========================  =========  ==========================================
field                     shape      meaning
========================  =========  ==========================================
``points``                (N, d)     particle positions [m]
``volumes``               (N,)       particle volumes V_I [m**d]
``spacing``               scalar     nominal particle spacing dx [m]
``smoothing``             scalar     smoothing length h = c * dx [m]
``boundary_normals``      (N, d)     outward unit normal, zero for interior
``boundary_areas``        (N,)       boundary area carried by the particle
                                     [m**(d-1)], zero for interior particles
``region``                (N,)       integer material label (0 = background)
``interface``             (N,)       True for particles on a material interface
``neighbour_offsets``     (N + 1,)   CSR offsets into ``neighbour_indices``
``neighbour_indices``     (P,)       neighbours J != I within the support (below),
                                     ascending within each particle (int32 below
                                     2^31 particles, else int64)
``lower``, ``upper``      (d,)       the box of the cloud's domain [m]
``axis_scale``            (d,)       the metric's scale per axis (1 for isotropic
                                     clouds): distances are measured in the
                                     scaled coordinates x_a / axis_scale_a
``local_spacing``         (N,)       each particle's spacing in the scaled
                                     coordinates [m] (``spacing`` everywhere for
                                     a uniform cloud)
``faces``                 or None    the cells' own faces (a corner-point grid's,
                                     :mod:`resim.meshless.grid_faces`), which the
                                     conservative scheme takes instead of the
                                     Voronoi cells of the points
========================  =========  ==========================================

The support of a pair is ``2 c max(local_spacing_I, local_spacing_J)`` in the scaled
coordinates (c = h / spacing): a per-particle metric with a symmetric pair value, which
serves graded clouds (spacing varying across the model) and layered ones (an axis scale of
e.g. 1 m / 50 m for 50 m x 50 m x 1 m cells). A cloud with one spacing on every axis is
*uniform*; the kernel schemes of the paper and ``consistent`` need one.
"""

from dataclasses import dataclass, field, replace

import numba
import numpy as np
from scipy.spatial import cKDTree

from .kernel import SUPPORT_RATIO
from .sparsity import index_dtype

DUPLICATE_TOLERANCE = 1e-9
"""Two particles closer than this fraction of the spacing are duplicates."""


@dataclass(frozen=True, eq=False)
class Cloud:
    """A particle cloud with its neighbour lists (see the module docstring)."""

    points: np.ndarray
    volumes: np.ndarray
    spacing: float
    smoothing: float
    boundary_normals: np.ndarray
    boundary_areas: np.ndarray
    region: np.ndarray
    interface: np.ndarray
    neighbour_offsets: np.ndarray = field(repr=False)
    neighbour_indices: np.ndarray = field(repr=False)
    lower: np.ndarray = field(default=None, repr=False)
    upper: np.ndarray = field(default=None, repr=False)
    axis_scale: np.ndarray = field(default=None, repr=False)
    local_spacing: np.ndarray = field(default=None, repr=False)
    faces: object = field(default=None, repr=False)

    @property
    def n_particles(self):
        return self.points.shape[0]

    @property
    def dimension(self):
        return self.points.shape[1]

    @property
    def boundary_mask(self):
        """(N,) True for particles that carry a piece of the outer boundary."""
        return self.boundary_areas > 0.0

    @property
    def smoothing_ratio(self):
        """c = h / dx."""
        return self.smoothing / self.spacing

    @property
    def is_uniform(self):
        """True for one spacing on every axis (isotropic metric, equal local spacings)."""
        return bool(np.all(self.axis_scale == 1.0) and np.all(self.local_spacing == self.spacing))

    @property
    def n_pairs(self):
        """Number of directed neighbour pairs (I, J), J != I."""
        return self.neighbour_indices.shape[0]

    def neighbour_counts(self):
        """(N,) number of neighbours of each particle."""
        return np.diff(self.neighbour_offsets)

    def with_smoothing_ratio(self, smoothing_ratio):
        """A new cloud with h = smoothing_ratio * spacing and fresh neighbour lists (its own
        faces kept)."""
        cloud = build_cloud(
            self.points, self.volumes, self.spacing, smoothing_ratio,
            boundary_normals=self.boundary_normals, boundary_areas=self.boundary_areas,
            region=self.region, interface=self.interface, lower=self.lower, upper=self.upper,
            axis_scale=self.axis_scale, local_spacing=self.local_spacing,
        )
        return cloud if self.faces is None else replace(cloud, faces=self.faces)

    def with_volumes(self, volumes):
        """A new cloud with other particle volumes (same neighbours)."""
        volumes = _checked_volumes(volumes, self.n_particles)
        return replace(self, volumes=volumes)


def build_cloud(points, volumes, spacing, smoothing_ratio, *, boundary_normals=None,
                boundary_areas=None, region=None, interface=None, lower=None, upper=None,
                axis_scale=None, local_spacing=None):
    """Validate the arrays of a cloud and find its neighbours.

    points (N, d) [m]; volumes (N,) [m**d]; spacing [m]; smoothing_ratio c = h/dx;
    boundary_normals (N, d), boundary_areas (N,), region (N,), interface (N,)
    default to an all-interior cloud of one material; lower, upper (d,) the box (default the
    points' bounding box); axis_scale (d,) (default ones) and local_spacing (N,) (default
    ``spacing``): the metric of the module docstring.
    """
    points = np.ascontiguousarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] not in (1, 2, 3) or points.shape[0] < 2:
        raise ValueError(f"points must have shape (N, d) with N >= 2 and d in 1, 2, 3; got {points.shape}")
    if not np.all(np.isfinite(points)):
        bad = int(np.flatnonzero(~np.isfinite(points).all(axis=1))[0])
        raise ValueError(f"points[{bad}] is not finite: {points[bad]}")
    n_particles, dimension = points.shape
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a positive length, got {spacing}")
    if not (np.isfinite(smoothing_ratio) and smoothing_ratio > 0):
        raise ValueError(f"smoothing ratio c = h/spacing must be positive, got {smoothing_ratio}")
    volumes = _checked_volumes(volumes, n_particles)
    normals = _optional(boundary_normals, (n_particles, dimension), 0.0, "boundary_normals", float)
    areas = _optional(boundary_areas, (n_particles,), 0.0, "boundary_areas", float)
    region = _optional(region, (n_particles,), 0, "region", np.int64)
    interface = _optional(interface, (n_particles,), False, "interface", bool)
    smoothing = float(smoothing_ratio) * float(spacing)
    lower, upper = _box(points, lower, upper)
    axis_scale = _optional(axis_scale, (dimension,), 1.0, "axis_scale", float)
    local_spacing = _optional(local_spacing, (n_particles,), float(spacing), "local_spacing",
                              float)
    if not (np.all(axis_scale > 0) and np.all(np.isfinite(axis_scale))):
        raise ValueError(f"axis_scale must be positive and finite, got {axis_scale.tolist()}")
    if not (np.all(local_spacing > 0) and np.all(np.isfinite(local_spacing))):
        raise ValueError("local_spacing must be positive and finite")
    tree = cKDTree(points / axis_scale)
    _reject_duplicates(tree, spacing)
    offsets, indices = neighbour_lists(tree, n_particles,
                                       SUPPORT_RATIO * float(smoothing_ratio) * local_spacing)
    return Cloud(points, volumes, float(spacing), smoothing, normals, areas, region,
                 interface, offsets, indices, lower, upper, axis_scale, local_spacing)


def neighbour_lists(tree, n_particles, radius):
    """CSR neighbour lists (offsets (N+1,), indices (P,)) of the pairs closer than the larger
    of their two radii (N,) in the tree's coordinates (one radius: one k-d tree pass)."""
    index_type = index_dtype(n_particles)
    if np.all(radius == radius[0]):
        pairs = tree.query_pairs(radius[0] * (1.0 - 1e-12), output_type="ndarray")
        return _pairs_to_csr(pairs.astype(np.int64, copy=False), n_particles, index_type)
    lists = tree.query_ball_point(tree.data, radius * (1.0 - 1e-12))
    counts = np.array([len(found) for found in lists], dtype=np.int64)
    rows = np.repeat(np.arange(n_particles, dtype=np.int64), counts)
    columns = np.concatenate([np.asarray(found, dtype=np.int64) for found in lists])
    keep = rows != columns
    pairs = np.unique(np.sort(np.column_stack([rows[keep], columns[keep]]), axis=1), axis=0)
    return _pairs_to_csr(pairs, n_particles, index_type)


def _box(points, lower, upper):
    """The domain box (lower, upper) (d,): given, or the points' bounding box; it must hold
    every point."""
    low = points.min(axis=0) if lower is None else np.asarray(lower, dtype=float)
    high = points.max(axis=0) if upper is None else np.asarray(upper, dtype=float)
    if low.shape != (points.shape[1],) or high.shape != low.shape:
        raise ValueError(f"the box corners must have {points.shape[1]} coordinates each, got "
                         f"{np.shape(lower)} and {np.shape(upper)}")
    slack = 1e-9 * np.maximum(high - low, 1e-300)
    outside = np.any((points < low - slack) | (points > high + slack), axis=1)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise ValueError(f"point {i} at {points[i].tolist()} lies outside the box "
                         f"{low.tolist()} - {high.tolist()}")
    return low, high


@numba.njit(cache=True)
def _pairs_to_csr(pairs, n_particles, index_type):
    """Symmetric CSR lists from unordered pairs (k, 2), each row sorted ascending: offsets
    int64, indices of ``index_type``."""
    counts = np.zeros(n_particles + 1, dtype=np.int64)
    for k in range(pairs.shape[0]):
        counts[pairs[k, 0] + 1] += 1
        counts[pairs[k, 1] + 1] += 1
    offsets = np.cumsum(counts)
    fill = offsets[:-1].copy()
    indices = np.empty(2 * pairs.shape[0], dtype=index_type)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        indices[fill[i]] = j
        fill[i] += 1
        indices[fill[j]] = i
        fill[j] += 1
    for i in range(n_particles):
        indices[offsets[i]:offsets[i + 1]].sort()
    return offsets, indices


def _reject_duplicates(tree, spacing):
    close = tree.query_pairs(DUPLICATE_TOLERANCE * spacing, output_type="ndarray")
    if close.shape[0]:
        i, j = (int(v) for v in close[0])
        raise ValueError(
            f"duplicate points: particles {i} and {j} coincide (closer than "
            f"{DUPLICATE_TOLERANCE:g} x spacing); {close.shape[0]} such pair(s) in all. "
            "Remove the duplicates before building the cloud.")


def _checked_volumes(volumes, n_particles):
    volumes = np.ascontiguousarray(volumes, dtype=float)
    if volumes.shape != (n_particles,):
        raise ValueError(f"volumes must have shape ({n_particles},), got {volumes.shape}")
    if not np.all(np.isfinite(volumes) & (volumes > 0)):
        bad = int(np.flatnonzero(~(np.isfinite(volumes) & (volumes > 0)))[0])
        raise ValueError(f"volumes must be positive and finite; volumes[{bad}] = {volumes[bad]}")
    return volumes


def _optional(value, shape, fill, name, dtype):
    if value is None:         # zeros: pages the system maps only when they are written
        return np.zeros(shape, dtype=dtype) if fill == 0 else np.full(shape, fill, dtype=dtype)
    array = np.ascontiguousarray(value, dtype=dtype)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    return array
