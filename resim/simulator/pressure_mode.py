"""Scenes with ``mode = "pressure"``: pressure solves only, no fluxes and no transport."""

from dataclasses import dataclass

import numpy as np

from ..effects import StepLimit
from .interrupts import NEVER, RunInterrupted
from .pressure_update import update_pressure, well_heads
from .wells import well_pressures
from .schedule import is_report_time


@dataclass
class PressureReport:
    """What a report of the pressure-only mode knows (no transport)."""

    pressure: np.ndarray
    well_rates: np.ndarray
    well_bhp: np.ndarray
    balance_correction: float
    well_flows: list = None                   # per well its connection flows (C,) [m^3/s]
    transport: object = None
    limiting_effect: str = StepLimit.REPORT
    oil_injection_rate: float = 0.0           # no transport: nothing enters the field's oil


def run_pressure_only(setup, state, on_report, stops=NEVER):
    """Mode "pressure": pressure solves only, no fluxes and no transport.

    Incompressible: one solve at the initial saturation, one report. Time-dependent: the
    pressure diffuses by backward-Euler steps of ``numerics.pressure_interval`` (cut at the
    report times) from the initial pressure, reported at t = 0 and every report time.
    stops: checked after every solve (a stop carries the state it reached).
    """
    if not setup.effects.time_dependent:
        update = _apply(state, update_pressure(setup, state, consistent=True))
        state.pressure = update.result.pressure
        _report(state, _pressure_report(update), on_report)
        return state
    lam_w, lam_o = setup.mobility.phases(state.saturation)
    at_wells = well_pressures(setup.wells, state.pressure, lam_w + lam_o, None,
                              well_heads(setup, lam_w, lam_o))
    _report(state, PressureReport(state.pressure, np.zeros(len(setup.wells)), at_wells, 0.0,
                                  [np.zeros(w.particles.size) for w in setup.wells]), on_report)
    end, every = setup.case.schedule.end, setup.case.schedule.report_every
    while state.time < end * (1 - 1e-12):
        update = _apply(state, update_pressure(setup, state))
        state.time = min(state.time + update.length, end)
        state.pressure = update.result.pressure
        if is_report_time(state.time, every) or state.time >= end * (1 - 1e-12):
            _report(state, _pressure_report(update), on_report)
        try:
            stops.check()
        except RunInterrupted as stop:
            stop.state, stop.interval = state, None
            raise
    return state


def _apply(state, update):
    state.pressure_solves += update.solves
    state.nonlinear_iterations += update.nonlinear_iterations
    state.step_nonlinear_iterations = update.step_nonlinear_iterations
    state.conservation_error = max(state.conservation_error, update.correction)
    state.controls = update.controls.copy()
    return update


def _report(state, report, on_report):
    state.reports += 1
    on_report(state, report)


def _pressure_report(update):
    result = update.result
    return PressureReport(result.pressure, update.rates, result.well_bhp, update.correction,
                          update.flows)
