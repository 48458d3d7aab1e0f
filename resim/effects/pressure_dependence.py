"""Pressure-dependent properties: stress-sensitive permeability and pressure-dependent viscosity.

k(p) = k0 exp(c_k (p - p0)) and mu_a(p) = mu_a0 exp(c_mu (p - p0)) (both phases alike)
multiply the total mobility tensor by exp((c_k - c_mu)(p - p0)) and leave the
fractional flow unchanged. The pressure equation becomes nonlinear; each pressure
update solves it by Newton (Jacobian-free, damped) or Picard, as the scene chooses
(:mod:`resim.nonlinear`), and the iteration counts go to the output.
"""

import numpy as np

EXPONENT_LIMIT = 700.0
"""|c (p - p0)| is clipped here so the factor stays finite (exp(700) ~ 1e304)."""


class PressureDependentMobility:
    """The pressure-dependence effect of a scene's [pressure_dependence] section."""

    name = "pressure-dependence"

    def __init__(self, spec):
        self.spec = spec
        self.coefficient = spec.mobility_coefficient
        self.reference_pressure = spec.reference_pressure
        self.method = spec.method
        self.terms = tuple(
            term for term, used in (
                ("pressure:stress-sensitive-permeability", spec.permeability_coefficient != 0.0),
                ("pressure:pressure-dependent-viscosity", spec.viscosity_coefficient != 0.0),
                (f"pressure:nonlinear-{spec.method}", True)) if used)

    def factor(self, pressure):
        """(N,) lambda_t(p) / lambda_t(p0) = exp((c_k - c_mu)(p - p0)) at pressure (N,) [Pa]."""
        exponent = self.coefficient * (pressure - self.reference_pressure)
        return np.exp(np.clip(exponent, -EXPONENT_LIMIT, EXPONENT_LIMIT))
