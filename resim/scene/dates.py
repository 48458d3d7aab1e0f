"""Dates of a schedule: the start date, dates as seconds since it, calendar months.

A schedule with ``start_date`` counts time from that moment; dates (``end``, the report
dates, the events' ``date``) are turned into seconds since it here, and a time in calendar
months or years (``report_every = "monthly"``, ``"3 month"``, ``end = "2 year"``) is
counted on the proleptic Gregorian calendar: month k after a start on the 31st falls on the
last day of a shorter month, always counted from the start (no drift). Without a start
date a month is pint's fixed 30.4375 days.

Dates are naive ``datetime`` s (no time zone): a TOML date is its midnight, a TOML
date-time with an offset is taken in UTC.
"""

import calendar
from datetime import UTC, date, datetime, timedelta

MONTHS_PER_YEAR = 12
CALENDAR_WORDS = {"monthly": 1, "quarterly": 3, "yearly": MONTHS_PER_YEAR}
"""``report_every`` words and the calendar months they count."""


def as_datetime(value, key):
    """The naive ``datetime`` of a TOML date or date-time (or an ISO 8601 string);
    ValueError naming ``key`` otherwise."""
    if isinstance(value, str):
        try:
            value = datetime.fromisoformat(value.strip())
        except ValueError:
            raise ValueError(f"{key}: {value!r} is not a date; give a TOML date (2027-01-01) "
                             "or date-time (2027-01-01T06:00:00)") from None
    if isinstance(value, datetime):
        if value.tzinfo is not None:
            value = value.astimezone(UTC).replace(tzinfo=None)
        return value
    if isinstance(value, date):
        return datetime(value.year, value.month, value.day)
    raise ValueError(f"{key}: expected a date (2027-01-01) or date-time "
                     f"(2027-01-01T06:00:00), got {type(value).__name__} {value!r}")


def seconds_since(start, moment):
    """[s] from ``start`` to ``moment`` (datetimes)."""
    return (moment - start) / timedelta(seconds=1)


def add_months(start, months):
    """``start`` plus a whole number of calendar ``months`` (the day clamped to the month's
    length: Jan 31 + 1 month is Feb 28 or 29)."""
    index = start.month - 1 + months
    year, month = start.year + index // MONTHS_PER_YEAR, index % MONTHS_PER_YEAR + 1
    day = min(start.day, calendar.monthrange(year, month)[1])
    return start.replace(year=year, month=month, day=day)


def month_seconds(start, months):
    """[s] from ``start`` to ``months`` calendar months after it."""
    return seconds_since(start, add_months(start, months))


def date_text(start, seconds):
    """ISO text of the moment ``seconds`` [s] after ``start`` (to the second)."""
    return (start + timedelta(seconds=round(float(seconds), 6))).isoformat(
        sep=" ", timespec="seconds")


def cf_time_units(start):
    """The CF ``units`` of times in seconds since ``start``: "seconds since 2027-01-01
    00:00:00" (calendar proleptic_gregorian)."""
    return f"seconds since {start.isoformat(sep=' ')}"


__all__ = ["CALENDAR_WORDS", "add_months", "as_datetime", "cf_time_units", "date_text",
           "month_seconds", "seconds_since"]
