"""The shipped scenes: every cases/*.toml runs a few steps; the quarter five-spot's piston-like
breakthrough approaches the classical areal sweep 0.72; a homogeneous five-spot is symmetric."""

from pathlib import Path

import numpy as np
import pytest

import resim
from resim.fluids.relperm import CoreyRelPerm
from resim.scene.property_fields import ConstantField
from resim.scene.reader import load_case
from resim.simulator import stepper
from resim.simulator.records import record
from resim.simulator.setup import build_setup
from resim.simulator.state import initial_state

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"

CASES = sorted(CASES_DIR.glob("*.toml"))
MILLIDARCY = 9.869233e-16
COARSE_SPACINGS = (40.0, 30.0, 20.0, 10.0, 5.0, 2.5)


def coarsest_spacing(case):
    """The largest of COARSE_SPACINGS that tiles the model box (>= 2 intervals per side)."""
    lengths = case.model.geometry.lengths
    for spacing in COARSE_SPACINGS:
        ratio = lengths / spacing
        if np.all(np.abs(ratio - np.rint(ratio)) < 1e-9) and np.all(np.rint(ratio) >= 2):
            return spacing
    raise AssertionError(f"no coarse spacing tiles {lengths}")


def shrunk(path):
    case = load_case(path)
    if case.model.grid is None:            # a grid's cells are its particles, as they are
        case.particles.spacing = coarsest_spacing(case)
    schedule = case.schedule
    if schedule.end_pvi is not None:
        schedule.end_pvi = 0.02
    else:
        schedule.end /= 50.0
    if schedule.report_every_pvi is not None:
        schedule.report_every_pvi = 0.01
    else:
        schedule.report_months = schedule.report_times = None
        schedule.report_every = schedule.end / 2 if schedule.end else schedule.report_every
    schedule.events = [e for e in schedule.events
                       if schedule.end is None or e.time < schedule.end]
    return case


def test_every_case_is_found():
    names = {path.stem for path in CASES}
    assert {"quarter_five_spot", "buckley_leverett", "five_spot_heterogeneous",
            "five_spot_anisotropic", "inclusion_low_perm", "inclusion_high_perm"} <= names


@pytest.mark.parametrize("path", CASES, ids=[path.stem for path in CASES])
def test_shipped_case_runs_a_few_steps(path):
    case = shrunk(path)
    dataset, summary = resim.run(case, return_summary=True)
    if case.mode == "pressure":            # pressure solves only, no transport step
        assert summary.steps == 0 and summary.pressure_solves > 0
        assert np.all(np.isfinite(dataset["pressure"].values))
        assert dataset.attrs["terms"].count("transport:") == 0
        return
    assert summary.steps > 0 and dataset.sizes["time"] >= 2
    assert np.all(np.diff(dataset["time"].values) > 0)
    saturation = dataset["water_saturation"].values
    compressible = "compressibility" in case.effects
    low, high = (0.0, 1.0) if compressible else (case.relperm.swc, 1.0 - case.relperm.sor)
    assert saturation.min() >= low - 1e-10 and saturation.max() <= high + 1e-10
    assert np.all(np.isfinite(dataset["pressure"].values))
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-8
    # the well rates are the flux form's own: only the solve's round-off is left for the
    # wells to take (measured <= 3.2e-12 on the full shipped cases)
    assert dataset.attrs["conservation"].startswith("flux form")
    assert summary.conservation_error <= 1e-10
    assert dataset["conservation_error"].values[-1] == summary.conservation_error
    if case.schedule.end_pvi is not None:
        assert float(dataset["pvi"].values[-1]) == pytest.approx(case.schedule.end_pvi, rel=1e-10)
    injects = any(w.is_injector for w in case.wells) or any(b.type == "rate" for b in case.boundary)
    if injects:                            # water went in somewhere
        assert float(dataset["pvi"].values[-1]) > 0
        assert saturation[-1].max() > case.initial.water_saturation
    else:                                  # something moved: gravity, capillarity or depletion
        assert np.ptp(dataset["pressure"].values[-1] - dataset["pressure"].values[0]) > 0 or \
            np.abs(saturation[-1] - saturation[0]).max() > 1e-6


# ---------------------------------------------------------------------------- piston-like sweep

CLASSICAL_SWEEP = 0.7178       # areal sweep at breakthrough, quarter five-spot, M = 1
SWEEP_SPACINGS = (40.0, 20.0, 15.0)


class Breakthrough(Exception):
    pass


def piston_breakthrough(spacing, order=1):
    """(PVI at the first report with field water cut > 1e-3, linearly interpolated PVI).

    Linear curves (nw = no = 1, swc = sor = 0, end points 1) and equal viscosities: the total
    mobility is constant, so the pressure is the same at every update and the saturation
    threshold may be lifted (saturation_change = 1); reports every 0.01 PVI.
    """
    case = load_case(CASES_DIR / "quarter_five_spot.toml")
    case.particles.spacing = spacing
    case.relperm = CoreyRelPerm(0.0, 0.0, 1.0, 1.0, 1.0, 1.0)
    case.fluid.oil.viscosity = case.fluid.water.viscosity
    case.initial.water_saturation = 0.0
    case.schedule.end_pvi, case.schedule.report_every_pvi = 1.0, 0.01
    case.numerics.saturation_change = 1.0
    case.numerics.transport_order = order
    setup = build_setup(case)
    history = []

    def on_report(state, interval):
        values = record(setup, state, interval)
        history.append((values["pvi"], values["field_water_cut"]))
        if values["field_water_cut"] > 1e-3:
            raise Breakthrough

    with pytest.raises(Breakthrough):   # stops the run at breakthrough
        stepper.run_intervals(setup, initial_state(setup), on_report, stepper.Timers())
    (before, cut_before), (at, cut_at) = history[-2], history[-1]
    return at, before + (1e-3 - cut_before) / (cut_at - cut_before) * (at - before)


@pytest.fixture(scope="module")
def sweeps():
    values = {order: [piston_breakthrough(spacing, order) for spacing in SWEEP_SPACINGS]
              for order in (1, 2)}
    print("\nquarter five-spot, M = 1, breakthrough PVI (first report / interpolated):")
    for order in (1, 2):
        for spacing, (report, interpolated) in zip(SWEEP_SPACINGS, values[order]):
            print(f"  order {order}, dx {spacing:4.0f} m: {report:.2f} / {interpolated:.4f}")
    return values


def test_piston_breakthrough_approaches_the_classical_sweep(sweeps):
    first, second = ([v[1] for v in sweeps[order]] for order in (1, 2))
    # measured (cell layout, 15 x 15, 30 x 30, 40 x 40), interpolated: order 1 0.500, 0.530,
    # 0.550; order 2 0.632, 0.683, 0.690 (0.696 at 10 m). f = S is linear: nothing sharpens
    # the contact front, so breakthrough comes early and upwinding converges slowly
    for values in (first, second):
        assert all(fine > coarse for coarse, fine in zip(values, values[1:])), values
        assert all(value < CLASSICAL_SWEEP for value in values)
    assert CLASSICAL_SWEEP - first[-1] < 0.2
    assert all(b > a + 0.1 for a, b in zip(first, second))
    assert CLASSICAL_SWEEP - second[-1] < 0.06


# ---------------------------------------------------------------------------- symmetry

def test_homogeneous_five_spot_producers_are_symmetric():
    """Five-spot geometry, constant 100 mD, 25 x 25 cell-centred particles (centre on one)."""
    case = load_case(CASES_DIR / "five_spot_heterogeneous.toml")
    case.model.permeability = ConstantField(100 * MILLIDARCY)
    case.particles.spacing = 24.0
    case.schedule.end_pvi, case.schedule.report_every_pvi = 0.6, 0.1
    dataset = resim.run(case)
    assert list(dataset["well"].values) == ["I1", "P1", "P2", "P3", "P4"]
    rates = dataset["well_water_rate"].values[:, 1:] + dataset["well_oil_rate"].values[:, 1:]
    assert np.all(rates > 0)
    spread = (rates.max(axis=1) - rates.min(axis=1)) / rates.mean(axis=1)
    water = dataset["well_water_rate"].values[-1, 1:]
    print(f"producer rate spread per report: {spread.max():.2e}; water {np.ptp(water):.2e} m3/s")
    # measured: <= 1.0e-14 at every report (7 reports, past breakthrough: cut 0.74 at 0.6 PVI)
    assert spread.max() <= 1e-8
    assert np.ptp(water) <= 1e-8 * water.mean() and water.mean() > 0
    # the saturation field is symmetric under x -> 600 - x and x <-> y
    x, y = dataset["x"].values, dataset["y"].values
    index = {(round(a, 6), round(b, 6)): k for k, (a, b) in enumerate(zip(x, y))}
    mirror = [index[(round(600 - a, 6), round(b, 6))] for a, b in zip(x, y)]
    transpose = [index[(round(b, 6), round(a, 6))] for a, b in zip(x, y)]
    saturation = dataset["water_saturation"].values[-1]
    # measured: 2.9e-15 and 5.9e-15
    assert np.abs(saturation - saturation[mirror]).max() <= 1e-8
    assert np.abs(saturation - saturation[transpose]).max() <= 1e-8


def test_a_kernel_scheme_still_runs_with_recovered_fluxes():
    """scheme = "consistent" (not a flux form): fluxes recovered, the wells absorb the
    operator's imbalance, and the run says so."""
    case = shrunk(CASES_DIR / "quarter_five_spot.toml")
    case.numerics.scheme = "consistent"
    dataset, summary = resim.run(case, return_summary=True)
    assert dataset.attrs["scheme"] == "consistent"
    assert dataset.attrs["conservation"].startswith("not a flux form")
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-12
    # measured 0.137 on this 40 m lattice (15 x 15): far above the flux form's round-off
    assert 1e-3 < summary.conservation_error < 0.3
    assert "largest volume correction" in summary.text()
