"""Scenes with mode = "pressure": pressure solves only, no fluxes and no transport built."""

import numpy as np
import pytest
from scipy.special import exp1

from resim.simulator.run import run
from resim.simulator.setup import build_setup

from effect_cases import box_model, case_of, scene

DAY = 86400.0
WELLS = [{"name": "I", "type": "injector", "position": [5, 5], "rate": "10 m3/day"},
         {"name": "P", "type": "producer", "position": [45, 45], "bhp": "100 bar"}]


@pytest.fixture
def no_transport(monkeypatch):
    """Make the stepper and every transport builder fail: a pressure-only run must reach none
    of them (the two-phase loop, flux recovery, transport operators and tables, pair list)."""
    import resim.fluids.mobility as mobility
    import resim.simulator.interval as interval
    import resim.simulator.setup as simulation_setup
    import resim.simulator.stepper as stepper
    import resim.simulator.transport.phase as phase
    import resim.simulator.transport.upwind as upwind

    def refuse(*args, **kwargs):
        raise AssertionError("transport code ran in a pressure-only scene")

    for module, name in ((stepper, "run_intervals"), (stepper, "pressure_interval"),
                         (stepper, "advance_to"), (interval, "recover_phase_fluxes"),
                         (interval, "build_transport"), (upwind, "transport_operator"),
                         (phase, "phase_operator"), (simulation_setup, "pair_list"),
                         (mobility, "uniform_table")):
        monkeypatch.setattr(module, name, refuse)


def pressure_scene(effects=(), **sections):
    data = scene(list(effects), "5 m", **sections)
    data["mode"] = "pressure"
    if "schedule" not in sections:
        data.pop("schedule")
    return data


def test_a_pressure_only_scene_solves_once_and_builds_no_transport(no_transport):
    case = case_of(box_model([50, 50]), pressure_scene(wells=WELLS))
    dataset, summary = run(case, return_summary=True)
    assert dataset.sizes["time"] == 1 and summary.pressure_solves >= 1 and summary.steps == 0
    assert dataset.attrs["terms"] == "pressure:darcy" and dataset.attrs["mode"] == "pressure"
    # the rate injector and the BHP producer balance (the producer takes the injection)
    rates = dataset["well_water_rate"].values[0] + dataset["well_oil_rate"].values[0]
    assert rates[0] == pytest.approx(-10 / DAY, rel=1e-12)
    assert rates[1] == pytest.approx(10 / DAY, rel=0.1)


def test_pressure_mode_with_gravity_builds_only_pressure_terms(no_transport):
    data = pressure_scene(["gravity"])
    setup = build_setup(case_of(box_model([20, 30]), data))
    assert setup.pairs is None
    assert setup.effects.terms == ["pressure:darcy", "pressure:gravity"]
    dataset = run(case_of(box_model([20, 30]), data))
    height = dataset["y"].values
    slope = np.polyfit(height, dataset["pressure"].values[0], 1)[0]
    assert slope == pytest.approx(-700 * 9.80665, rel=1e-12)     # hydrostatic oil column


def test_pressure_mode_compressible_follows_the_line_source(no_transport):
    # single-phase pressure diffusion from a producer in a 1 km square, no transport at all
    data = pressure_scene(
        ["compressibility"], compressibility={"rock": 0, "water": 0, "oil": "1e-8 1/Pa"},
        schedule={"end": "4 day", "report_every": "2 day"}, numerics={"pressure_interval": "0.05 day"},
        wells=[{"name": "P", "type": "producer", "position": [510, 510], "rate": "100 m3/day"}],
        initial={"water_saturation": 0.1, "pressure": "200 bar"})
    data["particles"] = {"spacing": "20 m"}
    model = box_model([1000, 1000], {"type": "constant", "value": "100 mD"})
    model.geometry.thickness = 10.0
    dataset, summary = run(case_of(model, data), return_summary=True)
    assert list(dataset["time"].values / DAY) == [0.0, 2.0, 4.0]
    assert summary.pressure_solves == 80 and summary.steps == 0     # 4 days / 0.05 day
    points = np.column_stack([dataset["x"].values, dataset["y"].values])
    well = np.argmin(np.hypot(*(points - 510).T))
    r = np.hypot(*(points - points[well]).T)
    ring = (r > 40) & (r < 200)
    ct, mu, k, h, rate = 0.9e-8, 2e-3, 100 * 9.869233e-16, 10.0, 100 / DAY   # oil: 2 cP
    t = 4 * DAY
    theis = rate * mu / (4 * np.pi * k * h) * exp1(r[ring] ** 2 * 0.2 * mu * ct / (4 * k * t))
    drawdown = 200e5 - dataset["pressure"].values[-1][ring]
    error = np.abs(drawdown / theis - 1).max()
    assert error < 0.02, error          # measured 0.0141
