"""Buckley-Leverett: cases/buckley_leverett.toml against the similarity solution
(resim.verification.buckley_leverett).

Corey curves with unequal exponents (nw = 2, no = 3, swc = sor = 0.1), a favourable
(mu_w = 1 cP, mu_o = 0.5 cP, end-point mobility ratio 0.5) and an adverse (mu_o / mu_w = 10)
viscosity ratio. The saturation at 0.25 PVI (before breakthrough in both) is compared with the
similarity solution S(xi), xi = x phi A / (Q t) = (x / L) / PVI, on three spacings (5, 2.5,
1.25 m, i.e. 60 x 2 to 240 x 8 cell-centred particles), with the shipped numerics.
"""

import itertools
import time
from pathlib import Path

import numpy as np
import pytest

import resim
from resim.fluids.mobility import fractional_flow
from resim.fluids.relperm import CoreyRelPerm
from resim.scene.reader import load_case
from resim.verification.buckley_leverett import buckley_leverett_profile, welge_tangent

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"

LENGTH = 300.0                      # [m], models/channel_300m.toml
SWC = SOR = 0.1
NW, NO = 2.0, 3.0
REPORT_PVI = 0.25
SPACINGS = (5.0, 2.5, 1.25)
VISCOSITIES = {"favourable": (1e-3, 0.5e-3), "adverse": (1e-3, 10e-3)}   # (mu_w, mu_o) [Pa s]


def run_channel(spacing, water_viscosity, oil_viscosity, order=None):
    case = load_case(CASES_DIR / "buckley_leverett.toml")
    if order is not None:
        case.numerics.transport_order = order
    case.particles.spacing = spacing
    case.relperm = CoreyRelPerm(SWC, SOR, NW, NO)
    case.fluid.water.viscosity = water_viscosity
    case.fluid.oil.viscosity = oil_viscosity
    case.schedule.end_pvi = REPORT_PVI
    case.schedule.report_every_pvi = REPORT_PVI
    start = time.perf_counter()
    dataset, summary = resim.run(case, return_summary=True)
    return dataset, summary, time.perf_counter() - start


def compare(dataset, water_viscosity, oil_viscosity):
    """(L1 error, front position error / L, injected-volume mismatch of the exact profile)."""
    curves = CoreyRelPerm(SWC, SOR, NW, NO)
    saturation = dataset["water_saturation"].values[-1]
    x = dataset["x"].values
    volume = dataset["pore_volume"].values
    pvi = float(dataset["pvi"].values[-1])
    exact = buckley_leverett_profile(curves, water_viscosity, oil_viscosity, SWC,
                                        x / LENGTH / pvi)
    l1 = float(volume @ np.abs(saturation - exact) / volume.sum())
    # the exact profile holds exactly the injected water (checks the xi scaling)
    mismatch = float(volume @ (exact - SWC) / (pvi * volume.sum()) - 1.0)
    front = welge_tangent(curves, water_viscosity, oil_viscosity, SWC)
    f_front, f_initial = fractional_flow(curves, np.array([front, SWC]), water_viscosity,
                                            oil_viscosity)
    exact_front = (f_front - f_initial) / (front - SWC) * pvi * LENGTH
    return l1, (numerical_front(x, saturation, 0.5 * (front + SWC)) - exact_front) / LENGTH, \
        mismatch


def numerical_front(x, saturation, level):
    """x [m] where the column-mean saturation last falls through ``level`` (linear)."""
    columns, inverse = np.unique(np.round(x, 9), return_inverse=True)
    mean = np.bincount(inverse, weights=saturation) / np.bincount(inverse)
    k = int(np.flatnonzero(mean >= level)[-1])
    return columns[k] + (mean[k] - level) / (mean[k] - mean[k + 1]) * (columns[k + 1] - columns[k])


@pytest.fixture(scope="module", params=list(VISCOSITIES))
def study(request):
    water_viscosity, oil_viscosity = VISCOSITIES[request.param]
    rows = []
    for spacing in SPACINGS:       # the upwind scheme's convergence (order 2: the ratio test)
        dataset, summary, wall = run_channel(spacing, water_viscosity, oil_viscosity, order=1)
        l1, front, mismatch = compare(dataset, water_viscosity, oil_viscosity)
        rows.append((spacing, l1, front, mismatch, wall, dataset, summary))
    print(f"\nBuckley-Leverett, {request.param} (mu_w, mu_o) = {VISCOSITIES[request.param]} Pa s")
    for spacing, l1, front, mismatch, wall, dataset, summary in rows:
        print(f"  dx {spacing:5.2f} m  N {dataset.sizes['particle']:5d}  L1 {l1:.4e}  "
              f"front error {front:+.4e} L  wall {wall:.2f} s  ({summary.steps} steps, "
              f"{summary.pressure_solves} pressure solves)")
    return request.param, rows


# measured (shipped numerics), dx = 5, 2.5, 1.25 m:
#   favourable: L1 1.04e-2, 6.64e-3, 2.56e-3; front error +9.2e-3, +5.0e-3, +2.6e-3 of L
#   adverse:    L1 9.08e-3, 4.31e-3, 3.10e-3; front error +1.96e-2, +1.07e-2, +6.3e-3 of L
# (a uniform 1D flow has no particle with a larger CFL rate than the others: all explicit)
FINEST_L1 = {"favourable": 3.5e-3, "adverse": 4e-3}
FINEST_FRONT = {"favourable": 4e-3, "adverse": 8e-3}


def test_l1_error_falls_with_refinement(study):
    name, rows = study
    errors = [row[1] for row in rows]
    assert all(fine < coarse for coarse, fine in itertools.pairwise(errors)), errors
    rate = np.polyfit(np.log(SPACINGS), np.log(errors), 1)[0]
    assert rate > 0.5, rate          # measured 1.01 (favourable), 0.78 (adverse)
    assert errors[-1] < FINEST_L1[name]


def test_front_position_error_falls_with_refinement(study):
    name, rows = study
    errors = [abs(row[2]) for row in rows]
    assert all(fine < coarse for coarse, fine in itertools.pairwise(errors)), errors
    rate = np.polyfit(np.log(SPACINGS), np.log(errors), 1)[0]
    assert rate > 0.5, rate          # measured 0.90 (favourable), 0.82 (adverse)
    assert errors[-1] < FINEST_FRONT[name]


def test_runs_conserve_water_and_stay_in_bounds(study):
    _, rows = study
    for spacing, l1, front, mismatch, wall, dataset, summary in rows:
        saturation = dataset["water_saturation"].values
        assert saturation.min() >= SWC - 1e-10 and saturation.max() <= 1 - SOR + 1e-10
        assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-12
        assert float(dataset["pvi"].values[-1]) == pytest.approx(REPORT_PVI, rel=1e-12)
        # before breakthrough no water leaves the channel
        assert float(dataset["field_water_rate"].values[-1]) <= 1e-9 * 60 / 86400
        # the exact profile integrates to the injected volume, up to the midpoint quadrature
        # of its shock (half a column of the jump); measured |mismatch| <= 6e-3
        assert abs(mismatch) < 0.5 * spacing / (LENGTH * REPORT_PVI)


def test_error_against_wall_time_is_recorded(study):
    name, rows = study
    walls = [row[4] for row in rows]
    errors = [row[1] for row in rows]
    print(f"{name}: L1 vs wall time: "
          + ", ".join(f"{e:.2e} in {w:.2f} s" for e, w in zip(errors, walls)))
    assert all(w > 0 for w in walls)


@pytest.mark.parametrize("name", list(VISCOSITIES))
def test_order_two_lowers_the_l1_error_at_every_spacing(name):
    water_viscosity, oil_viscosity = VISCOSITIES[name]
    ratios = []
    for spacing in SPACINGS:
        first, second = (compare(run_channel(spacing, water_viscosity, oil_viscosity, order)[0],
                                 water_viscosity, oil_viscosity)[0] for order in (1, 2))
        ratios.append(first / second)
    print(f"{name}: L1 order 1 / order 2 at dx = {SPACINGS}: "
          + ", ".join(f"{r:.2f}" for r in ratios))
    # measured: favourable 1.53, 1.62, 1.56; adverse 1.69, 2.33, 2.34 (one MUSCL-Hancock
    # stage per step at the first-order step). With the step of max f_w' the ratios were
    # 2.38-2.70: the local CFL takes 15-30 % fewer steps here and sharpens the first-order
    # shock (L1 1.2-1.9x lower), leaving order 2's about as it was; most of either error is
    # the one column the shock sits in
    assert min(ratios) >= 1.4, ratios
