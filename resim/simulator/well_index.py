"""The well index of a vertical well in a 2D particle, with a measured equivalent radius.

``WI = 2 pi sqrt(det K) H / (ln(r_e / r_w') + skin)`` [m^3] for the particle's permeability
K (2x2), the model thickness H, and:

* ``r_w' = r_w (k1^-1/2 + k2^-1/2) / 2`` with k1, k2 the eigenvalues of K / sqrt(det K):
  the equivalent circle of the elliptical wellbore in the isotropic coordinates
  xi = (K / sqrt(det K))^-1/2 x (exact for an ellipse);
* ``r_e``, the equivalent radius, is *measured*, the way Peaceman obtained 0.198 dx for
  the five-point scheme: a calibration solve of the actual meshless operator (same
  scheme, smoothing ratio and spacing) with a point source in a lattice and the exact
  radial solution prescribed outside a circle gives the radius at which the radial
  solution equals the well particle's pressure. For the default (conservative) scheme on
  a square lattice r_e = 0.1985 dx with isotropic K: Peaceman's value, as it must be, since
  on a lattice with isotropic K its face fluxes are the five-point scheme's; 0.262 dx for
  a 10:1 anisotropy along the axes and 0.455 dx at 45 degrees. The consistent scheme with
  c = 1.2 gives 0.0793 dx. The calibration is run with the well's own K and scheme.
"""

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..meshless.cloud import build_cloud
from ..meshless.generators import lattice
from ..pressure.solve import solve_pressure
from ..pressure.system import build_scheme

CALIBRATION_CELLS = 48
"""Lattice size (cells per side) of the equivalent-radius calibration solve."""

GROUP_MARGIN = math.log(1.5)
"""Smallest ln(r_eq / r_w') + skin a group connection is grown to: the group's equivalent
radius at least 1.5 times the effective wellbore radius r_w' e^-skin, so its index stays
positive and bounded (at most 2 pi sqrt(det K) H / 0.405)."""

MAX_GROUP = 1000
"""Most particles in one well's connection group."""

CALIBRATION_REACH = 16.0
"""Radius of the group's calibration disc beyond the group, in spacings of the isotropic
coordinates."""

MIN_CALIBRATION_REACH = 4.0
"""Smallest calibration reach (spacings) beyond the group; a well closer to the box than
that is calibrated by the geometric mean distance alone."""

TIE_TOLERANCE = 1e-6
"""Particles whose distances to the well differ by less than this fraction of the spacing
join a group together (a whole lattice shell at a time)."""


@dataclass(frozen=True, eq=False)
class WellConnection:
    """A well connected to one particle or to a group of particles.

    particles (G,); weights (G,), positive, summing to one: the share of the well's rate each
    particle receives (and the weights of the group pressure p_G = sum w_i p_i);
    equivalent_radius r_eq [m] of the group in the isotropic coordinates; index J [m^3]:
    q = J lambda (p_bhp - p_G) with J = 2 pi sqrt(det K) H / (ln(r_eq / r_w') + skin).
    """

    particles: np.ndarray
    weights: np.ndarray
    equivalent_radius: float
    index: float


def well_index(permeability, thickness, radius, skin, spacing, smoothing_ratio, scheme):
    """WI [m^3] of a vertical well in a 2D particle with permeability (2, 2) [m^2].

    Raises ValueError when ln(r_e / r_w') + skin <= 0, naming the cause: a negative skin
    (with the smallest valid skin) or a wellbore at least as large as the particle's
    equivalent radius (with the smallest valid spacing; such a well needs a connection to
    several particles, :func:`well_connection`).
    """
    determinant = float(np.linalg.det(permeability))
    wellbore = equivalent_wellbore(permeability, radius)
    equivalent = spacing * _unit_equivalent_radius(permeability, smoothing_ratio, scheme)
    denominator = math.log(equivalent / wellbore) + skin
    if denominator <= 0:
        raise ValueError(_index_refusal(radius, skin, spacing, equivalent, wellbore))
    return 2 * math.pi * math.sqrt(determinant) * thickness / denominator


def equivalent_wellbore(permeability, radius):
    """r_w' [m]: the circle of the isotropic coordinates equivalent to a wellbore of radius
    [m] in the permeability (2, 2) [m^2] (see module doc)."""
    scaled = permeability / math.sqrt(float(np.linalg.det(permeability)))
    return radius * 0.5 * float(np.sum(np.linalg.eigvalsh(scaled) ** -0.5))


def _unit_equivalent_radius(permeability, smoothing_ratio, scheme):
    """r_e / dx of a single particle with the permeability (2, 2), measured (cached)."""
    scaled = permeability / math.sqrt(float(np.linalg.det(permeability)))
    ratio, angle = _anisotropy(scaled)
    return unit_equivalent_radius(scheme, round(smoothing_ratio, 6), round(ratio, 6),
                                  round(angle, 4))


def _index_refusal(radius, skin, spacing, equivalent, wellbore):
    """The message of a well whose ln(r_e / r_w') + skin <= 0, naming the real cause."""
    geometric = math.log(equivalent / wellbore)
    sign = "+" if skin >= 0 else "-"
    terms = (f"ln(r_e / r_w') + skin = {geometric:.4g} {sign} {abs(skin):g} = {geometric + skin:.4g} "
             f"must be positive (r_e = {equivalent:.4g} m, the equivalent radius of the well "
             f"particle at spacing {spacing:g} m; r_w' = {wellbore:.4g} m, the wellbore radius "
             f"{radius:g} m in the isotropic coordinates of K)")
    if geometric > 0 and skin < 0:
        return (f"well skin {skin:g} is too negative for this well: {terms}; the smallest valid "
                f"skin for it is just above {-geometric:.4g} (a skin of s acts like a wellbore "
                f"of radius r_w e^-s = {radius * math.exp(-skin):.4g} m, larger than the "
                "well particle)")
    smallest = wellbore * math.exp(-skin) * spacing / equivalent
    return (f"well radius {radius:g} m (skin {skin:g}) is larger than the well particle's "
            f"equivalent radius: {terms}. A single-particle well index cannot represent a "
            f"wellbore this large against the spacing; use a particle spacing above "
            f"{smallest:.4g} m, or a radius below {equivalent * math.exp(skin) * radius / wellbore:.4g} m")


def _anisotropy(scaled):
    eigenvalues, vectors = np.linalg.eigh(scaled)
    major = vectors[:, 1]
    return float(eigenvalues[1] / eigenvalues[0]), float(math.atan2(major[1], major[0]) % math.pi)


@lru_cache(maxsize=64)
def unit_equivalent_radius(scheme, smoothing_ratio, ratio, angle):
    """r_e / dx measured for a point source, in the isotropic coordinates (see module doc)."""
    n = CALIBRATION_CELLS
    cloud = lattice([0.0, 0.0], [float(n), float(n)], 1.0, smoothing_ratio=smoothing_ratio,
                    layout="cell")
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    scaled = rotation @ np.diag([math.sqrt(ratio), 1 / math.sqrt(ratio)]) @ rotation.T
    offset = cloud.points - (n / 2 + 0.5)
    rho = np.sqrt(np.einsum("ka,ab,kb->k", offset, np.linalg.inv(scaled), offset))
    well = int(np.argmin(rho))
    outer = 0.95 * rho[np.abs(offset).max(axis=1) >= n / 2 - 1].min()
    fixed = rho >= outer
    exact = np.log(outer / np.maximum(rho, 1e-300)) / (2 * math.pi)
    source = np.zeros(cloud.n_particles)
    source[well] = 1.0 / cloud.volumes[well]
    pressure = solve_pressure(cloud, scaled, dirichlet=(fixed, exact[fixed]), source=source,
                              scheme=scheme)
    return float(outer * math.exp(-2 * math.pi * pressure[well]))


def well_connection(cloud, position, permeability, thickness, radius, skin, scheme):
    """The :class:`WellConnection` of a vertical well at ``position`` (2,) [m] in a 2D cloud
    (a :class:`resim.meshless.cloud.Cloud`): permeability (2, 2) [m^2] at the well,
    thickness H [m], radius r_w [m], skin [1], scheme: the operator's name.

    While ln(r_e / r_w') + skin > 0 this is the nearest particle with :func:`well_index`
    (unchanged). Otherwise the wellbore is larger than one particle: the well is connected
    to the particles nearest to it, whole shells at a time, with weights w_i proportional
    to V_i (a uniform inflow density over the group), until the group's equivalent radius
    r_eq satisfies ln(r_eq / r_w') + skin >= :data:`GROUP_MARGIN`. r_eq is defined like
    r_e: under the source w q the group pressure p_G = sum w_i p_i equals the radial solution
    at r_eq. The group is sized by the geometric mean distance
    ln r_eq ~ sum_ij w_i w_j ln rho_ij (rho_ii = r_e: the continuum Green's function between
    particles, the calibrated one on a particle) and r_eq is then *measured* by a
    calibration solve of the actual operator on the cloud's own particles around the well
    (:func:`calibrated_log_radius`). The radial relation
    p_G - p_w = q / (2 pi sqrt(det K) H) (ln(r_eq / r_w') + skin) gives the index J.
    """
    spacing = cloud.spacing
    wellbore = equivalent_wellbore(permeability, radius)
    equivalent = spacing * _unit_equivalent_radius(permeability, cloud.smoothing_ratio, scheme)
    position = np.asarray(position, dtype=float)
    rho = _metric_distances(cloud.points - position, permeability)
    order = np.argsort(rho, kind="stable")
    if math.log(equivalent / wellbore) + skin > 0:
        index = well_index(permeability, thickness, radius, skin, spacing,
                           cloud.smoothing_ratio, scheme)
        return WellConnection(order[:1], np.ones(1), equivalent, index)
    factor = 2 * math.pi * math.sqrt(float(np.linalg.det(permeability))) * thickness
    target = math.log(wellbore) - skin + GROUP_MARGIN
    for count in _shell_counts(rho[order], spacing):
        group = order[:count]
        weights = cloud.volumes[group] / cloud.volumes[group].sum()
        if _group_log_radius(cloud.points[group], weights, permeability, equivalent) < target:
            continue
        log_radius = calibrated_log_radius(cloud, position, group, weights, permeability, scheme)
        if log_radius >= target:
            return WellConnection(group, weights, math.exp(log_radius),
                                  factor / (log_radius - math.log(wellbore) + skin))
    raise ValueError(f"well radius {radius:g} m with skin {skin:g} needs a connection group of "
                     f"more than {MAX_GROUP} particles at spacing {spacing:g} m (effective "
                     f"wellbore radius r_w' e^-skin = {wellbore * math.exp(-skin):.4g} m); use a "
                     "coarser spacing, a smaller radius or a less negative skin")


def calibrated_log_radius(cloud, position, group, weights, permeability, scheme):
    """ln r_eq [ln m] of a source group (G,) with weights (G,) at ``position`` (2,) [m],
    measured on the cloud's own particles: a disc of the cloud around the well with the
    source w (unit total) and the exact radial solution prescribed beyond CALIBRATION_REACH
    spacings past the group (less if the cloud's box is nearer), solved with the operator
    (K / sqrt(det K), the scheme); r_eq is where the radial solution equals p_G. Falls back
    to the geometric mean distance when not even MIN_CALIBRATION_REACH spacings fit inside
    the box (a well at the boundary)."""
    scaled = permeability / math.sqrt(float(np.linalg.det(permeability)))
    stretch = math.sqrt(float(np.linalg.eigvalsh(np.linalg.inv(scaled)).max()))
    rho = _metric_distances(cloud.points - position, permeability)
    band = 2 * 2 * cloud.smoothing * stretch                      # two supports wide
    fits = _fitting_metric_radius(cloud, position, scaled) - band
    reach = float(rho[group].max())
    outer = min(reach + CALIBRATION_REACH * cloud.spacing, fits)
    if outer < reach + MIN_CALIBRATION_REACH * cloud.spacing:
        equivalent = cloud.spacing * _unit_equivalent_radius(permeability, cloud.smoothing_ratio,
                                                             scheme)
        return _group_log_radius(cloud.points[group], weights, permeability, equivalent)
    inside = np.flatnonzero(rho <= outer + band)
    local = build_cloud(cloud.points[inside], cloud.volumes[inside], cloud.spacing,
                        cloud.smoothing_ratio, lower=cloud.lower, upper=cloud.upper,
                        axis_scale=cloud.axis_scale, local_spacing=cloud.local_spacing[inside])
    renumber = np.full(cloud.n_particles, -1)
    renumber[inside] = np.arange(inside.size)
    members = renumber[group]
    built = build_scheme(scheme, local)
    source = np.zeros(inside.size)
    source[members] = weights / built.volumes[members]
    fixed = rho[inside] >= outer
    exact = np.log(outer / rho[inside][fixed]) / (2 * math.pi)
    pressure = solve_pressure(local, scaled, dirichlet=(fixed, exact), source=source,
                              scheme=built)
    return math.log(outer) - 2 * math.pi * float(weights @ pressure[members])


def _fitting_metric_radius(cloud, position, scaled):
    """Largest rho [m] whose disc rho(x - position) <= rho lies in the cloud's box: the
    ellipse reaches sqrt(S_aa) rho along axis a (scaled = S, (2, 2))."""
    room = np.minimum(position - cloud.lower, cloud.upper - position)
    return float(np.min(room / np.sqrt(np.diag(scaled))))


def _metric_distances(offsets, permeability):
    """(...,) lengths of offsets (..., 2) [m] in the isotropic coordinates of K (2, 2)."""
    scaled = permeability / math.sqrt(float(np.linalg.det(permeability)))
    return np.sqrt(np.einsum("...a,ab,...b->...", offsets, np.linalg.inv(scaled), offsets))


def _shell_counts(sorted_rho, spacing):
    """Group sizes (ascending): the nearest particle, then whole shells of equal distance."""
    gaps = np.flatnonzero(np.diff(sorted_rho[: MAX_GROUP + 1]) > TIE_TOLERANCE * spacing) + 1
    return [int(c) for c in gaps if c <= MAX_GROUP]


def _group_log_radius(points, weights, permeability, equivalent):
    """ln r_eq [ln m] by the geometric mean distance of a source group: points (G, 2) [m],
    weights (G,), r_e [m] of one particle."""
    distances = _metric_distances(points[:, None, :] - points[None, :, :], permeability)
    np.fill_diagonal(distances, equivalent)
    return float(weights @ np.log(distances) @ weights)
