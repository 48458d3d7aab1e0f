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
from functools import lru_cache

import numpy as np

from ..meshless.generators import lattice
from ..pressure.solve import solve_pressure

CALIBRATION_CELLS = 48
"""Lattice size (cells per side) of the equivalent-radius calibration solve."""


def well_index(permeability, thickness, radius, skin, spacing, smoothing_ratio, scheme):
    """WI [m^3] of a vertical well in a 2D particle with permeability (2, 2) [m^2]."""
    determinant = float(np.linalg.det(permeability))
    scaled = permeability / math.sqrt(determinant)
    eigenvalues = np.linalg.eigvalsh(scaled)
    wellbore = radius * 0.5 * float(np.sum(eigenvalues ** -0.5))
    ratio, angle = _anisotropy(scaled)
    equivalent = spacing * unit_equivalent_radius(scheme, round(smoothing_ratio, 6),
                                                  round(ratio, 6), round(angle, 4))
    denominator = math.log(equivalent / wellbore) + skin
    if denominator <= 0:
        raise ValueError(f"well radius {radius:g} m is not small against the particle spacing "
                         f"{spacing:g} m (equivalent radius {equivalent:.3g} m): ln(r_e/r_w) + skin "
                         "must be positive")
    return 2 * math.pi * math.sqrt(determinant) * thickness / denominator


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
