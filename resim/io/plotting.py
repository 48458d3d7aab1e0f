"""PNG figures of a simulation's NetCDF results (:mod:`resim.io.netcdf` layout).

Results are SI; figures show engineering units: days, bar, m3/day. Figures are drawn on
``matplotlib.figure.Figure`` objects with the Agg canvas, so plotting neither needs a display
nor changes pyplot's global backend.

Files written by :func:`plot_results` into ``output_dir``:

* ``saturation_t0123d.png``, ``pressure_t0123d.png``: maps at the chosen report times (the
  label is the time in days; decimals are added when labels would clash), with the wells
  marked and named (:mod:`resim.io.plot_maps`);
* ``well_rates.png`` (oil and water production of each producer and of the field; each
  injector's water injection, drawn positive and dashed), ``water_cut_time.png`` and
  ``water_cut_pvi.png`` (producers and field; an injector has no water cut),
  ``cumulative.png`` (oil and water produced, water injected against time and PVI),
  ``bhp.png``, ``recovery_factor.png``: production curves (a figure is skipped when the
  results hold nothing to draw on it, e.g. ``bhp.png`` without wells).

Which well injects and where it is come from :mod:`resim.io.run_info`.
"""

from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from ..constants import PASCAL_PER_BAR, SECONDS_PER_DAY
from . import time_axis
from .netcdf import open_results
from .plot_maps import MAP_FIELDS, plot_map
from .run_info import INJECTOR, well_sites

DPI = 110
VOLUME_SCALES = ((1e6, "million m3"), (1e3, "thousand m3"), (1.0, "m3"))
"""Units of the cumulative volumes: the largest whose value reaches 1 at the end."""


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
    labels = _time_labels(time_axis.days(dataset)[records])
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
    record_times = time_axis.seconds(dataset)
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


# ----------------------------------------------------------------------------- production

def plot_well_rates(dataset):
    """Figure: oil and water rates [m3/day] against time [d]: each producer's and the field's
    production, each injector's water injection (drawn positive, dashed)."""
    if not _any_finite(dataset, "well_water_rate", "well_oil_rate", "field_water_rate",
                       "field_oil_rate"):
        return None
    injectors, producers = _wells_by_kind(dataset)
    figure = Figure(figsize=(10.0, 4.2), layout="constrained")
    oil, water = figure.subplots(1, 2, sharex=True)
    _draw_wells(oil, dataset, "well_oil_rate", SECONDS_PER_DAY, producers)
    field = len(producers) != 1         # one producer: the field curve would be its own
    if field:
        _draw_series(oil, _days(dataset), dataset, "field_oil_rate", SECONDS_PER_DAY, "field",
                     color="black", linestyle="--")
    _decorate(oil, "time [d]", "oil production rate [m3/day]")
    _draw_wells(water, dataset, "well_water_rate", SECONDS_PER_DAY, producers)
    if field:
        _draw_series(water, _days(dataset), dataset, "field_water_rate", SECONDS_PER_DAY,
                     "field production", color="black", linestyle="--")
    _draw_wells(water, dataset, "well_water_rate", -SECONDS_PER_DAY, injectors,
                suffix=" injection", linestyle="--", marker="v")
    _decorate(water, "time [d]", "water rate [m3/day]")
    for axes in (oil, water):
        axes.set_ylim(bottom=min(0.0, axes.get_ylim()[0]))
    return figure


def plot_water_cut(dataset, against):
    """Figure: producers' and field water cut [-] against ``against``: "time" [d] or "pvi"."""
    x, x_label = (_days(dataset), "time [d]") if against == "time" else \
        (_values(dataset, "pvi"), "pore volumes injected [-]")
    if x is None or not _any_finite(dataset, "well_water_cut", "field_water_cut"):
        return None
    figure = Figure(figsize=(6.4, 4.5), layout="constrained")
    axes = figure.add_subplot()
    producers = _wells_by_kind(dataset)[1]
    _draw_wells(axes, dataset, "well_water_cut", 1.0, producers, x=x)
    if len(producers) != 1:
        _draw_series(axes, x, dataset, "field_water_cut", 1.0, "field", color="black",
                     linestyle="--")
    axes.set_ylim(-0.02, 1.02)
    _decorate(axes, x_label, "water cut [-]")
    return figure


def plot_cumulative(dataset):
    """Figure: cumulative oil produced, water produced (the producers') and water injected
    against time [d] and pore volumes injected [-]."""
    curves = _cumulative_curves(dataset)
    if not curves:
        return None
    largest = max(np.nanmax(np.abs(values)) for values, _ in curves.values())
    scale, unit = next(((s, u) for s, u in VOLUME_SCALES if largest >= s), VOLUME_SCALES[-1])
    pvi = _values(dataset, "pvi")
    panels = [(_days(dataset), "time [d]")]
    if pvi is not None and np.isfinite(pvi).any():
        panels.append((pvi, "pore volumes injected [-]"))
    figure = Figure(figsize=(5.0 * len(panels), 4.2), layout="constrained")
    for axes, (x, x_label) in zip(np.atleast_1d(figure.subplots(1, len(panels))), panels):
        for label, (values, style) in curves.items():
            axes.plot(x, values / scale, label=label, **style)
        _decorate(axes, x_label, f"cumulative volume [{unit}]")
        axes.set_ylim(bottom=0.0)
    return figure


def _cumulative_curves(dataset):
    """label -> ((time,) volume [m3], line style) of the field's cumulative volumes."""
    curves = {}
    if _any_finite(dataset, "cumulative_oil"):
        curves["oil produced"] = (dataset["cumulative_oil"].values,
                                  dict(color="tab:brown", marker="."))
    producers = _wells_by_kind(dataset)[1]
    if producers and _any_finite(dataset, "well_cumulative_water"):
        produced = dataset["well_cumulative_water"].values[:, producers].sum(axis=1)
        curves["water produced"] = (produced, dict(color="tab:blue", marker="."))
    if _any_finite(dataset, "cumulative_water_injected"):
        curves["water injected"] = (dataset["cumulative_water_injected"].values,
                                    dict(color="tab:blue", linestyle="--"))
    return curves


def plot_bhp(dataset):
    """Figure: bottom-hole pressure [bar] of every well against time [d]."""
    if not _any_finite(dataset, "well_bhp"):
        return None
    figure = Figure(figsize=(6.4, 4.5), layout="constrained")
    axes = figure.add_subplot()
    injectors, producers = _wells_by_kind(dataset)
    _draw_wells(axes, dataset, "well_bhp", 1.0 / PASCAL_PER_BAR, producers)
    _draw_wells(axes, dataset, "well_bhp", 1.0 / PASCAL_PER_BAR, injectors,
                suffix=" (injector)", linestyle="--", marker="v")
    _decorate(axes, "time [d]", "bottom-hole pressure [bar]")
    return figure


def plot_recovery_factor(dataset):
    """Figure: recovery factor [-] against pore volumes injected [-]."""
    pvi = _values(dataset, "pvi")
    if pvi is None or not _any_finite(dataset, "recovery_factor"):
        return None
    figure = Figure(figsize=(6.4, 4.5), layout="constrained")
    axes = figure.add_subplot()
    _draw_series(axes, pvi, dataset, "recovery_factor", 1.0, "recovery factor", marker=".",
                 color="tab:brown")
    _decorate(axes, "pore volumes injected [-]", "recovery factor [-]")
    axes.set_ylim(bottom=0.0)
    return figure


PRODUCTION_FIGURES = {
    "well_rates.png": plot_well_rates,
    "water_cut_time.png": lambda dataset: plot_water_cut(dataset, "time"),
    "water_cut_pvi.png": lambda dataset: plot_water_cut(dataset, "pvi"),
    "cumulative.png": plot_cumulative,
    "bhp.png": plot_bhp,
    "recovery_factor.png": plot_recovery_factor,
}
"""File name -> function drawing the Figure (or None when there is nothing to draw)."""


def _days(dataset):
    return time_axis.days(dataset)


def _values(dataset, name):
    return dataset[name].values if name in dataset else None


def _any_finite(dataset, *names):
    return any(name in dataset and np.isfinite(dataset[name].values).any() for name in names)


def _wells_by_kind(dataset):
    """(injector indices, other well indices) in the file's well order."""
    sites = well_sites(dataset)
    injectors = [index for index, site in enumerate(sites) if site.kind == INJECTOR]
    return injectors, [index for index in range(len(sites)) if index not in injectors]


def _draw_wells(axes, dataset, name, factor, wells=None, x=None, suffix="", **style):
    """One line per well (indices ``wells``, default all) of the (time, well) variable
    ``name`` times ``factor``; True if any was drawn."""
    if name not in dataset or dataset[name].dims != ("time", "well"):
        return False
    x = _days(dataset) if x is None else x
    names = dataset["well"].values
    drawn = False
    for index in range(len(names)) if wells is None else wells:
        values = dataset[name].values[:, index] * factor
        if np.isfinite(values).any():
            axes.plot(x, values, label=f"{names[index]}{suffix}",   # one colour a well
                      **{"marker": ".", "color": f"C{index % 10}", **style})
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
    axes.set_xlim(left=0.0)
    if axes.get_legend_handles_labels()[0]:
        axes.legend(fontsize="small")
