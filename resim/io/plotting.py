"""PNG figures of a simulation's NetCDF results (:mod:`resim.io.netcdf` layout).

Results are SI; figures show engineering units: days, bar, m3/day. Figures are drawn on
``matplotlib.figure.Figure`` objects with the Agg canvas, so plotting neither needs a display
nor changes pyplot's global backend.

Files written by :func:`plot_results` into ``output_dir``:

* ``saturation_t0123d.png``, ``pressure_t0123d.png``: maps at the chosen report times (the
  label is the time in days; decimals are added when labels would clash);
* ``well_rates.png``, ``water_cut_time.png``, ``water_cut_pvi.png``, ``bhp.png``,
  ``recovery_factor.png``: production curves (a figure is skipped when the results hold
  nothing to draw on it, e.g. ``bhp.png`` without wells).
"""

from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.tri import Triangulation

from ..constants import PASCAL_PER_BAR, SECONDS_PER_DAY
from .netcdf import open_results

MAP_LEVELS = 21
DPI = 110

MAP_FIELDS = {
    "water_saturation": ("saturation", "water saturation [-]", 1.0),
    "pressure": ("pressure", "pressure [bar]", 1.0 / PASCAL_PER_BAR),
}
"""Mapped record variable -> (file prefix, colour-bar label, factor from SI)."""


def plot_results(path_or_dataset, output_dir, times=None):
    """Write the figures listed in the module docstring; returns their paths (list of Path).

    ``path_or_dataset``: a results file or an ``xarray.Dataset`` of the same layout.
    ``times``: report times [s] for the maps (the nearest records are drawn); default the
    first, middle and last records.
    """
    dataset = _as_dataset(path_or_dataset)
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    records = _map_records(dataset, times)
    labels = _time_labels(dataset["time"].values[records] / SECONDS_PER_DAY)
    paths = []
    for name in MAP_FIELDS:
        if name in dataset:
            paths += [_save(plot_map(dataset, name, record), output_dir /
                            f"{MAP_FIELDS[name][0]}_t{label}d.png")
                      for record, label in zip(records, labels)]
    for file_name, draw in PRODUCTION_FIGURES.items():
        figure = draw(dataset)
        if figure is not None:
            paths.append(_save(figure, output_dir / file_name))
    return paths


def _as_dataset(path_or_dataset):
    if isinstance(path_or_dataset, xr.Dataset):
        return path_or_dataset
    return open_results(path_or_dataset)


def _map_records(dataset, times):
    """Record indices (sorted, unique) nearest to ``times`` [s]; default first, middle, last."""
    n_records = dataset.sizes["time"]
    if n_records == 0:
        raise ValueError("the results hold no records to plot")
    if times is None:
        return sorted({0, n_records // 2, n_records - 1})
    record_times = dataset["time"].values
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if not np.isfinite(times).all():
        raise ValueError(f"times must be finite report times in seconds; got {times.tolist()}")
    return sorted({int(np.argmin(np.abs(record_times - t))) for t in times})


def _time_labels(days):
    """File-name labels of ``days`` (K,): '0123', or '0123p50' when needed to keep them unique."""
    for decimals in range(7):
        labels = [f"{value:0{5 + decimals if decimals else 4}.{decimals}f}".replace(".", "p")
                  for value in days]
        if len(set(labels)) == len(labels):
            return labels
    return [f"{label}_r{i}" for i, label in enumerate(labels)]


def _save(figure, path):
    figure.savefig(path, dpi=DPI)
    return path


# ----------------------------------------------------------------------------- maps

def plot_map(dataset, name, record):
    """A Figure mapping the per-particle variable ``name`` at record index ``record``."""
    prefix, label, factor = MAP_FIELDS[name]
    values = dataset[name].values[record] * factor
    figure = Figure(figsize=(6.4, 5.0))
    axes = figure.add_subplot()
    points = _particle_points(dataset)
    limits = (0.0, 1.0) if name == "water_saturation" else _limits(values)
    if points.shape[1] == 1:
        _draw_line(axes, points[:, 0], values, label)
    else:
        mappable = _draw_plane(axes, points, values, limits)
        figure.colorbar(mappable, ax=axes, label=label)
        axes.set_aspect("equal")
        axes.set_ylabel("y [m]")
    axes.set_xlabel("x [m]")
    title = f"{label.split(' [')[0]}, {_time_title(dataset, record)}"
    if points.shape[1] == 3:
        title += f", middle z layer ({0.5 * (points[:, 2].min() + points[:, 2].max()):.3g} m)"
    axes.set_title(title)
    return figure


def _particle_points(dataset):
    """(N, d) [m] particle positions from the x, y, z variables."""
    axes = [axis for axis in ("x", "y", "z") if axis in dataset.variables]
    return np.column_stack([dataset[axis].values for axis in axes])


def _limits(values):
    finite = values[np.isfinite(values)]
    low, high = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    if high <= low:
        pad = max(abs(low) * 1e-6, 1e-12)
        low, high = low - pad, high + pad
    return low, high


def _draw_line(axes, x, values, label):
    order = np.argsort(x)
    axes.plot(x[order], values[order], marker=".")
    axes.set_ylabel(label)
    axes.grid(True, alpha=0.3)


def _draw_plane(axes, points, values, limits):
    """Filled contours (or a scatter when triangulation fails) in the x-y plane.

    3-D clouds are shown on the particles nearest to the middle z plane.
    """
    if points.shape[1] == 3:
        layer = _middle_layer(points[:, 2])
        points, values = points[layer], values[layer]
    levels = np.linspace(*limits, MAP_LEVELS)
    try:
        triangulation = Triangulation(points[:, 0], points[:, 1])
        return axes.tricontourf(triangulation, np.clip(values, *limits), levels=levels,
                                cmap="viridis")
    except (ValueError, RuntimeError):
        return axes.scatter(points[:, 0], points[:, 1], c=values, vmin=limits[0],
                            vmax=limits[1], s=12, cmap="viridis")


def _middle_layer(z):
    """(N,) mask of the particles in a slab around the middle z plane, one layer thick.

    The layer thickness is estimated as the z extent over N**(1/3) particles per column.
    """
    middle = 0.5 * (z.min() + z.max())
    thickness = (z.max() - z.min()) / max(round(z.size ** (1 / 3)), 1)
    nearest = np.abs(z - middle).min()
    return np.abs(z - middle) <= max(0.5 * thickness, nearest)


def _time_title(dataset, record):
    days = dataset["time"].values[record] / SECONDS_PER_DAY
    title = f"t = {days:.1f} d"
    if "pvi" in dataset and np.isfinite(dataset["pvi"].values[record]):
        title += f", PVI = {dataset['pvi'].values[record]:.3f}"
    return title


# ----------------------------------------------------------------------------- production

def plot_well_rates(dataset):
    """Figure: water and oil rates [m3/day] of every well and the field against time [d]."""
    if not _any_finite(dataset, "well_water_rate", "well_oil_rate", "field_water_rate",
                       "field_oil_rate"):
        return None
    figure = Figure(figsize=(9.0, 4.0))
    for axes, phase in zip(figure.subplots(1, 2, sharex=True), ("water", "oil")):
        _draw_wells(axes, dataset, f"well_{phase}_rate", SECONDS_PER_DAY)
        _draw_series(axes, _days(dataset), dataset, f"field_{phase}_rate", SECONDS_PER_DAY,
                     "field production", linestyle="--")
        axes.axhline(0.0, color="0.5", linewidth=0.6)
        _decorate(axes, "time [d]", f"{phase} rate [m3/day] (+ produced, - injected)")
    figure.tight_layout()
    return figure


def plot_water_cut(dataset, against):
    """Figure: well and field water cut [-] against ``against``: "time" [d] or "pvi" [-]."""
    x, x_label = (_days(dataset), "time [d]") if against == "time" else \
        (_values(dataset, "pvi"), "pore volumes injected [-]")
    if x is None or not _any_finite(dataset, "well_water_cut", "field_water_cut"):
        return None
    figure = Figure(figsize=(6.4, 4.5))
    axes = figure.add_subplot()
    _draw_wells(axes, dataset, "well_water_cut", 1.0, x=x)
    _draw_series(axes, x, dataset, "field_water_cut", 1.0, "field", linestyle="--")
    axes.set_ylim(-0.02, 1.02)
    _decorate(axes, x_label, "water cut [-]")
    return figure


def plot_bhp(dataset):
    """Figure: bottom-hole pressure [bar] of every well against time [d]."""
    if not _any_finite(dataset, "well_bhp"):
        return None
    figure = Figure(figsize=(6.4, 4.5))
    axes = figure.add_subplot()
    _draw_wells(axes, dataset, "well_bhp", 1.0 / PASCAL_PER_BAR)
    _decorate(axes, "time [d]", "bottom-hole pressure [bar]")
    return figure


def plot_recovery_factor(dataset):
    """Figure: recovery factor [-] against pore volumes injected [-]."""
    pvi = _values(dataset, "pvi")
    if pvi is None or not _any_finite(dataset, "recovery_factor"):
        return None
    figure = Figure(figsize=(6.4, 4.5))
    axes = figure.add_subplot()
    _draw_series(axes, pvi, dataset, "recovery_factor", 1.0, "recovery factor", marker=".")
    _decorate(axes, "pore volumes injected [-]", "recovery factor [-]")
    return figure


PRODUCTION_FIGURES = {
    "well_rates.png": plot_well_rates,
    "water_cut_time.png": lambda dataset: plot_water_cut(dataset, "time"),
    "water_cut_pvi.png": lambda dataset: plot_water_cut(dataset, "pvi"),
    "bhp.png": plot_bhp,
    "recovery_factor.png": plot_recovery_factor,
}
"""File name -> function drawing the Figure (or None when there is nothing to draw)."""


def _days(dataset):
    return dataset["time"].values / SECONDS_PER_DAY


def _values(dataset, name):
    return dataset[name].values if name in dataset else None


def _any_finite(dataset, *names):
    return any(name in dataset and np.isfinite(dataset[name].values).any() for name in names)


def _draw_wells(axes, dataset, name, factor, x=None):
    """One line per well of the (time, well) variable ``name``; True if any was drawn."""
    if name not in dataset:
        return False
    x = _days(dataset) if x is None else x
    drawn = False
    for index, well in enumerate(dataset["well"].values):
        values = dataset[name].values[:, index] * factor
        if np.isfinite(values).any():
            axes.plot(x, values, marker=".", label=str(well))
            drawn = True
    return drawn


def _draw_series(axes, x, dataset, name, factor, label, **style):
    """The (time,) variable ``name`` against ``x``; True if drawn."""
    if name not in dataset or not np.isfinite(dataset[name].values).any():
        return False
    axes.plot(x, dataset[name].values * factor, label=label, **style)
    return True


def _decorate(axes, x_label, y_label):
    axes.set_xlabel(x_label)
    axes.set_ylabel(y_label)
    axes.grid(True, alpha=0.3)
    if axes.get_legend_handles_labels()[0]:
        axes.legend(fontsize="small")
