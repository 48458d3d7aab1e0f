"""The IMPES time stepper: the loop over intervals and its retries.

One *interval* starts with a pressure update at the current saturation
(:mod:`resim.simulator.pressure_update`), fixes the fluxes and the transport
(:mod:`resim.simulator.interval`) and then advances the saturation by explicit sub-steps
under the step limit of every active effect, until the total mobility has changed by more
than ``numerics.mobility_change`` (:func:`~resim.simulator.update_rules.mobility_change`:
relative, in the pore-volume weighted mean or as a well's rate feels it) or the saturation
by more than ``numerics.saturation_change`` at a particle since the update, or
``numerics.pressure_interval`` has passed.

Well events (:mod:`resim.simulator.events`) end an interval: the step before one lands on
its time, the events there are applied and the next pressure update has the new wells (a
report at that time follows the update, so it shows the wells after the events).

Reports force nothing: a report (or the end) that falls inside a sub-step is taken by a
second, shorter step from the same state to the report time with the same fluxes; the run
itself goes on with the full step. The saturations, cumulative volumes and well rates of a
run are therefore independent of its report cadence (to round-off). Every record carries the
state at the start of its interval, from which a restart re-solves the interval's pressure
and retraces its steps, so a restarted run continues like the continuous one (to the
pressure solve's tolerance).

A time-dependent (compressible) run is the exception: its pressure is a state advanced by
backward-Euler steps that end at report times, and its transport lands on them
(:func:`advance_to`); it restarts from the record itself.

A failed sub-step (non-finite or out-of-bounds saturation) is retried with half the step
and logged with the limiting particle; a failed pressure update sends the run back to the
start of the interval (the whole state, well controls included) with half its length, the
interval's pressure solved again there (its transport is let go before each update, whose
peak memory it would add to). Below ``numerics.min_step`` the run stops with
:class:`SimulationError`, after the records already written. The stepper is the only writer
of the :class:`~resim.simulator.state.State`.
"""

import logging
import time as clock
from dataclasses import dataclass, field

import numpy as np

from ..effects import StepLimit
from ..pressure.linear_solvers import LinearSolverError
from .errors import SimulationError
from .events import EventTimeline
from .freed_memory import release_freed_memory
from .interrupts import NEVER, RunInterrupted
from .interval import build_interval, step_limit
from .pressure_update import update_pressure
from .run_checks import check_wells
from .schedule import REPORT_TOLERANCE, end_time, next_target
from .update_rules import update_due
from .well_phases import phase_rates

log = logging.getLogger("resim")


@dataclass
class Timers:
    """Wall time [s] of the run's parts, the retried steps (time, step, particle) and the
    per-step well series of the run's own steps
    (:class:`~resim.simulator.records.WellSteps`, or None: not kept)."""

    pressure: float = 0.0
    transport: float = 0.0
    output: float = 0.0
    failures: list = field(default_factory=list)
    well_steps: object = None


def pressure_interval(setup, state, consistent=False):
    """Update the pressure at the state and return the next :class:`Interval`; writes the
    update's work counters, the controls it settled on and (when the pressure is not a
    time-dependent state) the pressure into ``state``."""
    start_state = state.copy()
    release_freed_memory()
    update = update_pressure(setup, state, consistent)
    interval = build_interval(setup, state, update)
    interval.start_state, interval.consistent = start_state, consistent
    check_wells(interval.wells, interval.well_rates, interval.well_bhp, state.time)
    state.pressure_solves += update.solves
    state.nonlinear_iterations += update.nonlinear_iterations
    state.step_nonlinear_iterations = update.step_nonlinear_iterations
    state.conservation_error = max(state.conservation_error, update.correction)
    state.controls = update.controls.copy()
    if not setup.effects.time_dependent:
        state.pressure = interval.pressure
    return interval


def run_intervals(setup, state, on_report, timers, progress=None, stops=NEVER, written=None,
                  timeline=None):
    """Run from ``state`` to the end, calling ``on_report(state, interval)`` at each report;
    returns the state at the end.

    stops: :class:`resim.simulator.interrupts.StopRequests`, checked after every sub-step and
    pressure update; the :class:`RunInterrupted` it raises carries the ``state`` reached and
    its ``interval`` (the pressure there, for a time-dependent run, at the state's time).
    written: a restart's time of its last record [s]: ``state`` is the start of that
    record's interval, retraced without writing the reports up to it.
    timeline: the :class:`~resim.simulator.events.EventTimeline` of the case's well events
    (default: made here); the state's ``events_fired`` says how many are in force.
    """
    timeline = EventTimeline(setup) if timeline is None else timeline
    try:
        if setup.effects.time_dependent:
            return _run_intervals(setup, state, on_report, timers, progress, stops, timeline)
        return _run_free(setup, state, on_report, timers, progress, stops, written, timeline)
    except RunInterrupted as stop:
        stop.state, stop.interval = stop.reached
        if stop.interval is not None and stop.interval.pressure_rate is not None:
            stop.state.pressure = stop.interval.pressure_at(stop.state.time)
        raise


def _run_intervals(setup, state, on_report, timers, progress, stops, timeline):
    """The loop of a time-dependent run, whose transport lands on the report times (and
    its pressure steps on the event times)."""
    timeline.fire(state)
    interval = _timed_interval(timeline.setup_at(state.events_fired), state, timers,
                               consistent=True)
    if state.reports == 0:
        _report(state, interval, on_report)
    while True:
        target, is_end = next_target(setup, state, interval.injection_rate)
        saved = state.copy()
        limit = np.inf
        while True:
            start = clock.perf_counter()
            reached = advance_to(setup, state, interval,
                                 min(target, saved.time + limit, interval.end_time), timers,
                                 stops)
            timers.transport += clock.perf_counter() - start
            reached = reached and state.time >= target
            if interval.pressure_rate is not None:
                state.pressure = interval.pressure_at(state.time)
            fired = timeline.fire(state)
            updated, limit = _next_interval(timeline.setup_at(state.events_fired), state,
                                            saved, timers, consistent=reached or bool(fired))
            if updated is not None:
                interval = updated
                break
            state = _retried(state, saved, timers)
        if progress is not None:
            progress(state, interval)
        if reached:
            _report(state, interval, on_report)
            if is_end:
                return state
        _check_stop(stops, state, interval)


def _run_free(setup, state, on_report, timers, progress, stops, written, timeline):
    """The loop of the module docstring whose steps no report shortens (and whose steps
    land on the event times)."""
    restart = written is not None
    timeline.fire(state)
    interval = _timed_interval(timeline.setup_at(state.events_fired), state, timers,
                               consistent=not restart or timeline.at_event(state.time))
    if state.reports == 0 and not restart:
        _report(state, interval, on_report)
    written = state.time if written is None else written
    while True:
        saved = state.copy()
        limit = np.inf
        while True:
            start, output = clock.perf_counter(), timers.output
            event = timeline.next_time(state.events_fired)
            final, written, due = _advance_free(setup, state, interval,
                                                min(saved.time + limit, event), timers, stops,
                                                on_report, written, event)
            timers.transport += clock.perf_counter() - start - (timers.output - output)
            if final is not None:
                return final
            fired = timeline.fire(state)
            interval.transport = None     # its memory goes to the update; rebuilt if it fails
            updated, limit = _next_interval(timeline.setup_at(state.events_fired), state,
                                            saved, timers, consistent=bool(fired))
            if updated is not None:
                interval = updated
                if due:             # the report at an event shows the wells after it
                    _report(state, interval, on_report)
                    written = state.time
                break
            start_state = interval.start_state    # the interval again, solved where it began
            interval = _timed_interval(timeline.setup_at(start_state.events_fired),
                                       start_state.copy(), timers, interval.consistent)
            state = _retried(state, saved, timers)
        if progress is not None:
            progress(state, interval)
        _check_stop(stops, state, interval)


def _retried(state, saved, timers):
    """The saved state to retry an interval from; its steps leave the well series."""
    if timers.well_steps is not None:
        timers.well_steps.discard_after(saved.time)
    return state.retried_from(saved)


def _timed_interval(setup, state, timers, consistent=False):
    start = clock.perf_counter()
    interval = pressure_interval(setup, state, consistent)
    timers.pressure += clock.perf_counter() - start
    return interval


def _next_interval(setup, state, saved, timers, consistent=False):
    """(the next interval, inf) after a pressure update at ``state``, or (None, the length
    [s] to retry the interval from ``saved`` with) when the update failed."""
    try:
        return _timed_interval(setup, state, timers, consistent), np.inf
    except SimulationError:
        raise
    except (LinearSolverError, FloatingPointError, RuntimeError) as error:
        return None, _retry_length(setup, state, saved, timers, error)


def _retry_length(setup, state, saved, timers, error):
    limit = 0.5 * (state.time - saved.time)
    timers.failures.append((state.time, limit, -1))
    log.warning("pressure update at t = %.6g s failed (%s); retrying the interval with %.4g s",
                state.time, error, limit)
    if limit < setup.case.numerics.min_step:
        raise SimulationError(f"pressure update failed at t = {state.time:.6g} s: {error}") \
            from error
    return limit


def _advance_free(setup, state, interval, until, timers, stops, on_report, written,
                  event=np.inf):
    """Sub-steps from ``state`` until a pressure update is due or ``until`` [s]; a report
    inside a step is taken by a shorter step from a copy; the step to the ``event`` time
    [s] lands on it, and a report there waits for the update after the event. Returns (the
    state at the end, or None; the time of the last record written [s]; True when a report
    is due at the event)."""
    numerics = setup.case.numerics
    max_step = numerics.max_step or np.inf
    start_mobility = setup.mobility.total(interval.start_saturation)
    mobilities = setup.mobility.phases(state.saturation)
    while True:
        target, is_end = next_target(setup, state, interval.injection_rate, after=written)
        stable = _stable_step(setup, interval, state, mobilities)
        # a reservoir at rest has no step limit: its step ends at the end of the run
        dt = min(stable, max_step, until - state.time,
                 max(end_time(setup, state, interval.injection_rate) - state.time, 0.0))
        at_event = _at(target, event) and not is_end
        while state.time + dt >= target and not at_event:     # every report inside the step
            side = _landed(setup, state, interval, target, stable, mobilities, timers, is_end)
            _report(side, interval, on_report)
            state.reports, written = side.reports, target
            if is_end:
                return side, written, False
            target, is_end = next_target(setup, state, interval.injection_rate, after=written)
            at_event = _at(target, event) and not is_end
        take_step(setup, state, interval, dt, stable, mobilities, timers, stops,
                  snap=event if dt == event - state.time else None)
        mobilities = setup.mobility.phases(state.saturation)    # the next step's, too
        if update_due(setup, interval, state, start_mobility, mobilities) or \
                state.time >= until:
            return None, written, at_event and state.time >= event


def _at(target, event):
    """True if the report ``target`` [s] is at the ``event`` time [s] (to the tolerance)."""
    return bool(np.isfinite(event)) and abs(target - event) <= REPORT_TOLERANCE * max(event, 1.0)


def _landed(setup, state, interval, target, stable, mobilities, timers, final=False):
    """A copy of ``state`` advanced to the report time ``target`` [s] (the run's own state
    is not moved); ``final``: the end of the run, whose steps to it are the run's last."""
    side = state.copy()
    while side.time < target:
        take_step(setup, side, interval, target - side.time, stable, mobilities, timers,
                  landing=True, side=not final, snap=target)
        mobilities = setup.mobility.phases(side.saturation)
        stable = _stable_step(setup, interval, side, mobilities)
    return side


def _stable_step(setup, interval, state, mobilities=None):
    """The step limit [s] at the state (``mobilities``: the phase mobilities there, if
    known): the interval's own unless an effect's limit or the transport's CFL rates depend
    on the saturation."""
    if setup.effects.saturation_dependent_limit or interval.transport.local_cfl:
        stable, _, name = step_limit(setup, interval, state.saturation, mobilities)
        interval.limiting_effect = name
        return stable
    return interval.stable_step


def take_step(setup, state, interval, dt, stable, mobilities, timers, stops=NEVER,
              landing=False, side=False, snap=None):
    """One transport sub-step of at most dt [s] (``stable``: the step limit there [s]) from
    ``state`` (halved until the saturation stays finite and in bounds), written into
    ``state``; ``landing``: a step to a report; ``side``: a step of a copy to a report,
    not one of the run's (kept out of the well series); ``snap``: the time [s] the state is
    set to when the whole dt was taken (a step landing on it). Returns True if the whole dt
    was taken."""
    numerics = setup.case.numerics
    requested = dt
    low, high = setup.saturation_bounds()
    explicit_fraction = mobilities[0] / (mobilities[0] + mobilities[1])
    while True:
        step = interval.transport.advance(state.saturation, mobilities, explicit_fraction, dt)
        bad = ~np.isfinite(step.saturation) | (step.saturation < low) | \
            (step.saturation > high)
        if not bad.any():
            break
        dt = _halved(setup, state, dt, bad, step.saturation, timers)
    limited = interval.limiting_effect if dt >= stable * (1 - 1e-12) else \
        (StepLimit.MAX_STEP if dt >= (numerics.max_step or np.inf) * (1 - 1e-12) else
         StepLimit.REPORT if landing else StepLimit.PRESSURE_STEP)
    state.limit_counts[limited] = state.limit_counts.get(limited, 0) + 1
    water, oil = _accumulate(setup, state, interval, step, dt)
    state.saturation = step.saturation
    state.time = snap if snap is not None and dt == requested else state.time + dt
    state.steps += 1
    if timers.well_steps is not None and not side:
        timers.well_steps.add(state.time, water, oil, interval.well_bhp, state.controls,
                              state.water_injected, state.saturation, interval.well_flows)
    _check_stop(stops, state, interval)
    return dt == requested


def _halved(setup, state, dt, bad, saturation, timers):
    particle = int(np.flatnonzero(bad)[0])
    timers.failures.append((state.time, dt, particle))
    log.warning("transport step %.4g s at t = %.6g s failed at particle %d (S = %.12g); "
                "retrying with half the step", dt, state.time, particle, saturation[particle])
    dt *= 0.5
    if dt < setup.case.numerics.min_step:
        raise SimulationError(
            f"transport step fell below the minimum {setup.case.numerics.min_step:g} s at "
            f"t = {state.time:.6g} s; limiting particle {particle} at "
            f"{setup.cloud.points[particle].tolist()}")
    return dt


def _check_stop(stops, state, interval):
    try:
        stops.check()
    except RunInterrupted as stop:
        stop.reached = (state, interval)
        raise


def _report(state, interval, on_report):
    state.reports += 1
    on_report(state, interval)


def advance_to(setup, state, interval, target_time, timers, stops=NEVER):
    """Advance the saturation to ``target_time`` [s] or until a pressure update is due (or
    a stop is requested: :class:`RunInterrupted` after the sub-step): the transport of a
    time-dependent run, which lands on its report times.

    Returns True when the target was reached (False: the saturation changed by more than
    ``numerics.saturation_change`` or the pressure interval is over).
    """
    numerics = setup.case.numerics
    max_step = numerics.max_step or np.inf
    landing = target_time < interval.end_time
    while state.time < target_time:
        stable = _stable_step(setup, interval, state)
        dt = min(stable, max_step, target_time - state.time)
        to_target = dt == target_time - state.time
        take_step(setup, state, interval, dt, stable, setup.mobility.phases(state.saturation),
                  timers, stops, landing, snap=target_time if to_target else None)
        change = np.abs(state.saturation - interval.start_saturation).max()
        if change > numerics.saturation_change and state.time < target_time:
            return False
        if numerics.pressure_interval and \
                state.time - interval.start_time >= numerics.pressure_interval and \
                state.time < target_time:
            return False
    return True


def _accumulate(setup, state, interval, step, dt):
    """Cumulative volumes over one sub-step dt [s] of a
    :class:`~resim.simulator.transport.base.TransportStep` (the fractional flow its external
    outflow carried, the saturation its expansion term used)."""
    transport = interval.transport
    fraction = step.fraction
    state.water_injected += dt * interval.injection_rate
    produced = transport.external_outflow * fraction
    state.water_produced += dt * produced.sum()
    state.oil_produced += dt * ((transport.external_outflow * (1.0 - fraction)).sum() -
                                interval.oil_injection_rate)
    if transport.expansion is not None:
        state.water_released -= dt * float(transport.expansion @ step.expansion_saturation)
    water, oil = phase_rates(interval.wells, interval.well_rates, fraction, interval.well_flows)
    state.well_cumulative_water += water * dt
    state.well_cumulative_oil += oil * dt
    return water, oil
