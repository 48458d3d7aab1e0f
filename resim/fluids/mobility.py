"""Phase mobilities lambda_a(S) = kr_a(S) / mu_a, total mobility and fractional flow.

Functions take a relative permeability model (:mod:`resim.fluids.relperm`), water
saturations sw (N,) [-] and the viscosities mu_w, mu_o [Pa s]; mobilities are in
1 / (Pa s). :class:`PhaseMobility` binds a model and two viscosities for a run and
caches what the transport needs once (the largest f_w' and mobility slope, the f_w table and
its secant bounds).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.optimize import minimize_scalar

from ..constants import SATURATION_TABLE_POINTS
from .tables import secant_bounds, uniform_table
from .validation import check_positive

N_SAMPLES = 20001
"""Saturation samples on [swc, 1 - sor] for the searches over fractional flow curves."""


def _check_viscosities(mu_w, mu_o):
    return check_positive("mu_w (water viscosity, Pa s)", mu_w), \
        check_positive("mu_o (oil viscosity, Pa s)", mu_o)


def phase_mobilities(relperm, sw, mu_w, mu_o):
    """(lambda_w, lambda_o), each (N,) [1 / (Pa s)]: kr / mu at ``sw`` (N,); index by phase."""
    mu_w, mu_o = _check_viscosities(mu_w, mu_o)
    return relperm.water(sw) / mu_w, relperm.oil(sw) / mu_o


def total_mobility(relperm, sw, mu_w, mu_o):
    """lambda_w + lambda_o (N,) [1 / (Pa s)] at ``sw`` (N,)."""
    lam_w, lam_o = phase_mobilities(relperm, sw, mu_w, mu_o)
    return lam_w + lam_o


def fractional_flow(relperm, sw, mu_w, mu_o):
    """f_w = lambda_w / (lambda_w + lambda_o) (N,) [-] at ``sw`` (N,)."""
    lam_w, lam_o = phase_mobilities(relperm, sw, mu_w, mu_o)
    return lam_w / (lam_w + lam_o)


def fractional_flow_derivative(relperm, sw, mu_w, mu_o):
    """d f_w / d sw (N,) [-] from the model's derivatives (exact for Corey and tables).

    d f_w / d sw = (lambda_w' lambda_o - lambda_w lambda_o') / (lambda_w + lambda_o)**2.
    """
    lam_w, lam_o = phase_mobilities(relperm, sw, mu_w, mu_o)
    dlam_w = relperm.water_derivative(sw) / mu_w
    dlam_o = relperm.oil_derivative(sw) / mu_o
    with np.errstate(invalid="ignore"):
        return (dlam_w * lam_o - lam_w * dlam_o) / (lam_w + lam_o) ** 2


def max_fractional_flow_derivative(relperm, mu_w, mu_o, n_samples=N_SAMPLES):
    """max of d f_w / d sw over [swc, 1 - sor] [-] (the fastest saturation wave speed).

    Sampled on ``n_samples`` equally spaced saturations, then refined by a bounded search
    between the neighbours of the best sample; the larger of the two is returned.
    """
    grid = np.linspace(relperm.swc, 1.0 - relperm.sor, int(n_samples))
    speeds = fractional_flow_derivative(relperm, grid, mu_w, mu_o)
    best = int(np.argmax(speeds))
    if not np.isfinite(speeds[best]):
        return float(speeds[best])
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    refined = minimize_scalar(
        lambda s: -float(fractional_flow_derivative(relperm, s, mu_w, mu_o)),
        bounds=(low, high), method="bounded", options={"xatol": 1e-12})
    return float(max(speeds[best], -refined.fun))


@dataclass(frozen=True, eq=False)
class PhaseMobility:
    """lambda_w(S), lambda_o(S) and f_w(S) of a relative permeability model and two viscosities."""

    relperm: object
    water_viscosity: float
    oil_viscosity: float

    @property
    def lowest(self):
        """S_wc [-]."""
        return self.relperm.swc

    @property
    def highest(self):
        """1 - S_or [-]."""
        return 1.0 - self.relperm.sor

    def phases(self, saturation):
        """(lambda_w, lambda_o) (N,) [1/(Pa s)] at water saturations (N,)."""
        return phase_mobilities(self.relperm, saturation, self.water_viscosity,
                                self.oil_viscosity)

    def total(self, saturation):
        """lambda_w + lambda_o (N,) [1/(Pa s)]."""
        lam_w, lam_o = self.phases(saturation)
        return lam_w + lam_o

    def water(self, saturation):
        """lambda_w (N,) [1/(Pa s)]."""
        return self.relperm.water(saturation) / self.water_viscosity

    def oil(self, saturation):
        """lambda_o (N,) [1/(Pa s)]."""
        return self.relperm.oil(saturation) / self.oil_viscosity

    def fractional_flow(self, saturation):
        """f_w (N,) [-]."""
        return fractional_flow(self.relperm, saturation, self.water_viscosity, self.oil_viscosity)

    @cached_property
    def max_fractional_flow_derivative(self):
        """max f_w' over [S_wc, 1 - S_or] [-]."""
        return float(max_fractional_flow_derivative(self.relperm, self.water_viscosity,
                                                    self.oil_viscosity))

    @cached_property
    def max_mobility_slope(self):
        """max |d lambda_a / d S_w| over [S_wc, 1 - S_or] and both phases [1/(Pa s)]."""
        grid = np.linspace(self.lowest, self.highest, SATURATION_TABLE_POINTS)
        return max(float(np.abs(self.relperm.water_derivative(grid)).max()) / self.water_viscosity,
                   float(np.abs(self.relperm.oil_derivative(grid)).max()) / self.oil_viscosity)

    @cached_property
    def fractional_flow_table(self):
        """(saturations, f_w) on [S_wc, 1 - S_or], made non-decreasing: f(S_wc) = 0 and
        f(1 - S_or) = 1 hold exactly, so the implicit transport keeps the bounds exactly."""
        saturations, values = uniform_table(self.fractional_flow, self.lowest, self.highest)
        return saturations, np.maximum.accumulate(values)

    @cached_property
    def fractional_flow_secants(self):
        """(up, down) (K,): the largest f_w secant slopes [-] from each point of
        :attr:`fractional_flow_table` to a saturation above and below it
        (:func:`resim.fluids.tables.secant_bounds`): the local CFL of the upwind
        transport (:mod:`resim.simulator.transport.local_cfl`)."""
        return secant_bounds(*self.fractional_flow_table)
