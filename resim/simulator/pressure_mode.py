"""Scenes with ``mode = "pressure"``: pressure solves only, no fluxes and no transport."""

from dataclasses import dataclass

import numpy as np

from .pressure_solution import solve_pressure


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
