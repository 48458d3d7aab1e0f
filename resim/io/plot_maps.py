"""Maps of a run's per-particle fields at one report time, with its wells marked and named.

* Water saturation is coloured over the mobile range [S_wc, 1 - S_or] of the run's relative
  permeabilities (:func:`resim.io.run_info.saturation_range`; 0 - 1 when the file does not
  give it), water blue and oil red; pressure in bar over round contour levels.
* Colour-bar ticks are round numbers (the saturation's end points are ticks too).
* Every well with a known position is marked (injector: blue triangle, producer: black
  circle, unknown kind: grey square) and named.
* A 2D cloud much wider than high (a vertical section) is drawn with a stated vertical
  exaggeration; the axis the file names as the height (``vertical_axis``) is labelled so.
* 3D clouds are shown on the particles of the middle z layer, 1D clouds as a line.
"""

import numpy as np
from matplotlib import patheffects, ticker
from matplotlib.figure import Figure
from matplotlib.tri import Triangulation

from ..constants import PASCAL_PER_BAR
from . import time_axis
from .run_info import INJECTOR, PRODUCER, saturation_range, vertical_axis, well_sites

MAP_FIELDS = {
    "water_saturation": ("saturation", "water saturation [-]", 1.0, "RdYlBu"),
    "pressure": ("pressure", "pressure [bar]", 1.0 / PASCAL_PER_BAR, "viridis"),
}
"""Mapped record variable -> (file prefix, colour-bar label, factor from SI, colour map)."""

WELL_STYLE = {INJECTOR: dict(marker="v", color="white", edge="black", label="injector"),
              PRODUCER: dict(marker="o", color="black", edge="white", label="producer"),
              None: dict(marker="s", color="0.5", edge="black", label="well")}
"""Marker, face and edge colours of a well by kind (legible on every colour of the maps)."""
SATURATION_STEP = 0.025
"""Width of a saturation contour band [-]."""
MAX_SHOWN_ASPECT = 3.0
"""A section wider than this (shown width / height) gets a vertical exaggeration."""
EXAGGERATIONS = (2, 5, 10, 20, 50, 100)


def plot_map(dataset, name, record):
    """A Figure mapping the per-particle variable ``name`` at record index ``record``."""
    _, label, factor, colours = MAP_FIELDS[name]
    values = dataset[name].values[record] * factor
    points = _particle_points(dataset)
    sites = [site for site in well_sites(dataset) if site.position is not None]
    title = f"{label.split(' [')[0]}, {_time_title(dataset, record)}"
    if points.shape[1] == 1:
        figure = Figure(figsize=(6.4, 4.5))
        axes = figure.add_subplot()
        _draw_line(axes, points[:, 0], values, label, _limits(dataset, name, values), sites)
        axes.set_title(title, pad=16)       # above the wells' names
        return figure
    exaggeration = _exaggeration(points)
    wide = exaggeration > 1
    figure = Figure(figsize=(8.0, 4.6) if wide else (6.4, 5.2), layout="constrained")
    axes = figure.add_subplot()
    levels, ticks = _levels(dataset, name, values)
    if points.shape[1] == 3:
        middle = _middle_layer(points[:, 2])
        title += f"\nmiddle z layer ({np.median(points[middle, 2]):.3g} m), wells projected"
        points, values = points[middle], values[middle]
    mappable = _draw_plane(axes, points, values, levels, colours)
    bar = figure.colorbar(mappable, ax=axes, label=label, ticks=ticks,
                          orientation="horizontal" if wide else "vertical",
                          fraction=0.08 if wide else 0.05, pad=0.02)
    bar.ax.xaxis.set_major_formatter(ticker.FormatStrFormatter(_tick_format(ticks)))
    bar.ax.yaxis.set_major_formatter(ticker.FormatStrFormatter(_tick_format(ticks)))
    _draw_wells(axes, sites, points)
    axes.set_aspect(exaggeration)
    axes.set_xlabel("x [m]")
    height = vertical_axis(dataset) == "y"
    axes.set_ylabel(("height y" if height else "y") + " [m]")
    if wide:
        title += f"\n{'vertical exaggeration' if height else 'y stretched'} x{exaggeration:g}"
    axes.set_title(title, pad=10)       # clear of a well marker on the top edge
    return figure


def _particle_points(dataset):
    """(N, d) [m] particle positions from the x, y, z variables."""
    axes = [axis for axis in ("x", "y", "z") if axis in dataset.variables]
    return np.column_stack([dataset[axis].values for axis in axes])


def _limits(dataset, name, values):
    """(low, high) of the colour scale: [S_wc, 1 - S_or] for saturation, else the data."""
    if name == "water_saturation":
        return saturation_range(dataset) or (0.0, 1.0)
    finite = values[np.isfinite(values)]
    low, high = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    if high <= low:
        pad = max(abs(low) * 1e-6, 1e-12)
        low, high = low - pad, high + pad
    return float(low), float(high)


def _levels(dataset, name, values):
    """(contour levels, colour-bar ticks): saturation bands of SATURATION_STEP between its
    end points, ticks at tenths and the end points; other fields round levels covering
    the data, ticks every other level."""
    low, high = _limits(dataset, name, values)
    if name == "water_saturation":
        count = max(int(round((high - low) / SATURATION_STEP)), 4)
        levels = np.linspace(low, high, count + 1)
        # a value exactly at an end point (S_wc in place, 1 - S_or at an injector) would fall
        # outside the filled bands: the outer levels reach a hair beyond the end points
        levels[[0, -1]] += np.array([-1.0, 1.0]) * 1e-9 * (high - low)
        tenths = np.arange(np.ceil(low * 10 - 1e-9), np.floor(high * 10 + 1e-9) + 1) / 10
        inner = [t for t in tenths if min(t - low, high - t) > 0.06]   # no crowded ends
        return levels, np.array([low, *inner, high])
    levels = ticker.MaxNLocator(nbins=20, steps=[1, 2, 2.5, 5, 10]).tick_values(low, high)
    levels = levels[(levels > low - (levels[1] - levels[0])) &
                    (levels < high + (levels[1] - levels[0]))]
    return levels, levels[::2] if levels.size > 11 else levels


def _tick_format(ticks):
    """The fewest decimals that tell the ticks apart (at most 4)."""
    for decimals in range(5):
        if len({f"{t:.{decimals}f}" for t in ticks}) == len(ticks) and \
                np.allclose(np.round(ticks, decimals), ticks, rtol=0, atol=1e-9):
            return f"%.{decimals}f"
    return "%.4g"


def _exaggeration(points):
    """1, or the vertical exaggeration that brings a wide 2D section to a readable shape."""
    if points.shape[1] != 2:
        return 1
    width, height = np.ptp(points[:, 0]), np.ptp(points[:, 1])
    if not height > 0 or width / height <= MAX_SHOWN_ASPECT:
        return 1
    return next((f for f in EXAGGERATIONS if width / (height * f) <= MAX_SHOWN_ASPECT),
                EXAGGERATIONS[-1])


def _draw_plane(axes, points, values, levels, colours):
    """Filled contours over ``levels`` (or a scatter when triangulation fails) in x-y."""
    extend = _extend(values, levels)
    try:
        triangulation = Triangulation(points[:, 0], points[:, 1])
        return axes.tricontourf(triangulation, values, levels=levels, cmap=colours,
                                extend=extend)
    except (ValueError, RuntimeError):
        return axes.scatter(points[:, 0], points[:, 1], c=values, vmin=levels[0],
                            vmax=levels[-1], s=12, cmap=colours)


def _extend(values, levels):
    """Which colour-bar ends get an arrow: where values lie beyond the levels."""
    tolerance = 1e-9 * max(abs(levels[0]), abs(levels[-1]), 1.0)
    below = np.nanmin(values) < levels[0] - tolerance
    above = np.nanmax(values) > levels[-1] + tolerance
    return {(False, False): "neither", (True, False): "min", (False, True): "max",
            (True, True): "both"}[(bool(below), bool(above))]


def _draw_wells(axes, sites, points):
    """A marker and the name of every well at its (x, y) position."""
    if not sites:
        return
    low, high = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    middle = 0.5 * (low + high)
    outline = [patheffects.withStroke(linewidth=3, foreground="white")]
    shown = set()
    for site in sites:
        x, y = site.position[0], site.position[1]
        style = WELL_STYLE[site.kind]
        axes.plot(x, y, linestyle="none", markersize=9, markeredgecolor=style["edge"],
                  markeredgewidth=1.3, clip_on=False, zorder=5, marker=style["marker"],
                  color=style["color"], label=None if site.kind in shown else style["label"])
        shown.add(site.kind)
        right, top = x > middle[0], y > middle[1]
        axes.annotate(site.name, (x, y), xytext=(-8 if right else 8, -8 if top else 8),
                      textcoords="offset points", ha="right" if right else "left",
                      va="top" if top else "bottom", fontsize=9, fontweight="bold",
                      path_effects=outline, zorder=6, annotation_clip=False)
    axes.set_xlim(low[0], high[0])      # the cloud fills the frame; a well on the box's
    axes.set_ylim(low[1], high[1])      # edge is drawn over it (not clipped)
    axes.figure.legend(loc="outside lower right", ncol=len(shown), fontsize="small",
                       frameon=False)


def _draw_line(axes, x, values, label, limits, sites):
    order = np.argsort(x)
    axes.plot(x[order], values[order], marker=".")
    middle = 0.5 * (x.min() + x.max())
    for site in sites:
        right = site.position[0] > middle
        axes.axvline(site.position[0], color="0.3", linestyle=":", linewidth=1)
        axes.annotate(f"{site.name} ({site.kind or 'well'})", (site.position[0], 1.0),
                      xycoords=("data", "axes fraction"), xytext=(0, 2),   # above the frame
                      textcoords="offset points", ha="right" if right else "left",
                      va="bottom", fontsize=9)
    pad = 0.03 * (limits[1] - limits[0])
    if "saturation" in label:
        axes.set_ylim(limits[0] - pad, limits[1] + pad)
    axes.set_xlabel("x [m]")
    axes.set_ylabel(label)
    axes.grid(True, alpha=0.3)


def _middle_layer(z):
    """(N,) mask of the particles of one layer at the middle z plane: of a layered cloud (at
    most sqrt(N) distinct z), the particles at the z level nearest to the middle (two
    levels equally near: either); else a slab one layer thick (the z extent over N**(1/3)
    particles per column) around the particle nearest to it.
    """
    extent = float(z.max() - z.min())
    middle = 0.5 * (z.min() + z.max())
    resolution = 1e-6 * max(extent, 1e-300)
    levels = np.unique(np.round(z / resolution)) * resolution
    if levels.size <= np.sqrt(z.size):
        level = levels[np.argmin(np.abs(levels - middle))]
        return np.abs(z - level) <= 2 * resolution
    thickness = extent / max(round(z.size ** (1 / 3)), 1)
    centre = z[np.argmin(np.abs(z - middle))]
    return np.abs(z - centre) <= 0.5 * thickness


def _time_title(dataset, record):
    days = time_axis.days(dataset)[record]
    title = f"t = {days:.0f} d" if days >= 100 else f"t = {days:.3g} d"
    if "pvi" in dataset and np.isfinite(dataset["pvi"].values[record]):
        title += f", PVI = {dataset['pvi'].values[record]:.2f}"
    return title
