"""resim's meshless operator on a corner-point deck's cells against a TPFA solve of the same
cells (tracker issue 10, item 3: "compare it with a TPFA run of the same cells").

Usage::

    python benchmarks/grid_vs_tpfa.py                 # the four decks of models/grids
    python benchmarks/grid_vs_tpfa.py --decks models/grids/layered_box.grdecl

For each deck the same single-phase problem is solved twice on the deck's active cells:
the first column of cells (i = 0) held at 200 bar, the last (i = ncol - 1) at 100 bar,
no flow elsewhere, a 1 cP fluid. resim: ``solve_pressure`` with the conservative scheme on
the grid's particles (cell centres, the cells' own permeability tensors) and the grid's own
faces (:mod:`resim.meshless.grid_faces`: fault overlaps and PINCH connections included).
TPFA: the two-point transmissibilities of xtgeo
(``Grid.get_cell_transmissibilities``: harmonic half-transmissibilities through the shared
faces, clipped across faults, plus the fault and pinch-out NNCs), assembled and solved with
scipy. Printed: the flow rate through the block, each method's, their relative difference,
and the pressure differences (largest and RMS over the cells, in bar).
"""

import argparse
import time
from pathlib import Path

import numpy as np

from resim import numba_cache

numba_cache.configure()   # this script owns its process: key numba's cache by resim's sources

ROOT = Path(__file__).resolve().parents[1]
DECKS = [ROOT / "models" / "grids" / f"{name}.grdecl"
         for name in ("uniform_box", "layered_box", "unfaulted_block", "faulted_block")]
BAR = 1e5
VISCOSITY = 1e-3                              # [Pa s]
TPFA_UNIT = 1.0 / (86400.0 * 1e5)            # m3 cP / (day bar) of a 1 cP fluid -> m3 / (s Pa)


def boundary_masks(cells):
    """(inlet, outlet) masks (N,): the cells of the first and last grid column."""
    columns = cells.points.cell_index[:, 0]
    return columns == 0, columns == cells.shape[0] - 1


def resim_solve(cells, inlet, outlet):
    """(pressure (N,) [Pa], rate [m3/s] into the inlet cells, seconds) with resim."""
    from resim.pressure.solve import solve_pressure
    from resim.scene.grid_deck import grid_cloud
    from resim.scene.model import Particles

    cloud = grid_cloud(cells, Particles())
    permeability = cells.points.permeability
    fixed = inlet | outlet
    values = np.where(inlet, 200 * BAR, 100 * BAR)[fixed]
    started = time.perf_counter()
    pressure, info = solve_pressure(cloud, permeability / VISCOSITY,
                                    dirichlet=(fixed, values), scheme="conservative",
                                    rtol=1e-12, return_info=True)
    seconds = time.perf_counter() - started
    rates = np.zeros(cloud.n_particles)
    rates[fixed] = info.dirichlet_rates
    return pressure, -float(rates[inlet].sum()), seconds


def tpfa_solve(cells, inlet, outlet):
    """(pressure (N,) [Pa], rate [m3/s] into the inlet cells) with xtgeo's TPFA."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    import xtgeo

    grid = xtgeo.grid_from_file(cells.path, fformat="grdecl")
    props = {name: xtgeo.gridproperty_from_file(cells.path, fformat="grdecl", name=name,
                                                grid=grid)
             for name in ("PERMX", "PERMY", "PERMZ", "NTG")}
    tranx, trany, tranz, nnc = grid.get_cell_transmissibilities(
        props["PERMX"], props["PERMY"], props["PERMZ"], ntg=props["NTG"])
    number = -np.ones(grid.dimensions, dtype=np.int64)
    index = cells.points.cell_index
    number[tuple(index.T)] = np.arange(index.shape[0])
    rows, columns, values = [], [], []
    for axis, tran in enumerate((tranx, trany, tranz)):
        t = np.ma.filled(tran.values.astype(float), 0.0)
        shift = [0, 0, 0]
        shift[axis] = 1
        ni, nj, nk = grid.dimensions
        a = number[:ni - shift[0], :nj - shift[1], :nk - shift[2]]
        b = number[shift[0]:, shift[1]:, shift[2]:]
        tt = t[:ni - shift[0], :nj - shift[1], :nk - shift[2]]
        keep = (a >= 0) & (b >= 0) & (tt > 0)
        rows.append(a[keep]); columns.append(b[keep]); values.append(tt[keep])
    if len(nnc):
        a = number[nnc["I1"] - 1, nnc["J1"] - 1, nnc["K1"] - 1]
        b = number[nnc["I2"] - 1, nnc["J2"] - 1, nnc["K2"] - 1]
        keep = (a >= 0) & (b >= 0)
        rows.append(a[keep]); columns.append(b[keep])
        values.append(nnc["T"].to_numpy(float)[keep])
    a, b = np.concatenate(rows), np.concatenate(columns)
    t = np.concatenate(values) * TPFA_UNIT                          # [m3/(Pa s)] for 1 cP
    n = index.shape[0]
    matrix = sp.coo_matrix((np.concatenate([t, t, -t, -t]),
                            (np.concatenate([a, b, a, b]), np.concatenate([a, b, b, a]))),
                           shape=(n, n)).tocsr()
    fixed = inlet | outlet
    known = np.where(inlet, 200 * BAR, 100 * BAR)
    free = ~fixed
    rhs = -matrix[free][:, fixed] @ known[fixed]
    pressure = known.copy()
    pressure[free] = spla.spsolve(matrix[free][:, free].tocsc(), rhs)
    flux = matrix @ pressure                       # net outflow of each cell
    return pressure, float(flux[inlet].sum()), len(nnc)


def compare(path):
    """One row of the comparison table for a GRDECL deck (metres, mD)."""
    from resim.scene.grid_deck import read_grid_deck
    from resim.scene.units import unit_factor

    cells = read_grid_deck(path, unit_factor("mD", "permeability", "mD"))
    fill = float(cells.points.volumes.sum() / np.prod(cells.upper - cells.lower))
    inlet, outlet = boundary_masks(cells)
    resim_pressure, resim_rate, seconds = resim_solve(cells, inlet, outlet)
    tpfa_pressure, tpfa_rate, n_nnc = tpfa_solve(cells, inlet, outlet)
    difference = (resim_pressure - tpfa_pressure) / BAR
    return (f"| {path.stem} | {cells.points.n_points} | {fill:.1%} | {n_nnc} | {tpfa_rate * 86400:.2f} | "
            f"{resim_rate * 86400:.2f} | {resim_rate / tpfa_rate - 1:+.4f} | "
            f"{np.abs(difference).max():.3f} | {np.sqrt(np.mean(difference ** 2)):.3f} | "
            f"{seconds:.2f} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--decks", nargs="+", type=Path, default=DECKS)
    args = parser.parse_args(argv)
    print("| deck | cells | box filled | NNCs (TPFA) | TPFA rate [m3/day] | resim rate [m3/day] | "
          "rate difference | largest dp [bar] | RMS dp [bar] | resim solve [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for path in args.decks:
        print(compare(path))


if __name__ == "__main__":
    main()
