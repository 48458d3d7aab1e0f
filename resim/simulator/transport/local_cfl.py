"""The local CFL of the plain upwind transport: the longest step at which one explicit step is
a convex combination at the saturations of that step, instead of at the fastest wave speed
max f_w' everywhere.

With total inflow equal to total outflow at an explicit particle I (inflows F_JI > 0 from its
upwind neighbours, T_I from outside, w_I of it water), its step
(:mod:`~resim.simulator.transport.upwind`) reads::

    S_I' = S_I + dt / PV_I [sum_J F_JI (f_J - f_I) + (w_I - T_I f_I)]
         = S_I + sum_J c_J (S_J - S_I) + c_x (S_x - S_I),
    c_J = dt F_JI sigma_IJ / PV_I,   sigma_IJ = (f_J - f_I) / (S_J - S_I) >= 0,

sigma the secant of f_w (S_x the saturation of the water entering from outside). The new value
is a convex combination of S_I, its upwind neighbours' and S_x when the c sum to at most 1:
the particle's CFL rate is r_I = (sum_J F_JI sigma_IJ + T_I sigma_x) / PV_I and the step is
cfl / max r. The secants:

* an explicit upwind neighbour: from the step's own values, 0 where S_J = S_I (that inflow
  changes nothing); closer than :data:`NEAR` the bound below;
* an implicit upwind neighbour J, whose new value the step only finds: backward Euler keeps it
  within [lo_J, hi_J], the range of its old value, its upwind neighbours' (their ranges for
  implicit ones, met first in the upwind order) and what enters it from outside (the whole
  [S_wc, 1 - S_or] when the implicit particles are not in upwind order); its secant is at most
  the largest secant of f_w from S_I into that range
  (:attr:`resim.fluids.mobility.PhaseMobility.fractional_flow_secants`: ``up`` to a larger
  saturation, ``down`` to a smaller);
* the water entering from outside: ``up`` for pure water (S_x = 1 - S_or), else both.

Ahead of a front (S_J = S_I) the rate is zero and behind it f_w flattens towards 1 - S_or, so
the step is set where the flow is fast at the secant found there: on the quarter five-spot
half the steps of max f_w' at 20 m (357 against 723) and two thirds at 5 m (2081 against
3051), the first-order fronts sharper for it (``docs/numerics.md``). A compressible interval
(expansion terms) keeps the fixed rates.
"""

import numba
import numpy as np

NEAR = 1e-9
"""Saturation difference below which a secant from the step's values is replaced by its
bound (the quotient of two nearly equal fractional flows is round-off)."""

MARGIN = 1e-7
"""Widening of an implicit neighbour's range [lo, hi]: the implicit solve reads f_w from its
table (5e-8 off the curve), so its value may leave the range by that much."""


def local_rates(operator, implicit, is_implicit, ordered, saturation, fraction, table,
                secants):
    """(N,) the CFL rates r_I [1/s] of the module docstring (zero at the implicit particles).

    operator: the interval's :class:`~resim.simulator.transport.upwind.TransportOperator`;
    implicit: the implicit particles, upwind first, and is_implicit (N,) bool their mask;
    ordered: True if each receives from earlier ones only; saturation, fraction (N,): S_w
    and f_w at the step's start; table: the f_w table (saturations (K,), values (K,));
    secants: its (up (K,), down (K,)).
    """
    inflow = operator.inflow
    n = saturation.size
    table_s = table[0]
    low, high = np.empty(n), np.empty(n)
    implicit_ranges(implicit, inflow.indptr, inflow.indices, inflow.data, saturation,
                    is_implicit, operator.water_source, operator.total_source, table_s[0],
                    table_s[-1], ordered, low, high)
    rates = np.empty(n)
    explicit_rates(inflow.indptr, inflow.indices, inflow.data, saturation, fraction,
                   operator.water_source, operator.total_source, operator.pore_volume,
                   is_implicit, low, high, table_s, secants[0], secants[1], rates)
    return rates


@numba.njit(cache=True)
def implicit_ranges(implicit, indptr, indices, data, saturation, is_implicit, water_source,
                    total_source, lowest, highest, ordered, low, high):
    """[low, high] (N,), written at the implicit particles only, that each implicit particle's
    backward-Euler value stays in (inflow CSR indptr, indices, data [m^3/s]; the module
    docstring), widened by :data:`MARGIN`; the whole [lowest, highest] when not ``ordered``."""
    for k in range(implicit.shape[0]):
        i = implicit[k]
        if not ordered:
            low[i], high[i] = lowest, highest
            continue
        lo = hi = saturation[i]
        entering = total_source[i]
        if entering > 0.0:
            hi = highest
            if water_source[i] < entering:
                lo = lowest
        for slot in range(indptr[i], indptr[i + 1]):
            if data[slot] <= 0.0:
                continue
            j = indices[slot]
            if is_implicit[j]:
                lo, hi = min(lo, low[j]), max(hi, high[j])
            else:
                lo, hi = min(lo, saturation[j]), max(hi, saturation[j])
        low[i], high[i] = lo - MARGIN, hi + MARGIN


@numba.njit(cache=True)
def explicit_rates(indptr, indices, data, saturation, fraction, water_source, total_source,
                   pore_volume, is_implicit, low, high, table_s, up, down, out):
    """out (N,) [1/s]: r_I of the module docstring at every explicit particle, 0 at the
    implicit ones (their ranges low, high (N,)); up, down (K,) the secant bounds on the
    uniform table_s (K,)."""
    last = table_s.shape[0] - 1
    start = table_s[0]
    scale = last / (table_s[last] - start)
    for i in range(saturation.shape[0]):
        if is_implicit[i]:
            out[i] = 0.0
            continue
        s = saturation[i]
        k = min(max(int((s - start) * scale), 0), last - 1)
        up_i = max(up[k], up[k + 1])
        down_i = max(down[k], down[k + 1])
        rate = 0.0
        entering = total_source[i]
        if entering > 0.0:
            rate += entering * (up_i if water_source[i] >= entering else max(up_i, down_i))
        for slot in range(indptr[i], indptr[i + 1]):
            flux = data[slot]
            if flux <= 0.0:
                continue
            j = indices[slot]
            if is_implicit[j]:
                sigma = up_i if high[j] > s else 0.0
                if low[j] < s:
                    sigma = max(sigma, down_i)
            else:
                difference = saturation[j] - s
                if difference == 0.0:
                    continue
                if abs(difference) > NEAR:
                    sigma = abs((fraction[j] - fraction[i]) / difference)
                else:
                    sigma = up_i if difference > 0.0 else down_i
            rate += flux * sigma
        out[i] = rate / pore_volume[i]
