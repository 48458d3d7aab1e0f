"""Gravity: phase densities and a gravity vector, for vertical cross-sections and 3D clouds.

Darcy's law per phase, u_a = -lambda_a K (grad p_a - rho_a g), is written with the
phase potential Phi_a = p_a - rho_a g.x, u_a = -lambda_a K grad Phi_a. The pressure
equation takes the potentials through the same meshless operator
(:mod:`resim.simulator.pressure_equation`); the transport upwinds each phase on its own
potential difference (:mod:`resim.simulator.transport.phase`), so a heavy phase above a
light one flows down while the light one flows up (counter-current).

Because the operator annihilates constants exactly, a hydrostatic column (constant
Phi of every mobile phase) has no flow to round-off, and so has a fully
segregated column: water below oil, each at rest in its own potential.
"""

from dataclasses import dataclass

import numpy as np

from ..constants import STANDARD_GRAVITY
from .base import Effect, Parameter, check_phase_form_numerics


@dataclass
class GravityParameters:
    """Phase densities [kg/m^3], acceleration [m/s^2], direction (d,) or None (the last axis
    pointing down: -y of a 2D x-z cross-section, -z in 3D)."""

    water_density: float
    oil_density: float
    acceleration: float = STANDARD_GRAVITY
    direction: np.ndarray | None = None

    def validate(self, where="gravity"):
        """Raise ValueError for a zero direction vector."""
        if self.direction is not None:
            self.direction = np.asarray(self.direction, dtype=float)
            if not np.linalg.norm(self.direction) > 0:
                raise ValueError(f"{where}.direction: {self.direction.tolist()} has no direction; "
                                 "give a non-zero vector, e.g. [0, -1] (down the second axis)")

    def vector(self, dimension):
        """The gravity vector g (d,) [m/s^2] of a ``dimension``-D model."""
        if self.direction is None:
            unit = np.zeros(dimension)
            unit[-1] = -1.0
        else:
            if self.direction.size != dimension:
                raise ValueError(f"gravity.direction: {self.direction.size} components given for "
                                 f"a {dimension}D model; give {dimension}")
            unit = self.direction / np.linalg.norm(self.direction)
        return self.acceleration * unit


class Gravity(Effect):
    """The gravity effect on a cloud (arrays (N,))."""

    name = "gravity"
    terms = ("pressure:gravity", "transport:buoyancy")
    schema = (Parameter("water_density", "density", lower=0.0, lower_open=True),
              Parameter("oil_density", "density", lower=0.0, lower_open=True),
              Parameter("acceleration", "acceleration", STANDARD_GRAVITY, lower=0.0,
                        lower_open=True),
              Parameter("direction", "dimensionless", None, kind="quantities", lengths=(1, 2, 3)))
    Parameters = GravityParameters
    drives_flow = True
    default_numerics = {"transport": "explicit"}
    shifts_potentials = True
    step_limit = "gravity"

    @classmethod
    def check_numerics(cls, numerics, mode, where="numerics"):
        check_phase_form_numerics(cls.name, numerics, mode, where)

    def __init__(self, parameters, context):
        super().__init__(parameters, context)
        self.vector = parameters.vector(context.cloud.dimension)
        self.water_density = parameters.water_density
        self.oil_density = parameters.oil_density
        self.gravity_potential = context.cloud.points @ self.vector   # g.x [m^2/s^2]
        self._rates = (None, None)

    @property
    def density_difference(self):
        """rho_w - rho_o [kg/m^3]."""
        return self.water_density - self.oil_density

    def wellbore_weight(self):
        """The wellbore's fluid is weighed by g and the phase densities."""
        return self.vector, self.water_density, self.oil_density

    def potential_shifts(self, saturation):
        """(rho_w g.x, rho_o g.x) (N,) [Pa]: Phi_a = p - rho_a g.x."""
        return self.water_density * self.gravity_potential, self.oil_density * self.gravity_potential

    def hydrostatic_head(self, particles, saturation):
        """(N,) rho_I g.(x_I - x_top) [Pa] on ``particles`` (0 elsewhere): the head below their
        shallowest one, rho_I the mobility-weighted density at ``saturation``."""
        lam_w, lam_o = self.context.mobility.phases(saturation)
        density = (lam_w * self.water_density + lam_o * self.oil_density) / (lam_w + lam_o)
        potential = self.gravity_potential
        head = np.zeros(potential.size)
        head[particles] = density[particles] * (potential[particles] - potential[particles].min())
        return head

    def step_rates(self, pairs, pore_volume, saturation):
        """(N,) [1/s]: max|lambda'| sum_J T_IJ |(rho_w - rho_o) g.(x_I - x_J)| / PV_I.

        The buoyancy pair flux is G T (psi_I - psi_J) with G = lambda_w lambda_o / lambda_t,
        whose slope in either saturation is at most max|lambda_a'|; the rate depends on the
        pair list only, so it is computed once per pair list.
        """
        cached_pairs, rates = self._rates
        if cached_pairs is not pairs:
            shift = self.density_difference * self.gravity_potential
            weight = pairs.transmissibility * np.abs(shift[pairs.rows] - shift[pairs.cols])
            rates = self.context.mobility.max_mobility_slope * pairs.per_particle_sum(
                weight) / pore_volume
            self._rates = (pairs, rates)
        return rates

