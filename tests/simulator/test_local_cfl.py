"""The local CFL of the upwind transport (resim.simulator.transport.local_cfl): a step at its
limit is a convex combination at every explicit particle, implicit neighbours included; the
secant tables bound every secant of the table; its kernels against plain twins; on the quarter
five-spot at 20 m it takes half the steps of max f_w' and keeps bounds and balance."""

import numpy as np
import pytest
from random_flow import random_pressure_flow

import resim
from resim.fluids.mobility import PhaseMobility
from resim.fluids.relperm import CoreyRelPerm
from resim.fluids.tables import secant_bounds
from resim.simulator.transport import local_cfl
from resim.simulator.transport.upwind import (
    advance,
    cfl_rates,
    implicit_set,
    upwind_ordered,
)

COREY = CoreyRelPerm(0.1, 0.1, 2.0, 2.0)
MOBILITY = PhaseMobility(COREY, 1e-3, 5e-3)


@pytest.fixture(scope="module")
def flow():
    """Random-pressure fluxes on a jittered cloud (they circulate every way), balanced for
    an injector and a producer: the operator and the pressure."""
    return random_pressure_flow()


def _implicit(operator, pressure):
    rates = cfl_rates(operator, MOBILITY.max_fractional_flow_derivative)
    implicit = implicit_set(rates, pressure)
    return implicit, upwind_ordered(implicit, operator.inflow)


def _saturations(kind, n, rng):
    low, high = COREY.swc, 1.0 - COREY.sor
    if kind == "random":
        return rng.uniform(low, high, n)
    if kind == "plateaus":       # many equal neighbours: the zero-rate case
        return rng.choice([low, 0.35, 0.6, high], n)
    return np.full(n, low)


def _neighbour_bounds(operator, saturation, new, implicit):
    """Per explicit particle the min and max of its old value, its upwind neighbours' values
    (new ones for implicit neighbours) and 1 - S_or where water enters from outside."""
    inflow = operator.inflow
    used = saturation.copy()
    used[implicit] = new[implicit]
    lower, upper = saturation.copy(), saturation.copy()
    for i in range(saturation.size):
        upwind = inflow.indices[inflow.indptr[i]:inflow.indptr[i + 1]]
        values = used[upwind[inflow.data[inflow.indptr[i]:inflow.indptr[i + 1]] > 0]]
        if operator.total_source[i] > 0:
            values = np.append(values, 1.0 - COREY.sor)
        if values.size:
            lower[i], upper[i] = min(lower[i], values.min()), max(upper[i], values.max())
    return lower, upper


@pytest.mark.parametrize("kind", ["random", "plateaus", "swc"])
def test_a_step_at_the_local_limit_is_a_convex_combination(flow, kind):
    operator, pressure = flow
    implicit, ordered = _implicit(operator, pressure)
    explicit = np.ones(operator.pore_volume.size, bool)
    explicit[implicit] = False
    rng = np.random.default_rng(3)
    table, secants = MOBILITY.fractional_flow_table, MOBILITY.fractional_flow_secants
    global_step = 1.0 / cfl_rates(operator, MOBILITY.max_fractional_flow_derivative)[explicit].max()
    worst, gains = 0.0, []
    saturation = _saturations(kind, explicit.size, rng)
    for _ in range(60):
        fraction = MOBILITY.fractional_flow(saturation)
        rates = local_cfl.local_rates(operator, implicit, ~explicit, ordered, saturation,
                                      fraction, table, secants)
        assert np.all(rates >= 0) and np.all(rates[implicit] == 0)
        dt = 1.0 / rates.max() if rates.max() > 0 else 10 * global_step   # cfl = 1
        new = advance(operator, saturation, fraction.copy(), dt, implicit, table, ordered)
        lower, upper = _neighbour_bounds(operator, saturation, new, implicit)
        worst = max(worst, float(np.max(lower[explicit] - new[explicit])),
                    float(np.max(new[explicit] - upper[explicit])))
        gains.append(dt / global_step)
        saturation = new
    # measured: worst excursion 0 (random), 1.1e-16 (plateaus), 0 (swc); the implicit values
    # read f_w from its table (5e-8 off the curve), so 1e-9 bounds it with room
    assert worst <= 1e-9, worst
    # never a shorter step than max f_w' gives; measured gains min 1.14 / 1.10 / 1.06,
    # median 2.09 / 2.12 / 1.41
    assert min(gains) >= 1.0 - 1e-12 and np.median(gains) >= 1.3, (min(gains), np.median(gains))


def test_kernels_match_their_plain_twins(flow):
    operator, pressure = flow
    implicit, ordered = _implicit(operator, pressure)
    saturation = _saturations("plateaus", operator.pore_volume.size, np.random.default_rng(8))
    fraction = MOBILITY.fractional_flow(saturation)
    table, (up, down) = MOBILITY.fractional_flow_table, MOBILITY.fractional_flow_secants
    mask = np.zeros(saturation.size, bool)
    mask[implicit] = True
    ours = local_cfl.local_rates(operator, implicit, mask, ordered, saturation, fraction, table,
                                 (up, down))
    inflow, table_s = operator.inflow, table[0]
    low, high = {}, {}
    for i in implicit:                       # upwind order: implicit neighbours come first
        lo = hi = saturation[i]
        if operator.total_source[i] > 0:
            hi = table_s[-1]
        for slot in range(inflow.indptr[i], inflow.indptr[i + 1]):
            j = inflow.indices[slot]
            if inflow.data[slot] > 0:
                lo, hi = min(lo, low.get(j, saturation[j])), max(hi, high.get(j, saturation[j]))
        low[i], high[i] = (lo - local_cfl.MARGIN, hi + local_cfl.MARGIN) if ordered else \
            (table_s[0], table_s[-1])
    twin = np.zeros_like(ours)
    scale = (table_s.size - 1) / (table_s[-1] - table_s[0])     # the kernel's table index
    k = np.clip(((saturation - table_s[0]) * scale).astype(int), 0, table_s.size - 2)
    up_i, down_i = np.maximum(up[k], up[k + 1]), np.maximum(down[k], down[k + 1])
    for i in set(range(saturation.size)) - set(implicit.tolist()):
        rate = operator.total_source[i] * up_i[i]
        for slot in range(inflow.indptr[i], inflow.indptr[i + 1]):
            j, flux = inflow.indices[slot], inflow.data[slot]
            if flux <= 0:
                continue
            if j in low:
                sigma = max(up_i[i] if high[j] > saturation[i] else 0.0,
                            down_i[i] if low[j] < saturation[i] else 0.0)
            elif saturation[j] == saturation[i]:
                sigma = 0.0
            else:
                sigma = abs((fraction[j] - fraction[i]) / (saturation[j] - saturation[i]))
            rate += flux * sigma
        twin[i] = rate / operator.pore_volume[i]
    assert np.allclose(ours, twin, rtol=1e-13, atol=0.0)


def test_secant_tables_bound_every_secant_of_the_table():
    saturations, values = MOBILITY.fractional_flow_table
    up, down = secant_bounds(saturations, values)
    # the brute force on a coarser copy of the table
    coarse_s, coarse_v = saturations[::64], values[::64]
    coarse_up, coarse_down = secant_bounds(coarse_s, coarse_v)
    slopes = (coarse_v[None, :] - coarse_v[:, None]) / (coarse_s[None, :] - coarse_s[:, None] +
                                                        np.eye(coarse_s.size))
    assert np.allclose(coarse_up, np.triu(slopes, 1).max(axis=1), rtol=1e-14, atol=0)
    assert np.allclose(coarse_down, np.tril(slopes, -1).max(axis=1), rtol=1e-14, atol=0)
    # between table points: random s and s' on the piecewise linear table
    rng = np.random.default_rng(2)
    s = rng.uniform(saturations[0], saturations[-1], 20000)
    t = rng.uniform(saturations[0], saturations[-1], 20000)
    keep = np.abs(s - t) > 1e-6
    s, t = s[keep], t[keep]
    secant = (np.interp(t, saturations, values) - np.interp(s, saturations, values)) / (t - s)
    k = np.clip(np.searchsorted(saturations, s) - 1, 0, saturations.size - 2)
    bound = np.where(t > s, np.maximum(up[k], up[k + 1]), np.maximum(down[k], down[k + 1]))
    assert np.all(secant <= bound * (1 + 1e-12)), (secant - bound).max()
    # Corey 2/2 at mobility ratio 5: the largest secant up from S_wc is the Welge shock
    # speed, below the largest f_w' (3.07); near 1 - S_or the way up is flat
    assert up[0] == pytest.approx(2.156, abs=1e-3)
    assert up[-2] < 1e-3 and down[-1] > 1.0


def test_the_quarter_five_spot_takes_half_the_steps(monkeypatch):
    """At 20 m against the same run at max f_w' (the rates of every step fixed)."""
    case = resim.load_case("cases/quarter_five_spot.toml")
    case.particles.spacing = 20.0
    case.schedule.report_every_pvi = 0.05
    local_data, local = resim.run(case, return_summary=True)
    from resim.simulator.transport.upwind import UpwindTransport
    monkeypatch.setattr(UpwindTransport, "advection_rates_at",
                        lambda self, saturation, fraction: self.advection_rates)
    fixed_data, fixed = resim.run(case, return_summary=True)
    # measured: 357 against 723 steps, breakthrough 0.3399 against 0.3394 PVI
    assert local.steps <= 0.6 * fixed.steps, (local.steps, fixed.steps)
    assert local.failures == 0 and local.max_balance_relative <= 1e-12
    saturation = local_data["water_saturation"].values
    assert saturation.min() >= COREY.swc - 1e-12 and saturation.max() <= 1 - COREY.sor + 1e-12
    local_bt = resim.breakthrough(local_data, cut=1e-3).pvi
    fixed_bt = resim.breakthrough(fixed_data, cut=1e-3).pvi
    assert abs(local_bt - fixed_bt) <= 0.003, (local_bt, fixed_bt)
