"""Report times, the end of the run, pore volumes injected and compressible step lengths.

A schedule gives its end and report cadence in time [s] or in pore volumes injected
(PVI); report times are hit exactly (a transport sub-step is shortened to land on them).
Report times in time are a fixed interval (``report_every``), a list (``report_times``,
the scene's report dates) or calendar months counted from the start date
(``report_months``: month k is always counted from the start, :mod:`resim.scene.dates`).
"""

import numpy as np

from ..scene.dates import month_seconds
from .errors import SimulationError

REPORT_TOLERANCE = 1e-9
"""Relative slack of report-time arithmetic (a time within it of a report is on it)."""


def next_report_time(time, every):
    """The first multiple of ``every`` [s] after ``time`` [s]."""
    return (np.floor(time / every + REPORT_TOLERANCE) + 1) * every


def is_report_time(time, every):
    """True if ``time`` [s] is (to the tolerance) a multiple of ``every`` [s]."""
    return abs(time / every - np.rint(time / every)) < REPORT_TOLERANCE


AVERAGE_MONTH = 2629800.0
"""[s] 30.4375 days: a first guess of the calendar month a time falls in."""


def next_time_report(schedule, time):
    """[s] the first report time of the schedule in time after ``time`` [s] (inf: none is
    left, or its reports are in PVI)."""
    if schedule.report_every:
        return next_report_time(time, schedule.report_every)
    if schedule.report_times:
        times = np.asarray(schedule.report_times, dtype=float)
        k = np.searchsorted(times, time + REPORT_TOLERANCE * max(abs(time), 1.0), side="right")
        return float(times[k]) if k < times.size else np.inf
    if schedule.report_months:
        every, start = schedule.report_months, schedule.start_date
        k = max(int(time / (every * AVERAGE_MONTH)) - 1, 0)
        while month_seconds(start, k * every) <= time + REPORT_TOLERANCE * max(abs(time), 1.0):
            k += 1
        return month_seconds(start, k * every)
    return np.inf


def next_event_time(schedule, time):
    """[s] the first well event time after ``time`` [s] (inf: none)."""
    later = [event.time for event in schedule.events
             if event.time > time + REPORT_TOLERANCE * max(abs(time), 1.0)]
    return min(later, default=np.inf)


def pvi(setup, state):
    """Pore volumes of water injected."""
    return state.water_injected / setup.total_pore_volume


def next_target(setup, state, injection_rate, after=None):
    """(time of the next report or of the end [s], True if it is the end).

    injection_rate: the water entering from outside now [m^3/s] (converts PVI to time);
    after: the reports up to this time [s] are written (default: the state's time).
    """
    schedule = setup.case.schedule
    after = state.time if after is None else max(after, state.time)
    candidates = []
    report = next_time_report(schedule, after)
    if np.isfinite(report):
        candidates.append((report, False))
    if schedule.report_every_pvi and injection_rate > 0:
        current = pvi(setup, state)
        written = current + (after - state.time) * injection_rate / setup.total_pore_volume
        k = np.floor(written / schedule.report_every_pvi + REPORT_TOLERANCE) + 1
        candidates.append((state.time + (k * schedule.report_every_pvi - current) *
                           setup.total_pore_volume / injection_rate, False))
    if schedule.end:
        candidates.append((schedule.end, True))
    if schedule.end_pvi:
        if injection_rate <= 0:
            raise SimulationError("schedule.end_pvi needs water injection, but no water enters")
        candidates.append((state.time + (schedule.end_pvi - pvi(setup, state)) *
                           setup.total_pore_volume / injection_rate, True))
    target, is_end = min(candidates, key=lambda c: (c[0], not c[1]))
    ends = [c for c in candidates if c[1]]
    if ends and abs(ends[0][0] - target) <= REPORT_TOLERANCE * max(target, 1.0):
        return ends[0][0], True
    return target, is_end


def end_time(setup, state, injection_rate):
    """[s] the time of the end of the schedule (``end``, or ``end_pvi`` at the water entering
    now, injection_rate [m^3/s]); inf when neither can be reached."""
    schedule = setup.case.schedule
    if schedule.end:
        return float(schedule.end)
    if schedule.end_pvi and injection_rate > 0:
        return state.time + (schedule.end_pvi - pvi(setup, state)) * \
            setup.total_pore_volume / injection_rate
    return np.inf


SLIVER = 0.25
"""A pressure step that would leave less than this fraction of itself before the next report
or the end is split into two even ones instead: a sliver step of seconds stores pressure
changes of 1e-4 Pa on pressures of 1e7 Pa, below what float64 resolves in its balance."""


def pressure_step_length(setup, time):
    """Backward-Euler step [s] of a time-dependent pressure update at ``time`` [s]: the
    pressure interval, cut at the next report time, event time and the end (reports in PVI
    stop the transport earlier)."""
    schedule = setup.case.schedule
    length = setup.case.numerics.pressure_interval
    gap = min(next_time_report(schedule, time), next_event_time(schedule, time)) - time
    if schedule.end:
        gap = min(gap, schedule.end - time)
    if gap <= length:
        length = gap
    elif gap < (1.0 + SLIVER) * length:
        length = 0.5 * gap          # two even steps, not a full one and a sliver
    return max(length, setup.case.numerics.min_step)
