"""What a run did: :class:`RunSummary`, returned by ``resim.run(..., return_summary=True)``,
the well events that fired, and the wells it could not hold at their targets
(:class:`WellLimit`, from the per-step controls of :class:`ControlLog`; a well's own control
and targets are those the schedule's events gave it at the time)."""

from dataclasses import dataclass

import numpy as np

from ..constants import PASCAL_PER_BAR, SECONDS_PER_DAY
from .events import own_control
from .wells import WellControl

M3_PER_DAY = 1.0 / SECONDS_PER_DAY


@dataclass
class RunSummary:
    """Counts, wall times [s] and the worst water balance of a run."""

    steps: int
    pressure_solves: int
    reports: int
    pressure_seconds: float
    transport_seconds: float
    output_seconds: float
    total_seconds: float
    max_balance_relative: float
    failures: int
    conservation_error: float = 0.0
    conservative: bool = True
    effects: tuple = ()
    terms: tuple = ()
    limit_counts: dict = None
    nonlinear_iterations: int = 0
    finished_already: bool = False   # a restart found the run finished and changed nothing
    well_limits: tuple = ()          # WellLimit s: wells held by a limit or shut
    events: tuple = ()               # one line per well event fired (FiredEvent.text)

    def text(self):
        """The summary as the few lines ``resim run`` prints."""
        if self.finished_already:
            return (f"the run is already finished ({self.reports} reports, {self.steps} "
                    "transport steps); nothing to continue, the file is unchanged")
        limits = ", ".join(f"{name} {count}" for name, count in
                           sorted((self.limit_counts or {}).items(), key=lambda kv: -kv[1]))
        return (f"effects: {', '.join(self.effects) or 'none'}; terms built: "
                f"{', '.join(self.terms)}\n"
                f"steps limited by: {limits or 'none'}; nonlinear iterations "
                f"{self.nonlinear_iterations}\n"
                f"{self.steps} transport steps, {self.pressure_solves} pressure solves, "
                f"{self.reports} reports; wall {self.total_seconds:.2f} s = pressure "
                f"{self.pressure_seconds:.2f} + transport {self.transport_seconds:.2f} + output "
                f"{self.output_seconds:.2f} s; max |water balance| = "
                f"{self.max_balance_relative:.2e} of the pore volume; {self.failures} retried steps; "
                f"{self._conservation()}" +
                "".join(f"\n{limit.text()}" for limit in self.well_limits) +
                "".join(f"\nevent {event}" for event in self.events))

    def _conservation(self):
        if self.conservative:
            return (f"conservation error {self.conservation_error:.2e} of the throughput (flux "
                    "form: the linear solve's round-off, taken by the BHP wells)")
        return (f"largest volume correction {self.conservation_error:.2e} (not a flux form: the "
                "operator's rate imbalance absorbed by the BHP wells, or the pressure-level "
                "shift of a closed compressible reservoir)")


@dataclass(frozen=True)
class WellLimit:
    """A well held by something other than its own target for part of a run: ``control``
    (a :class:`WellControl`: BHP, a rate well at its BHP limit, or SHUT) instead of its own;
    times [s]; under a BHP limit ``limit`` [Pa] is the BHP held, ``target`` [m^3/s] the rate
    asked for and ``average`` the mean liquid rate magnitude [m^3/s] over the
    ``duration``."""

    well: str
    injector: bool
    control: int
    limit: float | None
    target: float | None
    start: float
    end: float
    duration: float
    episodes: int
    run_time: float
    average: float

    @property
    def to_end(self):
        return self.end >= self.run_time * (1 - 1e-9)

    def text(self):
        """One line, e.g. "I1 hit its BHP limit 350 bar from day 12.3 to the end (88 % of
        the run); injected 146 m3/day on average instead of 400"."""
        end = "the end" if self.to_end else f"day {self.end / SECONDS_PER_DAY:.1f}"
        times = "" if self.episodes == 1 else \
            f"{self.episodes} times, {self.duration / SECONDS_PER_DAY:.1f} days in all, "
        when = (f"from day {self.start / SECONDS_PER_DAY:.1f} to {end} ({times}"
                f"{100 * self.duration / self.run_time:.0f} % of the run)")
        if self.control == WellControl.BHP:
            verb = "injected" if self.injector else "produced"
            return (f"{self.well} hit its BHP limit {self.limit / PASCAL_PER_BAR:.4g} bar {when}; "
                    f"{verb} {self.average / M3_PER_DAY:.4g} m3/day on average instead of "
                    f"{self.target / M3_PER_DAY:.4g}")
        return f"{self.well} was shut (it would have flowed the wrong way) {when}"


class ControlLog:
    """Per well, the time it spent under each control other than its own (rate for a well
    with a target rate, else BHP, or shut by the schedule: as the events before the step
    left it; a well leaves it for BHP at its limit, or is shut by the rules), read from the
    per-step well series rows (:mod:`resim.io.well_series`) in order, apart for each limit
    and target the events gave it; :meth:`limits` sums them up. ``timeline``: the run's
    :class:`~resim.simulator.events.EventTimeline` (None: no events)."""

    def __init__(self, wells, timeline=None):
        self.times = np.zeros(0) if timeline is None else timeline.times
        self.in_force = [wells] if timeline is None else \
            [timeline.setup_at(count).wells for count in range(len(timeline) + 1)]
        self.own = np.array([[own_control(w.spec) for w in placed]
                             for placed in self.in_force], dtype=np.int64)
        self.values = [[(w.active_bhp, w.rate) for w in placed] for placed in self.in_force]
        self.last_time = 0.0
        self.previous = [None] * len(wells)  # (control, limit, target) of the last step seen
        self.periods = {}                    # (well, control, limit, target) ->
                                             #   [start, end, duration, episodes, integral, epoch]

    def add(self, rows):
        """Take the rows of the next steps (name -> arrays of the series)."""
        times = np.asarray(rows["step_time"], dtype=float)
        if times.size == 0:
            return
        starts = np.concatenate(([self.last_time], times[:-1]))
        dt = times - starts
        controls = np.asarray(rows["well_step_control"])
        liquid = np.abs(rows["well_step_water_rate"] + rows["well_step_oil_rate"])
        epochs = np.searchsorted(self.times, times, side="left")   # a step ending at an
        own = self.own[epochs]                                     # event is before it
        for k in range(controls.shape[1]):
            keys = [(int(c), *self.values[e][k]) for c, e in zip(controls[:, k], epochs)]
            off = controls[:, k] != own[:, k]
            for key in sorted({key for key, away in zip(keys, off) if away}, key=repr):
                under = off & np.array([row == key for row in keys])
                before = np.concatenate(([self.previous[k] == key], under[:-1]))
                epoch = int(epochs[under][0])
                period = self.periods.setdefault((k, *key), [float(starts[under][0]), 0.0,
                                                            0.0, 0, 0.0, epoch])
                period[1] = float(times[under][-1])
                period[2] += float(dt[under].sum())
                period[3] += int(np.count_nonzero(under & ~before))
                period[4] += float(liquid[under, k] @ dt[under])
            self.previous[k] = keys[-1]
        self.last_time = float(times[-1])

    def limits(self, run_time):
        """The :class:`WellLimit` s of the run so far (run_time [s]: its length)."""
        found = []
        for (k, control, *_), (start, end, duration, episodes, integral, epoch) in \
                sorted(self.periods.items(), key=lambda item: (item[0][0], item[1][0])):
            well = self.in_force[epoch][k]
            average = integral / duration if duration > 0 else np.nan
            found.append(WellLimit(well.name, well.is_injector, control, well.active_bhp,
                                   well.rate, start, end, duration, episodes, run_time,
                                   average))
        return tuple(found)
