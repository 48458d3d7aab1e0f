"""Generators of particle clouds.

Every generator returns a :class:`resim.meshless.cloud.Cloud` with neighbour lists for
``h = smoothing_ratio * spacing``.

Volumes: lattice clouds (uniform, perturbed, smoothly distorted) carry the
volume of the lattice point's dual cell clipped to the box (dx**d inside, half
of it on a face, a quarter at a 2D corner), so that the volumes add up to the
box volume exactly; perturbing or distorting a lattice keeps those volumes.
The inclusion cloud shares the volume of the lattice points it removes equally
among the particles it places on the interface. A user cloud
(:func:`cloud_from_points`) takes given volumes, or else the Shepard estimate
``V_I = 1 / sum_J W(r_IJ, h)`` (self included).

Boundary areas: the area vector of a lattice particle is the sum over the box
faces it touches of (dual-cell face area) x (outward normal); its length is
``boundary_areas`` and its direction ``boundary_normals``.
"""

import math

import numba
import numpy as np

from .cloud import _checked_volumes, build_cloud
from .kernel import SUPPORT_RATIO, kernel_value

DEFAULT_SMOOTHING_RATIO = 1.2
"""c = h/dx used when none is given: the smallest support that keeps every lattice
particle (corners included) above the consistent scheme's five neighbours in 2D,
and the most accurate per second in the work-precision study (README)."""


def lattice(lower, upper, spacing, *, smoothing_ratio=DEFAULT_SMOOTHING_RATIO, layout="vertex"):
    """Uniform lattice of the box [lower, upper] (each a length-d sequence, m).

    layout "vertex": points at i*dx including the box boundary (dual-cell volumes);
    layout "cell": points at cell centres (i + 1/2)*dx, the outer layer carrying
    the box faces. ``spacing`` must divide every box length.
    """
    lower, upper, counts = _box(lower, upper, spacing)
    points, index = _grid(lower, spacing, counts, layout)
    volumes, normals, areas = _lattice_measures(index, counts, spacing, layout)
    return build_cloud(points, volumes, spacing, smoothing_ratio,
                       boundary_normals=normals, boundary_areas=areas, lower=lower, upper=upper)


def tensor_lattice(edges, *, layout="cell", jitter=0.0, seed=0,
                   smoothing_ratio=DEFAULT_SMOOTHING_RATIO):
    """Rectilinear lattice from the cell edges of every axis: graded and layered clouds.

    edges: d increasing sequences of coordinates [m], the first and last of each the box.
    layout "cell": particles at the cell centres, volumes the cells; "vertex": particles at
    the edges themselves, volumes their dual cells. ``jitter`` moves interior particles by
    up to that fraction of their local widths per axis. The metric: ``axis_scale`` is the
    median width per axis over that of the first axis (1 m / 50 m for 50 m x 50 m x 1 m
    layers), ``local_spacing`` the largest width around each particle in the scaled
    coordinates, ``spacing`` the smallest of those.
    """
    axes = [np.asarray(e, dtype=float) for e in edges]
    if not 1 <= len(axes) <= 3 or any(a.ndim != 1 or a.size < 3 for a in axes):
        raise ValueError("edges must be 1 to 3 sequences of at least 3 coordinates each")
    if any(np.any(np.diff(a) <= 0) or not np.all(np.isfinite(a)) for a in axes):
        raise ValueError("every axis' edges must be finite and strictly increasing")
    if layout not in ("cell", "vertex"):
        raise ValueError(f"lattice layout must be 'vertex' or 'cell', got {layout!r}")
    if not 0.0 <= jitter < 0.5:
        raise ValueError(f"jitter must lie in [0, 0.5) (fraction of the widths), got {jitter}")
    coordinates, widths = zip(*(_axis_points(a, layout) for a in axes))
    mesh = np.meshgrid(*coordinates, indexing="ij")
    width = np.meshgrid(*widths, indexing="ij")
    index = np.meshgrid(*[np.arange(c.size) for c in coordinates], indexing="ij")
    points = np.column_stack([m.ravel() for m in mesh])
    widths = np.column_stack([w.ravel() for w in width])
    index = np.column_stack([i.ravel() for i in index])
    last = np.array([c.size - 1 for c in coordinates])
    volumes, normals, areas = _measures(index, last, widths)
    if jitter:
        interior = areas == 0
        offsets = np.random.default_rng(seed).uniform(-jitter, jitter, points.shape) * widths
        points[interior] += offsets[interior]
    scale = np.array([np.median(np.diff(a)) for a in axes])
    scale = scale / scale[0]
    gaps = np.meshgrid(*[_largest_gap(c) for c in coordinates], indexing="ij")
    local = (np.column_stack([g.ravel() for g in gaps]) / scale).max(axis=1)
    return build_cloud(points, volumes, float(local.min()), smoothing_ratio,
                       boundary_normals=normals, boundary_areas=areas,
                       lower=[a[0] for a in axes], upper=[a[-1] for a in axes],
                       axis_scale=scale, local_spacing=local)


def _axis_points(edges, layout):
    """(coordinates, widths) of the particles along one axis from its cell edges."""
    if layout == "cell":
        return 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)
    gaps = np.diff(edges)
    return edges.copy(), 0.5 * (np.append(gaps, 0.0) + np.insert(gaps, 0, 0.0))


def _largest_gap(coordinates):
    """(n,) the larger distance from each coordinate to its two neighbours on the axis."""
    gaps = np.diff(coordinates)
    return np.maximum(np.append(gaps, gaps[-1]), np.insert(gaps, 0, gaps[0]))


def _measures(index, last, widths):
    """Volumes (N,), outward normals (N, d) and boundary areas (N,) of lattice particles with
    their widths (N, d); ``last`` (d,) is the last index per axis."""
    at_low, at_high = index == 0, index == last
    volumes = np.prod(widths, axis=1)
    area_vector = np.zeros(index.shape)
    for axis in range(index.shape[1]):
        face = np.prod(np.delete(widths, axis, axis=1), axis=1) if index.shape[1] > 1 else 1.0
        area_vector[:, axis] = face * (at_high[:, axis].astype(float) - at_low[:, axis])
    areas = np.linalg.norm(area_vector, axis=1)
    normals = np.divide(area_vector, areas[:, None], out=np.zeros_like(area_vector),
                        where=areas[:, None] > 0)
    return volumes, normals, areas


def perturbed_lattice(lower, upper, spacing, jitter, *, seed=0,
                      smoothing_ratio=DEFAULT_SMOOTHING_RATIO, layout="vertex"):
    """Lattice whose interior particles move by uniform offsets in [-jitter*dx, jitter*dx]**d."""
    if not 0.0 <= jitter < 0.5:
        raise ValueError(f"jitter must lie in [0, 0.5) (fraction of the spacing), got {jitter}")
    base = lattice(lower, upper, spacing, smoothing_ratio=smoothing_ratio, layout=layout)
    points = base.points.copy()
    interior = ~base.boundary_mask
    rng = np.random.default_rng(seed)
    offsets = rng.uniform(-jitter * spacing, jitter * spacing, size=points.shape)
    points[interior] += offsets[interior]
    return _rebuilt(base, points, smoothing_ratio)


def distorted_lattice(lower, upper, spacing, amplitude=0.1, *,
                      smoothing_ratio=DEFAULT_SMOOTHING_RATIO):
    """Vertex lattice under the smooth map x_a += amplitude*L_a/pi * sin(2 pi s_a) prod_b!=a sin(pi s_b).

    s = (x - lower)/L are box coordinates; boundary particles stay where they are.
    The map is one-to-one for amplitude < 0.5; a cloud sheared like this is the
    smooth counterpart of a jittered one.
    """
    if not 0.0 <= amplitude < 0.5:
        raise ValueError(f"distortion amplitude must lie in [0, 0.5), got {amplitude}")
    base = lattice(lower, upper, spacing, smoothing_ratio=smoothing_ratio)
    lower = np.asarray(lower, dtype=float)
    length = np.asarray(upper, dtype=float) - lower
    s = (base.points - lower) / length
    sines = np.sin(np.pi * s)
    points = base.points.copy()
    for axis in range(base.dimension):
        others = np.prod(np.delete(sines, axis, axis=1), axis=1)
        points[:, axis] += amplitude * length[axis] / np.pi * np.sin(2 * np.pi * s[:, axis]) * others
    return _rebuilt(base, points, smoothing_ratio)


def inclusion_lattice(lower, upper, spacing, centre, radius, *, jitter=0.0, seed=0,
                      smoothing_ratio=DEFAULT_SMOOTHING_RATIO):
    """Vertex lattice with a circular (spherical) inclusion, as in the paper's Fig. 3b.

    Lattice points within 0.5*dx of the circle |r - centre| = radius are replaced by
    particles on the circle at arc spacing ~dx, tagged ``interface``; particles with
    |r - centre| <= radius get region 1. ``jitter`` perturbs the other interior particles.
    """
    base = perturbed_lattice(lower, upper, spacing, jitter, seed=seed,
                             smoothing_ratio=smoothing_ratio) if jitter else \
        lattice(lower, upper, spacing, smoothing_ratio=smoothing_ratio)
    centre = np.asarray(centre, dtype=float)
    if centre.shape != (base.dimension,):
        raise ValueError(f"inclusion centre must have {base.dimension} coordinates, got {centre.shape}")
    distance = np.linalg.norm(base.points - centre, axis=1)
    removed = np.abs(distance - radius) < 0.5 * spacing
    if np.any(removed & base.boundary_mask):
        raise ValueError("the inclusion must lie inside the box, at least one spacing from its boundary")
    circle = sphere_points(centre, radius, spacing)
    keep = ~removed
    n_circle = circle.shape[0]
    points = np.vstack([base.points[keep], circle])
    volumes = np.concatenate([base.volumes[keep],
                              np.full(n_circle, base.volumes[removed].sum() / n_circle)])
    normals = np.vstack([base.boundary_normals[keep], np.zeros_like(circle)])
    areas = np.concatenate([base.boundary_areas[keep], np.zeros(n_circle)])
    region = np.concatenate([(distance[keep] <= radius).astype(np.int64), np.ones(n_circle, np.int64)])
    interface = np.concatenate([np.zeros(keep.sum(), bool), np.ones(n_circle, bool)])
    return build_cloud(points, volumes, spacing, smoothing_ratio, boundary_normals=normals,
                       boundary_areas=areas, region=region, interface=interface,
                       lower=base.lower, upper=base.upper)


def _as_array(values, name):
    """A float array of ``values``; ValueError naming ``name`` for ragged or non-numeric
    input."""
    try:
        return np.ascontiguousarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers (N, d) [m]; got "
                         f"{type(values).__name__} that numpy cannot read as one (ragged rows "
                         "or non-numbers)") from None


def cloud_from_points(points, boundary_mask=None, *, spacing=None, volumes=None,
                      boundary_normals=None, smoothing_ratio=DEFAULT_SMOOTHING_RATIO):
    """A cloud from any (N, d) array of points.

    spacing defaults to :func:`estimated_spacing`; volumes to the
    Shepard estimate; boundary particles (``boundary_mask``) carry area spacing**(d-1)
    and the given outward ``boundary_normals`` (k, d) if any.
    """
    points = _as_array(points, "points")
    if points.ndim != 2:
        raise ValueError(f"points must have shape (N, d), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError("points must be finite; "
                         f"{int((~np.isfinite(points)).any(axis=1).sum())} are not")
    n_particles, dimension = points.shape
    if volumes is not None:
        volumes = _checked_volumes(volumes, n_particles)
    if spacing is None:
        spacing = estimated_spacing(points, volumes)
    mask = np.zeros(n_particles, bool) if boundary_mask is None else np.asarray(boundary_mask, bool)
    if mask.shape != (n_particles,):
        raise ValueError(f"boundary_mask must have shape ({n_particles},), got {mask.shape}")
    normals = np.zeros((n_particles, dimension))
    if boundary_normals is not None:
        given = _as_array(boundary_normals, "boundary_normals")
        if given.shape != (int(mask.sum()), dimension):
            raise ValueError(f"boundary_normals must have shape ({int(mask.sum())}, {dimension}), "
                             f"one per boundary particle; got {given.shape}")
        length = np.linalg.norm(given, axis=1, keepdims=True)
        if not np.all(np.isfinite(length) & (length > 0)):
            bad = int(np.flatnonzero(~(np.isfinite(length[:, 0]) & (length[:, 0] > 0)))[0])
            raise ValueError(f"boundary_normals[{bad}] = {given[bad].tolist()}: every boundary "
                             "normal must be a finite, non-zero vector (outward)")
        normals[mask] = given / length
    areas = np.where(mask, spacing ** (dimension - 1), 0.0)
    provisional = np.ones(n_particles) if volumes is None else volumes
    cloud = build_cloud(points, provisional, spacing, smoothing_ratio,
                        boundary_normals=normals, boundary_areas=areas)
    if volumes is None:
        cloud = cloud.with_volumes(shepard_volumes(cloud))
    return cloud


def shepard_volumes(cloud):
    """(N,) volume estimate 1 / sum_J W(|r_I - r_J|, h), the self term included [m**d]."""
    return 1.0 / kernel_sums(cloud.points, cloud.neighbour_offsets, cloud.neighbour_indices,
                             cloud.smoothing)


@numba.njit(cache=True)
def kernel_sums(points, offsets, indices, smoothing):
    """(N,) sum_J W(|r_I - r_J|, h) over the neighbours and the particle itself [1/m**d]."""
    n, d = points.shape
    sums = np.empty(n)
    for i in range(n):
        total = kernel_value(0.0, smoothing, d)
        for slot in range(offsets[i], offsets[i + 1]):
            j = indices[slot]
            r2 = 0.0
            for a in range(d):
                r2 += (points[j, a] - points[i, a]) ** 2
            total += kernel_value(np.sqrt(r2), smoothing, d)
        sums[i] = total
    return sums


def estimated_spacing(points, volumes=None):
    """Nominal spacing [m]: median V_I**(1/d) if volumes are given, else (box volume / N)**(1/d)."""
    n, d = points.shape
    if volumes is not None:
        return float(np.median(np.asarray(volumes, dtype=float) ** (1.0 / d)))
    if n == 0:
        raise ValueError("cannot estimate a spacing from an empty set of points (shape "
                         f"{points.shape}); give at least d + 1 = {d + 1} points")
    extent = points.max(axis=0) - points.min(axis=0)
    if np.any(extent <= 0):
        axis = int(np.flatnonzero(extent <= 0)[0])
        raise ValueError(f"cannot estimate a spacing: the {n} points span no volume (no extent "
                         f"along axis {axis}); give points that span every axis, or pass "
                         "spacing= (cloud_from_points) or volumes=")
    return float((np.prod(extent) / n) ** (1.0 / d))


def sphere_points(centre, radius, spacing):
    """Points on the circle (2D), sphere (3D) or the two ends (1D) at spacing ~dx, (k, d)."""
    d = centre.shape[0]
    if d == 1:
        return np.array([[centre[0] - radius], [centre[0] + radius]])
    if d == 2:
        n = max(6, int(round(2 * math.pi * radius / spacing)))
        angle = 2 * math.pi * (np.arange(n) + 0.5) / n
        return centre + radius * np.column_stack([np.cos(angle), np.sin(angle)])
    n = max(12, int(round(4 * math.pi * radius**2 / spacing**2)))
    k = np.arange(n) + 0.5
    polar = np.arccos(1 - 2 * k / n)
    azimuth = math.pi * (1 + 5**0.5) * k
    return centre + radius * np.column_stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)])


MAX_LATTICE_POINTS = 5e7
"""Largest lattice a generator builds (its arrays alone take ~20 GB; a scene's memory limit,
resim.scene.model.check_memory, is what a run goes by)."""


def _box(lower, upper, spacing):
    try:
        lower = np.atleast_1d(np.asarray(lower, dtype=float))
        upper = np.atleast_1d(np.asarray(upper, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"box corners must be sequences of numbers [m]; got {lower!r} and "
                         f"{upper!r}") from None
    if isinstance(spacing, bool) or not isinstance(spacing, (int, float, np.integer,
                                                              np.floating)):
        raise TypeError(f"spacing must be a number [m]; got {type(spacing).__name__} "
                        f"{spacing!r}")
    if lower.shape != upper.shape or lower.ndim != 1 or lower.size not in (1, 2, 3):
        raise ValueError(f"box corners must be two sequences of 1, 2 or 3 coordinates, got {lower} and {upper}")
    if not np.all(upper > lower):
        raise ValueError(f"box upper corner {upper} must exceed the lower corner {lower} on every axis")
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a positive length, got {spacing}")
    ratio = (upper - lower) / spacing
    counts = np.rint(ratio).astype(int)
    if np.any(np.abs(ratio - counts) > 1e-6 * np.maximum(ratio, 1)) or np.any(counts < 2):
        raise ValueError(f"spacing {spacing} must divide the box lengths {upper - lower} "
                         "into at least 2 intervals")
    points = float(np.prod(counts + 1.0))
    if points > MAX_LATTICE_POINTS:
        raise ValueError(f"spacing {spacing:g} m gives about {points:.3g} points "
                         f"({' x '.join(str(c) for c in counts)} intervals), more than "
                         f"{MAX_LATTICE_POINTS:.0e} a lattice is built with; use a larger spacing")
    return lower, upper, counts


def _grid(lower, spacing, counts, layout):
    if layout == "vertex":
        axes = [lower[a] + spacing * np.arange(counts[a] + 1) for a in range(lower.size)]
        shape = counts + 1
    elif layout == "cell":
        axes = [lower[a] + spacing * (np.arange(counts[a]) + 0.5) for a in range(lower.size)]
        shape = counts
    else:
        raise ValueError(f"lattice layout must be 'vertex' or 'cell', got {layout!r}")
    mesh = np.meshgrid(*axes, indexing="ij")
    index = np.meshgrid(*[np.arange(n) for n in shape], indexing="ij")
    points = np.column_stack([m.ravel() for m in mesh])
    return points, np.column_stack([i.ravel() for i in index])


def _lattice_measures(index, counts, spacing, layout):
    """Volumes (N,), outward normals (N, d) and boundary areas (N,) of lattice points."""
    last = counts if layout == "vertex" else counts - 1
    if layout == "vertex":
        widths = np.where((index == 0) | (index == last), 0.5 * spacing, spacing)
    else:
        widths = np.full(index.shape, float(spacing))
    return _measures(index, last, widths)


def _rebuilt(base, points, smoothing_ratio):
    return build_cloud(points, base.volumes, base.spacing, smoothing_ratio,
                       boundary_normals=base.boundary_normals, boundary_areas=base.boundary_areas,
                       region=base.region, interface=base.interface, lower=base.lower,
                       upper=base.upper)


__all__ = ["lattice", "tensor_lattice", "perturbed_lattice", "distorted_lattice",
           "inclusion_lattice", "cloud_from_points", "shepard_volumes", "DEFAULT_SMOOTHING_RATIO",
           "SUPPORT_RATIO"]
