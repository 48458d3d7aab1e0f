"""Corner-point grids: an Eclipse GRDECL deck read into particles, one per active cell.

A model file with a ``[grid]`` table (instead of ``[geometry]`` and ``[rock]``)::

    [grid]
    file = "grids/faulted_block.grdecl"    # relative to the model file
    permeability_unit = "mD"               # of PERMX/Y/Z (default mD)

is read with xtgeo (Equinor's reservoir-grid library: it reads and writes GRDECL, computes
corner-point cell volumes and centroids, and is maintained with the tools that write such
decks; resdata reads them too but is built around Eclipse's binary outputs). Every active
cell (ACTNUM 1, or all cells when the deck has no ACTNUM) with a positive bulk volume and
porosity becomes a particle:

* at the cell's centre (the mean of its eight corners, xtgeo's), with z the elevation
  (z = -depth: GRDECL depths point down, resim's third axis up, the way gravity's default
  direction reads it);
* with the cell's bulk volume, so the pore volume is PORO x NTG x V, the deck's;
* porosity PORO x NTG (the pore fraction of the bulk), permeability the diagonal tensor
  diag(NTG PERMX, NTG PERMY, PERMZ) (the net-to-gross scaling of the horizontal
  permeabilities of the usual simulators' transmissibilities);
* its (i, j, k) indices, zero-based, kept for wells and output;
* the metric of thin layers (the cloud's neighbour lists): the axis scale is the median
  cell size per axis (50:1 cells are the normal case) and each particle's local spacing
  its own cell's largest size in the scaled coordinates.

Keywords: SPECGRID, COORD, ZCORN (the geometry, required), ACTNUM (optional), PORO and
PERMX (required), PERMY (default PERMX), PERMZ (default PERMX), NTG (default 1), PINCH (its
threshold thickness; none: no pinch-outs). A missing keyword, a deck xtgeo cannot read, or
properties of the wrong size are errors naming the file and the keyword. The model box is
the bounding box of the active cells' corners.

**The operator's cells are the grid's.** The conservative operator balances fluxes through
the faces of each particle's cell; for a deck those are the grid's own cells and faces
(:mod:`resim.meshless.grid_faces`: the overlaps of the cells' faces on shared pillars,
faults' included, the vertical faces in a column, across pinched-out cells when the deck
has PINCH), not the Voronoi cells of the centres. Why not the Voronoi cells, or a power
(Laguerre) diagram whose weights would move the faces to the cells' boundaries: the
Voronoi faces lie midway between centres, so a thick cell next to a thin one lost rock to
it (14 % less flow than TPFA on the layered box), and the cells grew into every gap
(inactive cells, a fault's throw), connecting cells that do not touch (1.98 times TPFA's
flow on the faulted block). A power diagram reproduces a rectilinear grid (weights the
squared half-diagonals) but not the sloping layer boundaries of a pinch-out, a dipping
layer, the overlaps of a fault's non-neighbour connections or a cell facing an inactive
one; the grid's faces are all of those, exactly on vertical pillars. Each face carries where
it cuts the segment between the two centres, so the face tensor is the distance-weighted
mean (the harmonic one is TPFA's half-transmissibility sum), and only the faces between
grid neighbours enter the gradient reconstruction (across a fault or a pinch-out the
cells are not a smooth neighbourhood: measured on the faulted block, the gradients with
the fault's neighbours in them turned the flow through the fault around, 0.52 times
TPFA's flow). Measured against the TPFA of the same cells (``benchmarks/grid_vs_tpfa.py``,
face-to-face flow): uniform box +0.03 %, layered box of 0.5-4 m layers +0.03 %, pinched-out
block +0.01 %, faulted (and dipping) block -0.17 %, a one-layer deck across a 2 m throw
(half of the 4 m layer) +0.03 %. The differences that remain are the
face tensors (arithmetic where the neighbours' permeabilities differ by less than 2:1,
TPFA's are harmonic everywhere) and, on the dipping and faulted block, the operator's
gradient correction of the non-K-orthogonal connections, which TPFA leaves out.

Wells given by cells: :func:`well_cells` turns a well's (i, j, k) cells (1-based, as
COMPDAT) into its trajectory through the cells' centres and the cells' particles.
"""

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..meshless.grid_faces import grid_faces
from .point_cloud import PointData

REQUIRED_PROPERTIES = ("PORO", "PERMX")
OPTIONAL_PROPERTIES = {"PERMY": "PERMX", "PERMZ": "PERMX", "NTG": None}


@dataclass(eq=False)
class GridCells:
    """The active cells of a deck as particles: ``points`` (PointData with cell_index),
    the box (lower, upper) (3,) [m], the grid's shape (ncol, nrow, nlay), the file, the
    permeability unit and the number of cells left out (inactive, zero volume or porosity)."""

    points: PointData
    lower: np.ndarray
    upper: np.ndarray
    shape: tuple
    path: Path
    permeability_unit: str
    excluded: int
    sizes: np.ndarray = None      # (N, 3) the cells' dx, dy, dz [m]
    faces: object = None          # VirtualFaces of the cells (resim.meshless.grid_faces)
    pinch: float = 0.0            # [m] the PINCH threshold thickness (0: no PINCH keyword)
    corners: np.ndarray = None    # (N, 8, 3) the particles' cells' corners [m], z up
    number: np.ndarray = None     # (ncol, nrow, nlay) each cell's particle, -1 for none


def read_grid_deck(path, permeability_factor, permeability_unit="mD", where="grid.file"):
    """:class:`GridCells` of a GRDECL deck (see the module docstring)."""
    import xtgeo

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{where}: file {str(path)!r} not found")
    try:
        grid = xtgeo.grid_from_file(path, fformat="grdecl")
    except Exception as error:  # xtgeo raises several types for a deck it cannot read
        raise ValueError(f"{where}: {path.name} is not a readable GRDECL corner-point deck "
                         f"(SPECGRID, COORD and ZCORN are needed): {error}") from None
    values = _properties(grid, path, where)
    volume = np.asarray(grid.get_bulk_volume(asmasked=False).values, dtype=float)
    active = np.asarray(grid.get_actnum(asmasked=False).values) == 1
    porosity = values["PORO"] * values["NTG"]
    use = active & (volume > 0) & (porosity > 0)
    if not use.any():
        raise ValueError(f"{where}: {path.name} has no active cell with a positive volume "
                         "and porosity")
    x, y, z = (np.asarray(p.values, dtype=float) for p in grid.get_xyz(asmasked=False))
    points = np.column_stack([x[use], y[use], -z[use]])
    permeability = np.zeros((points.shape[0], 3, 3))
    permeability[:, 0, 0] = values["NTG"][use] * values["PERMX"][use]
    permeability[:, 1, 1] = values["NTG"][use] * values["PERMY"][use]
    permeability[:, 2, 2] = values["PERMZ"][use]
    permeability *= permeability_factor
    sizes = _cell_sizes(grid, use)
    scale = np.median(sizes, axis=0)
    scale = scale / scale[0]
    data = PointData(points, porosity[use], permeability, volume[use], path=path,
                     permeability_unit=permeability_unit)
    data.axis_scale = scale
    data.local_spacing = (sizes / scale).max(axis=1)
    data.cell_index = np.argwhere(use)
    corners = _corners(grid)
    lower, upper = _corner_box(corners[use])
    number = -np.ones(use.shape, dtype=np.int64)
    number[use] = np.arange(points.shape[0])
    pinch = pinch_thickness(path)
    thickness = (corners[..., 0:4, 2] - corners[..., 4:8, 2]).mean(axis=-1)
    bypass = ~use & ((thickness <= 0.0) | (~active & (thickness < pinch)))
    faces = grid_faces(corners, _pillars(corners), number, points, volume[use], bypass)
    return GridCells(data, lower, upper, tuple(int(n) for n in grid.dimensions), path,
                     permeability_unit, int(use.size - use.sum()), sizes, faces, pinch,
                     corners[use], number)


def grid_cloud(cells, particles, lower=None, upper=None):
    """The :class:`resim.Cloud` of a deck's cells (:class:`GridCells`) for a
    :class:`resim.scene.model.Particles` recipe (its smoothing): the particles at the cells'
    centres with their bulk volumes, carrying the cells' own faces
    (:mod:`resim.meshless.grid_faces`), which the conservative operator uses."""
    from dataclasses import replace

    from .point_cloud import point_cloud

    lower = cells.lower if lower is None else lower
    upper = cells.upper if upper is None else upper
    cloud = point_cloud(replace(particles, points=cells.points), lower, upper)
    return replace(cloud, faces=cells.faces)


_FACE_CORNERS = {"top": (0, 1, 2, 3), "bottom": (4, 5, 6, 7), "west": (0, 2, 4, 6),
                 "east": (1, 3, 5, 7), "south": (0, 1, 4, 5), "north": (2, 3, 6, 7)}
_AWAY = {(0, -1): "east", (0, 1): "west", (1, -1): "north", (1, 1): "south",
         (2, -1): "bottom", (2, 1): "top"}
"""(axis, sign of the next cell's index step) -> the face of a well's end cell away from it."""


def well_cells(cells, column=None, layers=None, ijk=None, where="well"):
    """(trajectory (P, 3) [m], particles (C,)) of a well given by grid cells: the points of
    its path through the cells' centres and the particle of each cell, in the order given.

    The cells, 1-based (i, j, k) as Eclipse's COMPDAT counts them: either ``column`` (i, j)
    with ``layers`` (k1, k2) (k1 <= k2, both included: a vertical completion from the top
    of k1 to the bottom of k2), or ``ijk`` a list of (i, j, k) cells (a deviated or
    horizontal well, in the order the well passes them). The trajectory runs from the
    centre of the first cell's face away from the second (its top for a column going down;
    a single cell: its top) through every cell's centre to the centre of the last cell's face
    away from the one before (its bottom), so P = C + 2 points: an inflow segment in every
    cell. ``cells`` is the deck's :class:`GridCells`.

    ValueError naming ``where`` and the cell: an index outside the grid, a cell that is not
    a particle (inactive, pinched out, of zero volume or porosity), a cell given twice, or
    neither (or both) of the two forms.
    """
    indices = _well_indices(cells, column, layers, ijk, where)
    particles = np.empty(len(indices), dtype=np.int64)
    for n, (i, j, k) in enumerate(indices):
        particle = int(cells.number[i - 1, j - 1, k - 1])
        if particle < 0:
            raise ValueError(f"{where}: cell (i, j, k) = ({i}, {j}, {k}) of "
                             f"{cells.path.name} is not active (ACTNUM 0, pinched out, or of "
                             "zero volume or porosity): a well connects only to active cells")
        particles[n] = particle
    if np.unique(particles).size != particles.size:
        twice = _first_repeat(indices)
        raise ValueError(f"{where}: cell (i, j, k) = {twice} is given twice; a well passes "
                         "each cell once")
    centres = cells.points.points[particles]
    first = _end_face(cells, indices, particles, 0)
    last = _end_face(cells, indices, particles, -1)
    return np.vstack([first, centres, last]), particles


def _well_indices(cells, column, layers, ijk, where):
    """The well's cells as a list of 1-based (i, j, k) tuples, checked against the grid."""
    if (ijk is None) == (column is None):
        raise ValueError(f"{where}: give either a column (i, j) with its layers (k1, k2) or "
                         "a list of (i, j, k) cells, one of the two")
    if ijk is None:
        column = _integers(column, 2, f"{where}: the column (i, j)")
        if layers is None:
            raise ValueError(f"{where}: the column {tuple(column)} needs its layers (k1, k2), "
                             "1-based, both included")
        k1, k2 = _integers(layers, 2, f"{where}: the layers (k1, k2)")
        if k2 < k1:
            raise ValueError(f"{where}: the layers (k1, k2) = ({k1}, {k2}) must have "
                             "k1 <= k2 (1-based, both included)")
        indices = [(column[0], column[1], k) for k in range(k1, k2 + 1)]
    else:
        if layers is not None:
            raise ValueError(f"{where}: layers go with a column; a list of cells gives each "
                             "cell's own k")
        if len(ijk) == 0:
            raise ValueError(f"{where}: the list of (i, j, k) cells is empty")
        indices = [tuple(_integers(cell, 3, f"{where}: cell {n}")) for n, cell in enumerate(ijk)]
    for cell in indices:
        for value, size, name in zip(cell, cells.shape, "ijk"):
            if not 1 <= value <= size:
                raise ValueError(f"{where}: cell (i, j, k) = {cell} is outside the grid of "
                                 f"{cells.path.name}: {name} = {value} must be in 1 .. {size} "
                                 f"(1-based; the grid is {cells.shape[0]} x {cells.shape[1]} "
                                 f"x {cells.shape[2]})")
    return indices


def _integers(values, count, what):
    """``count`` ints of ``values`` (a sequence of whole numbers), else ValueError."""
    try:
        items = list(values)
    except TypeError:
        items = None
    if items is None or len(items) != count or not all(
            isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in items):
        raise ValueError(f"{what} must be {count} whole numbers (1-based indices), got "
                         f"{values!r}")
    return [int(v) for v in items]


def _first_repeat(indices):
    seen = set()
    for cell in indices:
        if cell in seen:
            return cell
        seen.add(cell)
    return None


def _end_face(cells, indices, particles, end):
    """(3,) the centre of the end cell's face away from its neighbour in the well (its top
    for the first cell of a single-cell well, its bottom for the last)."""
    if len(indices) == 1:
        face = "top" if end == 0 else "bottom"
    else:
        here, there = (indices[0], indices[1]) if end == 0 else (indices[-1], indices[-2])
        step = np.subtract(there, here)
        axis = int(np.argmax(np.abs(step)))
        face = _AWAY[(axis, int(np.sign(step[axis])))]
    return cells.corners[particles[end], list(_FACE_CORNERS[face])].mean(axis=0)


PINCH_DEFAULT = 0.001
"""[m] Eclipse's PINCH threshold thickness when the keyword gives none (``1*``)."""


def pinch_thickness(path):
    """[m] the threshold thickness of the deck's PINCH keyword (its first item; Eclipse's
    0.001 m when defaulted), 0 when the deck has none: inactive cells thinner than it are
    pinched out, and the active cells above and below them connect across them."""
    text = Path(path).read_text(errors="replace")
    match = re.search(r"^PINCH\b[^\n]*\n((?:\s*--[^\n]*\n)*)\s*([^\s/]*)", text, re.MULTILINE)
    if match is None:
        return 0.0
    item = match.group(2)
    if item in ("", "1*"):
        return PINCH_DEFAULT
    try:
        value = float(item)
    except ValueError:
        raise ValueError(f"grid.file: {Path(path).name} keyword PINCH: its threshold "
                         f"thickness {item!r} is not a number (give metres, or 1* for "
                         f"Eclipse's {PINCH_DEFAULT} m)") from None
    if not value >= 0.0:
        raise ValueError(f"grid.file: {Path(path).name} keyword PINCH: threshold thickness "
                         f"{value:g} m must be non-negative")
    return value


def _properties(grid, path, where):
    """{keyword: (ncol, nrow, nlay) floats}; defaults filled (see module docstring)."""
    import xtgeo

    found = {}
    for name in (*REQUIRED_PROPERTIES, *OPTIONAL_PROPERTIES):
        try:
            prop = xtgeo.gridproperty_from_file(path, fformat="grdecl", name=name, grid=grid)
        except Exception as error:  # KeywordNotFoundError and shape errors
            if "not present" not in str(error) and "not found" not in str(error).lower():
                raise ValueError(f"{where}: keyword {name} of {path.name} cannot be read "
                                 f"({error})") from None
            if name in REQUIRED_PROPERTIES:
                raise ValueError(f"{where}: {path.name} has no {name} keyword; a deck needs "
                                 f"{', '.join(REQUIRED_PROPERTIES)} (PERMY and PERMZ default "
                                 "to PERMX, NTG to 1)") from None
            continue
        values = np.ma.filled(prop.values.astype(float), np.nan)
        found[name] = values
    for name, default in OPTIONAL_PROPERTIES.items():
        if name not in found:
            found[name] = found[default] if default else np.ones_like(found["PORO"])
    active = np.asarray(grid.get_actnum(asmasked=False).values) == 1
    for name, values in found.items():
        bad = active & ~np.isfinite(values)
        if bad.any() or np.any(values[active] < 0):
            i, j, k = (int(c) for c in np.argwhere(bad | (active & (values < 0)))[0])
            raise ValueError(f"{where}: {path.name} keyword {name} at cell (i, j, k) = "
                             f"({i}, {j}, {k}) (zero-based) is {values[i, j, k]!r}; values "
                             "must be finite and non-negative")
    return found


def _cell_sizes(grid, use):
    """(N, 3) cell sizes dx, dy, dz [m] of the used cells."""
    return np.column_stack([np.asarray(getter(asmasked=False).values, dtype=float)[use]
                            for getter in (grid.get_dx, grid.get_dy, grid.get_dz)])


def _corners(grid):
    """(ncol, nrow, nlay, 8, 3) every cell's corners [m], z up (xtgeo's corner order: the
    top's (i, j), (i+1, j), (i, j+1), (i+1, j+1), then the bottom's)."""
    xyz = [np.ma.getdata(p.values).astype(float) for p in grid.get_xyz_corners()]
    corners = np.stack(xyz, axis=-1).reshape(*xyz[0].shape, 8, 3)
    corners[..., 2] *= -1.0
    return corners


def _pillars(corners):
    """(ncol + 1, nrow + 1, 2, 3): the highest and the lowest corner on each pillar [m] (two
    points of its line: every corner lies on its pillar)."""
    ni, nj = corners.shape[:2]
    top = np.full((ni + 1, nj + 1, 3), np.nan)
    bottom = np.full((ni + 1, nj + 1, 3), np.nan)
    for c, (di, dj) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
        for candidate in (corners[:, :, 0, c], corners[:, :, -1, 4 + c]):
            for out, higher in ((top, True), (bottom, False)):
                view = out[di:di + ni, dj:dj + nj]
                better = np.isnan(view[..., 2]) | ((candidate[..., 2] > view[..., 2]) if higher
                                                   else (candidate[..., 2] < view[..., 2]))
                view[better] = candidate[better]
    return np.stack([top, bottom], axis=2)


def _corner_box(corners):
    """(lower, upper) (3,) [m] of the corners (M, 8, 3) of the used cells."""
    flat = corners.reshape(-1, 3)
    return flat.min(axis=0), flat.max(axis=0)


__all__ = ["GridCells", "grid_cloud", "pinch_thickness", "read_grid_deck", "well_cells"]
