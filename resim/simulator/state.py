"""The one run-time state of a simulation, written only by the stepper (and a restart).

Everything that changes while a run advances lives here, so that a retried interval is
undone by restoring a copy: time, saturation, pressure (the state of a time-dependent run,
the upwind directions of the phase form), the well controls, the number of well event times
passed, the cumulative volumes and the work counters. Arrays are (N,) per particle or (W,)
per well; volumes in m^3.
"""

from dataclasses import dataclass, field, replace

import numpy as np

from .events import own_control


@dataclass
class State:
    """The simulation state at a time (see the module docstring)."""

    time: float
    saturation: np.ndarray
    controls: np.ndarray                  # (W,) WellControl codes
    well_cumulative_water: np.ndarray     # (W,) produced (+) or injected (-) [m^3]
    well_cumulative_oil: np.ndarray       # (W,) [m^3]
    pressure: np.ndarray | None = None
    water_injected: float = 0.0
    water_produced: float = 0.0
    water_released: float = 0.0           # by expansion and pore compaction [m^3]
    oil_produced: float = 0.0
    steps: int = 0
    pressure_solves: int = 0
    nonlinear_iterations: int = 0
    step_nonlinear_iterations: int = 0
    reports: int = 0
    conservation_error: float = 0.0       # largest relative global imbalance so far
    limit_counts: dict = field(default_factory=dict)
    events_fired: int = 0                 # well event times passed (resim.simulator.events)

    def copy(self):
        """A deep copy (arrays and the limit counts are not shared)."""
        return replace(self, saturation=self.saturation.copy(), controls=self.controls.copy(),
                       well_cumulative_water=self.well_cumulative_water.copy(),
                       well_cumulative_oil=self.well_cumulative_oil.copy(),
                       pressure=None if self.pressure is None else self.pressure.copy(),
                       limit_counts=dict(self.limit_counts))

    def retried_from(self, saved):
        """The saved state to retry from, keeping the work this state has done (its counters)."""
        restored = saved.copy()
        restored.steps, restored.pressure_solves = self.steps, self.pressure_solves
        restored.nonlinear_iterations = self.nonlinear_iterations
        return restored


def initial_state(setup):
    """The state at time 0: the initial saturation, the wells' first controls (their own:
    rate, BHP, or shut as the scene starts them), and the initial pressure of a
    time-dependent run (None otherwise)."""
    n_wells = len(setup.wells)
    pressure = None if setup.initial_pressure is None else setup.initial_pressure.copy()
    controls = np.array([own_control(well.spec) for well in setup.wells], dtype=np.int64)
    return State(0.0, setup.initial_saturation.copy(), controls,
                 np.zeros(n_wells), np.zeros(n_wells), pressure)
