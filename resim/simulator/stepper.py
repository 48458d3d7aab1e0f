"""The IMPES time stepper: pressure update -> conservative fluxes -> explicit transport.

One *interval* starts with a pressure update at the current saturation (wells,
controls and the active effects: :mod:`resim.pressure_solution`), recovers
antisymmetric balanced pair fluxes (:mod:`resim.flux_recovery`) and then advances
the saturation by explicit upwind sub-steps (:mod:`resim.transport`, or
phase-potential upwinding with gravity or capillarity: :mod:`resim.phase_transport`)
under the step limit of every active effect, until the next report time, the end,
the pressure interval (a compressible step's end), or a saturation change above
the threshold. Report times (in time or in PVI) are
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

from .fluxes import recover_phase_fluxes
from ..pressure.linear_solvers import LinearSolverError
from .phase_transport import advance_phases, phase_operator
from .pressure_solution import solve_pressure
from .transport import advance, cfl_rates, implicit_set, transport_operator
from .wells import INJECTOR

ADVECTION = "advection"
"""Name of the CFL limit of the total-flux advection (the effects' limits carry their names)."""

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
    water_released: float = 0.0   # by expansion and pore compaction (compressible) [m^3]
    pressure: np.ndarray | None = None
    oil_produced: float = 0.0
    steps: int = 0
    pressure_solves: int = 0
    nonlinear_iterations: int = 0
    reports: int = 0
    step_nonlinear_iterations: int = 0
    limit_counts: dict = field(default_factory=dict)

    def copy(self):
        return replace(self, saturation=self.saturation.copy(),
                       well_cumulative_water=self.well_cumulative_water.copy(),
                       well_cumulative_oil=self.well_cumulative_oil.copy(),
                       pressure=None if self.pressure is None else self.pressure.copy(),
                       limit_counts=dict(self.limit_counts))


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
    advection_rate: np.ndarray   # (N,) CFL rate of the total-flux advection [1/s]
    limiting_effect: str = ADVECTION
    end_time: float = np.inf     # a compressible interval's planned end [s]
    start_pressure: np.ndarray | None = None
    pressure_rate: np.ndarray | None = None   # (N,) dp/dt over a compressible interval [Pa/s]
    step_context: object = None  # what the effects' step limits use (phase form)
    potential_difference: object = None       # psi = Phi_o - Phi_w (N,) or None


@dataclass
class Timers:
    pressure: float = 0.0
    transport: float = 0.0
    output: float = 0.0
    failures: list = field(default_factory=list)


def initial_state(setup):
    n_wells = len(setup.wells)
    state = State(0.0, setup.initial_saturation.copy(), np.zeros(n_wells), np.zeros(n_wells))
    if setup.effects.compressibility is not None:
        state.pressure = setup.initial_pressure.copy()
    return state


def pressure_update(setup, state, consistent=False):
    """Solve pressure at the state's saturation and build the transport operator.

    consistent: self-consistent upwind directions of the phase form (at report times, so
    that a restart from a report reproduces the continuous run).
    """
    effects = setup.effects
    solution = solve_pressure(setup, state, consistent)
    result, rates, pressure_rate = solution.result, solution.rates, solution.pressure_rate
    fraction = setup.fractional_flow(state.saturation)
    water_source, total_source, outflow = _external_terms(setup, rates, fraction)
    net_outflow = total_source - outflow
    water_expansion = None
    if pressure_rate is not None:
        net_outflow = net_outflow - effects.compressibility.total_expansion(
            setup.pore_volume, state.saturation, pressure_rate)
        water_expansion = effects.compressibility.water_expansion(setup.pore_volume, pressure_rate)
    fluxes = recover_phase_fluxes(result.assembled.pieces, result.pressure, setup.bulk_volume,
                                  net_outflow, setup.fixed_pressure, setup.recovery_solver)
    water_source, total_source, outflow = _outlet_terms(setup, fluxes, water_source,
                                                        total_source, outflow)
    interval = _interval(setup, state, result, fluxes, (water_source, total_source, outflow),
                         water_expansion, rates, solution.correction)
    if pressure_rate is not None:
        interval.end_time = state.time + solution.length
        interval.start_pressure = state.pressure.copy()
        interval.pressure_rate = pressure_rate
    else:
        state.pressure = result.pressure
    return interval


def _interval(setup, state, result, fluxes, external, water_expansion, rates, correction):
    """The :class:`Interval` of a pressure solution: transport operator and step limit."""
    water_source, total_source, outflow = external
    derivative, cfl = setup.max_fractional_flow_derivative, setup.case.numerics.cfl
    implicit = np.zeros(0, dtype=np.int64)
    context = psi = None
    if setup.effects.phase_form:
        pairs = setup.pairs if result.factor is None else setup.pairs.scaled(result.factor)
        operator = phase_operator(pairs, fluxes.flux, water_source, total_source, outflow,
                                  setup.pore_volume, water_expansion)
        context = setup.step_context(state.saturation, pairs)
        shift_w, shift_o = setup.effects.potential_shifts(state.saturation)
        psi = None if setup.effects.capillarity else shift_w - shift_o
        through = operator.total_inflow()
        if water_expansion is not None:          # an expanding particle sends out more
            through = np.maximum(through, operator.total_outflow())
        advection = through * derivative / setup.pore_volume
    else:
        operator = transport_operator(fluxes.flux, water_source, total_source, outflow,
                                      setup.pore_volume, water_expansion)
        advection = cfl_rates(operator, derivative)
    if setup.case.numerics.transport == "local-implicit" and not setup.effects.phase_form:
        implicit = implicit_set(operator, derivative, result.pressure)
        advection = advection.copy()
        advection[implicit] = 0.0
    interval = Interval(result.pressure, rates, result.well_bhp, operator,
                        float(water_source.sum()), np.inf, 0, state.saturation.copy(),
                        state.time, correction, implicit, advection, step_context=context,
                        potential_difference=psi)
    interval.stable_step, interval.limiting_particle, interval.limiting_effect = \
        step_limit(setup, interval, state.saturation)
    return interval


def step_limit(setup, interval, saturation):
    """(stable step [s], limiting particle, limiting effect name) at ``saturation`` (N,).

    The step obeys cfl / (sum of every active limit's rate) at every particle; the name is
    that of the largest share at the limiting particle.
    """
    rates = {ADVECTION: interval.advection_rate}
    context = interval.step_context
    if context is not None:
        context.saturation = saturation
        for effect in setup.effects.stepping_effects():
            rates[effect.name] = effect.step_rates(context)
    total = sum(rates.values())
    particle = int(np.argmax(total))
    if not total[particle] > 0:
        return np.inf, particle, ADVECTION
    name = max(rates, key=lambda key: rates[key][particle])
    return setup.case.numerics.cfl / total[particle], particle, name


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
    max_step = numerics.max_step or np.inf
    low, high = saturation_bounds(setup)
    varying = setup.effects.capillarity is not None
    while state.time < target_time:
        stable, name = interval.stable_step, interval.limiting_effect
        if varying:
            stable, _, name = step_limit(setup, interval, state.saturation)
            interval.limiting_effect = name
        dt = min(stable, max_step, target_time - state.time)
        mobilities = setup.mobilities(state.saturation)
        explicit_fraction = mobilities[0] / (mobilities[0] + mobilities[1])
        while True:
            fraction = explicit_fraction.copy()
            saturation = _advance(setup, interval, state.saturation, mobilities, fraction, dt)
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
        limited = name if dt >= stable * (1 - 1e-12) else \
            ("max_step" if dt >= max_step * (1 - 1e-12) else
             "pressure step" if target_time >= interval.end_time else "report")
        state.limit_counts[limited] = state.limit_counts.get(limited, 0) + 1
        _accumulate(setup, state, interval, fraction, dt, _expanded_at(interval, state, saturation))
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


def saturation_bounds(setup):
    """(low, high) accepted water saturations: [S_wc, 1 - S_or] to BOUND_TOLERANCE; [0, 1] when
    compressible (expansion of the connate water moves S_w past S_wc legitimately)."""
    if setup.effects.compressibility is not None:
        return -BOUND_TOLERANCE, 1.0 + BOUND_TOLERANCE
    return setup.relperm.swc - BOUND_TOLERANCE, 1.0 - setup.relperm.sor + BOUND_TOLERANCE


def _advance(setup, interval, saturation, mobilities, fraction, dt):
    """One sub-step dt [s] from ``saturation`` with its (lambda_w, lambda_o) and f_w (N,):
    phase-potential upwinding with gravity or capillarity, else the total-flux upwind
    operator (with its local implicit particles)."""
    if not setup.effects.phase_form:
        return advance(interval.operator, saturation, fraction, dt, interval.implicit,
                       setup.fraction_table)
    lam_w, lam_o = mobilities
    psi = interval.potential_difference
    if psi is None:
        shift_w, shift_o = setup.effects.potential_shifts(saturation)
        psi = shift_w - shift_o
    return advance_phases(interval.operator, saturation, lam_w, lam_o, psi, fraction, dt)


def _expanded_at(interval, state, new_saturation):
    """The saturations the expansion term of a sub-step used: the old one, the new one at
    the implicit particles (None when incompressible)."""
    if interval.operator.expansion is None:
        return None
    used = state.saturation.copy()
    used[interval.implicit] = new_saturation[interval.implicit]
    return used


def _accumulate(setup, state, interval, fraction, dt, expanded=None):
    """Cumulative volumes over one sub-step dt [s]; expanded (N,): the saturations of the
    expansion term (compressible runs)."""
    operator = interval.operator
    state.water_injected += dt * interval.injection_rate
    produced = operator.external_outflow * fraction
    state.water_produced += dt * produced.sum()
    state.oil_produced += dt * (operator.external_outflow * (1.0 - fraction)).sum()
    if operator.expansion is not None:
        state.water_released -= dt * float(operator.expansion @ expanded)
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
    """Injected + released by expansion - produced - change in place [m^3]."""
    in_place = setup.pore_volume @ (state.saturation - setup.initial_saturation)
    return state.water_injected + state.water_released - state.water_produced - in_place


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
    interval = pressure_update(setup, state, consistent=True)
    timers.pressure += clock.perf_counter() - start
    if state.reports == 0:
        on_report(state, interval)
    while True:
        target, is_end = next_target(setup, state, interval)
        saved = state.copy()
        limit = np.inf
        while True:
            start = clock.perf_counter()
            reached = transport(setup, state, interval,
                                min(target, saved.time + limit, interval.end_time), timers)
            timers.transport += clock.perf_counter() - start
            reached = reached and state.time >= target
            _interpolate_pressure(state, interval)
            try:
                start = clock.perf_counter()
                interval = pressure_update(setup, state, consistent=reached)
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


def _interpolate_pressure(state, interval):
    """A compressible interval ends where the transport stopped: p = p_n + (t - t_n) dp/dt."""
    if interval.pressure_rate is not None:
        state.pressure = interval.start_pressure + \
            (state.time - interval.start_time) * interval.pressure_rate


def _restore(state, saved):
    restored = saved.copy()
    restored.steps, restored.pressure_solves = state.steps, state.pressure_solves
    restored.nonlinear_iterations = state.nonlinear_iterations   # work done, kept
    return restored
