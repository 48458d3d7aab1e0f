"""resim.run end to end: NetCDF output, restart, water balance, and hard cases that must run
to the end inside the saturation bounds (coarse clouds, short schedules)."""

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import resim
from resim.simulator.stepper import SimulationError
from resim.scene.reader import CoreyRelPerm, load_case
from resim.simulator.records import resolved_scene
from resim.simulator.setup import build_setup

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"

DAY = 86400.0
MILLIDARCY = 9.869233e-16
BOUND = 1e-10
BALANCE = 1e-8


def coarse(name, spacing, end_pvi, report_every_pvi=0.05):
    case = load_case(CASES_DIR / f"{name}.toml")
    case.particles.spacing = spacing
    case.schedule.end_pvi = end_pvi
    case.schedule.report_every_pvi = report_every_pvi
    return case


def check_run(dataset, case, end_pvi):
    """Ran to the end; bounds and the water balance hold at every report."""
    relperm = case.relperm
    saturation = dataset["water_saturation"].values
    assert np.all(np.isfinite(saturation)) and np.all(np.isfinite(dataset["pressure"].values))
    assert saturation.min() >= relperm.swc - BOUND
    assert saturation.max() <= 1.0 - relperm.sor + BOUND
    pore_volume = dataset["pore_volume"].values.sum()
    balance = dataset["water_volume_balance"].values / pore_volume
    assert np.abs(balance).max() <= BALANCE
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= BALANCE
    assert float(dataset["pvi"].values[-1]) == pytest.approx(end_pvi, rel=1e-10)
    return float(np.abs(balance).max())


# ---------------------------------------------------------------------------- output file

@pytest.fixture(scope="module")
def written(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "quarter.nc"
    case = coarse("quarter_five_spot", 40.0, 0.1)
    resim.run(case, path)
    return case, path


def test_output_is_a_netcdf_time_series_with_units(written):
    case, path = written
    with xr.open_dataset(path, engine="h5netcdf") as dataset:
        assert dataset.sizes["time"] == 3                  # 0, 0.05, 0.1 PVI
        assert dataset.sizes["particle"] == 15 * 15
        assert dataset.sizes["well"] == 2
        assert list(dataset["well"].values) == ["I1", "P1"]
        expected = {"pressure": ("time", "particle"), "water_saturation": ("time", "particle"),
                    "well_water_rate": ("time", "well"), "well_oil_rate": ("time", "well"),
                    "well_bhp": ("time", "well"), "pvi": ("time",),
                    "water_volume_balance": ("time",)}
        units = {"pressure": "Pa", "water_saturation": "1", "well_water_rate": "m3/s",
                 "well_oil_rate": "m3/s", "well_bhp": "Pa", "pvi": "1",
                 "water_volume_balance": "m3"}
        for name, dimensions in expected.items():
            assert dataset[name].dims == dimensions, name
            assert dataset[name].attrs["units"] == units[name], name
        assert dataset["time"].attrs["units"] == "s"
        # the resolved case (what ran, with the time it was written), not the file's text
        def undated(text):
            return [line for line in text.splitlines() if not line.startswith("# Written by")]
        assert undated(dataset.attrs["scene"]) == undated(resolved_scene(case))
        assert dataset.attrs["scene"] != case.text and "[[wells]]" in dataset.attrs["scene"]
        assert dataset.attrs["resim_version"] == resim.__version__
        assert dataset.attrs["scheme"] == "conservative"
        assert dataset.attrs["conservation"].startswith("flux form")
        # the linear solve's round-off in the global balance: measured <= 1e-15 here
        assert 0.0 <= dataset["conservation_error"].values.max() <= 1e-12
        assert np.allclose(dataset["pvi"].values, [0.0, 0.05, 0.1], rtol=0, atol=1e-12)
        # rates positive for production: the injector's water rate is negative
        assert np.allclose(dataset["well_water_rate"].values[1:, 0], -200.0 / DAY, rtol=1e-12)
        assert np.all(dataset["well_oil_rate"].values[1:, 1] > 0)


def test_water_balance_holds_at_every_report(written):
    case, path = written
    with xr.open_dataset(path, engine="h5netcdf") as dataset:
        worst = check_run(dataset, case, 0.1)
    assert worst <= 1e-13          # measured 1.6e-16


# ---------------------------------------------------------------------------- restart

RESTART_VARIABLES = ("water_saturation", "well_water_rate", "well_oil_rate", "well_bhp",
                     "pressure", "pvi", "cumulative_oil", "well_cumulative_water")


@pytest.mark.parametrize("name, spacing", [("quarter_five_spot", 40.0),
                                           ("five_spot_anisotropic", 40.0)])
def test_restart_reproduces_the_continuous_run(tmp_path, name, spacing):
    continuous = resim.run(coarse(name, spacing, 0.2), tmp_path / "continuous.nc")
    path = tmp_path / "restarted.nc"
    case = coarse(name, spacing, 0.1)
    first = resim.run(case, path)
    assert first.sizes["time"] == 3
    case.schedule.end_pvi = 0.2
    restarted = resim.run(case, path, restart=True)
    assert restarted.sizes["time"] == continuous.sizes["time"] == 5
    assert np.array_equal(restarted["time"].values, continuous["time"].values)
    for variable in RESTART_VARIABLES:
        a, b = restarted[variable].values, continuous[variable].values
        scale = max(np.abs(b).max(), 1e-300)
        # measured: identical (0.0 difference)
        assert np.abs(a - b).max() <= 1e-10 * scale, variable
    assert np.array_equal(restarted["well_control"].values, continuous["well_control"].values)
    check_run(restarted, case, 0.2)


# ---------------------------------------------------------------------------- hard cases

def adverse_mobility():
    case = coarse("quarter_five_spot", 40.0, 0.3)
    case.fluid.oil.viscosity = 100 * case.fluid.water.viscosity     # mu_o / mu_w = 100
    return case


def contrast_inclusion():
    case = coarse("inclusion_low_perm", 40.0, 0.3)
    case.model.permeability.inclusion = case.model.permeability.background / 1e4
    return case


def wells_at_the_edges():
    """Injector on the xmin face, producer one spacing outside the 1e4-contrast inclusion."""
    case = contrast_inclusion()
    case.wells[0].position = np.array([0.0, 280.0])       # a particle of the xmin face
    case.wells[1].position = np.array([300.0, 440.0])     # circle: centre (300, 300), r 100
    return case


def strong_anisotropy():
    case = coarse("five_spot_anisotropic", 40.0, 0.3)
    case.model.permeability.k_min = case.model.permeability.k_max / 100
    return case


def distorted_cloud():
    case = coarse("quarter_five_spot", 30.0, 0.3)
    case.particles.jitter = 0.3
    return case


def distorted_heterogeneous():
    case = coarse("five_spot_heterogeneous", 40.0, 0.3)
    case.particles.jitter = 0.3
    case.particles.seed = 4
    return case


HARD_CASES = {"adverse-mobility-100": adverse_mobility,
              "inclusion-contrast-1e4": contrast_inclusion,
              "wells-at-boundary-and-inclusion": wells_at_the_edges,
              "anisotropy-100-rotated": strong_anisotropy,
              "jitter-0.3": distorted_cloud,
              "jitter-0.3-lognormal": distorted_heterogeneous}


@pytest.fixture(scope="module", params=list(HARD_CASES))
def hard_run(request):
    case = HARD_CASES[request.param]()
    dataset, summary = resim.run(case, return_summary=True)
    return request.param, case, dataset, summary


def test_hard_case_runs_to_the_end_in_bounds(hard_run):
    name, case, dataset, summary = hard_run
    worst = check_run(dataset, case, 0.3)
    saturation = dataset["water_saturation"].values
    print(f"{name}: {summary.text()}; S in [{saturation.min():.12f}, {saturation.max():.12f}], "
          f"max |balance| {worst:.2e} of PV")
    # measured max |balance| <= 6.9e-16 of the pore volume in all six
    assert summary.steps > 0 and dataset.sizes["time"] == 7


def test_hard_case_needs_no_retries(hard_run):
    """Every transport step and pressure update succeeds at the first attempt (measured: 0).

    Regression for a bug measured at commit 9f6442e: anisotropy-100-rotated had 7 retried
    intervals: from t = 9.99e7 s the controls of P2 and P4 (BHP 150 bar) alternated
    SHUT <-> BHP until MAX_CONTROL_ITERATIONS (RuntimeError "well controls did not settle in
    20 solves: I1=1, P1=1, P2=2, P3=1, P4=2"): shut, their particles were at 256.4 bar
    (> BHP: reopen); open, at 144.6 bar (< BHP: the producer would inject 2.7 m3/day: shut).
    """
    name, case, dataset, summary = hard_run
    assert summary.failures == 0, f"{name}: {summary.text()}"


def test_wells_at_the_edges_sit_where_asked():
    setup = build_setup(wells_at_the_edges())
    injector, producer = (setup.cloud.points[w.particle] for w in setup.wells)
    assert np.allclose(injector, [0.0, 280.0])
    assert setup.cloud.boundary_mask[setup.wells[0].particle]
    distance = np.linalg.norm(producer - [300.0, 300.0])
    assert 100.0 < distance <= 100.0 + 1.5 * 40.0      # measured 141.4 m: one ring outside
    low = setup.permeability[:, 0, 0].min()
    assert low == pytest.approx(100 * MILLIDARCY / 1e4, rel=1e-12)


def test_piston_like_flood_needs_no_retried_steps():
    """Linear curves, equal viscosities, 10 m vertex lattice: the swept zone is at f = 1.

    Regression for a bug measured at commit 9f6442e: the run stopped at t = 1.96e7 s
    (0.063 PVI) with SimulationError "transport step fell below the minimum 1000 s ...
    limiting particle 62 at [10.0, 10.0]": the saturation next to the injector drifted above
    1 + 1e-10 by ~1.3e-12 per step (fluxes balanced only to the recovery solve's tolerance),
    and halving the step cannot undo a drift. With the default min_step (0.0864 s) the run
    did not fail but crawled: the 15 m lattice took 302290 steps (420 s) to 0.45 PVI instead
    of ~300. With the remainder routed along a spanning tree (flux_recovery) it passes:
    measured 190 steps, 0 retries, max S - 1 = 7e-15.
    """
    case = coarse("quarter_five_spot", 10.0, 0.1)
    case.particles.layout = "vertex"
    case.relperm = CoreyRelPerm(0.0, 0.0, 1.0, 1.0, 1.0, 1.0)
    case.fluid.oil.viscosity = case.fluid.water.viscosity
    case.initial.water_saturation = 0.0
    case.numerics.min_step = 1000.0       # [s], 1/165 of the stable step: fail fast, not crawl
    try:
        dataset, summary = resim.run(case, return_summary=True)
    except SimulationError as error:
        pytest.fail(f"piston-like flood stopped: {error}")
    check_run(dataset, case, 0.1)
    assert summary.failures == 0
