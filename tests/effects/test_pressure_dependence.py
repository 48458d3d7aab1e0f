"""The pressure-dependence effect (resim/effects/pressure_dependence.py, the Newton and Picard
pressure updates of resim/simulator/pressure_solve.py) on a coarse quarter five-spot.

cases/quarter_five_spot.toml at 40 m (15 x 15 particles) to 0.2 PVI, reports every 0.05 PVI,
with stress-sensitive permeability k = k0 exp(c_k (p - p0)), c_k = 5e-8 1/Pa, p0 = 150 bar
(the producer's BHP): the injector's BHP is 283 bar at the start, where k is 1.9 times k0.
"""

from pathlib import Path

import numpy as np
import pytest

import resim
from resim.scene.reader import load_case
from resim.scene.effect_sections import read_effects

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"

SPACING = 40.0
END_PVI = 0.2
COEFFICIENT = "5e-8 1/Pa"
REFERENCE_PRESSURE = "150 bar"
METHODS = ("picard", "newton")


def coarse(dependence):
    """The coarse quarter five-spot with the [pressure_dependence] table ``dependence``."""
    case = load_case(CASES_DIR / "quarter_five_spot.toml")
    case.particles.spacing = SPACING
    case.schedule.end_pvi = END_PVI
    case.effects = read_pressure_dependence(dependence)
    return case


@pytest.fixture(scope="module")
def runs():
    """{(coefficient key, method): (dataset, summary)}; c_mu = -c_k for the viscosity runs."""
    results = {}
    for key, value in (("permeability_coefficient", COEFFICIENT),
                       ("viscosity_coefficient", "-" + COEFFICIENT)):
        for method in METHODS:
            table = {key: value, "reference_pressure": REFERENCE_PRESSURE, "method": method}
            results[key, method] = resim.run(coarse(table), return_summary=True)
    return results


def relative_difference(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_newton_and_picard_agree_at_every_report(runs):
    picard, _ = runs["permeability_coefficient", "picard"]
    newton, _ = runs["permeability_coefficient", "newton"]
    assert picard.sizes["time"] == newton.sizes["time"] == 5
    np.testing.assert_allclose(newton["time"].values, picard["time"].values, rtol=1e-12)
    for k in range(picard.sizes["time"]):
        # measured <= 1.8e-10 (pressure) at every report: both iterate to a scaled residual
        # of 1e-10
        assert relative_difference(newton["pressure"].values[k], picard["pressure"].values[k]) <= 1e-7
        assert relative_difference(newton["well_bhp"].values[k], picard["well_bhp"].values[k]) <= 1e-7
    np.testing.assert_allclose(newton["water_saturation"].values, picard["water_saturation"].values,
                               rtol=0, atol=1e-6)


def test_the_mobility_really_depends_on_pressure(runs):
    picard, _ = runs["permeability_coefficient", "picard"]
    plain = load_case(CASES_DIR / "quarter_five_spot.toml")
    plain.particles.spacing, plain.schedule.end_pvi = SPACING, END_PVI
    plain = resim.run(plain)
    # the permeability grows with the pressure near the injector, which lowers its BHP:
    # measured 283.2 bar at the start against 342.4 bar at constant k (drawdown ratio 0.69)
    injector = list(picard["well"].values).index("I1")
    drawdown = picard["well_bhp"].values[0, injector] - 150e5
    plain_drawdown = plain["well_bhp"].values[0, injector] - 150e5
    assert drawdown < 0.8 * plain_drawdown


@pytest.mark.parametrize("method", METHODS)
def test_iteration_counts_are_written(runs, method):
    dataset, summary = runs["permeability_coefficient", method]
    per_update = dataset["step_nonlinear_iterations"].values
    cumulative = dataset["nonlinear_iterations"].values
    assert np.issubdtype(per_update.dtype, np.integer) and np.issubdtype(cumulative.dtype, np.integer)
    assert np.all(per_update > 0)
    # cumulative: non-decreasing, at least the latest update's count, the summary's at the end
    assert np.all(np.diff(cumulative) >= 0) and np.all(cumulative >= per_update)
    assert cumulative[-1] == summary.nonlinear_iterations
    assert f"pressure:nonlinear-{method}" in dataset.attrs["terms"].split(",")
    assert "pressure:stress-sensitive-permeability" in dataset.attrs["terms"].split(",")


def test_newton_needs_fewer_iterations_than_picard(runs):
    picard = runs["permeability_coefficient", "picard"][0]["step_nonlinear_iterations"].values
    newton = runs["permeability_coefficient", "newton"][0]["step_nonlinear_iterations"].values
    # measured per report: Picard 14, 8, 9, 9, 9; Newton 4, 4, 4, 4, 4 (cumulative 96 and 39)
    assert np.all(newton < picard)
    assert runs["permeability_coefficient", "newton"][1].nonlinear_iterations < \
        runs["permeability_coefficient", "picard"][1].nonlinear_iterations


def read_pressure_dependence(table):
    """{"pressure-dependence": parameters} of a [pressure_dependence] table."""
    return read_effects({"effects": ["pressure-dependence"], "pressure_dependence": table})


def test_equal_coefficients_are_refused():
    with pytest.raises(ValueError, match="does not depend on pressure"):
        read_pressure_dependence({"permeability_coefficient": COEFFICIENT,
                                  "viscosity_coefficient": COEFFICIENT,
                                  "reference_pressure": REFERENCE_PRESSURE})


@pytest.mark.parametrize("method", METHODS)
def test_viscosity_coefficient_alone_equals_the_opposite_permeability_coefficient(runs, method):
    by_viscosity, _ = runs["viscosity_coefficient", method]
    by_permeability, _ = runs["permeability_coefficient", method]
    terms = by_viscosity.attrs["terms"].split(",")
    assert "pressure:pressure-dependent-viscosity" in terms
    assert "pressure:stress-sensitive-permeability" not in terms
    # the mobility factor exp((c_k - c_mu)(p - p0)) is the same: measured identical (0.0)
    for name in ("pressure", "well_bhp", "water_saturation"):
        assert relative_difference(by_viscosity[name].values, by_permeability[name].values) <= 1e-10
    assert np.array_equal(by_viscosity["step_nonlinear_iterations"].values,
                          by_permeability["step_nonlinear_iterations"].values)


def linear_flow_error(method, spacing):
    """Largest |p - p_exact| / (p_left - p_right) of 1D steady stress-sensitive flow."""
    from effect_cases import box_model, case_of, scene

    length, c, p0, p_left, p_right = 100.0, 1e-7, 100e5, 200e5, 100e5
    data = scene(["pressure-dependence"], f"{spacing} m", pressure_dependence={
        "permeability_coefficient": f"{c} 1/Pa", "reference_pressure": f"{p0} Pa",
        "method": method},
        boundary=[{"face": "xmin", "type": "pressure", "pressure": f"{p_left} Pa"},
                  {"face": "xmax", "type": "pressure", "pressure": f"{p_right} Pa"}])
    data["mode"] = "pressure"
    data.pop("schedule")
    model = box_model([length, 4 * spacing], {"type": "constant", "value": "100 mD"})
    dataset = resim.run(case_of(model, data))
    assert int(dataset["step_nonlinear_iterations"].values[0]) > 0
    x = dataset["x"].values
    e_left, e_right = np.exp(c * (p_left - p0)), np.exp(c * (p_right - p0))
    x0, x1 = x.min(), x.max()       # the face particles hold the face pressures
    exact = p0 + np.log(e_left + (e_right - e_left) * (x - x0) / (x1 - x0)) / c
    return np.abs(dataset["pressure"].values[0] - exact).max() / (p_left - p_right)


@pytest.mark.parametrize("method", METHODS)
def test_stress_sensitive_linear_flow_converges_to_the_analytic_profile(method):
    # 1D steady flow between two pressure faces, k = k0 exp(c (p - p0)) (k varies by e):
    # the flux -k(p)/mu dp/dx is constant, so exp(c (p - p0)) is linear in x:
    #   p(x) = p0 + ln(e_L + (e_R - e_L) x / L) / c,  e = exp(c (p_face - p0))
    errors = [linear_flow_error(method, spacing) for spacing in (4.0, 2.0, 1.0)]
    rate = np.polyfit(np.log([4.0, 2.0, 1.0]), np.log(errors), 1)[0]
    # measured: errors 4.3e-5, 1.0e-5, 2.5e-6 (Picard), rate about 2.04
    assert errors[-1] < 5e-6
    assert rate == pytest.approx(2.0, abs=0.15)
