"""The compressibility effect (resim/effects/compressibility.py, the backward-Euler pressure
update and the mass-conserving level shift of resim/impes.py) against analytic solutions.

* A closed square produced at a constant rate Q: the pore-volume-weighted average pressure
  follows the material-balance line p_i - Q t / (c_t PV) (exact by construction when c_t does
  not depend on the saturation), and the water volume balance closes.
* Theis: a producer at the centre of a square large enough to be infinite acting over the
  test time; the drawdown follows the line source Q mu / (4 pi k h) E1(r^2 phi mu c_t / (4 k t)),
  closer when the pressure step is halved.
* A waterflood with a compressibility contrast c_o / c_w = 100.
* Terms built with and without the effect; the scene errors.

Single-phase runs start at S_w = S_wc with k_ro(S_wc) = 1, so the total mobility is 1 / mu_o
wherever the water has not moved.
"""

import numpy as np
import pytest
from scipy.special import exp1

import resim
from resim.effects import BASE_TERMS
from resim.scene.model import read_model
from resim.scene.reader import read_case
from resim.simulator.setup import build_setup

DAY = 86400.0
BAR = 1e5
MILLIDARCY = 9.869233e-16

POROSITY = 0.2
THICKNESS = 10.0                     # [m]
PERMEABILITY = 100 * MILLIDARCY      # [m^2]
OIL_VISCOSITY = 1e-3                 # [Pa s]
INITIAL_PRESSURE = 200 * BAR
SWC = 0.2
COMPRESSIBLE_TERMS = ["pressure:accumulation", "transport:expansion"]


def square_model(length, permeability="100 mD"):
    """A homogeneous length x length x 10 m square, porosity 0.2."""
    return read_model({"geometry": {"lower": [0, 0], "upper": [length, length],
                                    "thickness": f"{THICKNESS} m"},
                       "rock": {"porosity": POROSITY,
                                "permeability": {"type": "constant", "value": permeability}}})


def scene(wells, end, report_every, spacing, compressibility=None, pressure_interval=None,
          transport="local-implicit", oil_viscosity="1 cP", swc=SWC):
    """A scene dict in days, metres and 1/Pa; ``compressibility`` (rock, water, oil) or None."""
    data = {"model": "inline",
            "effects": [] if compressibility is None else ["compressibility"],
            "relperm": {"model": "corey", "swc": swc, "sor": 0.1, "nw": 2, "no": 2},
            "fluid": {"water": {"viscosity": "1 cP"}, "oil": {"viscosity": oil_viscosity}},
            "wells": wells,
            "schedule": {"end": f"{end} day", "report_every": f"{report_every} day"},
            "numerics": {"transport": transport},
            "particles": {"spacing": f"{spacing} m"},
            "initial": {"water_saturation": swc, "pressure": f"{INITIAL_PRESSURE / BAR} bar"}}
    if compressibility is not None:
        data["compressibility"] = dict(zip(("rock", "water", "oil"),
                                           (f"{c} 1/Pa" for c in compressibility)))
    if pressure_interval is not None:
        data["numerics"]["pressure_interval"] = f"{pressure_interval} day"
    return data


def producer(position, rate):
    return {"name": "P", "type": "producer", "position": list(position), "rate": f"{rate} m3/day"}


def average_pressure(dataset):
    """(T,) pore-volume-weighted average pressure [Pa]."""
    volume = dataset["pore_volume"].values
    return dataset["pressure"].values @ volume / volume.sum()


# ---------------------------------------------------------------------------- closed reservoir

CLOSED_LENGTH, CLOSED_SPACING = 500.0, 25.0      # 20 x 20 particles
CLOSED_RATE = 50.0                               # [m^3/day]
CLOSED_END, CLOSED_REPORT, CLOSED_STEP = 20.0, 2.0, 0.5      # [day]
# (rock, water, oil) [1/Pa]: c_t must not depend on S_w for the line to be exact, so either
# only the oil is compressible (S_w stays at S_wc: strictly single phase), or c_w = c_o
# (the water expands and S_w creeps up by ~2e-3, but c_t = c_r + c_o everywhere)
CLOSED_COMPRESSIBILITIES = {"oil-only": (0.0, 0.0, 1e-8), "rock-water-oil": (1e-9, 1e-8, 1e-8)}
CLOSED_CONFIGURATIONS = [("oil-only", "local-implicit"), ("rock-water-oil", "explicit"),
                         ("rock-water-oil", "local-implicit")]


@pytest.fixture(scope="module")
def closed_runs():
    """{(compressibilities, transport): (dataset, summary)}, an off-centre rate producer."""
    runs = {}
    for name, transport in CLOSED_CONFIGURATIONS:
        data = scene([producer((0.3 * CLOSED_LENGTH, 0.6 * CLOSED_LENGTH), CLOSED_RATE)],
                     CLOSED_END, CLOSED_REPORT, CLOSED_SPACING, CLOSED_COMPRESSIBILITIES[name],
                     CLOSED_STEP, transport, oil_viscosity="2 cP")
        runs[name, transport] = resim.run(read_case(data, square_model(CLOSED_LENGTH)),
                                          return_summary=True)
    return runs


@pytest.mark.parametrize("configuration", CLOSED_CONFIGURATIONS,
                         ids=["-".join(c) for c in CLOSED_CONFIGURATIONS])
def test_closed_reservoir_follows_the_material_balance_line(closed_runs, configuration):
    dataset, summary = closed_runs[configuration]
    rock, water, oil = CLOSED_COMPRESSIBILITIES[configuration[0]]
    total_compressibility = rock + SWC * water + (1 - SWC) * oil
    pore_volume = float(dataset["pore_volume"].values.sum())
    time = dataset["time"].values
    assert dataset.sizes["time"] == 11 and time[-1] == pytest.approx(CLOSED_END * DAY, rel=1e-12)
    assert summary.failures == 0
    drawdown = CLOSED_RATE / DAY * time / (total_compressibility * pore_volume)
    error = np.abs(INITIAL_PRESSURE - average_pressure(dataset) - drawdown)
    # measured <= 3.0e-13 of the drawdown (1.8-2.5 bar at 20 days) at every report
    assert np.all(error[1:] <= 1e-10 * drawdown[1:])
    assert error[0] <= 1e-12 * INITIAL_PRESSURE
    # the producer keeps its rate: the BHP stays above zero and falls with the average
    bhp = dataset["well_bhp"].values[:, 0]
    assert np.all(np.diff(bhp) < 0) and bhp[-1] > 150 * BAR     # measured 183.4-184.2 bar


def test_closed_reservoir_bhp_reaches_the_pseudo_steady_decline():
    # the average pressure follows the material balance by construction (the volume
    # correction); the well's BHP does not: once the whole reservoir feels the well
    # (pseudo-steady state) it must fall at the same rate -Q / (c_t PV). 500 m square,
    # 50 m3/day, c_o = 1e-8 1/Pa, 60 days; measured slopes 1.0122, 1.0073, 1.0044, 1.0026
    # times -Q / (c_t PV) over the last reports
    data = scene([producer((0.3 * 500, 0.6 * 500), 50.0)], 60, 5, 25.0, (0.0, 0.0, 1e-8), 0.5,
                 "local-implicit", oil_viscosity="2 cP")
    dataset = resim.run(read_case(data, square_model(500.0)))
    time, bhp = dataset["time"].values, dataset["well_bhp"].values[:, 0]
    pore_volume = float(dataset["pore_volume"].values.sum())
    expected = -50.0 / DAY / ((1 - SWC) * 1e-8 * pore_volume)
    slopes = np.diff(bhp) / np.diff(time)
    assert slopes[-1] == pytest.approx(expected, rel=0.005)
    assert np.all(np.abs(slopes[-4:] / expected - 1) < 0.015)
    assert np.all(np.diff(np.abs(slopes[2:] / expected - 1)) < 0)   # converging, no jump


def test_closed_reservoir_oil_only_stays_single_phase(closed_runs):
    dataset, _ = closed_runs["oil-only", "local-implicit"]
    saturation = dataset["water_saturation"].values
    # no water expansion and k_rw(S_wc) = 0: the water never moves (measured: exactly S_wc)
    assert np.all(saturation == SWC)
    assert np.all(dataset["water_volume_balance_relative"].values == 0.0)


@pytest.mark.parametrize("transport", ["explicit", "local-implicit"])
def test_closed_reservoir_water_balance(closed_runs, transport):
    dataset, _ = closed_runs["rock-water-oil", transport]
    # the water expands by S_w (c_r + c_w) dp (200 m^3 released in 20 days, 4e-4 of the PV):
    # measured |balance| <= 2.3e-18 (explicit), 5.3e-18 (local-implicit) of the PV; the
    # implicit particles' expansion is booked at their new saturation (1.45e-8 when it was not)
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-12
    assert dataset["water_released"].values[-1] > 100.0


# ---------------------------------------------------------------------------- Theis

THEIS_LENGTH, THEIS_SPACING = 1000.0, 20.0       # 50 x 50 particles
THEIS_RATE = 100.0                               # [m^3/day]
THEIS_OIL_COMPRESSIBILITY = 1e-8                 # [1/Pa], the only compressible one
THEIS_SWC = 0.1
THEIS_END, THEIS_REPORT = 5.0, 1.0               # [day]
THEIS_STEPS = (0.1, 0.05, 0.025)                 # pressure intervals [day]
THEIS_TIMES = (4.0, 5.0)                         # compared report times [day]
THEIS_RADII = (40.0, 320.0)                      # from the well particle [m]


def line_source_drawdown(radius, time, compressibility):
    """Theis drawdown [Pa] at radius [m] and time [s] of THEIS_RATE in the THEIS reservoir."""
    rate = THEIS_RATE / DAY
    argument = radius ** 2 * POROSITY * OIL_VISCOSITY * compressibility / (4 * PERMEABILITY * time)
    return rate * OIL_VISCOSITY / (4 * np.pi * PERMEABILITY * THICKNESS) * exp1(argument)


@pytest.fixture(scope="module")
def theis_errors():
    """{pressure interval [day]: {report time [day]: max relative drawdown error}}, the
    largest share of the first ring of image wells (the closed boundary) at the compared
    particles and times, and {pressure interval: {report time: drawdown (ring,) [Pa]}}."""
    compressibility = (1 - THEIS_SWC) * THEIS_OIL_COMPRESSIBILITY
    centre = (0.5 * THEIS_LENGTH, 0.5 * THEIS_LENGTH)
    errors, boundary, drawdowns = {}, 0.0, {}
    for step in THEIS_STEPS:
        data = scene([producer(centre, THEIS_RATE)], THEIS_END, THEIS_REPORT, THEIS_SPACING,
                     (0.0, 0.0, THEIS_OIL_COMPRESSIBILITY), step, swc=THEIS_SWC)
        dataset, summary = resim.run(read_case(data, square_model(THEIS_LENGTH)),
                                     return_summary=True)
        assert summary.failures == 0
        x, y = dataset["x"].values, dataset["y"].values
        well = int(np.argmin(np.hypot(x - centre[0], y - centre[1])))
        radius = np.hypot(x - x[well], y - y[well])
        ring = (radius > THEIS_RADII[0]) & (radius < THEIS_RADII[1])
        errors[step], drawdowns[step] = {}, {}
        for day in THEIS_TIMES:
            k = int(np.flatnonzero(np.isclose(dataset["time"].values, day * DAY))[0])
            drawdown = INITIAL_PRESSURE - dataset["pressure"].values[k, ring]
            exact = line_source_drawdown(radius[ring], day * DAY, compressibility)
            errors[step][day] = float(np.abs(drawdown / exact - 1).max())
            drawdowns[step][day] = drawdown
            images = sum(line_source_drawdown(np.hypot(x[ring] - xi, y[ring] - yi), day * DAY,
                                              compressibility)
                         for xi, yi in ((-x[well], y[well]), (2 * THEIS_LENGTH - x[well], y[well]),
                                        (x[well], -y[well]), (x[well], 2 * THEIS_LENGTH - y[well])))
            boundary = max(boundary, float((images / exact).max()))
    print(f"\nTheis, max |drawdown / E1 - 1| at {THEIS_RADII[0]:g}-{THEIS_RADII[1]:g} m: {errors}; "
          f"closed boundary (image wells) <= {boundary:.2e}")
    return errors, boundary, drawdowns


def test_theis_reservoir_is_infinite_acting(theis_errors):
    _, boundary, _ = theis_errors
    # the four nearest image wells add at most 0.59 % of the line source (at 5 days, 320 m)
    assert boundary < 0.01


def test_theis_drawdown_matches_the_line_source(theis_errors):
    errors, _, _ = theis_errors
    # measured, dt = 0.05 day: 1.08 % at 4 days, 0.94 % at 5 days (dt = 0.1 day: 1.30, 1.10 %)
    for day in THEIS_TIMES:
        assert errors[THEIS_STEPS[1]][day] < 0.012
        assert errors[THEIS_STEPS[0]][day] < 0.014


def test_theis_time_error_is_first_order(theis_errors):
    """Backward Euler: halving the pressure step halves the change of the drawdown."""
    _, _, drawdowns = theis_errors
    coarse, medium, fine = (drawdowns[step] for step in THEIS_STEPS)
    ratios = {}
    for day in THEIS_TIMES:
        ratios[day] = (np.abs(fine[day] - medium[day]).max()
                       / np.abs(medium[day] - coarse[day]).max())
    print(f"change of the drawdown, (0.05 -> 0.025 day) / (0.1 -> 0.05 day): {ratios}")
    # measured 0.4989 (4 days), 0.4991 (5 days)
    for day in THEIS_TIMES:
        assert 0.45 < ratios[day] < 0.55


# ---------------------------------------------------------------------------- contrast

FLOOD_LENGTH, FLOOD_SPACING = 600.0, 30.0        # 20 x 20 particles
FLOOD_RATE = 400.0                               # [m^3/day]
FLOOD_END, FLOOD_STEP = 600.0, 5.0               # [day]
FLOOD_COMPRESSIBILITIES = (0.0, 1e-10, 1e-8)     # (rock, water, oil) [1/Pa]: c_o / c_w = 100
FLOOD_SWC = 0.1


def waterflood(transport, compressibility=FLOOD_COMPRESSIBILITIES, end=FLOOD_END):
    """Rate injector at (0, 0), producer at 150 bar at the opposite corner, 300 mD, mu_o = 5 cP."""
    wells = [{"name": "I", "type": "injector", "position": [0, 0], "rate": f"{FLOOD_RATE} m3/day"},
             {"name": "P", "type": "producer", "position": [FLOOD_LENGTH, FLOOD_LENGTH],
              "bhp": "150 bar"}]
    data = scene(wells, end, end / 10, FLOOD_SPACING, compressibility, FLOOD_STEP, transport,
                 oil_viscosity="5 cP", swc=FLOOD_SWC)
    return read_case(data, square_model(FLOOD_LENGTH, "300 mD"))


@pytest.fixture(scope="module")
def contrast_runs():
    return {transport: resim.run(waterflood(transport), return_summary=True)
            for transport in ("explicit", "local-implicit")}


@pytest.mark.parametrize("transport", ["explicit", "local-implicit"])
def test_compressibility_contrast_waterflood_runs(contrast_runs, transport):
    dataset, summary = contrast_runs[transport]
    assert summary.failures == 0                    # measured: no retried step
    assert dataset["time"].values[-1] == pytest.approx(FLOOD_END * DAY, rel=1e-12)
    saturation = dataset["water_saturation"].values
    pressure = dataset["pressure"].values
    # measured S_w in [0.099867, 0.8834] (explicit), [0.099866, 0.8824] (local-implicit): the
    # connate water is compressed below S_wc as the pressure rises, by at most S_wc c_w dp
    assert saturation.min() >= 0.0 and saturation.max() <= 1.0
    compressed = FLOOD_SWC * (1 - FLOOD_COMPRESSIBILITIES[1] * (pressure.max() - INITIAL_PRESSURE))
    assert saturation.min() >= compressed - 1e-12 and saturation.min() < FLOOD_SWC
    assert saturation.max() > 0.8
    # the pressure builds up while the oil (c_o = 1e-8) is compressed: measured average
    # 200.0, 226.6, 250.0, 269.6, 285.9, 299.4, 310.3, 319.0, 325.9, 331.1, 335.0 bar (explicit)
    average = average_pressure(dataset)
    assert np.all(np.diff(average) > 3 * BAR)
    assert 120 * BAR < average[-1] - average[0] < 150 * BAR
    # the injector stays under rate control below 400 bar (measured 397.0 bar at the end)
    assert np.all(dataset["well_control"].values[:, 0] == 0)


@pytest.mark.parametrize("transport", ["explicit", "local-implicit"])
def test_compressibility_contrast_water_balance(contrast_runs, transport):
    dataset, _ = contrast_runs[transport]
    # measured 1.3e-15 (explicit) and 1.2e-16 (local-implicit) of the PV; the local implicit
    # step must book its expansion at the new saturation and search S_w in [0, 1] (below
    # S_wc when the connate water is compressed): 2.8e-6 when it did neither
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-10


# ---------------------------------------------------------------------------- terms, errors

def test_terms_built_with_and_without_compressibility():
    without = resim.run(waterflood("explicit", compressibility=None, end=20.0))
    with_it = resim.run(waterflood("explicit", end=20.0))
    terms_without = without.attrs["terms"].split(",")
    terms_with = with_it.attrs["terms"].split(",")
    assert terms_without == list(BASE_TERMS)
    assert "pressure:accumulation" not in terms_without
    assert terms_with == terms_without + COMPRESSIBLE_TERMS
    assert without.attrs["effects"] == "" and with_it.attrs["effects"] == "compressibility"
    # an incompressible run builds no compressibility object at all
    assert build_setup(waterflood("explicit", compressibility=None)).effects.names == []


def test_compressibility_needs_a_pressure_interval():
    data = scene([producer((250, 250), 10)], 10, 1, 50, (0.0, 0.0, 1e-8))
    with pytest.raises(ValueError, match="pressure_interval"):
        read_case(data, square_model(500))
    # the same check when the interval is removed from a read case
    case = read_case(scene([producer((250, 250), 10)], 10, 1, 50, (0.0, 0.0, 1e-8), 1.0),
                     square_model(500))
    case.numerics.pressure_interval = None
    with pytest.raises(ValueError, match="pressure_interval"):
        build_setup(case)


def test_compressibility_section_without_the_effect_is_refused():
    data = scene([producer((250, 250), 10)], 10, 1, 50, (0.0, 0.0, 1e-8), 1.0)
    data["effects"] = []
    with pytest.raises(ValueError, match=r"\[compressibility\].*add 'compressibility'"):
        read_case(data, square_model(500))
