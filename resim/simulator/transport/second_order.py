"""Second-order transport (``numerics.transport_order = 2``): one MUSCL-Hancock step of limited
pair reconstructions, flux-corrected to the bounds, at the first-order stable step.

One step dt from S (N,):

1. the first-order step of the form (:mod:`~resim.simulator.transport.upwind` or
   :mod:`~resim.simulator.transport.phase`, local implicit particles included) gives S^L
   and its pair water fluxes W^L (P,), upwinded on the particles' saturations;
2. reconstruction: for pair k = (I, J) and its particle I, with G_I the particle's
   least-squares gradient (:mod:`~resim.simulator.transport.stencil`), b = S_J - S_I and
   a = 2 G_I . (x_J - x_I) - b (the difference on I's far side, exact on a lattice), the
   value at the pair midpoint is S_I,k = S_I + phi(a, b) / 2 with van Leer's limiter
   phi = 2ab / (a + b) (0 unless ab > 0), blended towards superbee,
   max(min(2|a|, |b|), min(|a|, 2|b|)), by the weight w(S) in [0, 1] of
   :func:`compression_weights`: 1 where f_w is linear (a contact, which no flux sharpens:
   the piston-like flood), 0 where it is genuinely nonlinear (shocks sharpen themselves, and
   a compressive limiter staircases rarefactions);
3. Hancock's predictor moves every midpoint value by half a step with its own particle's
   rate: S_I,k += dt / (2 PV_I) (external water terms - sum over I's pairs of the water
   flux carried at I's own midpoint values), second order in time with one flux evaluation;
4. the pair water fluxes on the upwind sides' predicted values (the total-flux form reads
   f_w from its monotone table, :attr:`resim.fluids.mobility.PhaseMobility.fractional_flow_table`,
   4097 points: 5e-8 off the curve; the phase form evaluates its phase-potential upwinding
   on both sides' values) give W^H; the correction A = W^H - W^L is antisymmetric (what
   leaves one particle enters the other), zero on the pairs of an implicit particle;
5. Zalesak's limiter scales each A_k by alpha_k in [0, 1] so that every particle ends within
   the minimum and maximum of S^L_I, S_I and its face neighbours' S (a bound S^L meets), and
   S = S^L + dt / PV * (net inflow of alpha A).

Every step conserves water to round-off (pair fluxes and the first-order step do) and stays
within those local bounds, so within [S_wc, 1 - S_or], at the first-order CFL step: in 1D
the limited Hancock step is the flux-limited Lax-Wendroff form S_I + (1 - c) phi / 2, total
variation diminishing up to c = 1. The fractional flow the external outflow carried (and the
saturation the expansion term used) are the first-order step's, so the stepper's cumulative
volumes stay exact.
"""

import numba
import numpy as np

from .base import Transport, TransportStep
from .phase import pair_water, water_pair_fluxes_sided

LINEAR_CURVATURE = 1.0
"""kappa(S) = |f''| (1 - S_or - S_wc) / |f'| at and above which f_w counts as nonlinear
(weight 0 of :func:`compression_weights`); Corey curves have kappa >= 3.5 except in a narrow
band about their inflection point, a linear f_w has 0."""


def compression_weights(table):
    """(K,) the superbee weight w = max(0, 1 - kappa / :data:`LINEAR_CURVATURE`) on the
    saturations of an f_w table (saturations (K,), f_w (K,)), kappa its relative curvature."""
    saturations, values = table
    slope = np.gradient(values, saturations)
    curvature = np.abs(np.gradient(slope, saturations))
    kappa = curvature * (saturations[-1] - saturations[0]) / np.maximum(np.abs(slope), 1e-300)
    return np.clip(1.0 - kappa / LINEAR_CURVATURE, 0.0, 1.0)


class SecondOrderTransport(Transport):
    """Order 2 on top of a first-order form ``base`` (UpwindTransport or PhaseTransport).

    stencil: :class:`~resim.simulator.transport.stencil.PairStencil`; flux (N, N) CSR total
    pair fluxes [m^3/s]; mobility: :class:`resim.fluids.mobility.PhaseMobility`.
    """

    def __init__(self, base, stencil, flux, mobility):
        self.base, self.stencil, self.mobility = base, stencil, mobility
        self.operator = base.operator
        self.pairs = base.pairs
        self.implicit = base.implicit
        self.advection_rates = base.advection_rates
        self.local_cfl = base.local_cfl
        self.advection_rates_at = base.advection_rates_at
        self.total_flux = stencil.pair_values(flux.tocsr() if flux.has_sorted_indices
                                              else flux.tocsr().sorted_indices())
        explicit = np.ones(stencil.n_particles, dtype=np.bool_)
        explicit[base.implicit] = False
        self.corrected = explicit[stencil.rows] & explicit[stencil.cols]
        """(P,) the pairs whose flux is corrected (no implicit particle)."""
        self.table = mobility.fractional_flow_table
        self.weights = compression_weights(self.table)
        self._gradient = np.empty(stencil.points.shape)

    def advance(self, saturation, mobilities, fraction, dt):
        """:class:`TransportStep` of one step dt [s] (see the module docstring)."""
        low = self.base.advance(saturation, mobilities, fraction, dt)
        stencil, operator = self.stencil, self.operator
        external = operator.water_source - operator.external_outflow * low.fraction
        if operator.expansion is not None:
            external = external - operator.expansion * saturation
        new = np.empty(saturation.size)
        if low.pair_water is None:
            table_s, table_f = self.table
            total_flux_step(stencil.rows, stencil.cols, self.total_flux, saturation,
                            low.saturation, low.fraction, stencil.offsets, stencil.neighbours,
                            stencil.coefficients, stencil.half, external, operator.pore_volume,
                            dt, table_s, table_f, self.weights, self.corrected, self._gradient,
                            new)
        else:
            gradients(saturation, stencil.offsets, stencil.neighbours, stencil.coefficients,
                      self._gradient)
            correction = self._phase_correction(saturation, low.pair_water, external, dt)
            flux_corrected(stencil.rows, stencil.cols, correction, low.saturation, saturation,
                           stencil.offsets, stencil.neighbours, operator.pore_volume, dt, new)
        return TransportStep(new, low.fraction, low.expansion_saturation)

    def _phase_correction(self, saturation, low_water, external, dt):
        """(P,) W^H - W^L of the phase form [m^3/s] (steps 2 to 4 of the module docstring)."""
        stencil, base, mobility = self.stencil, self.base, self.mobility
        p = stencil.rows.size
        row_value, col_value = np.empty(p), np.empty(p)
        table_s = self.table[0]
        side_values(stencil.rows, stencil.cols, saturation, self._gradient, stencil.half,
                    table_s, self.weights, row_value, col_value)
        psi = base.psi_at(saturation)
        transmissibility = base.pairs.transmissibility
        lw_row, lo_row = mobility.phases(row_value)
        lw_col, lo_col = mobility.phases(col_value)
        rate = external.copy()
        own_water_rates(stencil.rows, stencil.cols, self.total_flux, transmissibility, psi,
                        lw_row, lo_row, lw_col, lo_col, rate)
        predicted(stencil.rows, stencil.cols, rate, self.operator.pore_volume, dt, row_value,
                  col_value)
        lw_row, lo_row = mobility.phases(row_value)
        lw_col, lo_col = mobility.phases(col_value)
        high = np.empty(p)
        water_pair_fluxes_sided(stencil.rows, stencil.cols, self.total_flux, transmissibility,
                                psi, lw_row, lo_row, lw_col, lo_col, high)
        high -= low_water
        high[~self.corrected] = 0.0
        return high


@numba.njit(cache=True)
def gradients(saturation, offsets, neighbours, coefficients, out):
    """out[I] = G_I (N, d), d <= 3: the least-squares gradient of every particle from its
    face neighbours (offsets (N+1,), neighbours (Q,), coefficients (Q, d) [1/m])."""
    n, d = out.shape
    for i in range(n):
        s = saturation[i]
        g0 = g1 = g2 = 0.0
        for slot in range(offsets[i], offsets[i + 1]):
            difference = saturation[neighbours[slot]] - s
            g0 += coefficients[slot, 0] * difference
            if d > 1:
                g1 += coefficients[slot, 1] * difference
            if d > 2:
                g2 += coefficients[slot, 2] * difference
        out[i, 0] = g0
        if d > 1:
            out[i, 1] = g1
        if d > 2:
            out[i, 2] = g2


@numba.njit(cache=True, inline="always")
def uniform_lookup(s, start, scale, last, values):
    """values at s of a table on uniform points start + k / scale, k = 0..last, clamped (as
    :func:`resim.fluids.tables.table_lookup`, with the spacing's inverse given)."""
    position = (s - start) * scale
    if position <= 0.0:
        return values[0]
    if position >= last:
        return values[last]
    k = int(position)
    return values[k] + (position - k) * (values[k + 1] - values[k])


@numba.njit(cache=True, inline="always")
def limited(a, b, weight):
    """phi(a, b): van Leer's limited difference blended towards superbee by ``weight``; a the
    difference on the far side, b the one towards the pair's other particle."""
    if a * b <= 0.0:
        return 0.0
    x, y = abs(a), abs(b)
    m = 2.0 * x * y / (x + y)
    if weight > 0.0:
        m += weight * (max(min(2.0 * x, y), min(x, 2.0 * y)) - m)
    return m if b > 0.0 else -m


@numba.njit(cache=True, inline="always")
def pair_sides(k, i, j, saturation, gradient, half, start, scale, last, weights):
    """(S_I,k, S_J,k): the limited midpoint values of pair k = (i, j) from each side."""
    d = gradient.shape[1]
    gi = gradient[i, 0] * half[k, 0]
    gj = gradient[j, 0] * half[k, 0]
    for a in range(1, d):
        gi += gradient[i, a] * half[k, a]
        gj += gradient[j, a] * half[k, a]
    si, sj = saturation[i], saturation[j]
    b = sj - si
    weight = uniform_lookup(0.5 * (si + sj), start, scale, last, weights)
    # 2 G . (x_j - x_i) = 4 G . half: the far-side difference is that minus b
    return si + 0.5 * limited(4.0 * gi - b, b, weight), \
        sj - 0.5 * limited(4.0 * gj - b, b, weight)


@numba.njit(cache=True)
def total_flux_step(rows, cols, flux, saturation, low, fraction, offsets, neighbours,
                    coefficients, half, external, pore_volume, dt, table_s, table_f, weights,
                    corrected, gradient, out):
    """out (N,): the total-flux form's step (steps 2 to 5 of the module docstring) in one
    pass over the particles and three over the pairs.

    flux (P,) [m^3/s] rows to cols; saturation (N,) the step's start, low (N,) the first-order
    result, fraction (N,) the f_w its fluxes carried; the gradient weights (offsets,
    neighbours, coefficients) and half (P, d) of the stencil; external (N,) [m^3/s] the
    external water terms; f_w and the superbee weights (K,) on the uniform table_s (K,);
    gradient (N, d) work space. The correction of pair k with upwind particle u is
    F_k (f(S_u,k + dt r_u / (2 PV_u)) - f_u), r = external - the water each particle sends
    out at its own midpoint values; zero where not ``corrected``.
    """
    n = saturation.shape[0]
    p = rows.shape[0]
    start = table_s[0]
    last = table_s.shape[0] - 1
    scale = last / (table_s[last] - start)
    gradients(saturation, offsets, neighbours, coefficients, gradient)
    rate = external.copy()
    upper = np.maximum(low, saturation)
    lower = np.minimum(low, saturation)
    own = np.empty(n)
    for i in range(n):
        own[i] = uniform_lookup(saturation[i], start, scale, last, table_f)
    upwind = np.empty(p)
    for k in range(p):
        i, j = rows[k], cols[k]
        si, sj = saturation[i], saturation[j]
        upper[i] = max(upper[i], sj)
        lower[i] = min(lower[i], sj)
        upper[j] = max(upper[j], si)
        lower[j] = min(lower[j], si)
        vi, vj = pair_sides(k, i, j, saturation, gradient, half, start, scale, last, weights)
        f = flux[k]
        rate[i] -= f * (own[i] if vi == si else uniform_lookup(vi, start, scale, last, table_f))
        rate[j] += f * (own[j] if vj == sj else uniform_lookup(vj, start, scale, last, table_f))
        upwind[k] = vi if f > 0.0 else vj
    for i in range(n):
        rate[i] *= 0.5 * dt / pore_volume[i]
    gain = np.zeros(n)
    loss = np.zeros(n)
    correction = upwind             # overwritten pair by pair
    for k in range(p):
        if not corrected[k]:
            correction[k] = 0.0
            continue
        f = flux[k]
        u = rows[k] if f > 0.0 else cols[k]
        a = f * (uniform_lookup(upwind[k] + rate[u], start, scale, last, table_f) - fraction[u])
        correction[k] = a
        if a > 0.0:
            gain[cols[k]] += a
            loss[rows[k]] -= a
        elif a < 0.0:
            gain[rows[k]] -= a
            loss[cols[k]] += a
    zalesak(rows, cols, correction, low, upper, lower, gain, loss, pore_volume, dt, out)


@numba.njit(cache=True)
def side_values(rows, cols, saturation, gradient, half, table_s, weights, row_value,
                col_value):
    """The limited midpoint values (P,) of every pair from its row's and its column's side
    (the weights (K,) on the uniform saturations table_s (K,))."""
    start = table_s[0]
    last = table_s.shape[0] - 1
    scale = last / (table_s[last] - start)
    for k in range(rows.shape[0]):
        row_value[k], col_value[k] = pair_sides(k, rows[k], cols[k], saturation, gradient,
                                                half, start, scale, last, weights)


@numba.njit(cache=True)
def own_water_rates(rows, cols, flux, transmissibility, psi, lw_row, lo_row, lw_col, lo_col,
                    rate):
    """rate (N,) [m^3/s] -= the water each particle sends through its pairs with both sides at
    its own midpoint values (mobilities (P,) there): the phase form's predictor rate."""
    for k in range(rows.shape[0]):
        i, j = rows[k], cols[k]
        a = transmissibility[k] * (psi[i] - psi[j])
        rate[i] -= pair_water(flux[k], a, lw_row[k], lo_row[k], lw_row[k], lo_row[k])
        rate[j] += pair_water(flux[k], a, lw_col[k], lo_col[k], lw_col[k], lo_col[k])


@numba.njit(cache=True)
def predicted(rows, cols, rate, pore_volume, dt, row_value, col_value):
    """Hancock's half step: each side's value (P,) += dt rate / (2 PV) of its particle."""
    for k in range(rows.shape[0]):
        i, j = rows[k], cols[k]
        row_value[k] += 0.5 * dt * rate[i] / pore_volume[i]
        col_value[k] += 0.5 * dt * rate[j] / pore_volume[j]


@numba.njit(cache=True)
def flux_corrected(rows, cols, correction, low, old, offsets, neighbours, pore_volume, dt, out):
    """out = low + dt / PV * net inflow of the limited correction (Zalesak's limiter).

    correction (P,) [m^3/s] water moved from rows to cols beyond the first-order flux; low
    (N,) the first-order result; old (N,) the step's start; bounds per particle: min and max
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
    zalesak(rows, cols, correction, low, upper, lower, gain, loss, pore_volume, dt, out)


@numba.njit(cache=True)
def zalesak(rows, cols, correction, low, upper, lower, gain, loss, pore_volume, dt, out):
    """out = low + dt / PV * net inflow of alpha_k correction_k, alpha_k = min(R+ of the
    receiver, R- of the giver), R+- = min(1, room to the bound (upper, lower (N,)) / the
    gains (gain (N,) >= 0) or losses (loss (N,) <= 0) the corrections would bring)."""
    n = low.shape[0]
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
