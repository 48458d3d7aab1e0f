"""The IMPES time stepper: pressure update -> conservative fluxes -> explicit transport.

One *interval* starts with a pressure update at the current saturation (wells
and their controls, :mod:`resim.pressure_step`), recovers antisymmetric
balanced pair fluxes (:mod:`resim.flux_recovery`) and then advances the
saturation by explicit upwind sub-steps (:mod:`resim.transport`) under the CFL
limit, until the next report time, the end, the pressure interval, or a
saturation change above the threshold. Report times (in time or in PVI) are
hit exactly, and the pressure is always updated at a report time, so a run
restarted from its output continues exactly like the continuous run.

A failed sub-step (non-finite or out-of-bounds saturation) is retried with
half the step and logged with the limiting particle; a failed pressure update
sends the run back to the start of the interval with half its length. Below
``numerics.min_step`` the run stops with :class:`SimulationError`, after the
records already written.
"""

import logging
import time as clock
from dataclasses import dataclass, field, replace

import numpy as np

from .flux_recovery import recover_fluxes
from .linear_solvers import LinearSolverError
from .pressure_step import solve_pressure_step
from .transport import advance, explicit_step, implicit_set, stable_step, transport_operator
from .wells import BHP, INJECTOR

log = logging.getLogger("resim")

BOUND_TOLERANCE = 1e-10
"""Saturations must stay within [S_wc, 1 - S_or] to this."""


class SimulationError(RuntimeError):
    """The run cannot continue (step below the minimum); what was reported is kept."""


@dataclass
class State:
    """The simulation state at a time (arrays (N,) or (W,)); volumes in m^3."""

    time: float
    saturation: np.ndarray
    well_cumulative_water: np.ndarray
    well_cumulative_oil: np.ndarray
    water_injected: float = 0.0
    water_produced: float = 0.0
    oil_produced: float = 0.0
    steps: int = 0
    pressure_solves: int = 0
    nonlinear_iterations: int = 0
    reports: int = 0

    def copy(self):
        return replace(self, saturation=self.saturation.copy(),
                       well_cumulative_water=self.well_cumulative_water.copy(),
                       well_cumulative_oil=self.well_cumulative_oil.copy())


@dataclass
class Interval:
    """What one pressure update fixes for the transport sub-steps."""

    pressure: np.ndarray
    well_rates: np.ndarray       # (W,) [m^3/s], + into the reservoir
    well_bhp: np.ndarray         # (W,) [Pa]
    operator: object
    injection_rate: float        # total water entering from outside [m^3/s]
    stable_step: float
    limiting_particle: int
    start_saturation: np.ndarray
    start_time: float
    balance_correction: float    # relative rate imbalance absorbed by the BHP wells
    implicit: np.ndarray         # particles updated implicitly (local implicit step)


@dataclass
class Timers:
    pressure: float = 0.0
    transport: float = 0.0
    output: float = 0.0
    failures: list = field(default_factory=list)


def initial_state(setup):
    n_wells = len(setup.wells)
    return State(0.0, setup.initial_saturation.copy(), np.zeros(n_wells), np.zeros(n_wells))


def pressure_update(setup, state):
    """Solve pressure at the state's saturation and build the transport operator."""
    lam_w, lam_o = setup.mobilities(state.saturation)
    total = lam_w + lam_o
    tensor = total[:, None, None] * setup.permeability
    source = np.zeros(setup.cloud.n_particles)
    result = solve_pressure_step(setup.system, tensor, total, setup.wells, setup.bulk_volume,
                                 source, setup.pressure_solver, setup.case.pressure_dependence)
    if not np.all(np.isfinite(result.pressure)):
        raise FloatingPointError("the pressure solution is not finite")
    rates, correction = _balanced_rates(setup, result.well_rates)
    fraction = setup.fractional_flow(state.saturation)
    water_source, total_source, outflow = _external_terms(setup, rates, fraction)
    fluxes = recover_fluxes(result.matrix, result.pressure, setup.bulk_volume,
                            total_source - outflow, setup.fixed_pressure,
                            setup.recovery_solver)
    water_source, total_source, outflow = _outlet_terms(setup, fluxes, water_source,
                                                        total_source, outflow)
    operator = transport_operator(fluxes.flux, water_source, total_source, outflow,
                                  setup.pore_volume)
    derivative, cfl = setup.max_fractional_flow_derivative, setup.case.numerics.cfl
    if setup.case.numerics.transport == "local-implicit":
        implicit = implicit_set(operator, derivative, result.pressure)
        step, particle = explicit_step(operator, derivative, cfl, implicit)
    else:
        implicit = np.zeros(0, dtype=np.int64)
        step, particle = stable_step(operator, derivative, cfl)
    state.pressure_solves += result.solves
    state.nonlinear_iterations += result.nonlinear_iterations
    return Interval(result.pressure, rates, result.well_bhp, operator,
                    float(water_source.sum()), step, particle, state.saturation.copy(),
                    state.time, correction, implicit)


def _balanced_rates(setup, rates):
    """Rates whose sum balances the domain: the BHP wells absorb the discrete imbalance."""
    if setup.fixed_pressure.any():
        return rates, 0.0
    imbalance = rates.sum() + setup.face_inflow.sum()
    scale = np.abs(rates).sum() + setup.face_inflow.sum()
    free = np.array([w.control == BHP for w in setup.wells], dtype=bool) & (rates != 0)
    if not free.any() or scale == 0:
        return rates, 0.0
    adjusted = rates.copy()
    adjusted[free] -= imbalance * np.abs(rates[free]) / np.abs(rates[free]).sum()
    return adjusted, float(abs(imbalance) / scale)


def _external_terms(setup, rates, fraction):
    """(water source, total source, total outflow) (N,) [m^3/s] of wells and rate faces."""
    n = setup.cloud.n_particles
    water = setup.face_inflow.copy()
    total = setup.face_inflow.copy()
    outflow = np.zeros(n)
    for well, rate in zip(setup.wells, rates):
        i = well.particle
        if rate > 0:
            total[i] += rate
            water[i] += rate if well.kind == INJECTOR else rate * fraction[i]
        else:
            outflow[i] -= rate
    return water, total, outflow


def _outlet_terms(setup, fluxes, water, total, outflow):
    """Pressure-face particles take what the fluxes bring or draw."""
    fixed = setup.fixed_pressure
    if not fixed.any():
        return water, total, outflow
    net = fluxes.net_outflow()
    leaving = np.where(fixed, np.maximum(-net, 0.0), 0.0)
    entering = np.where(fixed, np.maximum(net, 0.0), 0.0)
    fraction = setup.fractional_flow(np.full(1, setup.outlet_saturation))[0]
    return water + entering * fraction, total + entering, outflow + leaving


def transport(setup, state, interval, target_time, timers):
    """Advance saturation to ``target_time`` [s] or until the saturation threshold is met.

    Returns True when the target was reached (False: a pressure update is due).
    """
    numerics = setup.case.numerics
    operator = interval.operator
    max_step = numerics.max_step or np.inf
    dt_stable = min(interval.stable_step, max_step)
    low, high = setup.relperm.swc - BOUND_TOLERANCE, 1.0 - setup.relperm.sor + BOUND_TOLERANCE
    while state.time < target_time:
        dt = min(dt_stable, target_time - state.time)
        explicit_fraction = setup.fractional_flow(state.saturation)
        while True:
            fraction = explicit_fraction.copy()
            saturation = advance(operator, state.saturation, fraction, dt, interval.implicit,
                                 setup.fraction_table)
            bad = ~np.isfinite(saturation) | (saturation < low) | (saturation > high)
            if not bad.any():
                break
            particle = int(np.flatnonzero(bad)[0])
            timers.failures.append((state.time, dt, particle))
            log.warning("transport step %.4g s at t = %.6g s failed at particle %d "
                        "(S = %.12g); retrying with half the step", dt, state.time, particle,
                        saturation[particle])
            dt *= 0.5
            if dt < numerics.min_step:
                raise SimulationError(
                    f"transport step fell below the minimum {numerics.min_step:g} s at "
                    f"t = {state.time:.6g} s; limiting particle {particle} at "
                    f"{setup.cloud.points[particle].tolist()}")
        _accumulate(setup, state, interval, fraction, dt)
        state.saturation = saturation
        state.time = state.time + dt if target_time - state.time > dt else target_time
        state.steps += 1
        change = np.abs(state.saturation - interval.start_saturation).max()
        if change > numerics.saturation_change and state.time < target_time:
            return False
        if numerics.pressure_interval and \
                state.time - interval.start_time >= numerics.pressure_interval and \
                state.time < target_time:
            return False
    return True


def _accumulate(setup, state, interval, fraction, dt):
    """Cumulative volumes over one sub-step dt [s]."""
    operator = interval.operator
    state.water_injected += dt * interval.injection_rate
    produced = operator.external_outflow * fraction
    state.water_produced += dt * produced.sum()
    state.oil_produced += dt * (operator.external_outflow * (1.0 - fraction)).sum()
    for k, (well, rate) in enumerate(zip(setup.wells, interval.well_rates)):
        if rate < 0:
            state.well_cumulative_water[k] += -rate * fraction[well.particle] * dt
            state.well_cumulative_oil[k] += -rate * (1.0 - fraction[well.particle]) * dt
        elif well.kind == INJECTOR:
            state.well_cumulative_water[k] -= rate * dt


def pvi(setup, state):
    """Pore volumes of water injected."""
    return state.water_injected / setup.total_pore_volume


def water_balance(setup, state):
    """Injected - produced - change in place [m^3]."""
    in_place = setup.pore_volume @ (state.saturation - setup.initial_saturation)
    return state.water_injected - state.water_produced - in_place


def next_target(setup, state, interval):
    """(time of the next report or of the end [s], True if it is the end)."""
    schedule = setup.case.schedule
    rate = interval.injection_rate
    candidates = []
    if schedule.report_every:
        k = np.floor(state.time / schedule.report_every + 1e-9) + 1
        candidates.append((k * schedule.report_every, False))
    if schedule.report_every_pvi and rate > 0:
        current = pvi(setup, state)
        k = np.floor(current / schedule.report_every_pvi + 1e-9) + 1
        candidates.append((state.time + (k * schedule.report_every_pvi - current) *
                           setup.total_pore_volume / rate, False))
    if schedule.end:
        candidates.append((schedule.end, True))
    if schedule.end_pvi:
        if rate <= 0:
            raise SimulationError("schedule.end_pvi needs water injection, but no water enters")
        candidates.append((state.time + (schedule.end_pvi - pvi(setup, state)) *
                           setup.total_pore_volume / rate, True))
    target, is_end = min(candidates, key=lambda c: (c[0], not c[1]))
    ends = [c for c in candidates if c[1]]
    if ends and abs(ends[0][0] - target) <= 1e-9 * max(target, 1.0):
        return ends[0][0], True
    return target, is_end


def run_intervals(setup, state, on_report, timers, progress=None):
    """Run from ``state`` to the end, calling ``on_report(state, interval)`` at each report."""
    start = clock.perf_counter()
    interval = pressure_update(setup, state)
    timers.pressure += clock.perf_counter() - start
    if state.reports == 0:
        on_report(state, interval)
    while True:
        target, is_end = next_target(setup, state, interval)
        saved = state.copy()
        limit = np.inf
        while True:
            start = clock.perf_counter()
            reached = transport(setup, state, interval, min(target, saved.time + limit), timers)
            timers.transport += clock.perf_counter() - start
            reached = reached and state.time >= target
            try:
                start = clock.perf_counter()
                interval = pressure_update(setup, state)
                timers.pressure += clock.perf_counter() - start
                break
            except (LinearSolverError, FloatingPointError, RuntimeError) as error:
                limit = 0.5 * (state.time - saved.time)
                timers.failures.append((state.time, limit, -1))
                log.warning("pressure update at t = %.6g s failed (%s); retrying the interval "
                            "with %.4g s", state.time, error, limit)
                if limit < setup.case.numerics.min_step:
                    raise SimulationError(f"pressure update failed at t = {state.time:.6g} s: "
                                          f"{error}") from error
                state = _restore(state, saved)
        if progress is not None:
            progress(state, interval)
        if reached:
            on_report(state, interval)
            if is_end:
                return state


def _restore(state, saved):
    restored = saved.copy()
    restored.steps, restored.pressure_solves = state.steps, state.pressure_solves
    return restored
