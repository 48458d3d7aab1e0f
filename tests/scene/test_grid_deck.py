"""Corner-point decks (GRDECL, read with xtgeo): the cells as particles with the deck's
volumes, pore volumes and permeabilities; the uniform box against TPFA of the same cells;
decks the operator cannot represent refused with the measured reason."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from resim.scene.grid_deck import read_grid_deck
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


def test_the_uniform_box_agrees_with_tpfa_of_the_same_cells(comparison):
    cells = read_grid_deck(GRIDS / "uniform_box.grdecl", MILLIDARCY)
    inlet, outlet = comparison.boundary_masks(cells)
    pressure, rate, _ = comparison.resim_solve(cells, inlet, outlet)
    reference, reference_rate, _ = comparison.tpfa_solve(cells, inlet, outlet)
    assert rate == pytest.approx(reference_rate, rel=1e-3)            # measured 3e-4
    assert np.abs(pressure - reference).max() < 0.02e5                # measured 0.006 bar


@pytest.mark.parametrize("deck, message", [
    ("layered_box", r"vary in size along z \(0.5 to 4 m\)"),
    ("unfaulted_block", r"fill 91.2% of their bounding box \(220 cells inactive"),
    ("faulted_block", r"fill 44.9% of their bounding box"),
])
def test_decks_the_operator_cannot_represent_are_refused(deck, message, tmp_path):
    model = tmp_path / "m.toml"
    model.write_text(f'[grid]\nfile = "{GRIDS / deck}.grdecl"\n')
    with pytest.raises(ValueError, match=message):
        load_model(model)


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
