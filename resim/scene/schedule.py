"""The ``[schedule]`` of a case: its end, its report times, its start date and its well events.

Times are seconds since the start of the run; a scene's dates and calendar intervals are
read into them (:mod:`resim.scene.dates`, :mod:`resim.scene.schedule_reader`), except the
calendar report cadence (``report_months``), which the simulator counts from
``start_date`` (:mod:`resim.simulator.schedule`).
"""

from dataclasses import dataclass, field
from datetime import datetime

from .events import WellEvent
from .toml_values import check_range


@dataclass
class Schedule:
    """End and report cadence, each as a time [s] or in pore volumes injected, the start
    date and the well events.

    end or end_pvi (the other None); one of report_every [s], report_every_pvi [1],
    report_times [s] (explicit, increasing: ``report_dates`` are read into it) or
    report_months (calendar months between reports, counted from start_date);
    start_date: the moment time 0 is (a naive ``datetime``; None: times are seconds since
    the start, and the output's time too); events: :class:`~resim.scene.events.WellEvent` s
    (at times [s] since the start; dates are read into times).
    """

    end: float | None = None
    end_pvi: float | None = None
    report_every: float | None = None
    report_every_pvi: float | None = None
    start_date: datetime | None = None
    report_times: list | None = None
    report_months: int | None = None
    events: list = field(default_factory=list)

    @property
    def in_pvi(self):
        return self.end_pvi is not None or self.report_every_pvi is not None

    def validate(self, where="schedule"):
        given = [key for key in ("end", "end_pvi") if getattr(self, key) is not None]
        if len(given) != 1:
            raise ValueError(f"{where}.end: give exactly one of 'end' (a time) or "
                             f"'end_pvi' (pore volumes injected), got {given or 'neither'}")
        check_range(getattr(self, given[0]), f"{where}.{given[0]}", 0.0, lower_open=True)
        reports = [key for key in REPORT_KEYS if getattr(self, key) is not None]
        if len(reports) != 1:
            raise ValueError(f"{where}.report_every: give exactly one of 'report_every' (a time, "
                             "or with start_date 'monthly' / 'yearly'), 'report_every_pvi' (pore "
                             "volumes injected), 'report_dates' (with start_date) or "
                             f"'report_times', got {reports or 'none'}")
        if self.start_date is not None and not isinstance(self.start_date, datetime):
            raise ValueError(f"{where}.start_date: expected a datetime, got "
                             f"{type(self.start_date).__name__} {self.start_date!r}")
        getattr(self, f"_validate_{reports[0]}")(where)
        for end_key, report_key in (("end", "report_every"), ("end_pvi", "report_every_pvi")):
            end, report = getattr(self, end_key), getattr(self, report_key)
            if end is not None and report is not None and report > end:
                raise ValueError(f"{where}.{report_key}: {report:g} is longer than "
                                 f"{end_key} = {end:g}")
        self._validate_events(where)

    def _validate_report_every(self, where):
        check_range(self.report_every, f"{where}.report_every", 0.0, lower_open=True)

    def _validate_report_every_pvi(self, where):
        check_range(self.report_every_pvi, f"{where}.report_every_pvi", 0.0, lower_open=True)

    def _validate_report_months(self, where):
        months = self.report_months
        if isinstance(months, bool) or not isinstance(months, int) or months < 1:
            raise ValueError(f"{where}.report_every: expected a whole number of calendar months "
                             f"(at least 1), got {months!r}")
        if self.start_date is None:
            raise ValueError(f"{where}.report_every: calendar months are counted from "
                             "start_date; give [schedule] start_date, or a fixed interval such "
                             "as '30 day'")

    def _validate_report_times(self, where):
        times = self.report_times
        if not isinstance(times, (list, tuple)) or not times:
            raise ValueError(f"{where}.report_times: expected a non-empty list of times, got "
                             f"{times!r}")
        for k, time in enumerate(times):
            check_range(time, f"{where}.report_times[{k}]", 0.0, self.end, lower_open=True)
            if k and not time > times[k - 1]:
                raise ValueError(f"{where}.report_times[{k}]: {time:g} s is not after the "
                                 f"report before it ({times[k - 1]:g} s); give them in order")

    def _validate_events(self, where):
        if not isinstance(self.events, list):
            raise TypeError(f"{where}.events: expected a list of WellEvent, got "
                            f"{type(self.events).__name__}")
        for k, event in enumerate(self.events):
            key = f"{where}.events[{k}]"
            if not isinstance(event, WellEvent):
                raise TypeError(f"{key}: expected a WellEvent, got {type(event).__name__}")
            event.validate(key)
            if self.end is not None and event.time >= self.end:
                raise ValueError(f"{key}.time: the event at {event.time:g} s is not before "
                                 f"the end of the run ({self.end:g} s)")


REPORT_KEYS = ("report_every", "report_every_pvi", "report_times", "report_months")
"""The ways a schedule gives its report times (exactly one)."""


__all__ = ["REPORT_KEYS", "Schedule"]
