"""The ``[schedule]`` table read into a :class:`~resim.scene.schedule.Schedule`.

Keys: ``end`` or ``end_pvi``; one of ``report_every``, ``report_every_pvi``,
``report_dates`` or ``report_times``; ``start_date``; ``[[schedule.events]]``.

A time is a quantity (``"100 day"``) or, with ``start_date`` (a TOML date or date-time),
a date (``2027-06-01``, or the string ``"2027-06-01"``): seconds since the start date. With a
start date, a time in months or years (``"3 month"``, ``"2 year"``) is counted in calendar
months (:mod:`resim.scene.dates`), and ``report_every`` may be ``"monthly"``,
``"quarterly"`` or ``"yearly"``; without one a month is pint's 30.4375 days and the words
are refused. Each event (:class:`~resim.scene.events.WellEvent`) has ``well`` and a ``time``
or a ``date``, and the changes it makes.
"""

from datetime import date, datetime

from .dates import (
    CALENDAR_WORDS,
    MONTHS_PER_YEAR,
    as_datetime,
    month_seconds,
    seconds_since,
)
from .events import CONTROLS, STATUSES, WellEvent
from .schedule import Schedule
from .sources import WellType
from .toml_values import (
    check_keys,
    key_name,
    read_choice,
    read_quantity,
    read_tables,
    read_text,
)
from .units import parse_quantity, to_si

SCHEDULE_KEYS = {"end", "end_pvi", "report_every", "report_every_pvi", "report_dates",
                 "report_times", "start_date", "events"}
EVENT_KEYS = {"time", "date", "well", "rate", "bhp", "bhp_limit", "control", "type", "status"}
CALENDAR_UNITS = {"month": 1, "year": MONTHS_PER_YEAR}
"""pint's names of the units counted in calendar months when a schedule has a start date."""


def read_schedule(table, where="schedule"):
    """:class:`~resim.scene.schedule.Schedule` of the [schedule] table."""
    check_keys(table, where, SCHEDULE_KEYS)
    start = None
    if "start_date" in table:
        start = as_datetime(table["start_date"], key_name(where, "start_date"))
    report_every, months = _read_report_every(table, where, start)
    return Schedule(
        end=read_time(table, "end", where, start, default=None),
        end_pvi=read_quantity(table, "end_pvi", "dimensionless", where, default=None),
        report_every=report_every,
        report_every_pvi=read_quantity(table, "report_every_pvi", "dimensionless", where,
                                       default=None),
        start_date=start,
        report_times=_read_report_times(table, where, start),
        report_months=months,
        events=[read_event(event, f"{where}.events[{k}]", start)
                for k, event in enumerate(read_tables(table, "events", where))],
    )


def read_event(table, where, start=None):
    """:class:`~resim.scene.events.WellEvent` of one [[schedule.events]] entry."""
    check_keys(table, where, EVENT_KEYS, required=("well",))
    when = [key for key in ("time", "date") if key in table]
    if len(when) != 1:
        raise ValueError(f"{where}: give exactly one of 'time' (e.g. '100 day') or 'date' "
                         f"(e.g. 2027-06-01, with [schedule] start_date), got {when or 'neither'}")
    if when[0] == "date" and not _is_date(table["date"]):
        raise ValueError(f"{where}.date: expected a date (2027-06-01) or date-time, got "
                         f"{table['date']!r}; give a duration as 'time'")
    return WellEvent(
        time=read_time(table, when[0], where, start),
        well=read_text(table, "well", where),
        rate=read_quantity(table, "rate", "rate", where, default=None),
        bhp=read_quantity(table, "bhp", "pressure", where, default=None),
        bhp_limit=read_quantity(table, "bhp_limit", "pressure", where, default=None),
        control=read_choice(table, "control", CONTROLS, where, default=None),
        type=_optional(WellType, read_choice(table, "type", tuple(WellType), where,
                                             default=None)),
        status=read_choice(table, "status", STATUSES, where, default=None),
    )


def read_time(table, key, where, start, default=None):
    """[s] since the start of ``table[key]``: a quantity, a date (seconds since ``start``)
    or, with ``start``, calendar months or years; ``default`` when absent."""
    if key not in table:
        return default
    return time_value(table[key], key_name(where, key), start)


def time_value(value, key, start):
    """[s] of one time value (see :func:`read_time`)."""
    if _is_date(value):
        if start is None:
            raise ValueError(f"{key}: a date needs [schedule] start_date (the date of time 0); "
                             "give start_date, or a time such as '100 day'")
        moment = as_datetime(value, key)
        if moment < start:
            raise ValueError(f"{key}: {moment.isoformat(sep=' ')} is before start_date "
                             f"{start.isoformat(sep=' ')}")
        return seconds_since(start, moment)
    months = _calendar_months(value, key) if start is not None else None
    if months is not None:
        return month_seconds(start, months)
    return to_si(value, "time", key)


def _read_report_every(table, where, start):
    """(report_every [s] or None, calendar months between reports or None)."""
    if "report_every" not in table:
        return None, None
    key, value = key_name(where, "report_every"), table["report_every"]
    if isinstance(value, str) and value.strip() in CALENDAR_WORDS:
        if start is None:
            raise ValueError(f"{key}: {value!r} counts calendar months from start_date; give "
                             "[schedule] start_date, or a fixed interval such as '30 day'")
        return None, CALENDAR_WORDS[value.strip()]
    months = _calendar_months(value, key) if start is not None else None
    if months is not None:
        return None, months
    return to_si(value, "time", key), None


def _read_report_times(table, where, start):
    """[s] of ``report_dates`` (dates, with start_date) or ``report_times`` (times), or None."""
    given = [key for key in ("report_dates", "report_times") if key in table]
    if not given:
        return None
    if len(given) > 1:
        raise ValueError(f"{key_name(where, 'report_times')}: give 'report_dates' or "
                         "'report_times', not both")
    key = key_name(where, given[0])
    values = table[given[0]]
    if not isinstance(values, list) or not values:
        raise ValueError(f"{key}: expected a non-empty list, got {values!r}")
    if given[0] == "report_dates":
        if start is None:
            raise ValueError(f"{key}: dates need [schedule] start_date (the date of time 0)")
        for k, value in enumerate(values):
            if not _is_date(value):
                raise ValueError(f"{key}[{k}]: expected a date (2027-06-01), got {value!r}")
    return [time_value(value, f"{key}[{k}]", start) for k, value in enumerate(values)]


def _calendar_months(value, key):
    """The whole number of calendar months of a quantity in months or years, else None."""
    if not isinstance(value, str):
        return None
    quantity = parse_quantity(value, key, "(expected a time as a number and a unit, e.g. "
                                          "'30 day')")
    per_unit = CALENDAR_UNITS.get(str(quantity.units))
    if per_unit is None:
        return None
    months = float(quantity.magnitude) * per_unit
    if months != round(months) or months < 0:
        raise ValueError(f"{key}: {value!r} is not a whole number of calendar months (with "
                         "start_date, months and years are counted on the calendar)")
    return round(months)


def _is_date(value):
    if isinstance(value, (date, datetime)):
        return True
    if not isinstance(value, str) or not value.strip()[:1].isdigit() or "-" not in value:
        return False
    try:
        datetime.fromisoformat(value.strip())
    except ValueError:
        return False
    return True


def _optional(kind, value):
    return None if value is None else kind(value)


__all__ = ["EVENT_KEYS", "SCHEDULE_KEYS", "read_event", "read_schedule", "read_time"]
