"""Corner-point decks (GRDECL, read with xtgeo): the cells as particles with the deck's
volumes, pore volumes and permeabilities; the operator on the grid's own faces against TPFA
of the same cells on every shipped deck (unequal layers, pinch-outs, a fault); wells given
by cells."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from resim.scene.grid_deck import pinch_thickness, read_grid_deck, well_cells
from resim.scene.model import Particles, load_model
from resim.scene.reader import load_case, loads_case
from resim.scene.units import to_si
from resim.scene.writer import case_to_toml

ROOT = Path(__file__).resolve().parents[2]
GRIDS = ROOT / "models" / "grids"
MILLIDARCY = to_si("1 mD", "permeability", "test")


@pytest.fixture(scope="module")
def comparison():
    spec = importlib.util.spec_from_file_location("grid_vs_tpfa",
                                                  ROOT / "benchmarks" / "grid_vs_tpfa.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_cells_are_particles_with_the_decks_rock():
    model = load_model(ROOT / "models" / "uniform_box.toml")
    cells = model.grid
    assert cells.shape == (24, 20, 6) and cells.points.n_points == 2880
    assert np.array_equal(cells.lower, [0.0, 0.0, -1512.0])
    assert np.array_equal(cells.upper, [600.0, 500.0, -1500.0])
    cloud, rock = model.build(Particles())
    # pore volume PORO x NTG x V: 600 m x 500 m x 2 m x sum of the layers' PORO NTG
    layers = np.array([0.22 * 0.9, 0.18 * 0.8, 0.15 * 0.7, 0.25, 0.20 * 0.95, 0.24])
    assert float(rock.pore_volumes(np.ones(2880)).sum()) == pytest.approx(
        600 * 500 * 2 * layers.sum(), rel=1e-12)
    first = np.flatnonzero((cells.points.cell_index == [3, 4, 1]).all(axis=1))[0]
    x, y = 87.5, 112.5
    permx = 50.0 * np.exp(0.3 * np.sin(x / 100) * np.cos(y / 80))
    assert cloud.points[first].tolist() == pytest.approx([x, y, -1503.0], abs=1e-9)
    assert rock.permeability[first].diagonal() == pytest.approx(
        np.array([0.8 * permx, 0.8 * permx, 0.1 * permx]) * MILLIDARCY, rel=1e-6)
    assert rock.porosity[first] == pytest.approx(0.18 * 0.8, rel=1e-6)


@pytest.mark.parametrize("deck, rate_tolerance, pressure_tolerance", [
    ("uniform_box", 1e-3, 0.02),          # measured +3e-4, 0.006 bar
    ("layered_box", 1e-3, 0.02),          # measured +3e-4, 0.006 bar (layers 0.5-4 m)
    ("unfaulted_block", 1e-3, 0.2),       # measured +1e-4, 0.07 bar (pinch-out, PINCH)
    ("faulted_block", 1e-2, 1.0),         # measured -1.6e-3, 0.30 bar (6 m throw, dip)
])
def test_the_decks_agree_with_tpfa_of_the_same_cells(comparison, deck, rate_tolerance,
                                                      pressure_tolerance):
    cells = read_grid_deck(GRIDS / f"{deck}.grdecl", MILLIDARCY)
    inlet, outlet = comparison.boundary_masks(cells)
    pressure, rate, _ = comparison.resim_solve(cells, inlet, outlet)
    reference, reference_rate, _ = comparison.tpfa_solve(cells, inlet, outlet)
    assert rate == pytest.approx(reference_rate, rel=rate_tolerance)
    assert np.abs(pressure - reference).max() < pressure_tolerance * 1e5


def test_one_layer_across_a_partial_throw_agrees_with_tpfa(comparison, monkeypatch, tmp_path):
    """One layer, 4 m thick, faulted by 2 m: the cells across the fault meet half face to half
    face (index neighbours, not regular: no gradient through them) and every cell's
    neighbours lie in the dipping layer (the gradient of least norm, within it)."""
    spec = importlib.util.spec_from_file_location("generate", GRIDS / "generate_faulted_block.py")
    generate = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generate)
    for name, value in (("SHAPE", (24, 20, 1)), ("THROW", 2.0), ("POROSITY", (0.22,)),
                        ("NET_TO_GROSS", (0.9,)), ("PERMEABILITY", (200.0,))):
        monkeypatch.setattr(generate, name, value)
    (tmp_path / "one_layer.grdecl").write_text(generate.deck(faulted=True))
    cells = read_grid_deck(tmp_path / "one_layer.grdecl", MILLIDARCY)
    across = cells.points.cell_index[cells.faces.left][:, 0] == 11
    assert not cells.faces.regular[across & (cells.faces.area[:, 0] != 0)].any()
    inlet, outlet = comparison.boundary_masks(cells)
    pressure, rate, _ = comparison.resim_solve(cells, inlet, outlet)
    reference, reference_rate, _ = comparison.tpfa_solve(cells, inlet, outlet)
    assert rate == pytest.approx(reference_rate, rel=1e-3)            # measured +3e-4
    assert np.abs(pressure - reference).max() < 0.02e5                # measured 0.004 bar


@pytest.mark.parametrize("deck", ["layered_box", "unfaulted_block", "faulted_block"])
def test_decks_of_unequal_cells_pinch_outs_and_faults_are_read(deck, tmp_path):
    model = tmp_path / "m.toml"
    model.write_text(f'[grid]\nfile = "{GRIDS / deck}.grdecl"\n')
    cloud, rock = load_model(model).build(Particles())
    assert cloud.faces is not None and cloud.n_particles == rock.porosity.size
    assert np.array_equal(cloud.faces.volumes, cloud.volumes)


def test_pinch_thickness_is_read_from_the_deck(tmp_path):
    assert pinch_thickness(GRIDS / "faulted_block.grdecl") == 0.5
    assert pinch_thickness(GRIDS / "layered_box.grdecl") == 0.0
    (tmp_path / "default.grdecl").write_text("PINCH\n 1* NOGAP /\n")
    assert pinch_thickness(tmp_path / "default.grdecl") == 0.001
    (tmp_path / "bad.grdecl").write_text("PINCH\n thin /\n")
    with pytest.raises(ValueError, match="bad.grdecl keyword PINCH: its threshold thickness "
                                         "'thin' is not a number"):
        pinch_thickness(tmp_path / "bad.grdecl")


def test_a_well_by_cells_runs_through_their_centres():
    cells = read_grid_deck(GRIDS / "unfaulted_block.grdecl", MILLIDARCY)
    trajectory, particles = well_cells(cells, column=(5, 6), layers=(1, 6))
    assert np.array_equal(cells.points.cell_index[particles],
                          [[4, 5, k] for k in range(6)])
    assert np.array_equal(trajectory[1:-1], cells.points.points[particles])
    # from the top of the block (1500 m) to its bottom: 4 + 0.5 + 1.4375 + 3 + 2 + 4 m
    # lower (the pinching layer 2 (1 - x / 400) m thick between x = 100 and 125 m)
    assert trajectory[0].tolist() == pytest.approx([112.5, 137.5, -1500.0], abs=1e-12)
    assert trajectory[-1].tolist() == pytest.approx([112.5, 137.5, -1514.9375], abs=1e-12)
    across, along = well_cells(cells, ijk=[(3, 4, 2), (4, 4, 2), (5, 4, 2)])
    assert across[0].tolist() == pytest.approx([50.0, 87.5, -1504.25], abs=1e-12)   # west face
    assert across[-1].tolist() == pytest.approx([125.0, 87.5, -1504.25], abs=1e-12)  # east face
    assert np.array_equal(cells.points.cell_index[along], [[2, 3, 1], [3, 3, 1], [4, 3, 1]])
    # east of the fault of the faulted block (6 m down, dipping 0.02): its top at x = 300 -
    # 325 m is 1512 - 1512.5 m deep; the column's first cell starts at its centre, 1512.25 m
    faulted = read_grid_deck(GRIDS / "faulted_block.grdecl", MILLIDARCY)
    east, _ = well_cells(faulted, column=(13, 1), layers=(1, 6))
    assert east[0].tolist() == pytest.approx([312.5, 12.5, -1512.25], abs=1e-12)
    assert east[-1, 2] == pytest.approx(-(1512.25 + 4 + 0.5 + 2 * (1 - 312.5 / 400) + 9),
                                        abs=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    ({"column": (25, 1), "layers": (1, 2)}, (r"cell \(i, j, k\) = \(25, 1, 1\) is outside "
                                             r"the grid of unfaulted_block.grdecl: i = 25 "
                                             r"must be in 1 .. 24")),
    ({"column": (16, 1), "layers": (1, 6)}, (r"cell \(i, j, k\) = \(16, 1, 3\) of "
                                             r"unfaulted_block.grdecl is not active")),
    ({"ijk": [(1, 1, 1), (1, 1, 1)]}, r"cell \(i, j, k\) = \(1, 1, 1\) is given twice"),
    ({"column": (1, 1), "layers": (3, 2)}, r"must have k1 <= k2"),
    ({"column": (1, 1)}, r"needs its layers \(k1, k2\)"),
    ({"ijk": [(1, 1, 0.5)]}, r"cell 0 must be 3 whole numbers"),
    ({}, r"give either a column"),
])
def test_bad_well_cells_are_refused(kwargs, message):
    cells = read_grid_deck(GRIDS / "unfaulted_block.grdecl", MILLIDARCY)
    with pytest.raises(ValueError, match="^injector: .*" + message):
        well_cells(cells, where="injector", **kwargs)


def test_bad_decks_name_the_file_and_keyword(tmp_path):
    text = (GRIDS / "uniform_box.grdecl").read_text()
    start = text.index("\nPORO\n")
    end = text.index("/", start) + 1
    (tmp_path / "no_poro.grdecl").write_text(text[:start] + text[end:])
    with pytest.raises(ValueError, match="no_poro.grdecl has no PORO keyword"):
        read_grid_deck(tmp_path / "no_poro.grdecl", MILLIDARCY)
    (tmp_path / "junk.grdecl").write_text("this is not a deck\n")
    with pytest.raises(ValueError, match="junk.grdecl is not a readable GRDECL"):
        read_grid_deck(tmp_path / "junk.grdecl", MILLIDARCY)
    with pytest.raises(ValueError, match="file .*nowhere.grdecl' not found"):
        read_grid_deck(tmp_path / "nowhere.grdecl", MILLIDARCY)


def test_a_grid_case_writes_back_bit_for_bit(tmp_path):
    case = load_case(ROOT / "cases" / "grid_waterflood.toml")
    back = loads_case(case_to_toml(case), tmp_path / "r.toml")
    assert np.array_equal(back.model.grid.points.points, case.model.grid.points.points)
    assert np.array_equal(back.model.grid.points.permeability,
                          case.model.grid.points.permeability)
