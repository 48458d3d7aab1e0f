"""A failed pressure update sends the run back to the start of its interval, the whole
state with it: time, saturation, cumulative volumes and the well controls."""

from pathlib import Path

import numpy as np

from resim.pressure.linear_solvers import LinearSolverError
from resim.scene.reader import load_case
from resim.simulator import pressure_solve, stepper
from resim.simulator.setup import build_setup
from resim.simulator.state import initial_state
from resim.simulator.wells import WellControl

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"
FAILING_UPDATE = 3


def test_a_retried_interval_restores_the_well_controls(monkeypatch):
    case = load_case(CASES_DIR / "quarter_five_spot.toml")
    case.particles.spacing = 40.0
    case.schedule.end_pvi, case.schedule.report_every_pvi = 0.2, 0.05
    setup = build_setup(case)
    entered = []
    real_update = stepper.update_pressure
    real_switch, real_solve = pressure_solve.switch_controls, pressure_solve._solve

    def update(setup, state, consistent=False):
        entered.append((state.time, state.controls.copy()))
        if len(entered) != FAILING_UPDATE:
            return real_update(setup, state, consistent)
        # this attempt shuts the producer in its first control iteration, then its next
        # solve fails: the controls it switched must not survive into the retry
        solves = []

        def switch(wells, controls, *args):
            new = controls.copy()
            new[1] = WellControl.SHUT
            return new, True

        def solve(*args):
            solves.append(1)
            if len(solves) > 1:
                raise LinearSolverError("injected failure")
            return real_solve(*args)

        monkeypatch.setattr(pressure_solve, "switch_controls", switch)
        monkeypatch.setattr(pressure_solve, "_solve", solve)
        try:
            return real_update(setup, state, consistent)
        finally:
            monkeypatch.setattr(pressure_solve, "switch_controls", real_switch)
            monkeypatch.setattr(pressure_solve, "_solve", real_solve)

    monkeypatch.setattr(stepper, "update_pressure", update)
    timers = stepper.Timers()
    state = stepper.run_intervals(setup, initial_state(setup), lambda s, i: None, timers)
    failed_time, failed_controls = entered[FAILING_UPDATE - 1]
    retry_time, retry_controls = entered[FAILING_UPDATE]
    assert any(step == -1 for _, _, step in timers.failures)     # the update failed once
    assert retry_time < failed_time                               # half the interval again
    assert np.array_equal(retry_controls, failed_controls)        # controls restored
    assert retry_controls[1] == WellControl.BHP
    assert np.all(state.controls == [WellControl.RATE, WellControl.BHP])
    assert abs(state.water_injected / setup.total_pore_volume - 0.2) < 1e-12
