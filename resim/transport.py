"""Explicit upwind water transport on antisymmetric particle-to-particle fluxes.

Between two pressure updates the total fluxes F_IJ [m^3/s] (antisymmetric,
balanced, :mod:`resim.flux_recovery`) and the external terms are fixed, and::

    PV_I dS_I/dt = sum_{J: F_JI > 0} F_JI f_J + w_I - (sum_{J: F_IJ > 0} F_IJ + o_I) f_I

with f = f_w(S) the water fractional flow, w_I the water entering from outside
(injectors, inflow boundaries) and o_I the total leaving to outside (producers,
outlets). Because inflow equals outflow at every particle, the update is a
convex combination of S_I, its upwind neighbours and the injected saturation
when ``dt * max f' * inflow_I / PV_I <= 1`` (the CFL limit below): saturations
stay in [S_wc, 1 - S_or] by construction, and water volume is conserved to
round-off because every pair flux leaves one particle and enters another.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True, eq=False)
class TransportOperator:
    """Fixed-flux upwind operator of one pressure interval (arrays (N,) unless noted).

    inflow: (N, N) CSR, inflow[I, J] = max(F_JI, 0) [m^3/s]; outflow: total leaving
    each particle (pairs and outside) [m^3/s]; water_source: water entering from
    outside [m^3/s]; total_source: all fluid entering from outside [m^3/s];
    pore_volume [m^3].
    """

    inflow: sp.csr_matrix
    outflow: np.ndarray
    water_source: np.ndarray
    total_source: np.ndarray
    external_outflow: np.ndarray
    pore_volume: np.ndarray

    def total_inflow(self):
        """(N,) everything entering each particle [m^3/s]."""
        return np.asarray(self.inflow.sum(axis=1)).ravel() + self.total_source


def transport_operator(flux, water_source, total_source, external_outflow, pore_volume):
    """Build the operator from the pair fluxes (N, N) CSR and the external terms (N,)."""
    positive = flux.maximum(0.0).tocsr()
    inflow = positive.T.tocsr()
    outflow = np.asarray(positive.sum(axis=1)).ravel() + external_outflow
    return TransportOperator(inflow, outflow, water_source, total_source, external_outflow,
                             pore_volume)


def stable_step(operator, max_fractional_flow_derivative, cfl):
    """Largest step [s] of the CFL limit and the particle that limits it."""
    rate = operator.total_inflow() * max_fractional_flow_derivative / operator.pore_volume
    particle = int(np.argmax(rate))
    if rate[particle] <= 0:
        return np.inf, particle
    return cfl / rate[particle], particle


def advance(operator, saturation, fractional_flow, dt):
    """Saturation (N,) after one explicit upwind step dt [s] with f = f_w(S) (N,)."""
    change = operator.inflow @ fractional_flow + operator.water_source \
        - operator.outflow * fractional_flow
    return saturation + dt * change / operator.pore_volume


def produced_water(operator, fractional_flow):
    """(N,) water leaving to outside [m^3/s] at the current fractional flows."""
    return operator.external_outflow * fractional_flow
