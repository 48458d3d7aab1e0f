"""Wells as source terms: placement, well index, and rate / BHP control with switching.

Sign convention: a well rate ``q`` [m^3/s] is positive when fluid enters the
reservoir (injection) and negative for production; reported rates in the
output are positive for production (see :mod:`resim.output`).

Well index. A well sits in the particle nearest to its position (the particle
whose cloud cell contains it). Its rate is ``q = WI * lambda_t * (p_bhp - p_I)``
with ``WI = 2 pi sqrt(det K) H / (ln(r_e / r_w') + skin)`` [m^3] for the
particle's permeability K (2x2), the model thickness H, and:

* ``r_w' = r_w (k1^-1/2 + k2^-1/2) / 2`` with k1, k2 the eigenvalues of
  K / sqrt(det K): the equivalent circle of the elliptical wellbore in the
  isotropic coordinates xi = (K / sqrt(det K))^-1/2 x (exact for an ellipse);
* ``r_e``, the equivalent radius, is *measured*, the way Peaceman obtained
  0.198 dx for the five-point scheme: a calibration solve of the actual
  meshless operator (same scheme, smoothing ratio and spacing) with a point
  source in a lattice and the exact radial solution prescribed outside a
  circle gives the radius at which the radial solution equals the well
  particle's pressure. For the consistent scheme with c = 1.2 on a square
  lattice r_e = 0.0793 dx (isotropic); it grows with anisotropy, which the
  calibration captures because it is run with the well's own K.
"""

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..meshless.generators import lattice
from ..pressure.solve import solve_pressure

INJECTOR, PRODUCER = "injector", "producer"
RATE, BHP, SHUT = 0, 1, 2
CONTROL_NAMES = {RATE: "rate", BHP: "bhp", SHUT: "shut"}

CALIBRATION_CELLS = 48
"""Lattice size (cells per side) of the equivalent-radius calibration solve."""


@dataclass
class Well:
    """A well at run time (SI units; rates are magnitudes, bhp in Pa)."""

    name: str
    kind: str
    particle: int
    index: float
    rate: float = None
    bhp: float = None
    bhp_limit: float = None
    allow_crossflow: bool = False
    control: int = RATE
    history: list = field(default_factory=list)

    @property
    def active_bhp(self):
        """The BHP [Pa] a pressure-controlled well holds: its target, else its limit."""
        return self.bhp if self.bhp is not None else self.bhp_limit

    @property
    def sign(self):
        """+1 for an injector, -1 for a producer."""
        return 1.0 if self.kind == INJECTOR else -1.0


def place_wells(specs, cloud, permeability, thickness, scheme, well_kinds=None):
    """Runtime :class:`Well` objects for the scene's well specs.

    specs: objects with name, type, position, rate, bhp, bhp_limit, radius, skin,
    allow_crossflow; permeability (N, d, d) [m^2]; thickness H [m] (2D).
    """
    wells = []
    for spec in specs:
        particle = nearest_particle(cloud, spec.position)
        index = well_index(permeability[particle], thickness, spec.radius, spec.skin,
                           cloud.spacing, cloud.smoothing_ratio, scheme)
        control = RATE if spec.rate is not None else BHP
        wells.append(Well(spec.name, spec.type, particle, index, spec.rate, spec.bhp,
                          spec.bhp_limit, spec.allow_crossflow, control))
    return wells


def nearest_particle(cloud, position):
    """Index of the particle nearest to ``position`` (d,)."""
    position = np.asarray(position, dtype=float)
    return int(np.argmin(np.linalg.norm(cloud.points - position, axis=1)))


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
