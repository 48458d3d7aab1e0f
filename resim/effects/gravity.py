"""Gravity: phase densities and a gravity vector, for vertical cross-sections and 3D clouds.

Darcy's law per phase, u_a = -lambda_a K (grad p_a - rho_a g), is written with the
phase potential Phi_a = p_a - rho_a g.x, u_a = -lambda_a K grad Phi_a. The pressure
equation takes the potentials through the same meshless operator
(:mod:`resim.pressure_terms`); the transport upwinds each phase on its own
potential difference (:mod:`resim.phase_transport`), so a heavy phase above a
light one flows down while the light one flows up (counter-current).

Because the operator annihilates constants exactly, a hydrostatic column (constant
Phi of every mobile phase) has no flow to round-off, and so has a fully
segregated column: water below oil, each at rest in its own potential.
"""

import numpy as np


class Gravity:
    """The gravity effect of a scene's [gravity] section on a cloud (arrays (N,))."""

    name = "gravity"
    terms = ("pressure:gravity", "transport:buoyancy")

    def __init__(self, spec, context):
        self.vector = spec.vector(context.cloud.dimension)
        self.water_density = spec.water_density
        self.oil_density = spec.oil_density
        self.gravity_potential = context.cloud.points @ self.vector   # g.x [m^2/s^2]
        self.context = context

    @property
    def max_mobility_slope(self):
        return self.context.max_mobility_slope

    @property
    def density_difference(self):
        """rho_w - rho_o [kg/m^3]."""
        return self.water_density - self.oil_density

    def potential_shifts(self, saturation):
        """(rho_w g.x, rho_o g.x) (N,) [Pa]: Phi_a = p - rho_a g.x."""
        return self.water_density * self.gravity_potential, self.oil_density * self.gravity_potential

    def step_rates(self, context):
        """(N,) [1/s]: max|lambda'| sum_J T_IJ |(rho_w - rho_o) g.(x_I - x_J)| / PV_I.

        The buoyancy pair flux is G T (psi_I - psi_J) with G = lambda_w lambda_o / lambda_t,
        whose slope in either saturation is at most max|lambda_a'|; the rate is fixed
        for a pair list, so it is computed once per pressure update.
        """
        if context.cached_gravity_rate is None:
            pairs = context.pairs
            shift = self.density_difference * self.gravity_potential
            weight = pairs.transmissibility * np.abs(shift[pairs.rows] - shift[pairs.cols])
            context.cached_gravity_rate = self.max_mobility_slope * pairs.per_particle_sum(
                weight) / context.pore_volume
        return context.cached_gravity_rate
