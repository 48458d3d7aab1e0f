"""Pressure-dependent properties: stress-sensitive permeability and pressure-dependent viscosity.

k(p) = k0 exp(c_k (p - p0)) and mu_a(p) = mu_a0 exp(c_mu (p - p0)) (both phases alike)
multiply the total mobility tensor by exp((c_k - c_mu)(p - p0)) and leave the
fractional flow unchanged. The pressure equation becomes nonlinear; each pressure
update solves it by Newton (Jacobian-free, damped) or Picard, as the scene chooses
(:mod:`resim.pressure.nonlinear`), and the iteration counts go to the output.
"""

import math
from dataclasses import dataclass

import numpy as np

from .base import Effect, Parameter

EXPONENT_LIMIT = 700.0
"""|c (p - p0)| is clipped here so the factor stays finite (exp(700) ~ 1e304)."""


@dataclass
class PressureDependenceParameters:
    """c_k, c_mu [1/Pa] of k(p) = k0 exp(c_k (p - p0)) and mu(p) = mu0 exp(c_mu (p - p0)),
    p0 [Pa], and the nonlinear method "newton" or "picard"."""

    reference_pressure: float
    permeability_coefficient: float = 0.0
    viscosity_coefficient: float = 0.0
    method: str = "picard"

    @property
    def mobility_coefficient(self):
        """c_k - c_mu [1/Pa]: lambda_t(p) = lambda_t(p0) exp(that * (p - p0))."""
        return self.permeability_coefficient - self.viscosity_coefficient

    def validate(self, where="pressure_dependence"):
        """Raise ValueError when the mobility does not depend on pressure or p0 is not a
        positive (absolute) pressure."""
        if not (isinstance(self.reference_pressure, (int, float)) and
                math.isfinite(self.reference_pressure) and self.reference_pressure > 0):
            raise ValueError(f"{where}.reference_pressure: {self.reference_pressure!r} is not a "
                             "positive absolute pressure (e.g. \"200 bar\")")
        if self.mobility_coefficient == 0.0:
            raise ValueError(f"{where}: permeability_coefficient - viscosity_coefficient is zero "
                             "(give permeability_coefficient (k = k0 exp(c_k (p - p0))) and/or "
                             "viscosity_coefficient (mu = mu0 exp(c_mu (p - p0))), in 1/Pa), so "
                             "the mobility does not depend on pressure; remove the effect")


class PressureDependence(Effect):
    """The pressure-dependence effect."""

    name = "pressure-dependence"
    schema = (Parameter("reference_pressure", "pressure", lower=0.0, lower_open=True),
              Parameter("permeability_coefficient", "inverse pressure", 0.0, lower=-1e-4,
                        upper=1e-4),
              Parameter("viscosity_coefficient", "inverse pressure", 0.0, lower=-1e-4,
                        upper=1e-4),
              Parameter("method", kind="choice", choices=("newton", "picard"), default="picard"))
    Parameters = PressureDependenceParameters

    def __init__(self, parameters, context):
        super().__init__(parameters, context)
        self.coefficient = parameters.mobility_coefficient
        self.reference_pressure = parameters.reference_pressure
        self.nonlinear_method = parameters.method
        self.terms = tuple(
            term for term, used in (
                ("pressure:stress-sensitive-permeability",
                 parameters.permeability_coefficient != 0.0),
                ("pressure:pressure-dependent-viscosity", parameters.viscosity_coefficient != 0.0),
                (f"pressure:nonlinear-{parameters.method}", True)) if used)

    def mobility_factor(self, pressure):
        """(N,) lambda_t(p) / lambda_t(p0) = exp((c_k - c_mu)(p - p0)) at pressure (N,) [Pa]."""
        exponent = self.coefficient * (pressure - self.reference_pressure)
        return np.exp(np.clip(exponent, -EXPONENT_LIMIT, EXPONENT_LIMIT))
