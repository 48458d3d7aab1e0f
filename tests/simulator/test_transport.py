"""Explicit upwind transport (resim.simulator.transport.upwind) on recovered, balanced pair fluxes.

The fluxes come from recover_fluxes applied to a *random* pressure field on a jittered cloud,
so they circulate in every direction, and are corrected to balance one injector and one
producer exactly. Under the CFL limit of stable_step the update is a convex combination:
saturations stay in [swc, 1 - sor] and water volume is conserved to round-off.
"""

import numpy as np
import pytest
from random_flow import RATE, random_pressure_flow

from resim.fluids import mobility as rp
from resim.fluids.relperm import CoreyRelPerm
from resim.simulator.transport.upwind import advance, cfl_rates

COREY = CoreyRelPerm(0.1, 0.1, 2.0, 2.0)
WATER_VISCOSITY, OIL_VISCOSITY = 1e-3, 5e-3   # [Pa s]
BOUND = 1e-10


@pytest.fixture(scope="module")
def operator():
    """Transport operator of random-pressure fluxes balanced for an injector and a producer."""
    return random_pressure_flow()[0]


def stable_step(operator, max_fractional_flow_derivative, cfl):
    """Largest step [s] of the CFL limit and the particle that limits it."""
    rate = cfl_rates(operator, max_fractional_flow_derivative)
    particle = int(np.argmax(rate))
    return cfl / rate[particle], particle


def fraction(saturation, relperm=COREY, mu_w=WATER_VISCOSITY, mu_o=OIL_VISCOSITY):
    return rp.fractional_flow(relperm, saturation, mu_w, mu_o)


def test_operator_inflow_equals_outflow_at_every_particle(operator):
    # measured: max |inflow - outflow| = 2.1e-18 m^3/s = 1.1e-15 of the rate
    assert np.abs(operator.total_inflow() - operator.outflow).max() <= 1e-13 * RATE
    # random pressures: fluxes go every way (measured 3614 upwind links for 441 particles)
    assert operator.inflow.nnz > 3 * operator.pore_volume.size


@pytest.mark.parametrize("start", ["swc", "random"])
def test_steps_at_the_cfl_limit_keep_bounds_and_conserve_water(operator, start):
    derivative = rp.max_fractional_flow_derivative(COREY, WATER_VISCOSITY, OIL_VISCOSITY)
    dt, _ = stable_step(operator, derivative, 1.0)          # the limit itself, cfl = 1
    n = operator.pore_volume.size
    low, high = COREY.swc, 1.0 - COREY.sor
    saturation = np.full(n, low) if start == "swc" else \
        np.random.default_rng(11).uniform(low, high, n)
    total_pore_volume = operator.pore_volume.sum()
    worst_bound = worst_balance = 0.0
    for _ in range(400):
        f = fraction(saturation)
        new = advance(operator, saturation, f, dt)
        change = operator.pore_volume @ (new - saturation)
        expected = dt * (operator.water_source.sum() - operator.external_outflow @ f)
        worst_balance = max(worst_balance, abs(change - expected) / total_pore_volume)
        worst_bound = max(worst_bound, low - new.min(), new.max() - high)
        saturation = new
    print(f"{start}: bound excess {worst_bound:.2e}, water balance {worst_balance:.2e} of PV")
    # measured: never outside the bounds (excess 0), balance 2.7e-18 and 4.7e-18 of the PV
    assert worst_bound <= BOUND
    assert worst_balance <= 1e-14
    # the flood really moved: the injector's particle is near 1 - sor
    assert saturation.max() > high - 0.05


def test_three_times_the_limit_overshoots(operator):
    derivative = rp.max_fractional_flow_derivative(COREY, WATER_VISCOSITY, OIL_VISCOSITY)
    dt, particle = stable_step(operator, derivative, 1.0)
    saturation = np.full(operator.pore_volume.size, COREY.swc)
    f = fraction(saturation)
    at_limit = advance(operator, saturation, f, dt)
    beyond = advance(operator, saturation, f, 3.0 * dt)
    high = 1.0 - COREY.sor
    # measured: at the limit max S = 0.426 (= swc + 1/max f'); at 3x max S = 1.078
    assert at_limit.max() <= high
    assert beyond.max() > high + 0.1
    assert int(np.argmax(beyond)) == particle     # the particle that sets the limit


@pytest.mark.parametrize("factor, inside", [(1.0, True), (1.1, False)])
def test_the_limit_is_sharp_for_a_linear_fractional_flow(operator, factor, inside):
    """f = (S - swc)/(1 - swc - sor): the limiting particle at swc fed only by water."""
    linear = CoreyRelPerm(0.2, 0.2, 1.0, 1.0)
    derivative = rp.max_fractional_flow_derivative(linear, 1e-3, 1e-3)
    assert derivative == pytest.approx(1.0 / 0.6, rel=1e-12)
    dt, particle = stable_step(operator, derivative, 1.0)
    saturation = np.full(operator.pore_volume.size, linear.swc)
    row = slice(operator.inflow.indptr[particle], operator.inflow.indptr[particle + 1])
    saturation[operator.inflow.indices[row]] = 1.0 - linear.sor    # every upwind neighbour swept
    new = advance(operator, saturation, fraction(saturation, linear, 1e-3, 1e-3), factor * dt)
    excess = new[particle] - (1.0 - linear.sor)
    # S_new = swc + factor * (1 - swc - sor): measured excess 0.0 (up to 1e-16) and 0.06
    if inside:
        assert abs(excess) <= 1e-12
    else:
        assert excess == pytest.approx((factor - 1.0) * 0.6, rel=1e-9)
