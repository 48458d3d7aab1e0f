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

from .flux_recovery import recover_phase_fluxes
from .linear_solvers import LinearSolverError
from .phase_transport import advance_phases, phase_operator
from .pressure_step import solve_pressure_step, well_rates
from .pressure_terms import PressureTerms
from .transport import advance, cfl_rates, implicit_set, transport_operator
from .wells import BHP, INJECTOR

MAX_UPWIND_SOLVES = 4
"""Phase form, first pressure update (no previous pressure): solves until the upwind
particles of the phase operators agree with the potentials of the solution. Later
updates take the directions of the previous solution (lagged, one solve)."""

CORRECTION_SPREAD = 1e-9
"""Share of the largest pressure change given to every particle by the volume correction of a
closed compressible reservoir (see _conserve_mass)."""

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


@dataclass
class PressureSolution:
    """One solved pressure update: the step result, balanced well rates (W,) [m^3/s], the
    relative correction they needed, and for a compressible step its length [s] and
    dp/dt (N,) [Pa/s] (else None)."""

    result: object
    rates: np.ndarray
    correction: float
    length: float | None = None
    pressure_rate: np.ndarray | None = None


def solve_pressure(setup, state, consistent=False):
    """:class:`PressureSolution` at the state's saturation (and pressure, if compressible).

    consistent: in phase form, iterate the upwind directions until the solution agrees
    with them (always at the first update); otherwise they are those of the last solution.
    """
    effects = setup.effects
    lam_w, lam_o = setup.mobilities(state.saturation)
    length = _pressure_step_length(setup, state) if effects.compressibility else None
    source = np.zeros(setup.cloud.n_particles)
    directions = state.pressure
    for _ in range(MAX_UPWIND_SOLVES):
        terms = PressureTerms(setup, state.saturation, lam_w, lam_o, state.pressure, length,
                              previous_pressure=directions)
        result = solve_pressure_step(terms, setup.wells, setup.bulk_volume, source,
                                     setup.pressure_solver, effects.pressure_dependence)
        if not np.all(np.isfinite(result.pressure)):
            raise FloatingPointError("the pressure solution is not finite")
        if not terms.phase_form or (state.pressure is not None and not consistent) or \
                terms.same_upwinding(result.pressure):
            break
        state.pressure_solves += result.solves
        directions = result.pressure
    state.pressure_solves += result.solves
    state.nonlinear_iterations += result.nonlinear_iterations
    state.step_nonlinear_iterations = result.nonlinear_iterations
    if effects.compressibility is not None:
        pressure_rate, correction = _conserve_mass(setup, terms, result, state.pressure, length)
        return PressureSolution(result, result.well_rates, correction, length, pressure_rate)
    rates, correction = _balanced_rates(setup, result.well_rates)
    return PressureSolution(result, rates, correction)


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


@dataclass
class PressureReport:
    """What a report of the pressure-only mode knows (no transport operator)."""

    pressure: np.ndarray
    well_rates: np.ndarray
    well_bhp: np.ndarray
    balance_correction: float
    operator: object = None
    limiting_effect: str = "report"


def run_pressure_only(setup, state, on_report):
    """Mode "pressure": pressure solves only, no fluxes and no transport.

    Incompressible: one solve at the initial saturation, one report. Compressible: the
    pressure diffuses by backward-Euler steps of ``numerics.pressure_interval`` (cut at the
    report times) from the initial pressure, reported at t = 0 and every report time.
    """
    if setup.effects.compressibility is None:
        solution = solve_pressure(setup, state, consistent=True)
        state.pressure = solution.result.pressure
        on_report(state, _pressure_report(solution))
        return state
    solution = None
    at_wells = np.array([state.pressure[w.particle] for w in setup.wells])
    on_report(state, PressureReport(state.pressure, np.zeros(len(setup.wells)), at_wells, 0.0))
    end, every = setup.case.schedule.end, setup.case.schedule.report_every
    while state.time < end * (1 - 1e-12):
        solution = solve_pressure(setup, state)
        state.time = min(state.time + solution.length, end)
        state.pressure = solution.result.pressure
        at_report = abs(state.time / every - np.rint(state.time / every)) < 1e-9
        if at_report or state.time >= end * (1 - 1e-12):
            on_report(state, _pressure_report(solution))
    return state


def _pressure_report(solution):
    result = solution.result
    return PressureReport(result.pressure, solution.rates, result.well_bhp, solution.correction)


def _interval(setup, state, result, fluxes, external, water_expansion, rates, correction):
    """The :class:`Interval` of a pressure solution: transport operator and step limit."""
    water_source, total_source, outflow = external
    derivative, cfl = setup.max_fractional_flow_derivative, setup.case.numerics.cfl
    implicit = np.zeros(0, dtype=np.int64)
    context = psi = None
    if setup.effects.phase_form:
        operator = phase_operator(setup.pairs, fluxes.flux, water_source, total_source, outflow,
                                  setup.pore_volume, water_expansion)
        context = setup.step_context(state.saturation)
        shift_w, shift_o = setup.effects.potential_shifts(state.saturation)
        psi = None if setup.effects.capillarity else shift_w - shift_o
    else:
        operator = transport_operator(fluxes.flux, water_source, total_source, outflow,
                                      setup.pore_volume, water_expansion)
    advection = cfl_rates(operator, derivative) if not setup.effects.phase_form else \
        np.maximum(operator.total_inflow(), 0.0) * derivative / setup.pore_volume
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


def _pressure_step_length(setup, state):
    """Backward-Euler step [s] of a compressible pressure update: the pressure interval,
    cut at the next report time and the end (reports in PVI stop the transport earlier)."""
    schedule = setup.case.schedule
    length = setup.case.numerics.pressure_interval
    if schedule.report_every:
        k = np.floor(state.time / schedule.report_every + 1e-9) + 1
        length = min(length, k * schedule.report_every - state.time)
    if schedule.end:
        length = min(length, schedule.end - state.time)
    return max(length, setup.case.numerics.min_step)


def _conserve_mass(setup, terms, result, old_pressure, length):
    """(dp/dt (N,) [Pa/s], relative correction): correct the pressure change so the volume
    taken up by compression equals the net inflow exactly.

    The meshless operator is not a flux form, so sum_I V_I (S p)_I is not exactly zero and
    the solved pressure gains or loses a little volume. Without a prescribed pressure the
    change is corrected by delta_I = eps w_I, w_I = |dp_I| + CORRECTION_SPREAD max|dp|: the
    correction goes where the pressure moves (a far corner that has not felt the well yet
    is left alone) and eps is fixed by the exact balance, BHP well rates following.
    """
    if setup.fixed_pressure.any():
        return (result.pressure - old_pressure) / length, 0.0
    capacity = setup.bulk_volume * terms.accumulation     # [m^3/(Pa s)]
    mobility = terms.total_mobility if result.factor is None else \
        terms.total_mobility * result.factor
    change = result.pressure - old_pressure
    weight = np.abs(change) + CORRECTION_SPREAD * np.abs(change).max() + 1e-300
    bhp_response = sum(w.index * mobility[w.particle] * weight[w.particle]
                       for w in setup.wells if w.control == BHP)
    inflow = result.well_rates.sum() + setup.face_inflow.sum()
    imbalance = inflow - capacity @ change
    result.pressure = result.pressure + imbalance / (capacity @ weight + bhp_response) * weight
    result.well_rates, result.well_bhp = well_rates(setup.wells, result.pressure, mobility)
    scale = max(abs(inflow), float(np.abs(capacity * change).sum()), 1e-300)
    return (result.pressure - old_pressure) / length, float(abs(imbalance) / scale)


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
    max_step = numerics.max_step or np.inf
    low, high = saturation_bounds(setup)
    varying = setup.effects.capillarity is not None
    while state.time < target_time:
        stable, name = interval.stable_step, interval.limiting_effect
        if varying:
            stable, _, name = step_limit(setup, interval, state.saturation)
        dt = min(stable, max_step, target_time - state.time)
        explicit_fraction = setup.fractional_flow(state.saturation)
        while True:
            fraction = explicit_fraction.copy()
            saturation = _advance(setup, interval, state.saturation, fraction, dt)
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
            ("max_step" if dt >= max_step * (1 - 1e-12) else "report")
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


def _advance(setup, interval, saturation, fraction, dt):
    """One sub-step dt [s]: phase-potential upwinding with gravity or capillarity, else the
    total-flux upwind operator (with its local implicit particles)."""
    if not setup.effects.phase_form:
        return advance(interval.operator, saturation, fraction, dt, interval.implicit,
                       setup.fraction_table)
    lam_w, lam_o = setup.mobilities(saturation)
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
    return restored
