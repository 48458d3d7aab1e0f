"""The per-step well series of a run (resim.io.well_series) and what the summary says of wells
that hit a limit (resim.simulator.summary): shapes and units, the report cumulatives
integrated back from the step rates, continuity over a restart, independence of the report
cadence, breakthrough between the reports that bracket it, the limit messages."""

import re
from pathlib import Path

import numpy as np
import pytest

import resim
from resim.io.well_series import STEP_VARIABLES, breakthrough
from resim.simulator.wells import WellControl

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"
DAY = 86400.0
BAR = 1e5


def quarter(end_pvi=0.5, every=0.05, spacing=40.0, transport=None):
    case = resim.load_case(CASES_DIR / "quarter_five_spot.toml")
    case.particles.spacing = spacing
    case.schedule.end_pvi, case.schedule.report_every_pvi = end_pvi, every
    if transport is not None:
        case.numerics.transport = transport
    return case


def favourable(limit):
    """Water 5 cP pushing oil 1 cP: the injector's BHP rises as water fills the reservoir
    (210 bar at the start to 273 bar at 0.5 PVI without a limit)."""
    case = quarter()
    case.fluid.water.viscosity, case.fluid.oil.viscosity = 5e-3, 1e-3
    case.wells[0].bhp_limit = limit
    return case


def integrated(dataset, name, times):
    """The step rates ``name`` (S, W) integrated from 0 to each of ``times``: constant over
    each step, as the stepper integrates them."""
    ends = dataset["step_time"].values
    starts = np.concatenate(([0.0], ends[:-1]))
    rates = dataset[name].values
    covered = np.clip(np.asarray(times)[:, None] - starts[None, :], 0.0,
                      (ends - starts)[None, :])
    return covered @ rates


@pytest.fixture(scope="module")
def flood():
    dataset, summary = resim.run(quarter(), return_summary=True)
    return dataset, summary


# ---------------------------------------------------------------------------- the series

def test_the_series_has_a_row_per_step_with_units(flood):
    dataset, summary = flood
    n_steps = dataset.sizes["well_step"]
    assert n_steps == summary.steps == 64          # no retried steps: one row each
    for name, spec in STEP_VARIABLES.items():
        assert dataset[name].dims == spec.dimensions, name
        assert dataset[name].shape == ((n_steps, 2) if "well" in spec.dimensions else
                                       (n_steps,)), name
        assert dataset[name].attrs["units"] == spec.units, name
    assert np.all(np.diff(dataset["step_time"].values) > 0)
    assert dataset["step_time"].values[-1] == dataset["time"].values[-1]
    assert dataset["step_pvi"].values[-1] == pytest.approx(0.5, rel=1e-12)
    # the injector at its rate, the producer at its BHP (rates positive for production)
    assert np.allclose(dataset["well_step_water_rate"].values[:, 0], -200.0 / DAY, rtol=1e-12)
    assert np.all(dataset["well_step_control"].values == [WellControl.RATE, WellControl.BHP])
    assert np.all(dataset["well_step_bhp"].values[:, 1] == 150 * BAR)
    cut = dataset["well_step_water_cut"].values[:, 1]
    assert cut[0] == 0.0 and 0.6 < cut[-1] < 0.7 and np.all(np.diff(cut) >= -1e-12)


def test_integrating_the_step_rates_gives_the_report_cumulatives():
    # explicit transport: a report's side step carries the fractional flow of the run's own
    # next step, so the integral to every report time is the report's cumulative
    dataset = resim.run(quarter(transport="explicit"))
    times = dataset["time"].values
    for series, cumulative in (("well_step_water_rate", "well_cumulative_water"),
                               ("well_step_oil_rate", "well_cumulative_oil")):
        expected = dataset[cumulative].values
        difference = np.abs(integrated(dataset, series, times) - expected).max()
        # measured: 3e-9 m3 of 3.6e5 m3 (the round-off of the sums)
        assert difference <= 1e-12 * np.abs(expected).max(), cumulative


def test_report_cumulatives_lie_between_the_integrals_at_the_steps_around_them(flood):
    # local-implicit transport: the side step to a report is shorter than the run's step,
    # and an implicit particle's fractional flow depends on the step (55 m3 of oil apart at
    # 0.35 PVI here); the end of the run is the run's own last step
    dataset, _ = flood
    times, ends = dataset["time"].values, dataset["step_time"].values
    after = np.searchsorted(ends, times[1:-1])
    for series, cumulative in (("well_step_water_rate", "well_cumulative_water"),
                               ("well_step_oil_rate", "well_cumulative_oil")):
        expected = dataset[cumulative].values
        low = integrated(dataset, series, ends[after - 1])
        high = integrated(dataset, series, ends[after])
        slack = 1e-12 * np.abs(expected).max()
        assert np.all(np.minimum(low, high) - slack <= expected[1:-1]), cumulative
        assert np.all(expected[1:-1] <= np.maximum(low, high) + slack), cumulative
        final = integrated(dataset, series, times[-1:])[0]
        assert np.abs(final - expected[-1]).max() <= slack, cumulative


def test_a_time_dependent_run_integrates_its_steps_too():
    case = resim.load_case(CASES_DIR / "compressible_depletion.toml")
    case.particles.spacing = 60.0
    case.schedule.end, case.schedule.report_every = 40 * DAY, 10 * DAY
    dataset = resim.run(case)
    times = dataset["time"].values
    assert np.isin(times[1:], dataset["step_time"].values).all()    # steps land on reports
    for series, cumulative in (("well_step_water_rate", "well_cumulative_water"),
                               ("well_step_oil_rate", "well_cumulative_oil")):
        expected = dataset[cumulative].values
        assert np.abs(integrated(dataset, series, times) - expected).max() <= \
            1e-12 * np.abs(expected).max(), cumulative


def test_the_series_does_not_depend_on_the_report_cadence(flood):
    dataset, _ = flood
    coarse = resim.run(quarter(every=0.25))
    assert coarse.sizes["time"] == 3
    for name in STEP_VARIABLES:
        # measured: identical (the run's own steps do not see the reports)
        assert np.array_equal(coarse[name].values, dataset[name].values), name


def test_a_restart_continues_the_series_without_gaps_or_duplicates(tmp_path, flood):
    continuous, _ = flood
    path = tmp_path / "restarted.nc"
    case = quarter(end_pvi=0.25)
    first = resim.run(case, path)
    case.schedule.end_pvi = 0.5
    restarted = resim.run(case, path, restart=True)
    assert first.sizes["well_step"] < restarted.sizes["well_step"] == \
        continuous.sizes["well_step"]
    for name in STEP_VARIABLES:
        a, b = restarted[name].values, continuous[name].values
        # measured: identical (the retraced interval's pressure solve repeats to round-off)
        assert np.abs(a - b).max() <= 1e-10 * max(np.abs(b).max(), 1e-300), name


# ---------------------------------------------------------------------------- breakthrough

@pytest.mark.parametrize("cut", [1e-3, 0.01, 0.1])
def test_breakthrough_lies_between_the_reports_that_bracket_it(flood, cut):
    dataset, _ = flood
    found = breakthrough(dataset, cut=cut)
    report_cut = dataset["field_water_cut"].values
    after = int(np.flatnonzero(report_cut > cut)[0])
    times, pvi = dataset["time"].values, dataset["pvi"].values
    assert times[after - 1] <= found.time <= times[after]
    assert pvi[after - 1] <= found.pvi <= pvi[after]
    # the producer is the only producing well: the same from its own cut
    by_well = breakthrough(dataset, well="P1", cut=cut)
    assert by_well.time == pytest.approx(found.time, rel=1e-12)
    # between the two step ends where the step cuts cross (the reports are ~10 steps apart)
    ends = dataset["step_time"].values
    step_cut = dataset["well_step_water_cut"].values[:, 1]
    k = int(np.flatnonzero(step_cut > cut)[0])
    assert ends[k - 1] < found.time <= ends[k]
    assert step_cut[k - 1] <= cut < step_cut[k]


def test_breakthrough_names_bad_input(flood):
    dataset, _ = flood
    assert breakthrough(dataset, cut=0.99) is None
    with pytest.raises(ValueError, match=r"no well 'P9'; the wells are \['I1', 'P1'\]"):
        breakthrough(dataset, well="P9")
    with pytest.raises(ValueError, match="cut must be in"):
        breakthrough(dataset, cut=1.5)
    with pytest.raises(ValueError, match="no per-step well series"):
        breakthrough(dataset.drop_vars("step_time"))


# ---------------------------------------------------------------------------- limit messages

NUMBER = r"([0-9.]+)"


def test_no_message_when_no_well_hits_a_limit(flood):
    _, summary = flood
    assert summary.well_limits == ()
    lines = summary.text().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("64 transport steps")
    assert not any("hit its" in line or "was shut" in line for line in lines)


def test_an_injector_at_its_bhp_limit_to_the_end_is_reported_with_what_it_injected():
    dataset, summary = resim.run(favourable(262 * BAR), return_summary=True)
    (limit,) = summary.well_limits
    assert (limit.well, limit.control, limit.episodes, limit.to_end) == \
        ("I1", WellControl.BHP, 1, True)
    # the switch lies between the last report at rate and the first at BHP
    control = dataset["well_control"].values[:, 0]
    first = int(np.flatnonzero(control == WellControl.BHP)[0])
    times = dataset["time"].values
    assert times[first - 1] < limit.start <= times[first]
    assert np.all(control[first:] == WellControl.BHP)
    end = times[-1]
    assert limit.end == end and limit.duration == pytest.approx(end - limit.start, rel=1e-12)
    # what it injected meanwhile: the report cumulative at the end less that at the switch
    injected = -dataset["well_cumulative_water"].values[-1, 0] - \
        -integrated(dataset, "well_step_water_rate", [limit.start])[0, 0]
    assert limit.average == pytest.approx(injected / (end - limit.start), rel=1e-10)
    assert limit.average < 200.0 / DAY
    line = summary.text().splitlines()[-1]
    match = re.fullmatch(rf"I1 hit its BHP limit 262 bar from day {NUMBER} to the end "
                         rf"\({NUMBER} % of the run\); injected {NUMBER} m3/day on average "
                         r"instead of 200", line)
    assert match, line
    start_day, share, rate = (float(value) for value in match.groups())
    assert start_day == pytest.approx(limit.start / DAY, abs=0.05)
    assert share == pytest.approx(100 * (end - limit.start) / end, abs=0.5)
    assert rate == pytest.approx(limit.average * DAY, rel=1e-3)
    assert 150 < rate < 200          # measured: 189.7 m3/day from day 653.2 (65 % of the run)


def test_an_injector_at_its_bhp_limit_for_a_while_is_reported_from_when_to_when():
    case = quarter()
    case.wells[0].bhp_limit = 300 * BAR      # needs 320 bar at first, 296 by 0.05 PVI
    dataset, summary = resim.run(case, return_summary=True)
    (limit,) = summary.well_limits
    control = dataset["well_control"].values[:, 0]
    assert control[0] == WellControl.BHP and np.all(control[1:] == WellControl.RATE)
    times = dataset["time"].values
    assert limit.start == 0.0 and 0.0 < limit.end < times[1] and not limit.to_end
    injected = -integrated(dataset, "well_step_water_rate", [limit.end])[0, 0]
    assert limit.average == pytest.approx(injected / limit.end, rel=1e-12)
    line = summary.text().splitlines()[-1]
    match = re.fullmatch(rf"I1 hit its BHP limit 300 bar from day 0.0 to day {NUMBER} "
                         rf"\({NUMBER} % of the run\); injected {NUMBER} m3/day on average "
                         r"instead of 200", line)
    assert match, line
    end_day, share, rate = (float(value) for value in match.groups())
    assert end_day == pytest.approx(limit.end / DAY, abs=0.05)
    assert share == pytest.approx(100 * limit.end / times[-1], abs=0.5)
    assert 150 < rate < 200 and rate == pytest.approx(limit.average * DAY, rel=1e-3)


def test_a_restarted_run_reports_the_limit_hit_before_the_restart(tmp_path):
    _, continuous = resim.run(favourable(262 * BAR), return_summary=True)
    path = tmp_path / "run.nc"
    case = favourable(262 * BAR)
    case.schedule.end_pvi = 0.4                 # the limit is hit before 0.4 PVI
    resim.run(case, path)
    case.schedule.end_pvi = 0.5
    _, summary = resim.run(case, path, restart=True, return_summary=True)
    (limit,), (expected,) = summary.well_limits, continuous.well_limits
    assert limit.start == pytest.approx(expected.start, rel=1e-10)
    assert limit.duration == pytest.approx(expected.duration, rel=1e-10)
    assert limit.average == pytest.approx(expected.average, rel=1e-10)
