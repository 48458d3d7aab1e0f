"""Wells (resim.simulator.wells, well_index, well_controls, pressure_solve): the well index
against the radial solution, and the rate / BHP control rules.

Radial check: a single-phase well in the middle of a large lattice with the exact (elliptical)
radial solution prescribed at every particle beyond a far circle (in the rho metric of K). The
well model's BHP, p_I + q / (WI lambda), must equal the analytic wellbore pressure, and a
BHP-controlled well must deliver the analytic rate.
"""

import math
from pathlib import Path

import numpy as np
import pytest

import resim
from resim.effects import ActiveEffects
from resim.pressure.boundary import Dirichlet
from resim.pressure.system import PressureSystem
from resim.scene.case import Well as WellSpec
from resim.scene.reader import load_case
from resim.simulator.pressure_equation import PressureTerms
from resim.simulator.pressure_solve import solve_with_wells
from resim.simulator.wells import WellControl, initial_controls, place_wells

RATE, BHP, SHUT = WellControl.RATE, WellControl.BHP, WellControl.SHUT
NO_EFFECTS = ActiveEffects([])

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"

DAY = 86400.0
BAR = 1e5
MILLIDARCY = 9.869233e-16
THICKNESS = 10.0                  # [m]
VISCOSITY = 1e-3                  # [Pa s]
WELLBORE_PRESSURE = 200 * BAR     # analytic p_w


def rotated(k_max, ratio, angle_degrees):
    """R diag(k_max, k_max / ratio) R^T (2, 2) [m^2]."""
    t = math.radians(angle_degrees)
    rotation = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    return rotation @ np.diag([k_max, k_max / ratio]) @ rotation.T


class RadialProblem:
    """Lattice [-L, L]^2 (vertex layout, a particle at the origin), well at the origin.

    p(rho) = p_w + sign q mu / (2 pi sqrt(det K) H) ln(rho / r_w'),
    rho^2 = x^T (K / sqrt(det K))^-1 x,
    r_w' = r_w (k1^-1/2 + k2^-1/2) / 2 (k1, k2 the eigenvalues of K / sqrt(det K)): the pressure
    of a circular wellbore of radius r_w in the anisotropic medium, far from the well.
    sign = +1 for a producer of rate q, -1 for an injector.
    """

    def __init__(self, permeability, spacing, half_width, radius, rate, sign, skin=0.0):
        self.cloud = resim.lattice([-half_width] * 2, [half_width] * 2, spacing)
        self.permeability = permeability
        determinant = float(np.linalg.det(permeability))
        scaled = permeability / math.sqrt(determinant)
        eigenvalues = np.linalg.eigvalsh(scaled)
        self.equivalent_wellbore = radius * 0.5 * float(np.sum(eigenvalues ** -0.5))
        points = self.cloud.points
        self.rho = np.sqrt(np.einsum("ka,ab,kb->k", points, np.linalg.inv(scaled), points))
        self.slope = rate * VISCOSITY / (2 * math.pi * math.sqrt(determinant) * THICKNESS)
        self.sign = sign
        self.exact = WELLBORE_PRESSURE + sign * self.slope * np.log(
            np.maximum(self.rho, 1e-300) / self.equivalent_wellbore)
        outer = 0.9 * self.rho[self.cloud.boundary_mask].min()
        self.fixed = self.rho >= outer
        self.outer_pressure = WELLBORE_PRESSURE + sign * self.slope * math.log(
            outer / self.equivalent_wellbore)
        self.skin_drop = self.slope * skin   # extra pressure drop across the skin [Pa]
        self.radius, self.skin = radius, skin

    def solve(self, spec):
        n = self.cloud.n_particles
        tensor = np.broadcast_to(self.permeability, (n, 2, 2)).copy()
        wells = place_wells([spec], self.cloud, tensor, THICKNESS, "consistent")
        system = PressureSystem(self.cloud, "consistent",
                                Dirichlet(self.fixed, np.where(self.fixed, self.exact, 0.0)))
        terms = PressureTerms.plain(system, tensor, np.full(n, 1.0 / VISCOSITY))
        result = solve_with_wells(terms, wells, initial_controls(wells),
                                  self.cloud.volumes * THICKNESS, np.zeros(n), "direct", NO_EFFECTS)
        return wells[0], result

    @property
    def drawdown(self):
        return abs(self.outer_pressure - WELLBORE_PRESSURE)


RADIAL_CASES = {
    # name: (permeability, spacing, half width, well radius, skin); measured BHP errors below
    "isotropic": (rotated(100 * MILLIDARCY, 1.0, 0.0), 20.0, 400.0, 0.1, 0.0),
    "anisotropic-10-at-30deg": (rotated(300 * MILLIDARCY, 10.0, 30.0), 20.0, 400.0, 0.1, 0.0),
    "isotropic-small-radius-skin": (rotated(50 * MILLIDARCY, 1.0, 0.0), 10.0, 200.0, 0.05, 2.0),
}


@pytest.mark.parametrize("name", RADIAL_CASES)
def test_rate_injector_bhp_matches_the_radial_solution(name):
    permeability, spacing, half_width, radius, skin = RADIAL_CASES[name]
    rate = 100.0 / DAY
    problem = RadialProblem(permeability, spacing, half_width, radius, rate, -1.0, skin)
    spec = WellSpec("I", np.zeros(2), "injector", rate=rate, radius=radius, skin=skin)
    well, result = problem.solve(spec)
    assert well.particle == int(np.argmin(problem.rho)) and result.controls[0] == RATE
    analytic = WELLBORE_PRESSURE + problem.skin_drop
    error = (result.well_bhp[0] - analytic) / problem.drawdown
    print(f"{name}: BHP {result.well_bhp[0] / BAR:.4f} bar, analytic {analytic / BAR:.4f} bar, "
          f"error {error:.2e} of the drawdown {problem.drawdown / BAR:.2f} bar")
    # measured errors (of the drawdown): isotropic -7.8e-8, anisotropic 2.6e-6, skin case -3.4e-8
    assert abs(error) <= 1e-4
    assert result.well_rates[0] == pytest.approx(rate, rel=1e-14)


@pytest.mark.parametrize("name", RADIAL_CASES)
def test_bhp_producer_rate_matches_the_radial_solution(name):
    permeability, spacing, half_width, radius, skin = RADIAL_CASES[name]
    rate = 80.0 / DAY
    problem = RadialProblem(permeability, spacing, half_width, radius, rate, 1.0, skin)
    bhp = WELLBORE_PRESSURE - problem.skin_drop
    spec = WellSpec("P", np.zeros(2), "producer", bhp=bhp, radius=radius, skin=skin)
    well, result = problem.solve(spec)
    assert result.controls[0] == BHP and result.well_bhp[0] == bhp
    error = -result.well_rates[0] / rate - 1.0
    print(f"{name}: rate {-result.well_rates[0] * DAY:.6f} m3/day, analytic {rate * DAY:.1f}, "
          f"relative error {error:.2e}")
    # measured relative rate errors: isotropic 7.8e-8, anisotropic -2.6e-6, skin case 2.7e-8
    assert abs(error) <= 1e-4


def test_well_index_scales_with_the_log_of_the_radii():
    """Halving r_w and adding skin s changes 1/WI by (ln 2 + s) / (2 pi k H)."""
    cloud = resim.lattice([0.0, 0.0], [200.0, 200.0], 20.0)
    k = 100 * MILLIDARCY
    tensor = np.broadcast_to(k * np.eye(2), (cloud.n_particles, 2, 2)).copy()
    specs = [WellSpec("A", np.array([100.0, 100.0]), "producer", bhp=1e7, radius=0.1),
             WellSpec("B", np.array([100.0, 100.0]), "producer", bhp=1e7, radius=0.05, skin=1.5)]
    first, second = place_wells(specs, cloud, tensor, THICKNESS, "consistent")
    difference = 1.0 / second.index - 1.0 / first.index
    assert difference == pytest.approx((math.log(2.0) + 1.5) / (2 * math.pi * k * THICKNESS),
                                       rel=1e-12)


# ---------------------------------------------------------------------------- control rules

class Box:
    """11 x 11 lattice (20 m), 100 mD, pressure held on the whole outer boundary."""

    def __init__(self):
        self.cloud = resim.lattice([0.0, 0.0], [200.0, 200.0], 20.0)
        n = self.cloud.n_particles
        self.tensor = np.broadcast_to(100 * MILLIDARCY * np.eye(2), (n, 2, 2)).copy()

    def wells(self, spec):
        return place_wells([spec], self.cloud, self.tensor, THICKNESS, "consistent")

    def solve(self, wells, boundary_pressure, controls=None):
        """The solve from ``controls`` (default: the wells' initial controls)."""
        n = self.cloud.n_particles
        fixed = self.cloud.boundary_mask
        system = PressureSystem(self.cloud, "consistent",
                                Dirichlet(fixed, np.where(fixed, boundary_pressure, 0.0)))
        terms = PressureTerms.plain(system, self.tensor, np.full(n, 1 / VISCOSITY))
        controls = initial_controls(wells) if controls is None else controls
        return solve_with_wells(terms, wells, controls, self.cloud.volumes * THICKNESS,
                                np.zeros(n), "direct", NO_EFFECTS)


CENTRE = np.array([100.0, 100.0])


def test_rate_producer_switches_to_bhp_at_its_minimum_and_back():
    box = Box()
    target = 1000.0 / DAY
    wells = box.wells(WellSpec("P", CENTRE, "producer", rate=target, bhp_limit=50 * BAR))
    result = box.solve(wells, 100 * BAR)
    well = wells[0]
    # at 1000 m3/day the BHP would be about -30 bar: the limit holds it at 50 bar
    assert result.controls[0] == BHP
    assert result.well_bhp[0] == 50 * BAR
    assert -target < result.well_rates[0] < 0.0          # producing, less than the target
    productivity = well.index / VISCOSITY
    particle_pressure = result.pressure[well.particle]
    assert result.well_rates[0] == pytest.approx(productivity * (50 * BAR - particle_pressure),
                                                 rel=1e-12)
    # with a 200 bar boundary, 50 bar would produce far more than the target: back to rate
    result = box.solve(wells, 200 * BAR, result.controls)
    assert result.controls[0] == RATE
    assert result.well_rates[0] == -target
    assert result.well_bhp[0] > 50 * BAR


def test_rate_producer_above_its_limit_keeps_rate_control():
    box = Box()
    target = 100.0 / DAY
    wells = box.wells(WellSpec("P", CENTRE, "producer", rate=target, bhp_limit=50 * BAR))
    result = box.solve(wells, 100 * BAR)
    assert result.controls[0] == RATE
    assert result.well_rates[0] == -target
    assert 50 * BAR < result.well_bhp[0] < 100 * BAR


def test_rate_injector_switches_to_bhp_at_its_maximum():
    box = Box()
    target = 1000.0 / DAY
    wells = box.wells(WellSpec("I", CENTRE, "injector", rate=target, bhp_limit=150 * BAR))
    result = box.solve(wells, 100 * BAR)
    assert result.controls[0] == BHP
    assert result.well_bhp[0] == 150 * BAR
    assert 0.0 < result.well_rates[0] < target


@pytest.mark.parametrize("crossflow", [False, True])
def test_producer_never_injects_unless_crossflow_is_allowed(crossflow):
    box = Box()
    wells = box.wells(WellSpec("P", CENTRE, "producer", bhp=150 * BAR, allow_crossflow=crossflow))
    result = box.solve(wells, 100 * BAR)     # the reservoir is below the producer's BHP
    well = wells[0]
    if crossflow:
        assert result.controls[0] == BHP
        particle_pressure = result.pressure[well.particle]
        assert 100 * BAR < particle_pressure < 150 * BAR
        assert result.well_rates[0] == pytest.approx(
            well.index / VISCOSITY * (150 * BAR - particle_pressure), rel=1e-12)
        assert result.well_rates[0] > 0.0     # it injects, as allowed
    else:
        assert result.controls[0] == SHUT
        assert result.well_rates[0] == 0.0
        assert np.allclose(result.pressure, 100 * BAR, rtol=1e-12)   # no source at all
        # a shut producer reopens once the reservoir pressure exceeds its BHP
        result = box.solve(wells, 200 * BAR, result.controls)
        assert result.controls[0] == BHP
        assert result.well_rates[0] < 0.0


def test_injector_never_produces():
    box = Box()
    wells = box.wells(WellSpec("I", CENTRE, "injector", bhp=80 * BAR))
    result = box.solve(wells, 100 * BAR)
    assert result.controls[0] == SHUT and result.well_rates[0] == 0.0


def test_injector_bhp_limit_in_a_run_switches_control():
    """Quarter five-spot (40 m) whose injector cannot take 200 m3/day below 160 bar."""
    case = load_case(CASES_DIR / "quarter_five_spot.toml")
    case.particles.spacing = 40.0
    case.wells[0].bhp_limit = 160 * BAR
    case.schedule.end = 200 * DAY
    case.schedule.end_pvi = None
    case.schedule.report_every = 100 * DAY
    case.schedule.report_every_pvi = None
    dataset = resim.run(case)
    control = dataset["well_control"].values
    bhp = dataset["well_bhp"].values
    injected = -dataset["well_water_rate"].values[:, 0]
    assert np.all(control[:, 0] == BHP) and np.all(control[:, 1] == BHP)
    assert np.allclose(bhp[:, 0], 160 * BAR, rtol=1e-14)
    assert np.all(injected > 0.0) and np.all(injected < 200.0 / DAY)
    # producer rate equals the injection (closed box, incompressible): the field balances
    produced = dataset["well_water_rate"].values[:, 1] + dataset["well_oil_rate"].values[:, 1]
    assert np.allclose(produced, injected, rtol=1e-10)


def test_an_injector_into_oil_has_the_composite_radial_bhp_of_its_water():
    # injection mobility: the connection carries the injected water's mobility lambda_w, the
    # reservoir (oil, S = S_wc) lambda_o = lambda_w / 5. Steady radial flow then has a water
    # bank out to the connection's equivalent radius r_eq, oil beyond:
    #   p_w = p(r) + q / (2 pi k H) [ln(r_eq / r_w) / lambda_w + ln(r / r_eq) / lambda_o]
    from dataclasses import replace

    permeability, spacing, half_width, radius, _ = RADIAL_CASES["isotropic"]
    oil_viscosity = 5 * VISCOSITY
    rate = 100.0 / DAY
    problem = RadialProblem(permeability, spacing, half_width, radius, rate * 5, -1.0)
    n = problem.cloud.n_particles
    tensor = np.broadcast_to(permeability, (n, 2, 2)).copy()
    spec = WellSpec("I", np.zeros(2), "injector", rate=rate, radius=radius)
    well = replace(place_wells([spec], problem.cloud, tensor, THICKNESS, "consistent")[0],
                   injected_mobility=1.0 / VISCOSITY)
    # the oil zone's exact solution (slope q mu_o / (2 pi k H)) prescribed beyond the far circle
    system = PressureSystem(problem.cloud, "consistent",
                            Dirichlet(problem.fixed, np.where(problem.fixed, problem.exact, 0.0)))
    terms = PressureTerms.plain(system, tensor, np.full(n, 1.0 / oil_viscosity))
    result = solve_with_wells(terms, [well], initial_controls([well]),
                              problem.cloud.volumes * THICKNESS, np.zeros(n), "direct", NO_EFFECTS)
    k = float(permeability[0, 0])
    equivalent = radius * math.exp(2 * math.pi * k * THICKNESS / well.index)
    oil_slope = rate * oil_viscosity / (2 * math.pi * k * THICKNESS)
    water_slope = rate * VISCOSITY / (2 * math.pi * k * THICKNESS)
    # problem.exact: p_w - oil_slope ln(rho / r_w); the oil zone holds it beyond r_eq
    analytic = WELLBORE_PRESSURE - oil_slope * math.log(equivalent / radius) + \
        water_slope * math.log(equivalent / radius)
    error = (result.well_bhp[0] - analytic) / (analytic - problem.outer_pressure)
    print(f"BHP {result.well_bhp[0] / BAR:.4f} bar, composite radial {analytic / BAR:.4f} bar, "
          f"error {error:.2e}; with the oil's mobility it would be "
          f"{(WELLBORE_PRESSURE) / BAR:.4f} bar")
    assert abs(error) <= 1e-4
    # the convention matters: the total mobility of the oil-filled particle would put the BHP
    # at p_w, (oil_slope - water_slope) ln(r_eq / r_w) higher
    assert WELLBORE_PRESSURE - analytic > 0.1 * (analytic - problem.outer_pressure)
