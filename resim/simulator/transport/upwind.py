"""Explicit upwind water transport on antisymmetric particle-to-particle fluxes.

Between two pressure updates the total fluxes F_IJ [m^3/s] (antisymmetric,
balanced, :mod:`resim.simulator.fluxes`) and the external terms are fixed, and::

    PV_I dS_I/dt = sum_{J: F_JI > 0} F_JI f_J + w_I - (sum_{J: F_IJ > 0} F_IJ + o_I) f_I

with f = f_w(S) the water fractional flow, w_I the water entering from outside
(injectors, inflow boundaries) and o_I the total leaving to outside (producers,
outlets). Because inflow equals outflow at every particle, the update is a
convex combination of S_I, its upwind neighbours and the injected saturation
when ``dt * max f' * inflow_I / PV_I <= 1`` (the CFL limit below): saturations
stay in [S_wc, 1 - S_or] by construction, and water volume is conserved to
round-off because every pair flux leaves one particle and enters another.

Local implicit step ("local-implicit"): the explicit limit is set by the few
particles with the largest inflow per pore volume, the well particles and
their first rings. Those whose CFL rate exceeds 1/:data:`IMPLICIT_GAIN` of
the largest are updated by backward Euler (one scalar monotone equation each,
solved by bisection in upwind order, Gauss-Seidel sweeps if the upwind graph
has cycles), the rest explicitly with a step up to IMPLICIT_GAIN times longer.
Every pair flux carries one fractional flow, the implicit value when its
upwind particle is implicit, so water stays conserved to round-off; backward
Euler upwinding is monotone for any step, so the bounds hold. Implicit
particles evaluate f_w from a monotone table on [S_wc, 1 - S_or]
(:attr:`resim.fluids.mobility.PhaseMobility.fractional_flow_table`).
"""

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp

from ...fluids.tables import table_lookup
from .base import Transport, TransportStep

IMPLICIT_GAIN = 8.0
"""Explicit step gain sought by the local implicit step (see module docstring)."""

IMPLICIT_LIMIT = 0.01
"""Largest fraction of the particles updated implicitly (at least 16 particles; particles
whose rates tie, to :data:`TIE_TOLERANCE`, are all in the set or all out of it)."""

TIE_TOLERANCE = 1e-9
"""Relative difference of two CFL rates below which they count as equal."""


class UpwindTransport(Transport):
    """The transport of one interval in the plain form: total-flux upwinding, with the local
    implicit particles (see the module docstring)."""

    def __init__(self, flux, water_source, total_source, external_outflow, pore_volume,
                 expansion, max_fractional_flow_derivative, pressure, fraction_table,
                 local_implicit):
        self.operator = transport_operator(flux, water_source, total_source, external_outflow,
                                           pore_volume, expansion)
        self.table = fraction_table
        rates = cfl_rates(self.operator, max_fractional_flow_derivative)
        self.implicit = np.zeros(0, dtype=np.int64)
        if local_implicit:
            self.implicit = implicit_set(rates, pressure)
            rates = rates.copy()
            rates[self.implicit] = 0.0
        self.advection_rates = rates
        """(N,) CFL rate of the advection [1/s] (zero at the implicit particles)."""

    def advance(self, saturation, mobilities, fraction, dt):
        """:class:`TransportStep` of one step dt [s] from ``saturation`` (N,) with f_w
        ``fraction`` (N,) there (not changed); the step's fraction is the new value at the
        implicit particles (the fluxes leaving them carry those), as is the saturation the
        expansion term used."""
        fraction = fraction.copy()
        new = advance(self.operator, saturation, fraction, dt, self.implicit, self.table)
        used = saturation
        if self.implicit.size:
            used = saturation.copy()
            used[self.implicit] = new[self.implicit]
        return TransportStep(new, fraction, used)


@dataclass(frozen=True, eq=False)
class TransportOperator:
    """Fixed-flux upwind operator of one pressure interval (arrays (N,) unless noted).

    inflow: (N, N) CSR, inflow[I, J] = max(F_JI, 0) [m^3/s]; outflow: total leaving
    each particle (pairs and outside) [m^3/s]; water_source: water entering from
    outside [m^3/s]; total_source: all fluid entering from outside [m^3/s];
    pore_volume [m^3]; expansion: PV (c_r + c_w) dp/dt [m^3/s] of a compressible run
    (the water term -expansion * S_w), or None.
    """

    inflow: sp.csr_matrix
    outflow: np.ndarray
    water_source: np.ndarray
    total_source: np.ndarray
    external_outflow: np.ndarray
    pore_volume: np.ndarray
    expansion: np.ndarray | None = None

    def total_inflow(self):
        """(N,) everything entering each particle [m^3/s]."""
        return np.asarray(self.inflow.sum(axis=1)).ravel() + self.total_source


def transport_operator(flux, water_source, total_source, external_outflow, pore_volume,
                       expansion=None):
    """Build the operator from the pair fluxes (N, N) CSR and the external terms (N,)."""
    positive = flux.maximum(0.0).tocsr()
    inflow = positive.T.tocsr()
    outflow = np.asarray(positive.sum(axis=1)).ravel() + external_outflow
    return TransportOperator(inflow, outflow, water_source, total_source, external_outflow,
                             pore_volume, expansion)


def cfl_rates(operator, max_fractional_flow_derivative):
    """(N,) inflow * max f' / PV [1/s]: the explicit step must stay below cfl / rate.

    A compressible particle may send out more than it receives (expansion): the
    larger of inflow and outflow counts then.
    """
    through = operator.total_inflow()
    if operator.expansion is not None:
        through = np.maximum(through, operator.outflow)
    return through * max_fractional_flow_derivative / operator.pore_volume


def implicit_set(rate, pressure):
    """Particles to update implicitly (ordered by decreasing pressure, i.e. upwind first),
    from the CFL rates (N,) [1/s] and the pressure (N,) [Pa]."""
    cap = max(16, int(IMPLICIT_LIMIT * rate.size))
    ranked = np.sort(rate)[::-1]
    count = int(np.count_nonzero(ranked > ranked[0] / IMPLICIT_GAIN))
    if count == 0:
        return np.zeros(0, dtype=np.int64)
    # the particles tied with the smallest rate kept (to round-off) all come or all stay
    # out, so a symmetric field keeps a symmetric set whatever order the ties come in
    smallest = ranked[min(count, cap) - 1]
    chosen = rate >= smallest * (1.0 - TIE_TOLERANCE)
    if np.count_nonzero(chosen) > cap:
        chosen = rate > smallest * (1.0 + TIE_TOLERANCE)
    candidates = np.flatnonzero(chosen)
    return candidates[np.argsort(-pressure[candidates], kind="stable")]


def advance(operator, saturation, fractional_flow, dt, implicit=None, table=None):
    """Saturation (N,) after one upwind step dt [s] with f = f_w(S) (N,).

    With ``implicit`` particles (and the f_w ``table``), those are updated by
    backward Euler first; ``fractional_flow`` is overwritten there with their
    new values, which every flux leaving them carries. Returns the saturation.
    """
    new_implicit = None
    if implicit is not None and implicit.size:
        new_implicit = _implicit_update(implicit, operator, saturation, fractional_flow, dt, table)
    change = operator.inflow @ fractional_flow + operator.water_source \
        - operator.outflow * fractional_flow
    if operator.expansion is not None:
        change = change - operator.expansion * saturation
    updated = saturation + dt * change / operator.pore_volume
    if new_implicit is not None:
        updated[implicit] = new_implicit
    return updated


def _implicit_update(implicit, operator, saturation, fractional_flow, dt, table):
    inflow = operator.inflow
    values = np.empty(implicit.size)
    expansion = operator.expansion if operator.expansion is not None else \
        np.zeros(saturation.size)
    # compression may take S_w past the end points (connate water expands): search [0, 1]
    low, high = (0.0, 1.0) if operator.expansion is not None else (table[0][0], table[0][-1])
    implicit_sweeps(implicit, inflow.indptr, inflow.indices, inflow.data, saturation,
                    fractional_flow, operator.outflow, operator.water_source,
                    operator.pore_volume, dt, table[0], table[1], values, expansion, low, high)
    return values


@numba.njit(cache=True)
def implicit_sweeps(implicit, indptr, indices, data, saturation, fraction, outflow,
                    water_source, pore_volume, dt, table_s, table_f, values, expansion,
                    lowest, highest):
    """Backward-Euler saturations of the implicit particles (into values, and f into fraction).

    Solves PV (S - S_old)/dt + outflow f(S) + expansion S = water_source + sum_J inflow_IJ f_J
    by bisection on [lowest, highest] for each implicit particle, sweeping in the given order until
    no value changes by more than 1e-15.
    """
    for sweep in range(50):
        largest = 0.0
        for k in range(implicit.shape[0]):
            i = implicit[k]
            entering = water_source[i]
            for slot in range(indptr[i], indptr[i + 1]):
                entering += data[slot] * fraction[indices[slot]]
            low, high = lowest, highest
            scale = pore_volume[i] / dt
            for _ in range(60):
                middle = 0.5 * (low + high)
                residual = scale * (middle - saturation[i]) + expansion[i] * middle + \
                    outflow[i] * table_lookup(middle, table_s, table_f) - entering
                if residual > 0.0:
                    high = middle
                else:
                    low = middle
            value = 0.5 * (low + high)
            if sweep > 0:
                largest = max(largest, abs(value - values[k]))
            values[k] = value
            fraction[i] = table_lookup(value, table_s, table_f)
        if sweep > 0 and largest <= 1e-15:
            break
