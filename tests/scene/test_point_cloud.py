"""The user's own particles ([particles] file, arrays) and scattered property samples:
values read exactly, every bad input named, and a run on scattered points that conserves
water to round-off and agrees with the lattice run."""

from pathlib import Path

import numpy as np
import pytest

import resim
from resim.scene.model import Particles
from resim.scene.point_cloud import PointData
from resim.scene.reader import load_case, loads_case
from resim.scene.units import to_si
from resim.scene.writer import case_to_toml

ROOT = Path(__file__).resolve().parents[2]
MILLIDARCY = to_si("1 mD", "permeability", "test")
QUARTER = (ROOT / "cases" / "quarter_five_spot.toml").read_text().replace(
    'model = "../models', f'model = "{ROOT}/models')


def scene_with(particles, tmp_path, name="own.toml"):
    """The quarter five-spot scene with its [particles] table replaced."""
    head, rest = QUARTER.split("[particles]", 1)
    tail = rest[rest.index("[numerics]"):]
    path = tmp_path / name
    path.write_text(f"{head}[particles]\n{particles}\n\n{tail}")
    return path


def scattered(count=30, spacing=20.0, jitter=0.3, seed=1):
    rng = np.random.default_rng(seed)
    x = (np.arange(count) + 0.5) * spacing
    grid = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1).reshape(-1, 2)
    return grid + rng.uniform(-jitter, jitter, grid.shape) * spacing


def write_csv(path, header, rows):
    np.savetxt(path, rows, delimiter=",", header=header, comments="")
    return path


def test_a_csv_cloud_is_read_in_si(tmp_path):
    points = scattered(4, 150.0)
    rows = np.column_stack([points, np.full(16, 0.25), np.full(16, 100.0), np.full(16, 50.0),
                            np.full(16, 22500.0)])
    write_csv(tmp_path / "p.csv", "x,y,porosity,kx,ky,volume", rows)
    case = load_case(scene_with('file = "p.csv"', tmp_path))
    own = case.particles.points
    assert np.array_equal(own.points, points)
    assert np.array_equal(own.permeability[:, 0, 0], np.full(16, 100.0 * MILLIDARCY))
    assert np.array_equal(own.permeability[:, 1, 1], np.full(16, 50.0 * MILLIDARCY))
    assert np.all(own.permeability[:, 0, 1] == 0)
    cloud, rock = case.model.build(case.particles)
    assert np.array_equal(rock.porosity, np.full(16, 0.25))
    assert np.array_equal(rock.bulk_volumes(np.ones(16)), np.full(16, 22500.0 * 10.0))


def test_full_tensors_and_npy_files(tmp_path):
    points = scattered(4, 150.0)
    rows = np.column_stack([points, np.full(16, 200.0), np.full(16, 30.0), np.full(16, 100.0)])
    write_csv(tmp_path / "t.csv", "x,y,kxx,kxy,kyy", rows)
    tensor = load_case(scene_with('file = "t.csv"\npermeability_unit = "D"', tmp_path)) \
        .particles.points.permeability
    assert np.array_equal(tensor[0], np.array([[200.0, 30.0], [30.0, 100.0]]) * to_si("1 D", "permeability", "t"))
    structured = np.zeros(16, dtype=[("x", float), ("y", float), ("porosity", float)])
    structured["x"], structured["y"], structured["porosity"] = points[:, 0], points[:, 1], 0.3
    np.save(tmp_path / "s.npy", structured)
    case = load_case(scene_with('file = "s.npy"', tmp_path, "s.toml"))
    assert np.array_equal(case.particles.points.porosity, np.full(16, 0.3))
    np.save(tmp_path / "plain.npy", points)
    case = load_case(scene_with('file = "plain.npy"', tmp_path, "plain.toml"))
    assert np.array_equal(case.particles.points.points, points)


BAD_FILES = [
    ("x,y\n10,10\n20,nan\n30,40\n50,10\n", r"column 'y': row 1 is not a finite number"),
    ("x,y\n10,10\n20,abc\n30,40\n50,10\n", r"row 1 column 'y': 'abc' is not a number"),
    ("x,y\n10,10\n10,10\n30,40\n50,10\n", r"points 0 and 1 are at the same place"),
    ("x\n10\n20\n30\n", r"has no column 'y'; a 2D model needs x, y"),
    ("x,y,poro\n10,10,0.2\n20,30,0.2\n30,40,0.2\n", r"unknown column 'poro'"),
    ("x,y,kx\n10,10,1\n20,30,1\n30,40,1\n", r"diagonal permeability without 'ky'"),
    ("x,y,permeability,kx,ky\n10,10,1,1,1\n20,30,1,1,1\n30,40,1,1,1\n",
     r"permeability in more than one form"),
    ("x,y\n10,10\n700,30\n30,40\n", r"point 1 at \[700.0, 30.0\] m is outside the model box"),
    ("x,y,porosity\n10,10,0.2\n20,30,0\n30,40,0.2\n", r"porosity 0 at point 1 is outside"),
    ("x,y,volume\n10,10,1\n20,30,-1\n30,40,1\n", r"volume -1 at point 1 is not positive"),
    ("x,y\n10,10\n20,30\n", r"2 points; a 2D cloud needs at least 3"),
    ("x,y,kxx,kxy,kyy\n10,10,1,2,1\n20,30,1,0,1\n30,40,1,0,1\n",
     r"permeability at point 0 is not positive definite"),
]


@pytest.mark.parametrize("text, message", BAD_FILES)
def test_bad_points_files_name_the_file_column_and_row(text, message, tmp_path):
    (tmp_path / "bad.csv").write_text(text)
    with pytest.raises(ValueError, match=message):
        load_case(scene_with('file = "bad.csv"', tmp_path))


@pytest.mark.parametrize("particles, message", [
    ('file = "nowhere.csv"', r"particles.file: file .*nowhere.csv' not found"),
    ('file = "p.csv"\njitter = 0.1', r"particles.jitter: a cloud read from particles.file"),
    ('file = "p.txt"', r"expected a .csv or .npy file"),
])
def test_bad_particle_tables(particles, message, tmp_path):
    write_csv(tmp_path / "p.csv", "x,y", scattered(4, 150.0))
    (tmp_path / "p.txt").write_text("x,y\n1,2\n")
    with pytest.raises(ValueError, match=message):
        load_case(scene_with(particles, tmp_path))


def test_a_run_on_scattered_points_conserves_and_agrees_with_the_lattice(tmp_path):
    write_csv(tmp_path / "points.csv", "x,y", scattered())
    case = load_case(scene_with('file = "points.csv"', tmp_path))
    case.schedule.end_pvi = 0.6
    own = resim.run(case)
    lattice_case = load_case(ROOT / "cases" / "quarter_five_spot.toml")
    lattice_case.particles.spacing = 20.0
    lattice_case.schedule.end_pvi = 0.6
    lattice = resim.run(lattice_case)
    # the conservative scheme's cells fill the model box: the pore volume is the box's
    assert float(own["pore_volume"].sum()) == pytest.approx(600 * 600 * 10 * 0.2, rel=1e-12)
    assert float(np.abs(own["water_volume_balance_relative"]).max()) < 1e-12
    for name in ("recovery_factor", "field_water_cut"):
        assert float(own[name][-1]) == pytest.approx(float(lattice[name][-1]), abs=0.01), name
    assert float(own["recovery_factor"][-1]) > 0.4


def test_arrays_from_python_run_and_have_no_scene_form(tmp_path):
    case = load_case(ROOT / "cases" / "quarter_five_spot.toml")
    points = scattered(10, 60.0)
    case.particles = Particles(points=PointData.from_arrays(
        points, porosity=np.full(100, 0.2), permeability=np.full((100, 2), 300 * MILLIDARCY)))
    case.schedule.end_pvi = 0.2
    result = resim.run(case.validate())
    assert float(np.abs(result["water_volume_balance_relative"]).max()) < 1e-12
    with pytest.raises(TypeError, match="particles given as arrays have no scene form"):
        case_to_toml(case)
    with pytest.raises(ValueError, match="permeability: expected"):
        PointData.from_arrays(points, permeability=np.ones((100, 3)))


def test_a_file_cloud_writes_back_bit_for_bit(tmp_path):
    write_csv(tmp_path / "p.csv", "x,y,porosity", np.column_stack([scattered(4, 150.0),
                                                                    np.full(16, 0.2)]))
    case = load_case(scene_with('file = "p.csv"\nsmoothing = 1.5', tmp_path))
    back = loads_case(case_to_toml(case), tmp_path / "elsewhere" / "r.toml")
    assert np.array_equal(back.particles.points.points, case.particles.points.points)
    assert np.array_equal(back.particles.points.porosity, case.particles.points.porosity)
    assert back.particles.smoothing == 1.5 and back.particles.spacing is None


def test_scattered_samples_reproduce_linear_and_log_linear_fields(tmp_path):
    rng = np.random.default_rng(4)
    samples = np.vstack([rng.uniform(0, 600, (40, 2)), [[0, 0], [600, 0], [0, 600],
                                                        [600, 600]]])
    porosity = 0.1 + 0.0002 * samples[:, 0] + 0.0001 * samples[:, 1]
    permeability = np.exp(np.log(50.0) + 0.004 * samples[:, 0])          # mD
    write_csv(tmp_path / "phi.csv", "x,y,value", np.column_stack([samples, porosity]))
    write_csv(tmp_path / "k.csv", "x,y,value", np.column_stack([samples, permeability]))
    model = (ROOT / "models" / "homogeneous_600m.toml").read_text()
    model = model.replace("porosity = 0.2                  # uniform porosity (fraction)",
                          'porosity = {type = "samples", path = "phi.csv"}')
    model = model.replace('type = "constant"               # isotropic k I everywhere\n'
                          'value = "300 mD"', 'type = "samples"\npath = "k.csv"')
    (tmp_path / "m.toml").write_text(model)
    scene = QUARTER.replace(f'model = "{ROOT}/models/homogeneous_600m.toml"',
                            'model = "m.toml"')
    (tmp_path / "s.toml").write_text(scene)
    case = load_case(tmp_path / "s.toml")
    cloud, rock = case.model.build(case.particles)
    x, y = cloud.points.T
    np.testing.assert_allclose(rock.porosity, 0.1 + 0.0002 * x + 0.0001 * y, rtol=1e-12)
    np.testing.assert_allclose(rock.permeability[:, 0, 0],
                               np.exp(np.log(50.0) + 0.004 * x) * MILLIDARCY, rtol=1e-12)
    back = loads_case(case_to_toml(case), tmp_path / "r.toml")
    assert np.array_equal(back.model.permeability.values, case.model.permeability.values)
    (tmp_path / "few.csv").write_text("x,y,value\n0,0,1\n100,100,1\n200,200,1\n")
    (tmp_path / "m.toml").write_text(model.replace('path = "k.csv"', 'path = "few.csv"'))
    with pytest.raises(ValueError, match="do not span the 2D box"):
        load_case(tmp_path / "s.toml")
