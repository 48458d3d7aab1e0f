"""Write the corner-point deck ``faulted_block.grdecl``: a dipping, faulted block of six
layers with a pinch-out, 24 x 20 x 6 = 2880 cells of 25 m x 25 m x 0.5-4 m (aspect up to
50:1; 2660 active), in Eclipse GRDECL (SPECGRID, COORD, ZCORN, ACTNUM, PORO, NTG, PERMX, PERMY, PERMZ).

    python models/grids/generate_faulted_block.py [--unfaulted | --box | --uniform] [-o PATH]

The geometry (depths positive down, metres):

* pillars vertical at x = 25 i, y = 25 j;
* the top at depth 1500 + 0.02 x (dipping 1.1 degrees to the east);
* a normal fault along the pillars at x = 300 m (i = 12): the cells east of it are 6 m
  deeper (``--unfaulted``: no throw, and no dip, for the comparison with TPFA);
* layer thicknesses 4, 0.5, 2 (1 - x / 400) (thinning to zero at x = 400 m; its cells
  whose west side is thinner than 0.5 m, from x = 325 m on, are pinched out: ACTNUM 0, and
  PINCH 0.5 m connects the cells above and below them),
  3, 2, 4 m;
* porosity 0.22, 0.18, 0.15, 0.25, 0.20, 0.24 by layer; NTG 0.9, 0.8, 0.7, 1.0, 0.95, 1.0;
  PERMX 200, 50, 20, 500, 150, 300 mD by layer times exp(0.3 sin(x / 100) cos(y / 80));
  PERMY = PERMX, PERMZ = 0.1 PERMX.

``--unfaulted`` writes ``unfaulted_block.grdecl`` (flat, no fault, the pinch-out kept),
``--box`` ``layered_box.grdecl`` (flat, no fault, the third layer 1 m thick everywhere:
all 2880 cells active, filling their bounding box), ``--uniform`` ``uniform_box.grdecl``
(the box with every layer 2 m thick: every cell 25 m x 25 m x 2 m).

The deck is regenerated bit for bit by this script (no randomness).
"""

import argparse
from pathlib import Path

import numpy as np

SHAPE = (24, 20, 6)              # ncol, nrow, nlay
CELL = 25.0                      # [m]
FAULT_COLUMN = 12
THROW = 6.0                      # [m]
THICKNESS = (4.0, 0.5, None, 3.0, 2.0, 4.0)
MIN_THICKNESS = 0.5
"""[m] a cell whose west side is thinner than this is pinched out: ACTNUM 0; the deck's PINCH
threshold thickness (the cells above and below connect across it)."""
POROSITY = (0.22, 0.18, 0.15, 0.25, 0.20, 0.24)
NET_TO_GROSS = (0.9, 0.8, 0.7, 1.0, 0.95, 1.0)
PERMEABILITY = (200.0, 50.0, 20.0, 500.0, 150.0, 300.0)


def layer_thickness(k, x, pinch=True, uniform=False):
    """Thickness [m] of layer k at x [m] (the pinching layer thins to zero at 400 m; 1 m
    everywhere without the pinch-out; 2 m every layer when uniform)."""
    if uniform:
        return np.full_like(x, 2.0)
    if THICKNESS[k] is None and not pinch:
        return np.full_like(x, 1.0)
    if THICKNESS[k] is None:
        return np.maximum(0.0, 2.0 * (1.0 - x / 400.0))
    return np.full_like(x, THICKNESS[k])


def corner_depths(faulted, pinch=True, uniform=False):
    """ZCORN (2 nlay, 2 nrow, 2 ncol) depths [m]: top and bottom of every cell corner."""
    ncol, nrow, nlay = SHAPE
    # the x of each corner: cell i has corners at 25 i (west) and 25 (i + 1) (east)
    x = CELL * (np.arange(2 * ncol) // 2 + np.arange(2 * ncol) % 2)
    cell_column = np.arange(2 * ncol) // 2
    top = 1500.0 + (0.02 * x if faulted else np.zeros_like(x))
    if faulted:
        top = top + np.where(cell_column >= FAULT_COLUMN, THROW, 0.0)
    depths = np.empty((2 * nlay, 2 * nrow, 2 * ncol))
    surface = top.copy()
    for k in range(nlay):
        bottom = surface + layer_thickness(k, x, pinch, uniform)
        depths[2 * k] = surface[None, :]
        depths[2 * k + 1] = bottom[None, :]
        surface = bottom
    return depths


def cell_properties():
    """(PORO, NTG, PERMX [mD]) arrays (ncol, nrow, nlay) by layer, PERMX varying in x, y."""
    ncol, nrow, nlay = SHAPE
    x = CELL * (np.arange(ncol) + 0.5)
    y = CELL * (np.arange(nrow) + 0.5)
    variation = np.exp(0.3 * np.sin(x[:, None] / 100.0) * np.cos(y[None, :] / 80.0))
    poro = np.broadcast_to(np.array(POROSITY), SHAPE).copy()
    ntg = np.broadcast_to(np.array(NET_TO_GROSS), SHAPE).copy()
    permx = variation[:, :, None] * np.array(PERMEABILITY)[None, None, :]
    return poro, ntg, permx


def keyword(name, values, per_line=6, fmt="{:.6f}"):
    """A GRDECL keyword block: the name, the values (Fortran order flattened), '/'."""
    lines = [name]
    flat = list(values)
    for start in range(0, len(flat), per_line):
        lines.append(" " + " ".join(fmt.format(v) for v in flat[start:start + per_line]))
    lines.append("/")
    return "\n".join(lines)


def deck(faulted=True, pinch=True, uniform=False):
    """The GRDECL text."""
    ncol, nrow, nlay = SHAPE
    pillars = []
    for j in range(nrow + 1):
        for i in range(ncol + 1):
            x, y = CELL * i, CELL * j
            pillars += [x, y, 1400.0, x, y, 1700.0]
    zcorn = corner_depths(faulted, pinch, uniform)
    poro, ntg, permx = cell_properties()
    thickness = zcorn[1::2, ::2, ::2] - zcorn[0::2, ::2, ::2]        # (nlay, nrow, ncol)
    actnum = (thickness >= MIN_THICKNESS).astype(int).transpose(2, 1, 0)  # (ncol, nrow, nlay)

    def fortran(array):           # i fastest, then j, then k
        return np.asarray(array).transpose(2, 1, 0).ravel()

    kind = "faulted" if faulted else "unfaulted" if pinch else \
        "uniform layered box" if uniform else "layered box"
    blocks = [f"-- {kind} block written by "
              "models/grids/generate_faulted_block.py (metres, mD)",
              "SPECGRID\n " + f"{ncol} {nrow} {nlay} 1 F" + "\n/",
              *([f"PINCH\n {MIN_THICKNESS} /"] if pinch else []),
              keyword("COORD", pillars, fmt="{:.3f}"),
              keyword("ZCORN", zcorn.ravel(), per_line=8, fmt="{:.4f}"),
              keyword("ACTNUM", fortran(actnum), per_line=20, fmt="{:d}"),
              keyword("PORO", fortran(poro)),
              keyword("NTG", fortran(ntg)),
              keyword("PERMX", fortran(permx)),
              keyword("PERMY", fortran(permx)),
              keyword("PERMZ", fortran(0.1 * permx))]
    return "\n\n".join(blocks) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--unfaulted", action="store_true", help="no fault throw, no dip")
    parser.add_argument("--box", action="store_true",
                        help="no fault, no dip, no pinch-out (the pinching layer 1 m thick): "
                             "every cell active, the cells fill their bounding box")
    parser.add_argument("--uniform", action="store_true",
                        help="the layered box with every layer 2 m thick (uniform cells)")
    parser.add_argument("-o", "--output", default=None, help="the deck to write")
    args = parser.parse_args(argv)
    name = "uniform_box.grdecl" if args.uniform else "layered_box.grdecl" if args.box else \
        "unfaulted_block.grdecl" if args.unfaulted else "faulted_block.grdecl"
    path = Path(args.output) if args.output else Path(__file__).with_name(name)
    box = args.box or args.uniform
    path.write_text(deck(faulted=not (args.unfaulted or box), pinch=not box,
                         uniform=args.uniform))
    print(f"wrote {path} ({np.prod(SHAPE)} cells)")


if __name__ == "__main__":
    main()
