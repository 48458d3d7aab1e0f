"""The faces of a corner-point grid's cells (resim.meshless.grid_faces): the grid's own
geometry (areas, fault overlaps, pinch-out connections, off-centre fractions), and the
conservative operator on them exact for linear pressure."""

from pathlib import Path

import numpy as np
import pytest

from resim.meshless.schemes.conservative import ConservativeScheme
from resim.scene.grid_deck import grid_cloud, read_grid_deck
from resim.scene.model import Particles

GRIDS = Path(__file__).resolve().parents[2] / "models" / "grids"


@pytest.fixture(scope="module")
def decks():
    return {name: read_grid_deck(GRIDS / f"{name}.grdecl", 1.0)
            for name in ("layered_box", "unfaulted_block", "faulted_block")}


def _pairs(cells):
    faces = cells.faces
    index = cells.points.cell_index
    return index[faces.left], index[faces.right]


def test_the_layered_box_faces_are_the_grids(decks):
    cells = decks["layered_box"]
    faces = cells.faces
    # 23 x 20 x 6 east faces, 24 x 19 x 6 north faces, 24 x 20 x 5 layer faces
    assert faces.n_faces == 23 * 20 * 6 + 24 * 19 * 6 + 24 * 20 * 5
    assert np.abs(faces.closure()).max() < 1e-12 * 625.0          # every cell closed
    assert faces.volumes.sum() == pytest.approx(600 * 500 * 14.5, rel=1e-14)
    low, high = _pairs(cells)
    vertical = low[:, 2] != high[:, 2]
    assert np.allclose(np.abs(faces.area[vertical, 2]), 625.0, rtol=1e-14)
    # the face between the 4 m top layer and the 0.5 m one: 2 m of 2.25 m from the top cell
    top = vertical & (np.minimum(low[:, 2], high[:, 2]) == 0)
    assert np.allclose(faces.fractions[top], 2.0 / 2.25, rtol=1e-12)
    assert faces.regular.all()


def test_fault_faces_are_the_overlaps_of_the_displaced_cells(decks):
    cells = decks["faulted_block"]
    faces = cells.faces
    low, high = _pairs(cells)
    across = (low[:, 0] == 11) & (high[:, 0] == 12)
    # at x = 300 m the west column's rock spans depths 1506-1520 m, the east one's (6 m
    # lower) 1512-1526 m: 8 m x 25 m overlap in each of the 20 rows
    assert np.abs(faces.area[across, 0]).sum() == pytest.approx(20 * 8 * 25.0, rel=1e-12)
    assert not faces.regular[across & (low[:, 2] != high[:, 2])].any()
    # the deepest west cell (1516-1520 m) meets the east cells of 1516-1516.5, 1516.5-1517
    # and 1517-1520 m: 12.5, 12.5 and 75 m2
    row = across & (low[:, 1] == 0) & (high[:, 1] == 0) & (low[:, 2] == 5)
    assert sorted(high[row, 2].tolist()) == [1, 2, 3]
    assert np.sort(np.abs(faces.area[row, 0])) == pytest.approx([12.5, 12.5, 75.0], rel=1e-12)


def test_pinched_out_cells_connect_the_layers_around_them_with_pinch(decks, tmp_path):
    """PINCH 0.5 m: the inactive cells of the thinning layer (thinner than 0.5 m from
    x = 325 m on) are passed by the vertical connections, as xtgeo's TPFA NNCs do."""
    cells = decks["unfaulted_block"]
    low, high = _pairs(cells)
    bypass = (low[:, 2] == 1) & (high[:, 2] == 3)
    assert cells.pinch == 0.5
    assert bypass.sum() == 11 * 20                   # columns i = 13 .. 23, every row
    assert not cells.faces.regular[bypass].any()
    text = (GRIDS / "unfaulted_block.grdecl").read_text().replace("PINCH\n 0.5 /\n", "")
    (tmp_path / "no_pinch.grdecl").write_text(text)
    closed = read_grid_deck(tmp_path / "no_pinch.grdecl", 1.0)
    assert closed.pinch == 0.0
    # without PINCH only the cells of zero thickness (i = 16 .. 23) are passed: the 0.25 -
    # 0.375 m inactive cells of i = 13 .. 15 close their columns
    low, high = _pairs(closed)
    passed = (low[:, 2] == 1) & (high[:, 2] == 3)
    assert passed.sum() == 8 * 20 and low[passed, 0].min() == 16
    assert closed.faces.n_faces == cells.faces.n_faces - 3 * 20


def test_more_connections_than_room_made_are_counted_and_redone(decks, monkeypatch):
    from resim.meshless import grid_faces

    monkeypatch.setattr(grid_faces, "FACES_PER_CELL", 0.01)        # room for 28 of ~2500
    again = read_grid_deck(GRIDS / "faulted_block.grdecl", 1.0)
    for name in ("left", "right", "area", "centroid", "fractions", "regular"):
        assert np.array_equal(getattr(again.faces, name), getattr(decks["faulted_block"].faces,
                                                                   name))


@pytest.mark.parametrize("deck", ["layered_box", "unfaulted_block", "faulted_block"])
def test_the_operator_on_grid_faces_is_exact_for_linear_pressure(decks, deck):
    cells = decks[deck]
    cloud = grid_cloud(cells, Particles())
    scheme = ConservativeScheme(cloud)
    gradient = np.array([0.3, -0.2, 1.5])
    pressure = cloud.points @ gradient
    tensor = np.broadcast_to(np.diag([2.0, 3.0, 0.5]), (cloud.n_particles, 3, 3)).copy()
    flux = scheme.flux_matrix(scheme.flux_data(tensor)) @ pressure
    exact = -scheme.faces.area @ (np.diag([2.0, 3.0, 0.5]) @ gradient)
    assert np.abs(flux - exact).max() < 1e-9 * np.abs(exact).max()
