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
from .local_cfl import local_rates

IMPLICIT_GAIN = 16.0
"""Explicit step gain sought by the local implicit step (see module docstring)."""

IMPLICIT_LIMIT = 0.02
"""Largest fraction of the particles updated implicitly (at least 16 particles; particles
whose rates tie, to :data:`TIE_TOLERANCE`, are all in the set or all out of it). With the
gain, the quarter five-spot at 120 x 120 takes 3052 steps to 1 PVI (6129 with 8 and 1 %);
a larger implicit set smears the fronts reaching the producer (the piston-like sweep at
10 m with order 2 breaks through at 0.683 PVI with 5 %, 0.696 with 2 %)."""

TIE_TOLERANCE = 1e-9
"""Relative difference of two CFL rates below which they count as equal."""


class UpwindTransport(Transport):
    """The transport of one interval in the plain form: total-flux upwinding, with the local
    implicit particles (see the module docstring)."""

    def __init__(self, flux, water_source, total_source, external_outflow, pore_volume,
                 expansion, max_fractional_flow_derivative, pressure, fraction_table,
                 local_implicit, secants=None):
        self.operator = transport_operator(flux, water_source, total_source, external_outflow,
                                           pore_volume, expansion)
        self.table = fraction_table
        self.secants = secants if expansion is None else None
        self.local_cfl = self.secants is not None
        rates = cfl_rates(self.operator, max_fractional_flow_derivative)
        self.implicit = np.zeros(0, dtype=np.int64)
        self.ordered = True
        if local_implicit:
            self.implicit = implicit_set(rates, pressure)
            self.ordered = upwind_ordered(self.implicit, self.operator.inflow)
            rates = rates.copy()
            rates[self.implicit] = 0.0
        self.is_implicit = np.zeros(rates.size, dtype=np.bool_)
        self.is_implicit[self.implicit] = True
        self.advection_rates = rates
        """(N,) CFL rate of the advection at max f_w' [1/s] (zero at the implicit particles):
        the implicit set's measure, and the step's when there is no local CFL."""

    def advection_rates_at(self, saturation, fraction):
        """(N,) the CFL rates [1/s] of a step from ``saturation`` with f_w ``fraction`` (N,):
        the local ones (:mod:`~resim.simulator.transport.local_cfl`) when ``secants`` were
        given and the interval is incompressible, else :attr:`advection_rates`."""
        if not self.local_cfl:
            return self.advection_rates
        return local_rates(self.operator, self.implicit, self.is_implicit, self.ordered,
                           saturation, fraction, self.table, self.secants)

    def advance(self, saturation, mobilities, fraction, dt):
        """:class:`TransportStep` of one step dt [s] from ``saturation`` (N,) with f_w
        ``fraction`` (N,) there (not changed); the step's fraction is the new value at the
        implicit particles (the fluxes leaving them carry those), as is the saturation the
        expansion term used."""
        fraction = fraction.copy()
        new = advance(self.operator, saturation, fraction, dt, self.implicit, self.table,
                      self.ordered)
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


def advance(operator, saturation, fractional_flow, dt, implicit=None, table=None,
            ordered=False):
    """Saturation (N,) after one upwind step dt [s] with f = f_w(S) (N,).

    With ``implicit`` particles (and the f_w ``table``), those are updated by
    backward Euler first; ``fractional_flow`` is overwritten there with their
    new values, which every flux leaving them carries (``ordered``: the implicit particles
    come in upwind order, one sweep is exact). Returns the saturation.
    """
    new_implicit = None
    if implicit is not None and implicit.size:
        new_implicit = _implicit_update(implicit, operator, saturation, fractional_flow, dt,
                                        table, ordered)
    inflow = operator.inflow
    updated = np.empty(saturation.size)
    expansion = operator.expansion
    explicit_update(inflow.indptr, inflow.indices, inflow.data, saturation, fractional_flow,
                    operator.water_source, operator.outflow, operator.pore_volume,
                    expansion if expansion is not None else np.zeros(0), dt, updated)
    if new_implicit is not None:
        updated[implicit] = new_implicit
    return updated


def upwind_ordered(implicit, inflow):
    """True if every implicit particle (in the order given) receives from implicit
    particles earlier in that order only: one Gauss-Seidel sweep is then exact."""
    position = np.full(inflow.shape[0], -1, dtype=np.int64)
    position[implicit] = np.arange(implicit.size)
    return bool(_upwind_ordered(implicit, inflow.indptr, inflow.indices, inflow.data, position))


@numba.njit(cache=True)
def _upwind_ordered(implicit, indptr, indices, data, position):
    for k in range(implicit.shape[0]):
        i = implicit[k]
        for slot in range(indptr[i], indptr[i + 1]):
            if data[slot] > 0.0 and position[indices[slot]] >= k:
                return False
    return True


@numba.njit(cache=True)
def explicit_update(indptr, indices, data, saturation, fraction, water_source, outflow,
                    pore_volume, expansion, dt, out):
    """out = S + dt / PV (inflow @ f + w - outflow f - expansion S) (expansion (N,), or (0,)
    for none): the explicit upwind step of the module docstring."""
    compressible = expansion.shape[0] > 0
    for i in range(saturation.shape[0]):
        change = water_source[i] - outflow[i] * fraction[i]
        for slot in range(indptr[i], indptr[i + 1]):
            change += data[slot] * fraction[indices[slot]]
        if compressible:
            change -= expansion[i] * saturation[i]
        out[i] = saturation[i] + dt * change / pore_volume[i]


def _implicit_update(implicit, operator, saturation, fractional_flow, dt, table, ordered):
    inflow = operator.inflow
    values = np.empty(implicit.size)
    expansion = operator.expansion if operator.expansion is not None else \
        np.zeros(saturation.size)
    # compression may take S_w past the end points (connate water expands): search [0, 1]
    low, high = (0.0, 1.0) if operator.expansion is not None else (table[0][0], table[0][-1])
    implicit_sweeps(implicit, inflow.indptr, inflow.indices, inflow.data, saturation,
                    fractional_flow, operator.outflow, operator.water_source,
                    operator.pore_volume, dt, table[0], table[1], values, expansion, low, high,
                    1 if ordered else MAX_SWEEPS)
    return values


MAX_SWEEPS = 50
"""Gauss-Seidel sweeps over implicit particles whose upwind graph has cycles."""


@numba.njit(cache=True)
def implicit_sweeps(implicit, indptr, indices, data, saturation, fraction, outflow,
                    water_source, pore_volume, dt, table_s, table_f, values, expansion,
                    lowest, highest, sweeps):
    """Backward-Euler saturations of the implicit particles (into values, and f into fraction).

    Solves PV (S - S_old)/dt + outflow f(S) + expansion S = water_source + sum_J inflow_IJ f_J
    on [lowest, highest] for each implicit particle (:func:`implicit_root`), sweeping in
    the given order up to ``sweeps`` times, until no value changes by more than 1e-15.
    """
    for sweep in range(sweeps):
        largest = 0.0
        for k in range(implicit.shape[0]):
            i = implicit[k]
            entering = water_source[i]
            for slot in range(indptr[i], indptr[i + 1]):
                entering += data[slot] * fraction[indices[slot]]
            value = implicit_root(saturation[i], pore_volume[i] / dt, expansion[i], outflow[i],
                                  entering, table_s, table_f, lowest, highest)
            if sweep > 0:
                largest = max(largest, abs(value - values[k]))
            values[k] = value
            fraction[i] = table_lookup(value, table_s, table_f)
        if sweep > 0 and largest <= 1e-15:
            break


@numba.njit(cache=True)
def implicit_root(old, scale, expansion, outflow, entering, table_s, table_f, lowest, highest):
    """The root in [lowest, highest] of r(S) = scale (S - old) + expansion S + outflow f(S)
    - entering, f the table (K,) interpolated linearly and held beyond its ends: r is
    piecewise linear and increasing, so a bisection over the table's points finds the piece
    of the root and the root is solved there exactly, from the piece's start (the nearer end
    when r has no root in [lowest, highest]; the start itself when r vanishes there)."""
    n = table_s.shape[0]
    slope = scale + expansion
    constant = entering + scale * old
    # r at the table's points: slope s_k + outflow f_k - constant
    if slope * table_s[0] + outflow * table_f[0] - constant > 0.0:
        start, end, f_start, gradient = lowest, table_s[0], table_f[0], 0.0
    elif slope * table_s[n - 1] + outflow * table_f[n - 1] - constant <= 0.0:
        start, end, f_start, gradient = table_s[n - 1], highest, table_f[n - 1], 0.0
    else:
        low, high = 0, n - 1           # r(s_low) <= 0 < r(s_high)
        while high - low > 1:
            middle = (low + high) // 2
            if slope * table_s[middle] + outflow * table_f[middle] - constant > 0.0:
                high = middle
            else:
                low = middle
        start, end, f_start = table_s[low], table_s[high], table_f[low]
        gradient = (table_f[high] - table_f[low]) / (end - start)
    denominator = slope + outflow * gradient
    residual = slope * start + outflow * f_start - constant     # r(start) <= 0 but at lowest
    value = start - residual / denominator if denominator > 0.0 else start
    value = min(max(value, start), end)
    return min(max(value, lowest), highest)
