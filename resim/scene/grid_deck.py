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

* at the cell's centroid, with z the elevation (z = -depth: GRDECL depths point down,
  resim's third axis up, the way gravity's default direction reads it);
* with the cell's bulk volume, so the pore volume is PORO x NTG x V, the deck's;
* porosity PORO x NTG (the pore fraction of the bulk), permeability the diagonal tensor
  diag(NTG PERMX, NTG PERMY, PERMZ) (the net-to-gross scaling of the horizontal
  permeabilities of the usual simulators' transmissibilities);
* its (i, j, k) indices, zero-based, kept for wells and output;
* the metric of thin layers: the cloud's axis scale is the median cell size per axis
  (50:1 cells are the normal case, the operator's per-axis support handles them) and each
  particle's local spacing its own cell's largest size in the scaled coordinates.

Keywords: SPECGRID, COORD, ZCORN (the geometry, required), ACTNUM (optional), PORO and
PERMX (required), PERMY (default PERMX), PERMZ (default PERMX), NTG (default 1). A missing
keyword, a deck xtgeo cannot read, or properties of the wrong size are errors naming the
file and the keyword. The model box is the bounding box of the active cells' corners.

**What is refused, and why.** The conservative operator builds the virtual (Voronoi) cells
of the particles in the model box. When the active cells fill their bounding box (a
layered box, any ACTNUM-complete deck without faults or pinch-outs) those cells are the
grid's and the operator is the grid's. When they do not (a fault throw, a pinched-out
layer, inactive cells leave gaps), the virtual cells grow into the gaps and connect the
cells across them: measured on the faulted block of ``models/grids`` (45 % of its box
filled) the flow through it came out 1.98 times the TPFA rate of the same cells, and 0.96
times on its unfaulted, pinched version (91 %) (``benchmarks/grid_vs_tpfa.py``). And the
faces between particles lie midway between their centres: where cell sizes vary along an
axis (layers of 4 m next to 0.5 m) a thick cell's virtual cell loses rock to its thin
neighbour, 14 % less flow than TPFA on the layered box. On the box of uniform cells the
flow agrees with TPFA to 3e-4. Decks that are not uniform boxes are refused
(:func:`check_representable`) until the operator's cells are the grid's (a power diagram
whose weights are the cells' half-widths would make them so on rectilinear grids; faults
need the grid's own faces).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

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
    lower, upper = _corner_box(grid, use)
    return GridCells(data, lower, upper, tuple(int(n) for n in grid.dimensions), path,
                     permeability_unit, int(use.size - use.sum()), sizes)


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


def _corner_box(grid, use):
    """(lower, upper) (3,) [m] of the used cells' corners (z up)."""
    xyz = [np.ma.getdata(p.values).astype(float)[use] for p in grid.get_xyz_corners()]
    x = np.concatenate([xyz[c] for c in range(0, 24, 3)])
    y = np.concatenate([xyz[c] for c in range(1, 24, 3)])
    z = -np.concatenate([xyz[c] for c in range(2, 24, 3)])
    return np.array([x.min(), y.min(), z.min()]), np.array([x.max(), y.max(), z.max()])


FILL_TOLERANCE = 1e-6
"""Relative shortfall of the cells' bulk volume against their bounding box accepted."""
SIZE_TOLERANCE = 1e-6
"""Relative spread of the cell sizes along an axis accepted (largest / smallest - 1)."""


def check_representable(cells, where="grid.file"):
    """Raise ValueError when the operator's virtual cells would not be the deck's cells:
    gaps in the box (:func:`check_fills_box`) or cell sizes that vary along an axis."""
    check_fills_box(cells, where)
    spread = []
    for axis, name in enumerate("xyz"):
        widths = cells.sizes[:, axis]
        spread.append((float(widths.max() / widths.min() - 1.0), name, widths))
    worst = max(spread, key=lambda item: item[0])
    if worst[0] > SIZE_TOLERANCE:
        relative, name, widths = worst
        raise ValueError(f"{where}: the cells of {cells.path.name} vary in size along {name} "
                         f"({widths.min():.4g} to {widths.max():.4g} m): resim's conservative "
                         "operator puts the faces between particles midway between their "
                         "centres, so a thick cell next to a thin one would lose part of its "
                         "rock to its neighbour (measured on models/grids/layered_box.grdecl: "
                         "14 % less flow than the TPFA of the same cells). Only decks of "
                         "uniform cells per axis are read for now")


def check_fills_box(cells, where="grid.file"):
    """Raise ValueError when the active cells do not fill their bounding box (see the
    module docstring: gaps would be bridged by the operator's virtual cells)."""
    box = float(np.prod(cells.upper - cells.lower))
    bulk = float(cells.points.volumes.sum())
    if bulk < (1.0 - FILL_TOLERANCE) * box:
        raise ValueError(f"{where}: the active cells of {cells.path.name} fill {bulk / box:.1%} "
                         f"of their bounding box ({cells.excluded} cells inactive, pinched or "
                         "of zero volume; faults leave gaps too): resim's conservative "
                         "operator builds its cells in the model box and would connect the "
                         "cells across those gaps. Only decks whose active cells fill their "
                         "box are read for now (no faults, pinch-outs or inactive cells)")


__all__ = ["GridCells", "read_grid_deck", "check_representable", "check_fills_box"]
