"""Reports force nothing: a run's results do not depend on how often it reports (issue:
recovery 0.58205 / 0.58158 / 0.58143 for reports every 0.05 / 0.01 / 0.002 PVI before)."""

from pathlib import Path

import numpy as np
import pytest

import resim

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"
COMPARED = ("water_saturation", "pressure", "well_water_rate", "well_oil_rate", "well_bhp",
            "cumulative_oil", "well_cumulative_water", "cumulative_water_injected",
            "time_steps", "pressure_solves")


def run_every(name, every, **settings):
    case = resim.load_case(CASES_DIR / f"{name}.toml")
    case.particles.spacing = settings.pop("spacing")
    case.schedule.end_pvi, case.schedule.report_every_pvi = 0.3, every
    for key, value in settings.items():
        setattr(case.numerics, key, value)
    return resim.run(case)


@pytest.mark.parametrize("name, settings", [
    ("quarter_five_spot", {"spacing": 40.0}),
    ("quarter_five_spot", {"spacing": 40.0, "transport_order": 2}),
    ("cross_section_waterflood", {"spacing": 10.0}),     # gravity and capillarity
])
def test_results_are_independent_of_the_report_cadence_to_round_off(name, settings):
    coarse = run_every(name, 0.1, **dict(settings))
    fine = run_every(name, 0.02, **dict(settings))
    assert coarse.sizes["time"] == 4 and fine.sizes["time"] == 16
    common = fine.isel(time=slice(0, None, 5))
    assert np.allclose(common["time"].values, coarse["time"].values, rtol=1e-12, atol=0)
    for variable in COMPARED:
        a, b = common[variable].values, coarse[variable].values
        # measured: identical (0.0 difference)
        assert np.abs(a - b).max() <= 1e-11 * max(np.abs(b).max(), 1e-300), variable


def test_a_reservoir_at_rest_runs_to_its_end_in_one_step():
    # no flow (a pressure face only): no step limit. The step is bounded by the end of the
    # run, not by the reports; before that bound the last record was at t = 4.2e16 s
    case = resim.load_case(CASES_DIR / "buckley_leverett.toml")
    case.boundary = [face for face in case.boundary if face.type == "pressure"]
    case.schedule.end_pvi = case.schedule.report_every_pvi = None
    case.schedule.end, case.schedule.report_every = 10 * 86400.0, 5 * 86400.0
    dataset, summary = resim.run(case, return_summary=True)
    assert dataset["time"].values.tolist() == [0.0, 5 * 86400.0, 10 * 86400.0]
    assert summary.steps == 1
    saturation = dataset["water_saturation"].values
    assert np.array_equal(saturation[-1], saturation[0])
