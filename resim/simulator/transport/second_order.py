"""Second-order transport (``numerics.transport_order = 2``): limited midpoint
reconstruction, flux-corrected to the bounds, under a strong-stability-preserving
Runge-Kutta step.

One forward-Euler stage from S:

1. the first-order step of the form (:mod:`~resim.simulator.transport.upwind` or
   :mod:`~resim.simulator.transport.phase`, local implicit particles included) gives S^L
   and its pair water fluxes W^L (P,), upwinded on the particles' saturations;
2. the same pair fluxes on the limited midpoint saturations of
   :mod:`~resim.simulator.transport.stencil` give W^H (the total-flux form reads f_w there
   from its monotone table, :attr:`resim.fluids.mobility.PhaseMobility.fractional_flow_table`,
   4097 points: 5e-8 off the curve); the correction A = W^H - W^L is
   antisymmetric (what leaves one particle enters the other), zero on the pairs of an
   implicit particle;
3. Zalesak's limiter scales each A_k by alpha_k in [0, 1] so that every particle ends within
   the minimum and maximum of S^L_I, S_I and its face neighbours' S (a bound S^L meets), and
   S = S^L + dt / PV * (net inflow of alpha A).

Every stage conserves water to round-off (pair fluxes and the first-order step do) and
stays within those local bounds, so within [S_wc, 1 - S_or], at the first-order CFL step.
The step is Heun's SSP-RK2, S^{n+1} = (S^n + E(E(S^n))) / 2 with E one stage: a convex
combination of bounded stages, second order in time at the same CFL limit. The fractional
flow the external outflow carried (and the saturation the expansion term used) is the mean
of the two stages', so the stepper's cumulative volumes stay exact.
"""

import numba
import numpy as np

from ...fluids.tables import table_lookup
from .base import Transport, TransportStep
from .phase import water_pair_fluxes_sided


CFL_FACTOR = 0.5
"""Order 2 steps at half the first-order limit. Zalesak's limiter keeps the bounds at any
first-order step, but beyond about half of it the midpoint correction of a forward-Euler stage
is mostly limited away (the reconstructed upwind flux is local-extremum diminishing only up to
about half the upwind step): the Buckley-Leverett L1 error at 2.5 m is 5.9e-3 at cfl 0.9,
3.3e-3 at 0.6, 2.8e-3 at 0.45 (first order: 5.5e-3 at 0.9)."""


class SecondOrderTransport(Transport):
    """Order 2 on top of a first-order form ``base`` (UpwindTransport or PhaseTransport).

    stencil: :class:`~resim.simulator.transport.stencil.PairStencil`; flux (N, N) CSR total
    pair fluxes [m^3/s]; mobility: :class:`resim.fluids.mobility.PhaseMobility`.
    """

    cfl_factor = CFL_FACTOR

    def __init__(self, base, stencil, flux, mobility):
        self.base, self.stencil, self.mobility = base, stencil, mobility
        self.operator = base.operator
        self.pairs = base.pairs
        self.implicit = base.implicit
        self.advection_rates = base.advection_rates
        self.total_flux = stencil.pair_values(flux.tocsr() if flux.has_sorted_indices
                                              else flux.tocsr().sorted_indices())
        explicit = np.ones(stencil.n_particles, dtype=np.bool_)
        explicit[base.implicit] = False
        self.corrected = explicit[stencil.rows] & explicit[stencil.cols]
        """(P,) the pairs whose flux is corrected (no implicit particle)."""

    def advance(self, saturation, mobilities, fraction, dt):
        """:class:`TransportStep` of one SSP-RK2 step dt [s] (see the module docstring)."""
        first = self._stage(saturation, mobilities, fraction, dt)
        middle = first.saturation
        lam_w, lam_o = self.mobility.phases(middle)
        second = self._stage(middle, (lam_w, lam_o), lam_w / (lam_w + lam_o), dt)
        return TransportStep(0.5 * (saturation + second.saturation),
                             0.5 * (first.fraction + second.fraction),
                             0.5 * (first.expansion_saturation + second.expansion_saturation))

    def _stage(self, saturation, mobilities, fraction, dt):
        low = self.base.advance(saturation, mobilities, fraction, dt)
        stencil = self.stencil
        if low.pair_water is not None:           # the phase form: its own pair fluxes
            row_value, col_value = stencil.midpoint_values(saturation)
            correction = self._high_order_water(saturation, row_value, col_value) - \
                low.pair_water
            correction[~self.corrected] = 0.0
        else:
            correction = np.empty(stencil.rows.size)
            table_s, table_f = self.mobility.fractional_flow_table
            upwind_corrections(stencil.rows, stencil.cols, self.total_flux, saturation,
                               low.fraction, stencil.limited_gradients(saturation),
                               stencil.half, table_s, table_f, self.corrected, correction)
        corrected = np.empty(saturation.size)
        flux_corrected(stencil.rows, stencil.cols, correction, low.saturation, saturation,
                       stencil.offsets, stencil.neighbours, self.operator.pore_volume, dt,
                       corrected)
        return TransportStep(corrected, low.fraction, low.expansion_saturation)

    def _high_order_water(self, saturation, row_value, col_value):
        """(P,) the phase form's pair water fluxes [m^3/s] on the midpoint saturations."""
        lw_row, lo_row = self.mobility.phases(row_value)
        lw_col, lo_col = self.mobility.phases(col_value)
        return self._phase_water(saturation, lw_row, lo_row, lw_col, lo_col)

    def _phase_water(self, saturation, lw_row, lo_row, lw_col, lo_col):
        base, stencil = self.base, self.stencil
        out = np.empty(stencil.rows.size)
        water_pair_fluxes_sided(stencil.rows, stencil.cols, self.total_flux,
                                base.pairs.transmissibility, base.psi_at(saturation),
                                lw_row, lo_row, lw_col, lo_col, out)
        return out


@numba.njit(cache=True)
def upwind_corrections(rows, cols, flux, saturation, fraction, gradient, half, table_s,
                       table_f, corrected, out):
    """out[k] = F_k (f(S_u + G_u . (x_d - x_u) / 2) - f_u) for pair k with upwind particle u
    (downwind d): the total-flux form's correction beyond the first-order flux F_k f_u
    (fraction (N,) the step's f_w), f_w at the midpoint from its table; zero where not
    ``corrected``."""
    d = gradient.shape[1]
    for k in range(rows.shape[0]):
        if not corrected[k]:
            out[k] = 0.0
            continue
        f = flux[k]
        u = rows[k] if f > 0.0 else cols[k]
        sign = 1.0 if f > 0.0 else -1.0
        value = saturation[u]
        for a in range(d):
            value += sign * gradient[u, a] * half[k, a]
        out[k] = f * (table_lookup(value, table_s, table_f) - fraction[u])


@numba.njit(cache=True)
def flux_corrected(rows, cols, correction, low, old, offsets, neighbours, pore_volume, dt, out):
    """out = low + dt / PV * net inflow of the limited correction (Zalesak's limiter).

    correction (P,) [m^3/s] water moved from rows to cols beyond the first-order flux; low
    (N,) the first-order result; old (N,) the stage's start; bounds per particle: min and max
    of low_I, old_I and old over its face neighbours (offsets, neighbours).
    """
    n = low.shape[0]
    upper = np.empty(n)
    lower = np.empty(n)
    for i in range(n):
        high = max(low[i], old[i])
        small = min(low[i], old[i])
        for slot in range(offsets[i], offsets[i + 1]):
            value = old[neighbours[slot]]
            high = max(high, value)
            small = min(small, value)
        upper[i] = high
        lower[i] = small
    gain = np.zeros(n)
    loss = np.zeros(n)
    for k in range(rows.shape[0]):
        a = correction[k]
        if a > 0.0:
            gain[cols[k]] += a
            loss[rows[k]] -= a
        elif a < 0.0:
            gain[rows[k]] -= a
            loss[cols[k]] += a
    for i in range(n):
        room_up = pore_volume[i] * (upper[i] - low[i]) / dt
        room_down = pore_volume[i] * (lower[i] - low[i]) / dt
        upper[i] = min(1.0, room_up / gain[i]) if gain[i] > 0.0 else 1.0
        lower[i] = min(1.0, room_down / loss[i]) if loss[i] < 0.0 else 1.0
    net = np.zeros(n)
    for k in range(rows.shape[0]):
        a = correction[k]
        i, j = rows[k], cols[k]
        if a > 0.0:
            alpha = min(upper[j], lower[i])
        else:
            alpha = min(upper[i], lower[j])
        moved = max(alpha, 0.0) * a
        net[i] -= moved
        net[j] += moved
    for i in range(n):
        out[i] = low[i] + dt * net[i] / pore_volume[i]
