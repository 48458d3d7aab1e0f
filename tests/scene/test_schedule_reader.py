"""Schedules in scenes: start dates, report dates and calendar cadences, well events and shut
wells, read into seconds since the start, checked with the event and key named, and written
back by the scene writer bit for bit."""

from datetime import datetime
from pathlib import Path

import pytest
from scene.test_writer import assert_same

from resim.scene.dates import add_months
from resim.scene.reader import loads_case
from resim.scene.writer import case_to_toml

ROOT = Path(__file__).resolve().parents[2]
DAY = 86400.0
BAR = 1e5
SCHEDULE = '''[schedule]
end_pvi = 1.0                   # stop after 1 pore volume injected (or end = "3600 day")
report_every_pvi = 0.05         # write a report every 0.05 PVI (or report_every = "180 day")'''


def scene(schedule, wells=None):
    """The quarter five-spot's text with its [schedule] replaced (and its wells, given as
    {old: new} text replacements)."""
    text = (ROOT / "cases" / "quarter_five_spot.toml").read_text()
    text = text.replace('"../models/', f'"{ROOT}/models/').replace(SCHEDULE, schedule)
    for old, new in (wells or {}).items():
        assert old in text
        text = text.replace(old, new)
    return text


def read(schedule, wells=None):
    return loads_case(scene(schedule, wells), ROOT / "cases" / "test.toml")


def error(schedule, wells=None):
    with pytest.raises(ValueError) as raised:
        read(schedule, wells)
    return str(raised.value).split(": ", 1)[1]     # without the scene's path


EVENTS = '''[schedule]
start_date = 2027-01-01
end = 2029-01-01
report_every = "monthly"

[[schedule.events]]
date = 2027-03-15
well = "I1"
rate = "100 m3/day"
bhp_limit = "300 bar"

[[schedule.events]]
time = "200 day"
well = "P1"
control = "rate"
rate = "150 m3/day"
bhp_limit = "100 bar"

[[schedule.events]]
time = "200 day"
well = "I1"
control = "bhp"
bhp = "250 bar"

[[schedule.events]]
date = "2028-01-01T12:00:00"
well = "P1"
status = "shut"

[[schedule.events]]
date = 2028-03-01
well = "P1"
status = "open"
rate = "80 m3/day"
'''


def test_dates_and_calendar_reports_are_seconds_since_the_start_date():
    case = read(EVENTS)
    schedule = case.schedule
    assert schedule.start_date == datetime(2027, 1, 1)
    assert schedule.end == (365 + 366) * DAY                  # 2028 is a leap year
    assert schedule.report_months == 1 and schedule.report_every is None
    times = [event.time for event in schedule.events]
    assert times == [73 * DAY, 200 * DAY, 200 * DAY, 365.5 * DAY, (365 + 31 + 29) * DAY]
    first = schedule.events[0]
    assert first.rate == pytest.approx(100 / DAY, rel=1e-15) and first.bhp_limit == 300 * BAR
    assert (schedule.events[2].control, schedule.events[2].bhp) == ("bhp", 250 * BAR)
    assert schedule.events[3].status == "shut" and schedule.events[4].rate == \
        pytest.approx(80 / DAY, rel=1e-15)


@pytest.mark.parametrize("every, months", [('"monthly"', 1), ('"quarterly"', 3),
                                           ('"yearly"', 12), ('"3 month"', 3),
                                           ('"2 year"', 24), ('"1 month"', 1)])
def test_calendar_cadences_with_a_start_date(every, months):
    case = read(f'[schedule]\nstart_date = 2027-01-31\nend = "3 year"\n'
                f'report_every = {every}\n')
    assert case.schedule.report_months == months
    # "3 year" is three calendar years from the start date
    assert case.schedule.end == (365 + 365 + 366) * DAY


def test_without_a_start_date_a_month_is_a_fixed_interval_and_the_words_are_refused():
    case = read('[schedule]\nend = "360 day"\nreport_every = "1 month"\n')
    assert case.schedule.report_every == 30.4375 * DAY       # pint's month, as before
    assert case.schedule.report_months is None
    assert error('[schedule]\nend = "360 day"\nreport_every = "monthly"\n').startswith(
        "schedule.report_every: 'monthly' counts calendar months from start_date; give "
        "[schedule] start_date")


def test_report_dates_and_times():
    case = read('[schedule]\nstart_date = 2027-01-01\nend = 2028-01-01\n'
                'report_dates = [2027-02-01, 2027-06-01T06:00:00, "2027-12-31"]\n')
    assert case.schedule.report_times == [31 * DAY, (151 + 0.25) * DAY, 364 * DAY]
    case = read('[schedule]\nend = "100 day"\nreport_times = ["1 week", "10 day", "99 day"]\n')
    assert case.schedule.report_times == [7 * DAY, 10 * DAY, 99 * DAY]
    assert error('[schedule]\nend = "100 day"\nreport_times = ["10 day", "7 day"]\n') == \
        "schedule.report_times[1]: 604800 s is not after the report before it (864000 s); " \
        "give them in order"


def test_months_are_counted_from_the_start_without_drift():
    start = datetime(2027, 1, 31)
    assert [add_months(start, k).day for k in range(4)] == [31, 28, 31, 30]
    assert add_months(datetime(2028, 1, 31), 1) == datetime(2028, 2, 29)
    assert add_months(start, 13) == datetime(2028, 2, 29)


@pytest.mark.parametrize("event, message", [
    ('time = "10 day"\nwell = "P9"\nrate = "1 m3/day"',
     "schedule.events[0].well: no well 'P9'; the wells are 'I1', 'P1'"),
    ('time = "10 day"\nwell = "I1"\nrat = "1 m3/day"',
     "schedule.events[0].rat: unknown key (did you mean 'rate'?)"),
    ('time = "10 day"\nwell = "I1"\nrate = "100 bar"',
     "schedule.events[0].rate: '100 bar' has dimension of pressure, expected rate"),
    ('time = "10 day"\nwell = "I1"\nrate = "-100 m3/day"',
     "schedule.events[0].rate: give the rate as a positive magnitude"),
    ('date = 2027-03-01\nwell = "I1"\nrate = "10 m3/day"',
     "schedule.events[0].date: a date needs [schedule] start_date (the date of time 0)"),
    ('time = "4000 day"\nwell = "I1"\nrate = "10 m3/day"',
     "schedule.events[0].time: the event at 3.456e+08 s is not before the end of the run"),
    ('time = "10 day"\nwell = "P1"\ncontrol = "rate"',
     ("schedule.events[0].control: switching 'P1' to rate control needs its target in the "
      "same event: give 'rate'")),
    ('time = "10 day"\nwell = "P1"\nrate = "10 m3/day"',
     ("schedule.events[0].rate: well 'P1' is under bhp control here; to give it a rate "
      "switch it with control = 'rate'")),
    ('time = "10 day"\nwell = "I1"\nbhp = "200 bar"',
     "schedule.events[0].bhp: well 'I1' is under rate control here"),
    ('time = "10 day"\nwell = "P1"\nbhp_limit = "20 bar"',
     "schedule.events[0].bhp_limit: well 'P1' is under bhp control here"),
    ('time = "10 day"\nwell = "P1"\ntype = "injector"',
     "schedule.events[0].type: switching 'P1' to a injector needs its new target"),
    ('time = "10 day"\nwell = "P1"\ntype = "producer"\nbhp = "100 bar"',
     "schedule.events[0].type: well 'P1' is already a producer"),
    ('time = "10 day"\nwell = "P1"\nstatus = "open"',
     "schedule.events[0].status: well 'P1' is already open here"),
    ('time = "10 day"\nwell = "P1"\nstatus = "closed"',
     "schedule.events[0].status: 'closed' is not valid"),
    ('time = "10 day"\nwell = "P1"\ncontrol = "bhp"\nbhp = "100 bar"\nbhp_limit = "50 bar"',
     "schedule.events[0].bhp_limit: only a rate-controlled well has a BHP limit"),
    ('time = "10 day"\nwell = "P1"',
     "schedule.events[0]: the event changes nothing"),
    ('well = "P1"\nstatus = "shut"',
     "schedule.events[0]: give exactly one of 'time' (e.g. '100 day') or 'date'"),
    ('time = "10 day"\ndate = 2027-01-01\nwell = "P1"\nstatus = "shut"',
     "schedule.events[0]: give exactly one of 'time' (e.g. '100 day') or 'date'"),
])
def test_bad_events_are_refused_naming_the_event_and_key(event, message):
    schedule = f'[schedule]\nend = "3600 day"\nreport_every = "100 day"\n\n' \
               f'[[schedule.events]]\n{event}\n'
    assert error(schedule).startswith(message), error(schedule)


def test_shutting_every_well_of_an_incompressible_reservoir_is_refused():
    events = '[schedule]\nend = "3600 day"\nreport_every = "100 day"\n' \
             '[[schedule.events]]\ntime = "5 day"\nwell = "I1"\ncontrol = "bhp"\n' \
             'bhp = "200 bar"\n[[schedule.events]]\ntime = "10 day"\nwell = "P1"\n' \
             'status = "shut"\n'
    assert read(events).schedule.events[1].status == "shut"     # I1 holds the pressure
    assert error(events + '[[schedule.events]]\ntime = "20 day"\nwell = "I1"\n'
                          'status = "shut"\n').startswith(
        "schedule.events[2] (at 1.728e+06 s): every well is shut ('I1', 'P1') and no "
        "boundary face is open: an incompressible reservoir then has no pressure level")


def test_an_event_date_before_the_start_and_a_report_date_without_one_are_refused():
    assert error('[schedule]\nstart_date = 2027-01-01\nend = "100 day"\n'
                 'report_every = "10 day"\n[[schedule.events]]\ndate = 2026-12-01\n'
                 'well = "P1"\nbhp = "100 bar"\n').startswith(
        "schedule.events[0].date: 2026-12-01 00:00:00 is before start_date 2027-01-01 00:00:00")
    assert error('[schedule]\nend = "100 day"\nreport_dates = [2027-02-01]\n').startswith(
        "schedule.report_dates: dates need [schedule] start_date")


def test_an_unbalanced_drive_after_an_event_is_refused_before_any_work():
    rate_wells = {'bhp = "150 bar"                 # bottom-hole pressure control (instead '
                  'of a rate)': 'rate = "200 m3/day"', 'bhp_limit = "400 bar"': ''}
    balanced = '[schedule]\nend = "100 day"\nreport_every = "10 day"\n'
    assert read(balanced, rate_wells).wells[1].rate == pytest.approx(200 / DAY, rel=1e-15)
    assert error(balanced + '[[schedule.events]]\ntime = "10 day"\nwell = "I1"\n'
                            'rate = "300 m3/day"\n', rate_wells).startswith(
        "schedule.events[0] (at 864000 s): no well or face fixes a pressure, so the "
        "incompressible flow needs injection = production")


def test_a_well_may_start_shut_and_is_opened_by_an_event():
    wells = {'allow_crossflow = false         # default: the producer never injects':
             'status = "shut"'}
    case = read('[schedule]\nend = "100 day"\nreport_every = "10 day"\n'
                '[[schedule.events]]\ntime = "20 day"\nwell = "P1"\nstatus = "open"\n', wells)
    assert case.wells[1].status == "shut" and case.wells[0].status == "open"
    assert error('[schedule]\nend = "100 day"\nreport_every = "10 day"\n',
                 {'allow_crossflow = false         # default: the producer never injects':
                  'status = "closed"'}).startswith("wells[1].status: 'closed' is not valid")


def test_the_writer_gives_back_the_schedule_bit_for_bit(tmp_path):
    calendar = ('[schedule]\nstart_date = 2027-01-31T06:30:00\nend_pvi = 0.5\n'
                'report_every = "2 month"\n')
    dates = ('[schedule]\nstart_date = 2027-01-01\nend = 2027-12-01\n'
             'report_dates = [2027-02-01, 2027-06-01T06:00:00]\n'
             '[[schedule.events]]\ntime = "100 day"\nwell = "P1"\ntype = "injector"\n'
             'rate = "10 m3/day"\n')
    for text in (EVENTS, calendar, dates):
        case = read(text)
        written = case_to_toml(case)
        back = loads_case(written, tmp_path / "resolved.toml")
        assert_same(case, back)
        assert "[[schedule.events]]" in written or not case.schedule.events
    shut = read('[schedule]\nend = "100 day"\nreport_every = "10 day"\n'
                '[[schedule.events]]\ntime = "20 day"\nwell = "P1"\nstatus = "open"\n',
                {'allow_crossflow = false         # default: the producer never injects':
                 'status = "shut"'})
    assert_same(shut, loads_case(case_to_toml(shut), tmp_path / "shut.toml"))
