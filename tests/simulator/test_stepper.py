"""The IMPES stepper (resim.simulator.stepper): pressure update, transport to a target, report times,
water balance and PVI bookkeeping, on coarse versions of the shipped cases."""

from pathlib import Path

import numpy as np
import pytest

from resim.fluids.relperm import CoreyRelPerm
from resim.scene.reader import load_case
from resim.simulator import stepper
from resim.simulator.records import water_balance
from resim.simulator.schedule import pvi
from resim.simulator.setup import BOUND_TOLERANCE, build_setup
from resim.simulator.state import initial_state
from resim.simulator.transport.upwind import advance
from resim.simulator.wells import WellControl

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"

DAY = 86400.0


def coarse(name, spacing, **numerics):
    case = load_case(CASES_DIR / f"{name}.toml")
    case.particles.spacing = spacing
    for key, value in numerics.items():
        setattr(case.numerics, key, value)
    return case


CASES = {"quarter_five_spot": 40.0, "five_spot_anisotropic": 40.0, "buckley_leverett": 5.0,
         "inclusion_low_perm": 40.0}


@pytest.fixture(scope="module", params=list(CASES))
def setup_and_interval(request):
    setup = build_setup(coarse(request.param, CASES[request.param]))
    state = initial_state(setup)
    return setup, state, stepper.pressure_interval(setup, state)


def test_pressure_update_gives_a_balanced_transport_operator(setup_and_interval):
    setup, state, interval = setup_and_interval
    operator = interval.transport.operator
    throughput = operator.outflow.max()
    # every particle passes on what it receives; measured <= 4.3e-15 of the largest throughput
    assert np.abs(operator.total_inflow() - operator.outflow).max() <= 1e-12 * throughput
    # globally: what enters from outside leaves to outside
    entering, leaving = operator.total_source.sum(), operator.external_outflow.sum()
    assert entering == pytest.approx(leaving, rel=1e-12)
    assert interval.injection_rate > 0
    assert np.isfinite(interval.stable_step) and interval.stable_step > 0


def test_well_rates_balance_the_injection(setup_and_interval):
    setup, state, interval = setup_and_interval
    if setup.fixed_pressure.any():      # buckley_leverett: the outlet face takes the injection
        assert not setup.wells
        assert interval.transport.external_outflow.sum() == pytest.approx(
            setup.face_inflow.sum(), rel=1e-12)
        assert interval.injection_rate == pytest.approx(60.0 / DAY, rel=1e-12)
        return
    assert abs(interval.well_rates.sum()) <= 1e-12 * np.abs(interval.well_rates).max()
    injected = sum(rate for well, rate in zip(setup.wells, interval.well_rates)
                   if well.is_injector)
    assert interval.injection_rate == pytest.approx(injected, rel=1e-14)
    # the BHP producers absorbed the meshless operator's imbalance at t = 0, 40 m: measured
    # 1.1e-13 (quarter five-spot), 3.0e-2 (anisotropic five-spot), 4.7e-14 (inclusion)
    assert 0.0 <= interval.balance_correction < 0.3


def test_transport_reaches_its_target_exactly_and_conserves_water(setup_and_interval):
    setup, state, interval = setup_and_interval
    state = state.copy()
    target = 20 * interval.stable_step
    threshold = setup.case.numerics.saturation_change
    setup.case.numerics.saturation_change = 1.0     # no early return for a pressure update
    try:
        reached = stepper.advance_to(setup, state, interval, target, stepper.Timers())
    finally:
        setup.case.numerics.saturation_change = threshold
    assert reached and state.time == target
    if interval.transport.local_cfl:
        # each step at the local limit of its start, never below max f_w''s (measured 16
        # steps on the quarter five-spot, where max f_w' takes 20)
        fixed = setup.case.numerics.cfl * interval.transport.cfl_factor / \
            interval.transport.advection_rates.max()
        assert 1 <= state.steps <= np.ceil(target / fixed * (1 + 1e-12)) + 1
    else:
        assert state.steps in (20, 21)      # 20 steps, plus a round-off remainder at most
    assert state.water_injected == pytest.approx(target * interval.injection_rate, rel=1e-13)
    # measured |balance| <= 1.1e-16 of the pore volume
    assert abs(water_balance(setup, state)) <= 1e-13 * setup.total_pore_volume
    assert pvi(setup, state) == state.water_injected / setup.total_pore_volume


def test_saturation_threshold_hands_back_for_a_pressure_update(setup_and_interval):
    setup, state, interval = setup_and_interval
    state = state.copy()
    threshold = setup.case.numerics.saturation_change
    reached = stepper.advance_to(setup, state, interval, 1e6 * interval.stable_step, stepper.Timers())
    assert not reached
    change = np.abs(state.saturation - interval.start_saturation).max()
    assert change > threshold
    assert state.steps >= 1


def record_reports(case):
    setup = build_setup(case)
    reports = []
    controls = []

    def on_report(state, interval):
        reports.append((state.time, pvi(setup, state),
                        water_balance(setup, state) / setup.total_pore_volume))
        controls.append(state.controls.copy())

    stepper.run_intervals(setup, initial_state(setup), on_report, stepper.Timers())
    record_reports.controls = np.array(controls)
    return setup, np.array(reports)


def test_reports_land_on_the_pvi_grid():
    case = coarse("quarter_five_spot", 40.0)
    case.schedule.end_pvi, case.schedule.report_every_pvi = 0.2, 0.05
    setup, reports = record_reports(case)
    assert np.allclose(reports[:, 1], [0.0, 0.05, 0.1, 0.15, 0.2], rtol=0, atol=1e-12)
    assert np.all(np.diff(reports[:, 0]) > 0)
    assert np.abs(reports[:, 2]).max() <= 1e-12        # measured 2e-16


def test_reports_land_on_the_time_grid():
    case = coarse("quarter_five_spot", 40.0)
    case.schedule.end_pvi = case.schedule.report_every_pvi = None
    case.schedule.end, case.schedule.report_every = 100 * DAY, 25 * DAY
    setup, reports = record_reports(case)
    assert np.array_equal(reports[:, 0], DAY * np.array([0.0, 25.0, 50.0, 75.0, 100.0]))
    assert np.all(record_reports.controls[:, 0] == WellControl.RATE)   # the injector kept its rate
    rate = 200.0 / DAY
    assert reports[-1, 1] == pytest.approx(100 * DAY * rate / setup.total_pore_volume, rel=1e-12)


def test_end_pvi_without_injection_is_an_error():
    case = coarse("buckley_leverett", 5.0)
    case.boundary = [face for face in case.boundary if face.type == "pressure"]
    case.wells = []
    with pytest.raises(ValueError, match="injects no water"):   # refused before any work
        record_reports(case)


def test_a_fully_swept_reservoir_stays_at_the_upper_bound():
    """Water injected into a reservoir at S = 1 - sor everywhere must leave it there.

    Piston-like curves (linear, swc = sor = 0), equal viscosities, quarter five-spot on a
    10 m vertex lattice (3721 particles, where the flux recovery is solved iteratively).
    With f = 1 everywhere the upwind update adds (inflow - outflow) dt / PV per step, so
    the recovered fluxes must balance far better than the bound tolerance over a run's
    worth of steps (1 PVI is about 1900 steps of this interval).
    """
    case = coarse("quarter_five_spot", 10.0)
    case.particles.layout = "vertex"
    case.relperm = CoreyRelPerm(0.0, 0.0, 1.0, 1.0, 1.0, 1.0)
    case.fluid.oil.viscosity = case.fluid.water.viscosity
    case.initial.water_saturation = 0.0
    setup = build_setup(case)
    interval = stepper.pressure_interval(setup, initial_state(setup))
    operator = interval.transport.operator
    # each particle balances to round-off of its own throughput: measured 8.3e-16
    own = np.abs(operator.total_inflow() - operator.outflow) / operator.outflow
    assert own.max() <= 1e-13
    saturation = np.ones(setup.cloud.n_particles)
    steps = int(setup.total_pore_volume / (interval.injection_rate * interval.stable_step))
    for _ in range(steps):
        saturation = advance(operator, saturation, setup.fractional_flow(saturation),
                             interval.stable_step, interval.transport.implicit,
                             setup.mobility.fractional_flow_table)
    excess = saturation.max() - 1.0
    print(f"{steps} steps: max S - 1 = {excess:.3e} at particle {int(np.argmax(saturation))}")
    # measured 4.2e-13 (particle 124). Regression: at commit 9f6442e it was 2.4e-9 at particle
    # 62 ([10, 10] m, next to the injector): the recovered fluxes balanced each particle only
    # to ~1.4e-12 of its throughput (gmres-amg, RECOVERY_TOLERANCE relative to the whole
    # right-hand side), a drift of 1.3e-12 per step that passed BOUND_TOLERANCE after ~80 steps
    assert excess <= BOUND_TOLERANCE
    assert saturation.min() >= 1.0 - BOUND_TOLERANCE      # measured 1 - 3.3e-16
