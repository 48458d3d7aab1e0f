"""Well events in runs (resim.simulator.events), CF time from a start date, and the run guard
(resim.simulator.run_checks): the per-step well series hold the new targets from each event
on and the old ones before, a shut well has exactly zero rate while the rules would reopen
it, a type switch injects, a BHP switch holds its BHP to the bit, the volumes balance to
round-off through every event, monthly reports land on the first of each month as decoded
datetimes that every reader of resim takes, a stopped run restarted across events equals the
continuous one, and a run whose balance or wells go wrong stops with a clear error and keeps
its records."""

import json
import re
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import resim
from resim.io import time_axis
from resim.io.netcdf import describe, open_results
from resim.io.run_reader import read_run
from resim.scene.case import Well, WellType
from resim.scene.events import WellEvent
from resim.scene.reader import load_case
from resim.simulator.errors import NonPhysicalError
from resim.simulator.run_checks import (
    BALANCE_TOLERANCE,
    check_record,
    check_well_values,
)
from resim.simulator.wells import WellControl

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"
DAY = 86400.0
BAR = 1e5


def quarter(end=200.0, every=25.0, spacing=40.0):
    """The quarter five-spot on a 15 x 15 cloud, in time: end and reports every [day]."""
    case = load_case(CASES / "quarter_five_spot.toml")
    case.particles.spacing = spacing
    schedule = case.schedule
    schedule.end_pvi = schedule.report_every_pvi = None
    schedule.end, schedule.report_every = end * DAY, every * DAY
    return case


def with_second_producer(case, status="open"):
    """A BHP producer P2 at 150 bar in the corner (600 m, 0)."""
    case.wells.append(Well("P2", np.array([600.0, 0.0]), WellType.PRODUCER, bhp=150 * BAR,
                           status=status))
    return case


def series(dataset, name, well):
    """(step end times [s], the per-step variable ``well_step_<name>`` of well index ``well``)."""
    return time_axis.seconds(dataset, "step_time"), dataset[f"well_step_{name}"].values[:, well]


def integrated(dataset, name, times):
    """The step rates ``name`` (S, W) integrated from 0 to each of ``times`` [s]."""
    ends = time_axis.seconds(dataset, "step_time")
    starts = np.concatenate(([0.0], ends[:-1]))
    covered = np.clip(np.asarray(times)[:, None] - starts[None, :], 0.0,
                      (ends - starts)[None, :])
    return covered @ dataset[name].values


def assert_consistent(dataset):
    """Water balance at round-off at every record, and every well's cumulative volumes the
    integral of its per-step rates (through every event)."""
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-12
    times = time_axis.seconds(dataset)
    for phase in ("water", "oil"):
        cumulative = dataset[f"well_cumulative_{phase}"].values
        steps = integrated(dataset, f"well_step_{phase}_rate", times)
        assert np.abs(cumulative - steps).max() <= 1e-9 * max(np.abs(cumulative).max(), 1.0)


# ------------------------------------------------------------------------------- events

def test_a_rate_event_holds_the_new_target_from_its_time_and_the_old_before(tmp_path):
    case = quarter()
    old = case.wells[0].rate
    case.schedule.events = [WellEvent(50 * DAY, "I1", rate=100 / DAY)]
    dataset, summary = resim.run(case, tmp_path / "rate.nc", return_summary=True)
    time, water = series(dataset, "water_rate", 0)
    assert 50 * DAY in time                          # a step lands on the event
    before, after = time <= 50 * DAY, time > 50 * DAY
    assert before.sum() >= 2 and after.sum() >= 3   # measured 2 and 4 steps
    np.testing.assert_allclose(water[before], -old, rtol=1e-14)
    np.testing.assert_allclose(water[after], -100 / DAY, rtol=1e-14)
    # the producer follows at its BHP: what goes in comes out
    _, produced = series(dataset, "water_rate", 1)
    liquid = produced + series(dataset, "oil_rate", 1)[1]
    np.testing.assert_allclose(liquid[after], 100 / DAY, rtol=1e-9)
    # the report at the event shows the wells after it; the one before, the old rate
    records = time_axis.seconds(dataset)
    at = {t: k for k, t in enumerate(records)}
    assert dataset["well_water_rate"].values[at[25 * DAY], 0] == pytest.approx(-old, rel=1e-14)
    assert dataset["well_water_rate"].values[at[50 * DAY], 0] == \
        pytest.approx(-100 / DAY, rel=1e-14)
    assert_consistent(dataset)
    assert summary.events == ("day 50: I1 rate 100 m3/day",)
    fired = json.loads(dataset.attrs["events"])
    assert fired == [{"index": 0, "time": 50 * DAY, "well": "I1",
                      "changes": {"rate": 100 / DAY}}]


def test_a_shut_well_has_zero_rate_while_the_rules_would_reopen_it(tmp_path):
    case = with_second_producer(quarter())
    case.schedule.events = [WellEvent(40 * DAY, "P2", status="shut"),
                            WellEvent(120 * DAY, "P2", status="open")]
    dataset = resim.run(case, tmp_path / "shut.nc")
    time, water = series(dataset, "water_rate", 2)
    liquid = water + series(dataset, "oil_rate", 2)[1]
    control, bhp = series(dataset, "control", 2)[1], series(dataset, "bhp", 2)[1]
    shut = (time > 40 * DAY) & (time <= 120 * DAY)
    assert shut.sum() >= 3
    assert np.all(liquid[shut] == 0.0) and np.all(control[shut] == WellControl.SHUT)
    # a shut well reports its particle pressure: above its BHP of 150 bar, so the rules would
    # have reopened it (a producer reopens when the reservoir is above its BHP)
    assert bhp[shut].min() > 150 * BAR + 1 * BAR
    assert np.all(liquid[time <= 40 * DAY] > 0) and np.all(liquid[time > 120 * DAY] > 0)
    assert np.all(control[time > 120 * DAY] == WellControl.BHP)
    cumulative = dataset["well_cumulative_oil"].values[:, 2]
    records = time_axis.seconds(dataset)
    inside = (records >= 40 * DAY) & (records <= 120 * DAY)
    assert np.ptp(cumulative[inside]) == 0.0
    assert_consistent(dataset)


def test_a_well_that_starts_shut_flows_only_once_opened(tmp_path):
    case = with_second_producer(quarter(end=100.0), status="shut")
    case.schedule.events = [WellEvent(60 * DAY, "P2", status="open")]
    dataset = resim.run(case, tmp_path / "opened.nc")
    time, water = series(dataset, "water_rate", 2)
    liquid = water + series(dataset, "oil_rate", 2)[1]
    assert np.all(liquid[time <= 60 * DAY] == 0.0)
    assert np.all(liquid[time > 60 * DAY] > 1.0 / DAY)
    assert dataset["well_control"].values[0, 2] == WellControl.SHUT
    assert_consistent(dataset)


def test_a_producer_switched_to_an_injector_injects_water(tmp_path):
    case = with_second_producer(quarter())
    case.schedule.events = [WellEvent(75 * DAY, "P2", type=WellType.INJECTOR, rate=50 / DAY)]
    dataset = resim.run(case, tmp_path / "type.nc")
    time, water = series(dataset, "water_rate", 2)
    oil = series(dataset, "oil_rate", 2)[1]
    after = time > 75 * DAY
    np.testing.assert_allclose(water[after], -50 / DAY, rtol=1e-14)
    assert np.all(oil[after] == 0.0) and np.all(oil[~after] > 0)
    records = time_axis.seconds(dataset)
    injected = dataset["cumulative_water_injected"].values
    k75, end = list(records).index(75 * DAY), len(records) - 1
    assert injected[end] - injected[k75] == pytest.approx(250 / DAY * 125 * DAY, rel=1e-12)
    assert dataset["well_cumulative_water"].values[end, 2] < \
        dataset["well_cumulative_water"].values[k75, 2]
    assert_consistent(dataset)


def test_a_switch_to_bhp_holds_the_bhp_to_the_bit(tmp_path):
    case = quarter()
    case.schedule.events = [WellEvent(60 * DAY, "I1", control="bhp", bhp=180 * BAR)]
    dataset = resim.run(case, tmp_path / "bhp.nc")
    time, bhp = series(dataset, "bhp", 0)
    control = series(dataset, "control", 0)[1]
    after = time > 60 * DAY
    assert np.all(bhp[after] == 180 * BAR) and np.all(control[after] == WellControl.BHP)
    assert np.all(control[~after] == WellControl.RATE) and np.all(bhp[~after] > 200 * BAR)
    water = series(dataset, "water_rate", 0)[1]
    assert np.all(water[after] < 0) and np.all(np.abs(water[after]) < 200 / DAY)
    assert_consistent(dataset)


def test_a_switch_to_rate_takes_the_new_rate_and_limit(tmp_path):
    case = quarter(end=150.0)
    case.schedule.events = [WellEvent(50 * DAY, "P1", control="rate", rate=150 / DAY,
                                      bhp_limit=120 * BAR),
                            WellEvent(50 * DAY, "I1", control="bhp", bhp=320 * BAR)]
    dataset = resim.run(case, tmp_path / "rate_control.nc")
    time, water = series(dataset, "water_rate", 1)
    liquid = water + series(dataset, "oil_rate", 1)[1]
    after = time > 50 * DAY
    np.testing.assert_allclose(liquid[after], 150 / DAY, rtol=1e-14)
    assert np.all(series(dataset, "control", 1)[1][after] == WellControl.RATE)
    assert np.all(series(dataset, "bhp", 1)[1][after] > 120 * BAR)
    assert np.all(series(dataset, "bhp", 0)[1][after] == 320 * BAR)
    assert_consistent(dataset)


def test_events_that_leave_no_pressure_datum_are_refused_before_the_run(tmp_path):
    from resim.simulator.errors import IllPosedError

    case = quarter(end=150.0)
    case.schedule.events = [WellEvent(50 * DAY, "P1", control="rate", rate=200 / DAY,
                                      bhp_limit=120 * BAR)]
    with pytest.raises(IllPosedError, match=r"at t = 50 day no open well holds a bottom-hole "
                                            r"pressure \(I1: rate, P1: rate\)"):
        resim.run(case, tmp_path / "no_datum.nc")
    assert not (tmp_path / "no_datum.nc").exists()


# --------------------------------------------------------------------- dates and readers

@pytest.fixture(scope="module")
def dated(tmp_path_factory):
    """A year of monthly reports from 2027-01-01 with events by date."""
    case = quarter()
    schedule = case.schedule
    schedule.start_date = datetime(2027, 1, 1)
    schedule.end, schedule.report_every, schedule.report_months = 365 * DAY, None, 1
    schedule.events = [WellEvent(73 * DAY, "I1", rate=100 / DAY),        # 2027-03-15
                       WellEvent(181 * DAY, "I1", control="bhp", bhp=250 * BAR)]
    path = tmp_path_factory.mktemp("dated") / "dated.nc"
    dataset, summary = resim.run(case, path, return_summary=True)
    return case, path, dataset, summary


def test_monthly_reports_land_on_the_first_of_each_month_as_decoded_dates(dated):
    _, path, dataset, summary = dated
    months = np.array([f"2027-{m:02d}-01" for m in range(1, 13)] + ["2028-01-01"],
                      dtype="datetime64[ns]")
    with xr.open_dataset(path, engine="h5netcdf") as opened:       # plain xarray decodes
        assert opened["time"].dtype == np.dtype("datetime64[ns]")
        assert np.array_equal(opened["time"].values, months)
        assert np.datetime64("2027-03-15") in opened["step_time"].values
        assert opened["time"].encoding["units"] == "seconds since 2027-01-01 00:00:00"
        assert opened["time"].encoding["calendar"] == "proleptic_gregorian"
    assert np.array_equal(dataset["time"].values, months)
    starts = [datetime(2027, m, 1) for m in range(1, 13)] + [datetime(2028, 1, 1)]
    seconds = [(day - datetime(2027, 1, 1)).total_seconds() for day in starts]
    assert time_axis.seconds(dataset).tolist() == seconds
    with h5py_file(path) as f:                                      # stored: seconds
        assert f["time"][:].tolist() == seconds
    assert summary.events == ("day 73 (2027-03-15 00:00:00): I1 rate 100 m3/day",
                              "day 181 (2027-07-01 00:00:00): I1 bhp 250 bar, control bhp")
    assert [event["date"] for event in json.loads(dataset.attrs["events"])] == \
        ["2027-03-15 00:00:00", "2027-07-01 00:00:00"]
    assert_consistent(dataset)


@contextmanager
def h5py_file(path):
    import h5py

    with h5py.File(path, "r") as f:
        yield f


def test_every_reader_of_resim_takes_a_file_with_dates(dated, tmp_path):
    from resim.io.export import export
    from resim.io.field_units import write_field_units
    from resim.io.plotting import plot_results
    from resim.io.run_info import well_sites
    from resim.study.results import member_indicators

    case, path, dataset, _ = dated
    xr.testing.assert_identical(read_run(path, lazy=False), open_results(path))
    with read_run(path) as lazy:
        assert np.array_equal(lazy["time"].values, dataset["time"].values)
    figures = plot_results(path, tmp_path / "figures")
    assert any(p.name.startswith("saturation_t") for p in figures) and \
        any(p.name == "bhp.png" for p in figures)
    written = export(path, tmp_path / "run.pvd")
    assert len(written.files) >= 13 and all(Path(p).exists() for p in written.files)
    row = member_indicators(path, case)
    assert row["end_day"] == 365.0 and 0 < row["recovery"] < 1
    assert [site.name for site in well_sites(dataset)] == ["I1", "P1"]
    field = write_field_units(path)
    with xr.open_dataset(field, engine="h5netcdf") as converted:
        assert np.array_equal(converted["time"].values, dataset["time"].values)
    info = describe(path)
    assert info.n_records == 13 and info.last_time == 365 * DAY


def test_a_restart_with_another_start_date_is_refused(tmp_path):
    case = quarter(end=50.0)
    case.schedule.start_date = datetime(2027, 1, 1)
    path = tmp_path / "dated.nc"
    resim.run(case, path)
    case.schedule.start_date = datetime(2027, 2, 1)
    case.schedule.end = 75 * DAY
    with pytest.raises(resim.RestartError, match="counts its time from start_date 2027-01-01 "
                                                 "00:00:00, the case from 2027-02-01 00:00:00"):
        resim.run(case, path, restart=True)


def test_without_a_start_date_time_stays_seconds(tmp_path):
    dataset = resim.run(quarter(end=50.0), tmp_path / "seconds.nc")
    assert dataset["time"].dtype == np.float64 and dataset["time"].attrs["units"] == "s"
    assert dataset["time"].values.tolist() == [0.0, 25 * DAY, 50 * DAY]
    assert "start_date" not in dataset.attrs and "events" not in dataset.attrs


# ---------------------------------------------------------------------------- restart

class StopAt:
    """Stop requests that arrive at the first check after the run's own steps passed
    ``time`` [s] (a signal at a known point)."""

    def __init__(self, time):
        self.time, self.now, self.signal_name = time, 0.0, None

    def check(self):
        if self.now > self.time:
            from resim.simulator.interrupts import RunInterrupted
            raise RunInterrupted("SIGTERM")


def stop_and_restart(case_factory, path, time, monkeypatch):
    from resim.simulator import run as run_module
    from resim.simulator import stepper

    stop, take_step = StopAt(time), stepper.take_step

    def watched(setup, state, *args, **kwargs):
        taken = take_step(setup, state, *args, **kwargs)
        if not kwargs.get("side"):
            stop.now = state.time
        return taken

    @contextmanager
    def requests():
        yield stop

    with monkeypatch.context() as patch:
        patch.setattr(run_module, "stop_requests", requests)
        patch.setattr(stepper, "take_step", watched)
        with pytest.raises(resim.RunInterrupted) as stopped:
            resim.run(case_factory(), path)
    return stopped.value, resim.run(case_factory(), path, restart=True)


def events_case():
    case = with_second_producer(quarter())
    case.schedule.events = [WellEvent(40 * DAY, "P2", status="shut"),
                            WellEvent(90 * DAY, "I1", rate=120 / DAY),
                            WellEvent(120 * DAY, "P2", status="open"),
                            WellEvent(150 * DAY, "I1", control="bhp", bhp=220 * BAR)]
    return case


def compressible_case():
    """A compressible quarter five-spot whose producer is shut in and opened again."""
    case = load_case(CASES / "quarter_five_spot_schedule.toml")
    case.particles.spacing = 40.0
    case.schedule.end = 620 * DAY
    return case


@pytest.mark.parametrize("factory, stop_between", [(events_case, (40, 120)),
                                                   (compressible_case, (181, 425))])
def test_a_run_stopped_and_restarted_across_events_equals_the_continuous_run(
        tmp_path, monkeypatch, factory, stop_between):
    continuous = resim.run(factory(), tmp_path / "continuous.nc")
    stop, restarted = stop_and_restart(factory, tmp_path / "stopped.nc",
                                       np.mean(stop_between) * DAY, monkeypatch)
    assert stop_between[0] * DAY < stop.time < stop_between[1] * DAY
    assert np.array_equal(restarted["time"].values, continuous["time"].values)
    for name in ("water_saturation", "pressure", "cumulative_oil", "well_bhp",
                 "well_water_rate", "well_cumulative_water", "well_control"):
        a, b = restarted[name].values, continuous[name].values
        assert a.shape == b.shape and np.abs(a - b).max() <= 1e-12 * np.abs(b).max(), name
    for name in ("well_step_water_rate", "well_step_bhp", "well_step_control"):
        a, b = restarted[name].values, continuous[name].values
        assert a.shape == b.shape and np.abs(a - b).max() <= 1e-12 * np.abs(b).max(), name
    assert restarted.attrs["events"] == continuous.attrs["events"]
    assert len(json.loads(restarted.attrs["events"])) == 4
    assert_consistent(restarted)


# ------------------------------------------------------------------------------ guard

def test_the_tolerance_is_far_above_what_the_shipped_cases_reach():
    # measured: the largest |water_volume_balance_relative| of any record of the shipped
    # cases is 1.1e-14 (inclusion_low_perm); a broken run reaches 1e-3 .. 0.5
    assert 1e-12 <= BALANCE_TOLERANCE <= 1e-6


def imbalanced(monkeypatch, after=5, volume=1e-3):
    """Make every transport step after the ``after``-th lose ``volume`` of the pore volume
    of water from the cumulative injection (a broken component)."""
    from resim.simulator import stepper

    accumulate, calls = stepper._accumulate, [0]

    def leaky(setup, state, interval, step, dt):
        result = accumulate(setup, state, interval, step, dt)
        calls[0] += 1
        if calls[0] > after:
            state.water_injected -= volume * setup.total_pore_volume
        return result

    monkeypatch.setattr(stepper, "_accumulate", leaky)


def test_a_run_whose_balance_breaks_stops_and_keeps_its_records(tmp_path, monkeypatch):
    imbalanced(monkeypatch)
    path = tmp_path / "broken.nc"
    with pytest.raises(NonPhysicalError, match=r"water volume balance error is -?[0-9.e-]+ of "
                                               r"the pore volume, beyond the tolerance 1e-08"):
        resim.run(quarter(), path)
    info = describe(path)
    assert info.status.startswith("failed: NonPhysicalError: at t = ")
    assert info.n_records >= 2
    kept = open_results(path)
    balance = np.abs(kept["water_volume_balance_relative"].values)
    assert balance[:-1].max() <= BALANCE_TOLERANCE < balance[-1]   # the bad one is kept too
    assert kept.sizes["well_step"] >= 1


def test_the_command_exits_non_zero_with_one_line(tmp_path, monkeypatch, capsys):
    from resim.cli import main

    imbalanced(monkeypatch)
    scene = tmp_path / "quarter.toml"
    scene.write_text((CASES / "quarter_five_spot.toml").read_text()
                     .replace('"../models/', f'"{ROOT}/models/')
                     .replace('spacing = "10 m"', 'spacing = "40 m"'))
    code = main(["run", str(scene), "-o", str(tmp_path / "broken.nc"), "--quiet"])
    error = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(error) == 1
    assert error[0].startswith("resim run: at t = ") and "water volume balance error" in \
        error[0] and error[0].endswith(f"the reports written so far are in "
                                       f"{tmp_path / 'broken.nc'}")


@pytest.mark.parametrize("rates, bhp, message", [
    ([1e-3, np.nan], [2e7, 1e7], "well 'P1' has a rate of nan m^3/s"),
    ([1e-3, -1e-3], [2e7, -1.6e6], "well 'P1' has a bottom-hole pressure of -16 bar"),
    ([1e-3, -1e-3], [np.inf, 1e7], "well 'I1' has a bottom-hole pressure of inf bar"),
    ([1e-3, 0.0], [2e7, 0.0], "well 'P1' has a bottom-hole pressure of 0 bar"),
])
def test_a_well_in_a_state_no_well_can_be_in_stops_the_run(rates, bhp, message):
    with pytest.raises(NonPhysicalError, match=re.escape(f"at t = 2 day {message}")):
        check_well_values(["I1", "P1"], rates, bhp, 2 * DAY)
    check_well_values(["I1", "P1"], [1e-3, -1e-3], [2e7, 1e7], 2 * DAY)     # physical


def test_a_record_beyond_the_tolerance_is_refused_and_one_within_it_is_not():
    values = {"water_volume_balance_relative": 0.5 * BALANCE_TOLERANCE,
              "well_water_rate": np.array([-1e-3]), "well_oil_rate": np.array([0.0]),
              "well_bhp": np.array([2e7])}
    check_record(values, DAY, ["I1"])
    for bad in (2 * BALANCE_TOLERANCE, -0.2, np.nan):
        with pytest.raises(NonPhysicalError, match="water volume balance error"):
            check_record({**values, "water_volume_balance_relative": bad}, DAY, ["I1"])


def test_a_non_physical_bhp_from_the_pressure_update_stops_the_run(tmp_path, monkeypatch):
    from resim.simulator import stepper

    build, calls = stepper.build_interval, [0]

    def negative(setup, state, update):
        interval = build(setup, state, update)
        calls[0] += 1
        if calls[0] > 3:
            interval.well_bhp = np.array([interval.well_bhp[0], -16e5])
        return interval

    monkeypatch.setattr(stepper, "build_interval", negative)
    path = tmp_path / "negative.nc"
    with pytest.raises(NonPhysicalError, match="well 'P1' has a bottom-hole pressure of -16 "
                                               "bar"):
        resim.run(quarter(), path)
    assert describe(path).status.startswith("failed: NonPhysicalError")
    assert describe(path).n_records >= 1


# ------------------------------------------------------------------------- shipped case

def test_the_shipped_schedule_case_fires_its_events_on_their_dates(tmp_path):
    case = load_case(CASES / "quarter_five_spot_schedule.toml")
    case.particles.spacing = 40.0
    dataset, summary = resim.run(case, tmp_path / "shipped.nc", return_summary=True)
    assert dataset["time"].values[0] == np.datetime64("2027-01-01")
    assert dataset["time"].values[-1] == np.datetime64("2030-01-01")
    assert dataset.sizes["time"] == 37
    assert [line.split(": ")[0] for line in summary.events] == [
        "day 181 (2027-07-01 00:00:00)", "day 365 (2028-01-01 00:00:00)",
        "day 425 (2028-03-01 00:00:00)", "day 547 (2028-07-01 00:00:00)"]
    time, water = series(dataset, "water_rate", 1)
    liquid = water + series(dataset, "oil_rate", 1)[1]
    shut = (time > 365 * DAY) & (time <= 425 * DAY)
    assert np.all(liquid[shut] == 0.0)
    np.testing.assert_allclose(liquid[(time > 181 * DAY) & (time <= 365 * DAY)], 150 / DAY,
                               rtol=1e-12)
    bhp, control = series(dataset, "bhp", 0)[1], series(dataset, "control", 0)[1]
    held = (time > 547 * DAY) & (control == WellControl.BHP)
    assert held.sum() >= 0.8 * (time > 547 * DAY).sum() and np.all(bhp[held] == 250 * BAR)
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-12
