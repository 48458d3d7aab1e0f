"""3D wells (resim.simulator.well_connections, wells): trajectories, per-connection indices,
the rate split by drawdown, the BHP datum with the wellbore's hydrostatic head.

Radial checks as in test_wells.py, in 3D: a fully penetrating well in the middle of a lattice
of several layers with the exact radial solution prescribed at every particle beyond a far
circle (in the metric of the horizontal K). Without a vertical pressure gradient at the
outer circle the flow is horizontal in every layer, so a layered reservoir's layers take
rates in proportion to k h whether vertical flow is possible (kv/kh = 0.1) or not (1e-8).
"""

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import resim
from resim.effects import ActiveEffects
from resim.meshless.generators import tensor_lattice
from resim.pressure.boundary import Dirichlet
from resim.pressure.system import PressureSystem
from resim.scene.case import Well as WellSpec
from resim.scene.reader import loads_case
from resim.simulator.pressure_equation import PressureTerms
from resim.simulator.pressure_solve import solve_with_wells
from resim.simulator.well_connections import trajectory_pieces, unit_plane_radius
from resim.simulator.wells import WellControl, connection_flows, initial_controls, place_wells

RATE, BHP = WellControl.RATE, WellControl.BHP
NO_EFFECTS = ActiveEffects([])
ROOT = Path(__file__).resolve().parents[2]

DAY = 86400.0
BAR = 1e5
MILLIDARCY = 9.869233e-16
VISCOSITY = 1e-3                  # [Pa s]
WELLBORE_PRESSURE = 200 * BAR     # analytic p_w
SPACING, HALF_WIDTH = 20.0, 210.0  # 21 x 21 columns, the well's at the centre


def horizontal(k_max, ratio, angle_degrees):
    t = math.radians(angle_degrees)
    rotation = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    return rotation @ np.diag([k_max, k_max / ratio]) @ rotation.T


class LayeredRadial:
    """Cell lattice [-L, L]^2 x [0, H] of the given layers (thicknesses (L,) [m] from the top,
    horizontal permeability (2, 2) per layer times its factor, kv/kh); the exact radial solution
    of each layer (all layers at one wellbore pressure) prescribed beyond a far circle."""

    def __init__(self, layers, factors, plane, kv_kh, rate, radius=0.1, dz=5.0):
        self.thicknesses = np.asarray(layers, dtype=float)
        z_edges = np.arange(0.0, self.thicknesses.sum() + 1e-9, dz)
        xy_edges = np.arange(-HALF_WIDTH, HALF_WIDTH + 1e-9, SPACING)
        self.cloud = tensor_lattice([xy_edges, xy_edges, z_edges])
        top = z_edges[-1]
        self.layer = np.minimum(np.searchsorted(np.cumsum(self.thicknesses),
                                                top - self.cloud.points[:, 2], side="right"),
                                len(layers) - 1)
        self.factors = np.asarray(factors, dtype=float)
        n = self.cloud.n_particles
        self.permeability = np.zeros((n, 3, 3))
        self.permeability[:, :2, :2] = plane
        self.permeability[:, 2, 2] = kv_kh * math.sqrt(float(np.linalg.det(plane)))
        self.permeability *= self.factors[self.layer][:, None, None]
        scaled = plane / math.sqrt(float(np.linalg.det(plane)))
        self.wellbore = radius * 0.5 * float(np.sum(np.linalg.eigvalsh(scaled) ** -0.5))
        xy = self.cloud.points[:, :2]
        self.rho = np.sqrt(np.einsum("ka,ab,kb->k", xy, np.linalg.inv(scaled), xy))
        transmissivity = 2 * math.pi * math.sqrt(float(np.linalg.det(plane))) * \
            float(self.factors @ self.thicknesses) / VISCOSITY         # sum of the layers' k h
        self.slope = rate / transmissivity                            # producer: p rises outward
        outer = 0.9 * self.rho[np.abs(xy).max(axis=1) >= HALF_WIDTH - SPACING].min()
        self.fixed = self.rho >= outer
        self.exact = WELLBORE_PRESSURE + self.slope * np.log(np.maximum(self.rho, 1e-300) /
                                                             self.wellbore)
        self.drawdown = self.slope * math.log(outer / self.wellbore)
        self.top, self.radius, self.rate = top, radius, rate

    def solve(self, spec):
        n = self.cloud.n_particles
        system = PressureSystem(self.cloud, "conservative",
                                Dirichlet(self.fixed, np.where(self.fixed, self.exact, 0.0)))
        wells = place_wells([spec], self.cloud, self.permeability, 1.0, "conservative",
                            faces=system.scheme.faces)
        mobility = np.full(n, 1.0 / VISCOSITY)
        terms = PressureTerms.plain(system, self.permeability, mobility)
        result = solve_with_wells(terms, wells, initial_controls(wells), self.cloud.volumes,
                                  np.zeros(n), "direct", NO_EFFECTS)
        flows = connection_flows(wells, result.controls, result.well_rates, result.well_bhp,
                                 result.pressure, mobility)
        return wells[0], result, flows[0]

    def well(self, **control):
        return WellSpec("P", np.zeros(2), "producer", radius=self.radius, top=self.top,
                        bottom=0.0, **control)


PLANES = {"isotropic": horizontal(100 * MILLIDARCY, 1.0, 0.0),
          "anisotropic-10-at-30deg": horizontal(300 * MILLIDARCY, 10.0, 30.0)}


def test_the_equivalent_radius_measured_on_the_3d_operator_is_peacemans_on_a_lattice():
    # square cells: Peaceman's 0.198 dx (seven-point = five-point per layer); rectangular
    # cells: 0.14 sqrt(dx^2 + dy^2) to the 0.5 % of Peaceman's own fit
    assert unit_plane_radius("conservative", 1.2, 1.0, 1.0, 0.0) == pytest.approx(0.1985, abs=1e-4)
    for aspect in (0.5, 2.0, 4.0):
        assert unit_plane_radius("conservative", 1.2, aspect, 1.0, 0.0) == \
            pytest.approx(0.14 * math.sqrt(1 + aspect**2), rel=5e-3)


@pytest.mark.parametrize("name", PLANES)
def test_a_rate_producer_through_three_layers_has_the_radial_bhp(name):
    problem = LayeredRadial([10.0, 10.0, 10.0], [1.0, 1.0, 1.0], PLANES[name], 0.1, 300.0 / DAY)
    well, result, flows = problem.solve(problem.well(rate=problem.rate))
    assert well.particles.size == 6 and result.controls[0] == RATE
    error = (result.well_bhp[0] - WELLBORE_PRESSURE) / problem.drawdown
    print(f"{name}: BHP {result.well_bhp[0] / BAR:.4f} bar, analytic "
          f"{WELLBORE_PRESSURE / BAR:.4f}, error {error:.2e} of the drawdown "
          f"{problem.drawdown / BAR:.3f} bar")
    assert abs(error) <= 1e-3          # the bound is 1 %
    assert result.well_rates[0] == pytest.approx(-problem.rate, rel=1e-13)
    assert flows.sum() == pytest.approx(-problem.rate, rel=1e-13)


@pytest.mark.parametrize("kv_kh", [1e-8, 0.1])
@pytest.mark.parametrize("control", ["rate", "bhp"])
def test_a_layered_reservoir_shares_the_rate_by_k_h(kv_kh, control):
    # five layers of 20 / 200 / 50 / 500 / 100 mD, 5 to 15 m thick (particles of 5 m: one
    # to three per layer)
    thicknesses = [5.0, 10.0, 5.0, 15.0, 5.0]
    factors = [0.2, 2.0, 0.5, 5.0, 1.0]
    plane = horizontal(100 * MILLIDARCY, 1.0, 0.0)
    problem = LayeredRadial(thicknesses, factors, plane, kv_kh, 500.0 / DAY)
    given = {"rate": problem.rate} if control == "rate" else {"bhp": WELLBORE_PRESSURE}
    well, result, flows = problem.solve(problem.well(**given))
    layer = problem.layer[well.particles]
    per_layer = np.bincount(layer, weights=flows, minlength=len(factors))
    kh = np.asarray(factors) * np.asarray(thicknesses)
    shares = per_layer / per_layer.sum()
    print(f"kv/kh {kv_kh}, {control}: layer shares {np.round(shares, 6).tolist()}, "
          f"k h shares {np.round(kh / kh.sum(), 6).tolist()}")
    print(f"largest relative departure {np.abs(shares / (kh / kh.sum()) - 1).max():.2e}")
    assert np.abs(shares / (kh / kh.sum()) - 1).max() <= 1e-9   # the bound is 1 %
    assert np.all(flows < 0)
    assert flows.sum() == pytest.approx(result.well_rates[0], rel=1e-13)
    if control == "bhp":      # and the rate is the radial one of the summed k h
        assert -result.well_rates[0] == pytest.approx(problem.rate, rel=2e-3)


def test_trajectory_lengths_add_up_in_every_particle():
    cloud = resim.lattice([0, 0, 0], [100, 100, 30], 10.0, layout="cell")
    path = np.array([[5.0, 5.0, 25.0], [55.0, 45.0, 15.0], [95.0, 45.0, 15.0]])
    particles, lengths, points, path_lengths = trajectory_pieces(cloud, path)
    assert path_lengths.sum() == pytest.approx(np.linalg.norm(np.diff(path, axis=0),
                                                              axis=1).sum(), rel=1e-12)
    # every piece of the polyline given to one particle: projected lengths add up exactly
    total = np.abs(np.diff(path, axis=0)).sum(axis=0)
    assert np.allclose(lengths.sum(axis=0), total, rtol=1e-12)
    assert np.unique(particles).size == particles.size
    # each connection's mean point lies in its particle's cell
    assert np.all(np.abs(points - cloud.points[particles]) <= 5.0 + 1e-9)
    assert particles[0] == np.argmin(np.linalg.norm(cloud.points - path[0], axis=1))
    assert particles[-1] == np.argmin(np.linalg.norm(cloud.points - path[-1], axis=1))


# ---------------------------------------------------------------------------- full runs

SCENE = """
description = "3D test box"
effects = {effects}
[model]
description = "box"
[model.geometry]
lower = ["0 m", "0 m", "0 m"]
upper = ["200 m", "200 m", "40 m"]
[model.rock]
porosity = 0.2
[model.rock.permeability]
type = "layers"
thickness = ["10 m", "10 m", "10 m", "10 m"]
values = ["50 mD", "500 mD", "100 mD", "200 mD"]
kv_kh = 0.1
[relperm]
model = "corey"
swc = 0.2
sor = 0.2
nw = 2.0
no = 2.0
[fluid.water]
viscosity = "1 cP"
[fluid.oil]
viscosity = "5 cP"
{gravity}
{wells}
[schedule]
{schedule}
[particles]
spacing = "10 m"
[initial]
water_saturation = 0.2
pressure = "150 bar"
"""

FIVE_SPOT_WELLS = """
[[wells]]
name = "I1"
type = "injector"
position = ["105 m", "105 m"]
rate = "300 m3/day"
bhp_limit = "400 bar"
[[wells]]
name = "P1"
type = "producer"
position = ["5 m", "5 m"]
bhp = "120 bar"
[[wells]]
name = "P2"
type = "producer"
position = ["195 m", "195 m"]
bhp = "120 bar"
"""

GRAVITY = """
[gravity]
water_density = "1000 kg/m3"
oil_density = "800 kg/m3"
"""


def scene(wells, effects='[]', gravity="", schedule="end_pvi = 0.3\nreport_every_pvi = 0.1"):
    return loads_case(SCENE.format(wells=wells, effects=effects, gravity=gravity,
                                   schedule=schedule), ROOT / "cases" / "scene.toml")


@pytest.mark.parametrize("with_gravity", [False, True])
def test_a_3d_flood_balances_water_and_volume_to_round_off(tmp_path, with_gravity):
    case = scene(FIVE_SPOT_WELLS, '["gravity"]' if with_gravity else "[]",
                 GRAVITY if with_gravity else "")
    dataset = resim.run(case, tmp_path / "flood.nc")
    balance = np.abs(dataset["water_volume_balance_relative"].values).max()
    rates = dataset["well_water_rate"].values + dataset["well_oil_rate"].values
    print(f"gravity {with_gravity}: max |water balance| {balance:.2e}, BHP "
          f"{np.round(dataset['well_bhp'].values[-1] / BAR, 3).tolist()} bar")
    assert balance <= 1e-10
    # incompressible: production equals injection at every report (after the first)
    assert np.abs(rates[1:].sum(axis=1)).max() <= 1e-9 * np.abs(rates[1:]).max()
    assert -rates[-1, 0] * DAY == pytest.approx(300.0, rel=1e-12)
    assert np.all(dataset["well_bhp"].values[1:, 0] > 125 * BAR)    # above the producers
    # the connections: four per well (the 40 m column), their rates summing to the wells'
    well_of = dataset["connection_well"].values
    assert np.bincount(well_of).tolist() == [4, 4, 4]
    assert np.allclose(dataset["connection_length"].values, 10.0, rtol=1e-12)
    assert np.array_equal(dataset["z"].values[dataset["connection_particle"].values],
                          np.tile([35.0, 25.0, 15.0, 5.0], 3))
    for name, well_name in (("connection_rate", None), ("connection_water_rate",
                                                        "well_water_rate")):
        per_well = np.stack([np.bincount(well_of, weights=row, minlength=3)
                             for row in dataset[name].values])
        expected = rates if well_name is None else dataset[well_name].values
        assert np.abs(per_well - expected).max() <= 1e-12 * np.abs(expected).max()
    # the 500 mD layer (the second from the top) takes most of the injector's water
    injected = -dataset["connection_rate"].values[-1, :4]
    assert np.argmax(injected) == 1 and injected.sum() * DAY == pytest.approx(300.0)
    assert dataset["well_x"].values.tolist() == [105.0, 5.0, 195.0]
    assert dataset["well_z"].values.tolist() == [40.0, 40.0, 40.0]


def test_a_column_at_rest_with_a_bhp_producer_at_its_hydrostatic_pressure_stays_at_rest(
        tmp_path):
    # oil at residual water (water immobile): the reservoir is hydrostatic in oil; a
    # producer completed over the whole column at the oil's pressure at its datum (20 m below
    # the top) takes nothing, and the pressure stays hydrostatic
    datum, top, g, rho = 20.0, 40.0, 9.80665, 800.0
    bhp = 150 * BAR + rho * g * (top - datum) - rho * g * 5.0    # p at z = 20 m (top particle 35 m)
    wells = f"""
[[wells]]
name = "P1"
type = "producer"
position = ["105 m", "105 m"]
bhp = "{bhp!r} Pa"
datum = "{datum} m"
"""
    case = scene(wells, '["gravity"]', GRAVITY, 'end = "10 day"\nreport_every = "5 day"')
    dataset = resim.run(case, tmp_path / "rest.nc")
    pressure = dataset["pressure"].values[-1]
    expected = bhp + rho * g * (datum - dataset["z"].values)
    assert np.abs(pressure - expected).max() <= 1e-9 * bhp
    rate = np.abs(dataset["well_water_rate"].values + dataset["well_oil_rate"].values).max()
    assert rate <= 1e-12


def test_3d_well_input_errors_name_the_key():
    def error_of(wells):
        with pytest.raises(ValueError) as error:
            scene(wells).validate()
        return str(error.value)

    base = '[[wells]]\nname = "P"\ntype = "producer"\nbhp = "100 bar"\n'
    assert "wells[0].top: z = 50 m is outside the model's z range 0 - 40 m" in \
        error_of(base + 'position = ["5 m", "5 m"]\ntop = "50 m"\n')
    assert "wells[0].top: z = 10 m must be above bottom z = 20 m" in \
        error_of(base + 'position = ["5 m", "5 m"]\ntop = "10 m"\nbottom = "20 m"\n')
    assert "wells[0].trajectory[1]: [300.0, 5.0, 5.0] m is outside the model box" in \
        error_of(base + 'trajectory = [["5 m", "5 m", "5 m"], ["300 m", "5 m", "5 m"]]\n')
    assert "wells[0].trajectory: a well along a trajectory has no position" in \
        error_of(base + 'position = ["5 m", "5 m"]\n'
                 'trajectory = [["5 m", "5 m", "5 m"], ["100 m", "5 m", "5 m"]]\n')
    assert "wells[0].position: missing required key" in error_of(base)


# ---------------------------------------------------------------------------- grid cells

GRID_SCENE = """
description = "wells by cell indices"
model = "{model}"
effects = []
[relperm]
model = "corey"
swc = 0.15
sor = 0.2
nw = 2.0
no = 2.0
[fluid.water]
viscosity = "0.5 cP"
[fluid.oil]
viscosity = "2 cP"
{wells}
[schedule]
end_pvi = 0.05
report_every_pvi = 0.05
[particles]
{particles}
[initial]
water_saturation = 0.15
pressure = "180 bar"
"""

GRID_WELLS = """
[[wells]]
name = "I1"
type = "injector"
column = [1, 1]
layers = [1, 6]
rate = "200 m3/day"
bhp_limit = "400 bar"
[[wells]]
name = "P1"
type = "producer"
cells = [[24, 20, 2], [24, 20, 3]]
bhp = "150 bar"
"""


def grid_case(wells=GRID_WELLS, model="models/uniform_box.toml", particles=""):
    return loads_case(GRID_SCENE.format(model=ROOT / model, wells=wells, particles=particles),
                      ROOT / "cases" / "scene.toml")


def test_a_well_by_cell_indices_connects_exactly_those_cells(tmp_path):
    from resim.simulator.setup import build_setup

    case = grid_case()
    setup = build_setup(case)
    number = case.model.grid.number
    injector, producer = setup.wells
    assert injector.particles.tolist() == [number[0, 0, k] for k in range(6)]
    assert producer.particles.tolist() == [number[23, 19, 1], number[23, 19, 2]]
    # a vertical column of the uniform deck: each connection is its cell's 2 m along z
    lengths = np.array([[0.0, 0.0, 2.0]] * 6)
    for well in (injector, producer):
        assert np.all(well.connection_indices > 0)
    dataset = resim.run(case, tmp_path / "cells.nc")
    rates = dataset["well_water_rate"].values + dataset["well_oil_rate"].values
    assert np.abs(rates[-1].sum()) <= 1e-9 * np.abs(rates[-1]).max()
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-10
    from resim.simulator.well_connections import cell_pieces
    path, _ = case.wells[0].grid_completion(case.model)
    assert np.allclose(cell_pieces(path, injector.particles)[1], lengths, atol=1e-9)


def test_wells_by_cell_indices_are_checked():
    def error_of(wells, model=ROOT / "models/uniform_box.toml"):
        with pytest.raises(ValueError) as error:
            grid_case(wells, model, "" if "grid" in Path(model).read_text() else
                      'spacing = "10 m"')
        return str(error.value)

    base = '[[wells]]\nname = "P"\ntype = "producer"\nbhp = "100 bar"\n'
    assert "is outside the grid of uniform_box.grdecl: i = 30 must be in 1 .. 24" in \
        error_of(base + "column = [30, 1]\nlayers = [1, 2]\n")
    assert "wells[0].layers: expected 2 whole numbers" in \
        error_of(base + "column = [3, 1]\nlayers = [1.5, 2]\n")
    assert "wells[0].position: a well given by grid cells" in \
        error_of(base + 'column = [3, 1]\nlayers = [1, 2]\nposition = ["5 m", "5 m"]\n')
    assert "need a corner-point grid model" in \
        error_of(base + "column = [3, 1]\nlayers = [1, 2]\n", ROOT / "models/layered_3d_410m.toml")
