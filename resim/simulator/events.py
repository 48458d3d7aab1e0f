"""Well events in a run: the wells in force after each event time, and firing them.

The case's events (:class:`resim.scene.events.WellEvent`, in ``case.schedule.events``)
fire at their times. The stepper's transport step lands on an event time (as on a report
time), the events of that time are applied, and a pressure update with the new wells
follows; no interval spans an event time. The state counts the event times passed
(``state.events_fired``), so a retried interval and a restart have the wells of their
time: at the start of an interval at time t every event at or before t is in force.

The run's wells are immutable :class:`~resim.simulator.wells.PlacedWell` s with their
scene well as ``spec``. After an event the changed ones are made anew from the old with the
new spec (``dataclasses.replace(placed, spec=..., injected_mobility=...)``: an injector's
connection carries the mobility of the water it injects, a producer's its particles'), and
the set-up the pressure update sees is ``dataclasses.replace(setup, wells=...)``, built once
per event time. A changed well's control is reset to its own (:func:`own_control`: rate with
a target rate, BHP with a target BHP, shut when the schedule shut it); the control rules of
:mod:`resim.simulator.well_controls` take it from there and never reopen a well the
schedule shut.
"""

from dataclasses import dataclass, replace

import numpy as np

from ..constants import PASCAL_PER_BAR, SECONDS_PER_DAY
from ..scene.dates import date_text
from ..scene.events import wells_in_force
from .pressure_update import check_pressure_datum
from .wells import WellControl

TIME_SLACK = 1e-12
"""Relative slack of an event time: a state this close to it has reached it (a
backward-Euler step cut at the event ends there to an ulp)."""


def own_control(spec):
    """The :class:`WellControl` a scene well holds on its own: SHUT when its status is shut,
    else RATE with a target rate, else BHP."""
    if getattr(spec, "status", "open") == "shut":
        return WellControl.SHUT
    return WellControl.RATE if spec.rate is not None else WellControl.BHP


@dataclass(frozen=True)
class FiredEvent:
    """An event that fired: its index in the schedule, time [s], well and changes."""

    index: int
    time: float
    well: str
    changes: dict

    def text(self, start_date=None):
        """One line, e.g. "day 100.0 (2027-04-11 00:00:00): P1 rate 300 m3/day"."""
        when = f"day {self.time / SECONDS_PER_DAY:.6g}"
        if start_date is not None:
            when += f" ({date_text(start_date, self.time)})"
        return f"{when}: {self.well} " + ", ".join(f"{key} {_value_text(key, value)}"
                                                  for key, value in self.changes.items())

    def record(self, start_date=None):
        """The event as a JSON-ready dict (the run file's ``events`` attribute)."""
        entry = {"index": self.index, "time": self.time, "well": self.well,
                 "changes": {key: value if isinstance(value, float) else str(value)
                             for key, value in self.changes.items()}}
        if start_date is not None:
            entry["date"] = date_text(start_date, self.time)
        return entry


class EventTimeline:
    """The event times of a run's schedule and the set-ups with the wells in force after
    each (``setup``: the run's :class:`~resim.simulator.setup.Setup`, its wells those at
    the start)."""

    def __init__(self, setup):
        self.base = setup
        schedule = setup.case.schedule
        self.start_date = schedule.start_date
        groups = wells_in_force(setup.case.wells, schedule.events, setup.case.model)
        self.times = np.array([time for time, _, _ in groups], dtype=float)
        self.indices = [fired for _, fired, _ in groups]
        self.specs = [tuple(wells) for _, _, wells in groups]
        self._setups = {0: setup}
        mobility = setup.mobility
        self.injected_mobility = float(mobility.water(np.array([mobility.highest]))[0])

    def __len__(self):
        return self.times.size

    def count_at(self, time):
        """The number of event times at or before ``time`` [s]."""
        return int(np.searchsorted(self.times, time + TIME_SLACK * max(abs(time), 1.0),
                                   side="right"))

    def at_event(self, time):
        """True if ``time`` [s] is an event time (to :data:`TIME_SLACK`)."""
        slack = TIME_SLACK * max(abs(time), 1.0)
        return bool(np.any(np.abs(self.times - time) <= slack))

    def next_time(self, count):
        """[s] the event time after ``count`` of them have fired (inf: none left)."""
        return float(self.times[count]) if count < self.times.size else np.inf

    def setup_at(self, count):
        """The set-up with the wells in force after ``count`` event times."""
        if count not in self._setups:
            previous = self.setup_at(count - 1)
            before = self.specs[count - 2] if count > 1 else self.base.case.wells
            wells = tuple(well if spec is old else self._placed(well, spec)
                          for well, old, spec in zip(previous.wells, before,
                                                     self.specs[count - 1]))
            self._setups[count] = replace(self.base, wells=wells)
        return self._setups[count]

    def _placed(self, well, spec):
        return replace(well, spec=spec,
                       injected_mobility=self.injected_mobility if spec.is_injector else None)

    def fire(self, state):
        """Apply the event times at or before the state's time not yet applied: count them
        in ``state.events_fired`` and reset the changed wells' controls to their own.
        Returns the :class:`FiredEvent` s (empty when none fired)."""
        fired = []
        while state.events_fired < self.times.size and \
                self.count_at(state.time) > state.events_fired:
            count = state.events_fired
            before, after = self.setup_at(count).wells, self.setup_at(count + 1).wells
            for k, (old, new) in enumerate(zip(before, after)):
                if old is not new:
                    state.controls[k] = own_control(new.spec)
            state.events_fired = count + 1
            fired += [self.fired_event(k) for k in self.indices[count]]
        return fired

    def fired_event(self, index):
        """The :class:`FiredEvent` of the schedule's event ``index``."""
        event = self.base.case.schedule.events[index]
        return FiredEvent(index, float(event.time), event.well, event.changes())

    def fired_before(self, count):
        """The :class:`FiredEvent` s of the first ``count`` event times, in firing order."""
        return [self.fired_event(k) for indices in self.indices[:count] for k in indices]

    def check_datum(self):
        """Raise :class:`~resim.simulator.errors.IllPosedError` if after an event time no
        open well holds a BHP of its own and nothing else fixes the pressure level of an
        incompressible run (:func:`~resim.simulator.pressure_update.check_pressure_datum`)."""
        own = self.own_controls()
        for count in range(1, len(self) + 1):
            check_pressure_datum(self.setup_at(count), own[count], self.times[count - 1])

    def own_controls(self):
        """(G + 1, W) the wells' own controls at the start and after each event time."""
        rows = [[own_control(well.spec) for well in self.base.wells]]
        rows += [[own_control(spec) for spec in specs] for specs in self.specs]
        return np.array(rows, dtype=np.int64).reshape(len(rows), len(self.base.wells))


def _value_text(key, value):
    if key == "rate":
        return f"{value * SECONDS_PER_DAY:.6g} m3/day"
    if key in ("bhp", "bhp_limit"):
        return f"{value / PASCAL_PER_BAR:.6g} bar"
    return str(value)


__all__ = ["TIME_SLACK", "EventTimeline", "FiredEvent", "own_control"]
