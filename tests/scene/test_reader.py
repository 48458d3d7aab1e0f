"""Scene files read into validated cases (resim.scene), and every shipped case."""

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from resim.meshless.generators import DEFAULT_SMOOTHING_RATIO
from resim.fluids.relperm import CoreyRelPerm, TableRelPerm
from resim.scene.case import FaceBoundary, Well
from resim.scene.reader import load_case, read_case
from resim.scene.model import load_model

ROOT = Path(__file__).resolve().parents[2]
CASES = sorted((ROOT / "cases").glob("*.toml"))
QUARTER_FIVE_SPOT = ROOT / "cases" / "quarter_five_spot.toml"
DAY = 86400.0
MILLIDARCY = 9.869233e-16
BAR = 1e5


def test_the_expected_cases_are_shipped():
    assert {path.stem for path in CASES} >= {
        "quarter_five_spot", "five_spot_heterogeneous", "five_spot_anisotropic",
        "inclusion_low_perm", "inclusion_high_perm", "buckley_leverett"}


@pytest.mark.parametrize("path", CASES, ids=lambda path: path.stem)
def test_every_shipped_case_loads_and_builds(path):
    case = load_case(path)
    cloud, rock = case.model.build(case.particles)
    d = case.model.dimension
    # a few thousand particles: quick to run (a 3D case needs its layers too)
    assert 500 <= cloud.n_particles <= (5000 if d == 2 else 10000)
    assert rock.porosity.shape == (cloud.n_particles,)
    assert rock.permeability.shape == (cloud.n_particles, d, d)
    assert np.all((rock.porosity > 0) & (rock.porosity <= 1))
    np.testing.assert_allclose(rock.permeability, np.swapaxes(rock.permeability, 1, 2), rtol=0,
                               atol=1e-12 * rock.permeability.max())
    eigenvalues = np.linalg.eigvalsh(rock.permeability)
    assert np.all(eigenvalues > 0.1 * MILLIDARCY) and np.all(eigenvalues < 1e5 * MILLIDARCY)
    box_volume = np.prod(case.model.geometry.lengths) * rock.thickness
    assert cloud.volumes.sum() * rock.thickness == pytest.approx(box_volume, rel=1e-9)
    for well in case.wells:
        points = well.completion(case.model) if d == 3 else [well.position]
        assert all(case.model.geometry.contains(point) for point in points)
    assert case.wells or case.boundary or {"gravity", "capillarity"} & set(case.effects)
    assert case.text == path.read_text() and case.path == path
    for name in case.effects:      # every named effect has its parameters
        assert case.effects[name] is not None
    assert 1e-4 < case.fluid.water.viscosity < 1e-1 and 1e-4 < case.fluid.oil.viscosity < 1e-1


def test_quarter_five_spot_values_are_si():
    case = load_case(QUARTER_FIVE_SPOT)
    injector, producer = case.wells
    assert (injector.name, injector.type, injector.control) == ("I1", "injector", "rate")
    assert injector.rate == pytest.approx(200.0 / DAY, rel=1e-12)
    assert injector.bhp_limit == pytest.approx(400 * BAR)
    np.testing.assert_array_equal(injector.position, [0.0, 0.0])
    assert (producer.control, producer.bhp, producer.is_injector) == ("bhp", 150 * BAR, False)
    np.testing.assert_array_equal(producer.position, [600.0, 600.0])
    assert injector.radius == 0.1 and injector.skin == 0.0 and producer.allow_crossflow is False
    assert case.relperm == CoreyRelPerm(swc=0.1, sor=0.1, nw=2.0, no=2.0, krw_max=1.0, kro_max=1.0)
    assert case.fluid.water.viscosity == pytest.approx(1e-3)
    assert case.fluid.oil.viscosity == pytest.approx(5e-3)
    assert (case.schedule.end, case.schedule.end_pvi) == (None, 1.0)
    assert case.schedule.report_every_pvi == 0.05
    assert (case.particles.spacing, case.particles.layout) == (10.0, "cell")
    assert case.numerics.min_step == pytest.approx(1e-6 * DAY)
    assert (case.numerics.cfl, case.numerics.saturation_change) == (0.9, 0.5)
    assert (case.numerics.mobility_change, case.numerics.order) == (0.01, 2)
    assert case.initial.water_saturation == 0.1 and case.initial.pressure == 150 * BAR
    cloud, rock = case.model.build(case.particles)
    assert cloud.n_particles == 3600
    np.testing.assert_allclose(rock.permeability[:, 0, 0], 300 * MILLIDARCY, rtol=1e-6)
    assert rock.thickness == 10.0
    assert rock.pore_volumes(cloud.volumes).sum() == pytest.approx(600 * 600 * 10 * 0.2)


def test_buckley_leverett_has_face_conditions_and_no_wells():
    case = load_case(ROOT / "cases" / "buckley_leverett.toml")
    assert case.wells == []
    inlet, outlet = case.boundary
    assert (inlet.face, inlet.type, inlet.axis, inlet.side) == ("xmin", "rate", 0, -1)
    assert inlet.rate == pytest.approx(60.0 / DAY) and inlet.pressure is None
    assert (outlet.face, outlet.type, outlet.pressure, outlet.side) == ("xmax", "pressure", 100 * BAR, 1)


def test_inclusion_cases_use_the_inclusion_cloud():
    for name, value in (("inclusion_low_perm", 1.0), ("inclusion_high_perm", 3000.0)):
        case = load_case(ROOT / "cases" / f"{name}.toml")
        cloud, rock = case.model.build(case.particles)
        inside = (cloud.region == 1) | cloud.interface
        assert cloud.interface.sum() > 30
        np.testing.assert_allclose(rock.permeability[inside, 0, 0], value * MILLIDARCY, rtol=1e-6)
        np.testing.assert_allclose(rock.permeability[~inside, 0, 0], 100 * MILLIDARCY, rtol=1e-6)


def test_a_case_can_be_changed_before_running():
    case = load_case(QUARTER_FIVE_SPOT)
    case.schedule.end_pvi = 0.5
    case.particles.spacing = 20.0
    cloud, rock = case.model.build(case.particles)
    assert cloud.n_particles == 900 and case.schedule.end_pvi == 0.5


# ------------------------------------------------------------------------------ strict reading


@pytest.fixture(scope="module")
def quarter():
    """(parsed scene dict, model) of the quarter five-spot."""
    data = tomllib.loads(QUARTER_FIVE_SPOT.read_text())
    return data, load_model(ROOT / "models" / "homogeneous_600m.toml")


def read_changed(quarter, change):
    data, model = quarter
    data = copy.deepcopy(data)
    change(data)
    return read_case(data, model)


def error_of(quarter, change):
    with pytest.raises(ValueError) as error:
        read_changed(quarter, change)
    return str(error.value)


def set_key(*keys, value):
    def change(data):
        table = data
        for key in keys[:-1]:
            table = table[key]
        table[keys[-1]] = value
    return change


def delete_key(*keys):
    def change(data):
        table = data
        for key in keys[:-1]:
            table = table[key]
        del table[keys[-1]]
    return change


def test_unknown_keys_suggest_the_nearest_valid_key(quarter):
    def misspell(section, wrong, right):
        def change(data):
            table = data if section is None else data[section] if isinstance(section, str) \
                else data[section[0]][section[1]]
            table[wrong] = table.pop(right)
        return change
    assert error_of(quarter, misspell(("fluid", "water"), "viscosty", "viscosity")).startswith(
        "fluid.water.viscosty: unknown key (did you mean 'viscosity'?)")
    assert error_of(quarter, misspell(None, "welss", "wells")).startswith(
        "welss: unknown key (did you mean 'wells'?)")
    assert error_of(quarter, misspell("schedule", "report_evry_pvi", "report_every_pvi")).startswith(
        "schedule.report_evry_pvi: unknown key (did you mean 'report_every_pvi'?)")

    def misspell_well(data):
        data["wells"][1]["bph"] = data["wells"][1].pop("bhp")
    assert error_of(quarter, misspell_well).startswith("wells[1].bph: unknown key (did you mean 'bhp'?)")


@pytest.mark.parametrize("keys, message", [
    (("relperm", "nw"), "relperm.nw: missing required key"),
    (("fluid", "oil"), "fluid.oil: missing required key"),
    (("fluid", "water", "viscosity"), "fluid.water.viscosity: missing required key"),
    (("particles", "spacing"), "particles.spacing: missing required key"),
    (("schedule",), "schedule: a two-phase scene needs a [schedule] (end or end_pvi, "
                    "report_every or report_every_pvi)"),
    (("wells", 0, "type"), "wells[0].type: missing required key"),
])
def test_missing_required_keys_are_named(quarter, keys, message):
    assert error_of(quarter, delete_key(*keys)) == message


@pytest.mark.parametrize("keys, value, message", [
    (("wells", 1, "rate"), "500 m3/dya", r"wells[1].rate: '500 m3/dya' is not a valid quantity: "),
    (("fluid", "water", "viscosity"), "5 bar",
     "fluid.water.viscosity: '5 bar' has dimension of pressure, expected viscosity (e.g. '1 cP')"),
    (("wells", 0, "allow_crossflow"), "yes", "wells[0].allow_crossflow: expected true or false"),
    (("wells", 0, "name"), 3, "wells[0].name: expected a non-empty string, got 3"),
    (("wells", 0, "position"), ["1 m"], "wells[0].position: expected 2 values, got 1"),
    (("wells", 0, "type"), "injecter", "wells[0].type: 'injecter' is not valid (did you mean 'injector'?)"),
    (("particles", "seed"), 1.5, "particles.seed: expected an integer, got 1.5"),
    (("particles", "layout"), "cells", "particles.layout: 'cells' is not valid (did you mean 'cell'?)"),
    (("numerics", "scheme"), "consistant", "numerics.scheme: 'consistant' is not valid (did you mean 'consistent'?)"),
    (("numerics", "linear_solver"), "amg", "numerics.linear_solver: 'amg' is not valid"),
    (("relperm", "model"), "brooks", "relperm.model: 'brooks' is not valid"),
    (("fluid", "water"), 1.0, "fluid.water: expected a table"),
    (("wells",), {"name": "x"}, "wells: expected a list of tables"),
])
def test_wrong_types_and_units_are_named(quarter, keys, value, message):
    assert error_of(quarter, set_key(*keys, value=value)).startswith(message)


@pytest.mark.parametrize("keys, value, message", [
    (("relperm", "swc"), 0.9, "relperm: swc + sor must be < 1"),
    (("relperm", "sor"), -0.1, "relperm: sor must be in [0, 1]; got -0.1"),
    (("relperm", "nw"), 0.0, "relperm: nw must be a finite number > 0; got 0.0"),
    (("relperm", "kro_max"), 1.5, "relperm: kro_max must be in (0, 1]; got 1.5"),
    (("fluid", "oil", "viscosity"), "0 cP", "fluid.oil.viscosity must be a finite number > 0; got 0.0"),
    (("wells", 0, "rate"), "-200 m3/day", "wells[0].rate: give the rate as a positive magnitude"),
    (("wells", 1, "rate"), "200 m3/day", "wells[1]: give exactly one of 'rate'"),
    (("wells", 1, "bhp_limit"), "100 bar", "wells[1].bhp_limit: only a rate-controlled well"),
    (("wells", 1, "position"), ["600 m", "601 m"], "wells[1].position: [600.0, 601.0] m is outside the model box"),
    (("wells", 1, "name"), "I1", "wells[1].name: 'I1' is already the name of wells[0]"),
    (("wells", 0, "radius"), "0 m", "wells[0].radius: 0 is out of range"),
    (("schedule", "report_every_pvi"), 0.0, "schedule.report_every_pvi: 0 is out of range"),
    (("schedule", "report_every_pvi"), 2.0, "schedule.report_every_pvi: 2 is longer than end_pvi = 1"),
    (("schedule", "end"), "30 day", "schedule.end: give exactly one of 'end' (a time) or 'end_pvi'"),
    (("particles", "spacing"), "7 m", "particles.spacing: 7 m must divide the box lengths"),
    (("particles", "jitter"), 0.5, "particles.jitter: 0.5 is out of range; valid values lie in [0, 0.5)"),
    (("numerics", "cfl"), 1.5, "numerics.cfl: 1.5 is out of range"),
    (("numerics", "max_step"), "0.01 s", "numerics.max_step: 0.01 is out of range"),
    (("initial", "water_saturation"), 0.95, "initial.water_saturation: 0.95 is out of range; valid values lie in [0.1, 0.9]"),
    (("effects",), ["gravity"], "effects: 'gravity' is called for but the scene has no [gravity]"),
    (("effects",), ["magnetism"], "effects: unknown effect 'magnetism'"),
    (("fluid", "water", "density"), "1000 kg/m3", "fluid.water.density: densities are parameters "
                                                  "of the gravity effect"),
])
def test_bad_values_are_refused_with_the_valid_range(quarter, keys, value, message):
    assert error_of(quarter, set_key(*keys, value=value)).startswith(message)


def test_schedule_needs_an_end_and_a_report_cadence(quarter):
    assert error_of(quarter, delete_key("schedule", "end_pvi")).startswith(
        "schedule.end: give exactly one of 'end' (a time) or 'end_pvi' (pore volumes injected), "
        "got neither")
    case = read_changed(quarter, set_key("schedule", value={"end": "3600 day", "report_every": "180 day"}))
    assert (case.schedule.end, case.schedule.report_every) == (3600 * DAY, 180 * DAY)


def test_defaults(quarter):
    def minimal(data):
        for key in ("numerics", "initial", "effects"):
            del data[key]
        data["particles"] = {"spacing": "20 m"}
        data["wells"][0] = {"name": "I1", "type": "injector", "position": [0, 0], "rate": "200 m3/day"}
    case = read_changed(quarter, minimal)
    well = case.wells[0]
    assert (well.radius, well.skin, well.allow_crossflow, well.bhp_limit) == (0.1, 0.0, False, None)
    assert (case.particles.jitter, case.particles.smoothing, case.particles.layout,
            case.particles.seed) == (0.0, DEFAULT_SMOOTHING_RATIO, "cell", 0)
    assert (case.numerics.scheme, case.numerics.cfl, case.numerics.saturation_change,
            case.numerics.linear_solver) == ("default", 0.9, 0.5, "auto")
    assert (case.numerics.mobility_change, case.numerics.order) == (0.02, 2)
    assert case.numerics.min_step == pytest.approx(1e-6 * DAY)
    assert case.numerics.pressure_interval is None and case.numerics.max_step is None
    assert case.initial.water_saturation == 0.1 and case.initial.pressure == 100 * BAR
    assert list(case.effects) == [] and case.boundary == []


def test_boundary_entries(quarter):
    def with_faces(faces):
        def change(data):
            data["boundary"] = faces
        return change
    case = read_changed(quarter, with_faces([{"face": "ymin", "type": "pressure", "pressure": "120 bar"}]))
    assert case.boundary == [FaceBoundary("ymin", "pressure", None, 120 * BAR)]
    assert error_of(quarter, with_faces([{"face": "zmin", "type": "rate", "rate": 1e-3}])).startswith(
        "boundary[0].face: 'zmin' is not valid")
    assert error_of(quarter, with_faces([{"face": "xmin", "type": "rate", "pressure": "1 bar"}])).startswith(
        "boundary[0].pressure: a face of type 'rate' takes 'rate', not 'pressure'")
    assert error_of(quarter, with_faces([{"face": "xmin", "type": "pressure", "pressure": "1 bar"},
                                         {"face": "xmin", "type": "pressure", "pressure": "2 bar"}])
                    ).startswith("boundary[1].face: face 'xmin' already has a condition")
    assert error_of(quarter, with_faces([{"face": "xmin", "type": "rate"}])).startswith(
        "boundary[0].rate: missing required key")


def test_a_case_needs_something_to_drive_the_flow(quarter):
    assert error_of(quarter, set_key("wells", value=[])).startswith(
        "wells: the scene has no [[wells]] and no [[boundary]] entries")

    def rate_producer(data):
        data["wells"][1] = {"name": "P1", "type": "producer", "position": [600, 600], "rate": "100 m3/day"}
        del data["wells"][0]["bhp_limit"]
    assert error_of(quarter, rate_producer).startswith(
        "wells: no well or face fixes a pressure, so the incompressible flow needs injection = production")

    def balanced(data):
        rate_producer(data)
        data["wells"][1]["rate"] = "200 m3/day"
    assert read_changed(quarter, balanced).wells[1].rate == pytest.approx(200 / DAY)


def test_relperm_table(quarter):
    table = {"model": "table", "sw": [0.0, 0.2, 0.5, 0.85, 1.0], "krw": [0.0, 0.0, 0.2, 0.6, 0.6],
             "kro": [1.0, 0.9, 0.3, 0.0, 0.0]}

    def with_table(data):
        data["relperm"] = dict(table)
        data["initial"]["water_saturation"] = 0.3
    relperm = read_changed(quarter, with_table).relperm
    assert isinstance(relperm, TableRelPerm)
    assert (relperm.swc, relperm.sor, relperm.krw_max, relperm.kro_max) == (0.2, pytest.approx(0.15), 0.6, 1.0)
    assert error_of(quarter, set_key("relperm", value={**table, "sw": [0.0, 0.5, 0.2, 0.85, 1.0]})
                    ).startswith("relperm: table column sw must be strictly increasing")
    assert error_of(quarter, set_key("relperm", value={**table, "nw": 2.0})).startswith(
        "relperm.nw: unknown key")


def test_load_case_errors_name_the_file_and_key(tmp_path):
    model = ROOT / "models" / "homogeneous_600m.toml"
    text = QUARTER_FIVE_SPOT.read_text().replace('"../models/homogeneous_600m.toml"', f'"{model}"')
    scene = tmp_path / "scene.toml"
    scene.write_text(text.replace('rate = "200 m3/day"', 'rate = "200 m3/dya"'))
    with pytest.raises(ValueError, match=r"scene\.toml: wells\[0\]\.rate: '200 m3/dya' is not a valid quantity"):
        load_case(scene)
    scene.write_text(text.replace('model = "', 'modell = "'))
    with pytest.raises(ValueError, match=r"scene\.toml: modell: unknown key \(did you mean 'model'\?\)"):
        load_case(scene)
    scene.write_text(text.replace(f'"{model}"', '"missing.toml"'))
    with pytest.raises(ValueError, match=r"scene\.toml: model: file 'missing\.toml' not found"):
        load_case(scene)
    scene.write_text(text + "\n[oops\n")
    with pytest.raises(ValueError, match=r"scene\.toml: not valid TOML"):
        load_case(scene)
    scene.write_text(text)
    case = load_case(scene)
    assert case.name == "scene" and case.model.path == model


def test_inclusion_case_with_cell_layout_is_refused(tmp_path):
    text = (ROOT / "cases" / "inclusion_low_perm.toml").read_text()
    model = ROOT / "models" / "inclusion_low_perm.toml"
    scene = tmp_path / "scene.toml"
    scene.write_text(text.replace('"../models/inclusion_low_perm.toml"', f'"{model}"')
                     .replace('layout = "vertex"', 'layout = "cell"'))
    with pytest.raises(ValueError, match=r"particles\.layout: a model with an inclusion"):
        load_case(scene)


def test_well_and_boundary_data_objects():
    well = Well("P", np.array([1.0, 2.0]), "producer", bhp=1e7)
    assert (well.control, well.is_injector, well.radius) == ("bhp", False, 0.1)
    face = FaceBoundary("ymax", "pressure", pressure=1e7)
    assert (face.axis, face.side) == (1, 1)


@pytest.mark.parametrize("key, value, message", [
    ("transport_order", 3, "transport_order: 3 is not valid; valid values: 1"),
    ("transport_order", "2", "transport_order: '2' is not valid"),
    ("mobility_change", 0.0, "mobility_change"),
    ("mobility_change", -0.1, "mobility_change"),
])
def test_bad_transport_numerics_are_refused_with_the_key(key, value, message):
    case = load_case(QUARTER_FIVE_SPOT)
    setattr(case.numerics, key, value)
    with pytest.raises(ValueError, match=message):
        case.validate()


def test_order_two_needs_the_faces_of_the_conservative_scheme():
    case = load_case(QUARTER_FIVE_SPOT)
    case.numerics.transport_order, case.numerics.scheme = 2, "consistent"
    with pytest.raises(ValueError, match="transport_order = 2 reconstructs on the faces"):
        case.validate()
