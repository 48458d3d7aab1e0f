"""Ensemble plots of a study: production bands and a sensitivity (tornado) chart.

:func:`plot_bands` draws the field water cut and the recovery factor against PVI for
every finished member (thin lines) with the P10, P50 and P90 of the ensemble at each PVI
(petroleum convention: P90 is the low value, exceeded by 90 % of the members; P10 the
high one). :func:`plot_tornado` draws, for each parameter, the mean of an indicator over
the members at the parameter's lowest level and at its highest (for sampled designs: the
lowest and highest third of its samples), as a bar from one to the other about the
ensemble mean, widest swing on top: the one-at-a-time or main-effect sensitivity.
"""

from pathlib import Path

import numpy as np

from ..io.well_series import STEP_TIME, STEP_VARIABLES, step_water_cut

PVI_POINTS = 401
"""Samples of the common PVI axis of the bands."""
END_TOLERANCE = 1e-6
"""Relative PVI by which a member's last report may fall short of the axis's end (members
run to the same end_pvi stop within round-off of it)."""


def plot_study(study, directory, indicator="recovery"):
    """Write ``bands.png`` and ``tornado.png`` (when there are parameters) to ``directory``;
    returns the paths written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    table = study.indicators()
    paths = [plot_bands(study, table, directory / "bands.png")]
    parameters = [column for column in table.columns if _is_parameter(column, study)]
    if parameters and len(table) > 1:
        paths.append(plot_tornado(table, parameters, indicator, directory / "tornado.png",
                                  study.name, given_values(study, parameters)))
    return paths


def given_values(study, columns):
    """{column: {coordinate value: the value as the study gave it ("100 mD")}}."""
    labels = {column: {} for column in columns}
    for member in study.members:
        for path, value in member.coordinates.items():
            for column in columns:
                if column.split(" [")[0] == path:
                    labels[column][value] = str(member.assignment[path])
    return labels


def _is_parameter(column, study):
    paths = {path for member in study.members for path in member.assignment}
    return column.split(" [")[0] in paths


def ensemble_curves(study, variable):
    """(pvi (P,), values (members, P)) of a report variable on a common PVI axis; each
    member's curve interpolated linearly, NaN beyond its last report (up to
    :data:`END_TOLERANCE`)."""
    from ..io.run_reader import read_run
    from .status import is_finished

    curves, ends = [], []
    for member in study.members:
        if not is_finished(member.directory(study.root), member.output_path(study.root)):
            continue
        data = read_run(member.output_path(study.root), lazy=False,
                        names=("time", "pvi", variable, "well", *STEP_VARIABLES))
        curves.append(_series(data, variable))
        ends.append(float(data["pvi"].values[-1]))
    axis = np.linspace(0.0, max(ends), PVI_POINTS)
    values = np.array([np.where(axis <= pvi[-1] * (1 + END_TOLERANCE),
                                np.interp(axis, pvi, series), np.nan)
                       for pvi, series in curves])
    return axis, values


def _series(data, variable):
    """(pvi, values) of a report variable; the field water cut from the per-step well
    series when the file has them (:func:`resim.io.well_series.step_water_cut`: the
    producers' cuts weighted by their liquid at every step's end, what breakthrough is read
    from), far finer than the reports."""
    if variable == "field_water_cut" and STEP_TIME in data.variables:
        _, pvi, cut = step_water_cut(data)
        return pvi, cut
    return data["pvi"].values, data[variable].values


def percentiles(values):
    """(P10, P50, P90) (each (P,)) in the petroleum sense: P10 the high value, exceeded by
    10 % of the members; NaN where no member has a value."""
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return tuple(np.nanpercentile(values, q, axis=0) for q in (90, 50, 10))


def plot_bands(study, table, path):
    """Water cut and recovery vs PVI, members and P10/P50/P90."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for axis, variable, label in ((axes[0], "field_water_cut", "field water cut"),
                                  (axes[1], "recovery_factor", "recovery factor")):
        pvi, values = ensemble_curves(study, variable)
        for curve in values:
            axis.plot(pvi, curve, color="0.45", linewidth=0.6, alpha=0.6, zorder=4)
        p10, p50, p90 = percentiles(values)
        axis.fill_between(pvi, p90, p10, color="tab:blue", alpha=0.25, linewidth=0,
                          label="P90 – P10", zorder=2)
        axis.plot(pvi, p50, color="tab:blue", linewidth=2.0, label="P50", zorder=3)
        axis.plot(pvi, p10, color="tab:blue", linewidth=0.8, linestyle="--", zorder=3)
        axis.plot(pvi, p90, color="tab:blue", linewidth=0.8, linestyle="--", zorder=3)
        axis.set_xlabel("pore volumes injected")
        axis.set_ylabel(label)
        axis.set_xlim(0.0, pvi[-1])
        axis.set_ylim(0.0, 1.0)
        axis.grid(True, alpha=0.3)
    axes[0].plot([], [], color="0.45", linewidth=0.6, alpha=0.6,
                 label=f"members ({len(table)})")
    axes[0].legend(loc="upper left", fontsize=8)
    figure.suptitle(f"study {study.name}: {len(table)} members "
                    "(P90 is exceeded by 90 % of the members)", fontsize=10)
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def main_effects(table, parameters, indicator, labels=None):
    """[(parameter, mean at its low end, mean at its high end, low label, high label)],
    widest swing first; labels: {column: {value: text}} for the levels (else the value)."""
    labels = labels or {}
    effects = []
    for parameter in parameters:
        column = table[parameter]
        levels = np.unique(column.values)
        if levels.size < 2:
            continue
        if levels.size <= 5 or not np.issubdtype(column.dtype, np.number):
            low_mask, high_mask = column == levels[0], column == levels[-1]
            names = labels.get(parameter, {})
            low_label = names.get(levels[0], _level(levels[0]))
            high_label = names.get(levels[-1], _level(levels[-1]))
        else:
            low_cut, high_cut = np.quantile(column, [1 / 3, 2 / 3])
            low_mask, high_mask = column <= low_cut, column >= high_cut
            low_label, high_label = f"≤ {_level(low_cut)}", f"≥ {_level(high_cut)}"
        effects.append((parameter, float(table.loc[low_mask, indicator].mean()),
                        float(table.loc[high_mask, indicator].mean()), low_label, high_label))
    return sorted(effects, key=lambda e: -abs(e[2] - e[1]))


def _level(value):
    return f"{value:.3g}" if isinstance(value, (float, np.floating)) else str(value)


def plot_tornado(table, parameters, indicator, path, name, labels=None):
    """The sensitivity of ``indicator`` to each parameter (see the module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if indicator not in table.columns:
        raise ValueError(f"study plot: indicator {indicator!r} is not a column of the "
                         f"indicator table; columns: {', '.join(table.columns)}")
    effects = main_effects(table, parameters, indicator, labels)
    centre = float(table[indicator].mean())
    figure, axis = plt.subplots(figsize=(9, 1.6 + 0.6 * max(len(effects), 1)),
                                constrained_layout=True)
    for row, (parameter, low, high, low_label, high_label) in enumerate(reversed(effects)):
        axis.barh(row, low - centre, left=centre, color="tab:red", height=0.6)
        axis.barh(row, high - centre, left=centre, color="tab:green", height=0.6)
        for value, label in ((low, low_label), (high, high_label)):
            axis.annotate(label, (value, row), xytext=(4 if value >= centre else -4, 0),
                          textcoords="offset points", va="center", fontsize=8,
                          ha="left" if value >= centre else "right")
    axis.set_yticks(range(len(effects)), [e[0].split(" [")[0] for e in reversed(effects)],
                    fontsize=9)
    axis.axvline(centre, color="0.3", linewidth=1.0)
    axis.set_xlabel(f"mean {indicator}: parameter at its low (red) / high (green) end",
                    fontsize=9)
    axis.set_title(f"study {name}: {indicator}, ensemble mean {centre:.4g}", fontsize=10)
    low_edge = min([e[1] for e in effects] + [e[2] for e in effects] + [centre])
    high_edge = max([e[1] for e in effects] + [e[2] for e in effects] + [centre])
    margin = 0.25 * (high_edge - low_edge) or 0.05 * abs(centre) or 0.05
    axis.set_xlim(low_edge - margin, high_edge + margin)
    axis.grid(True, axis="x", alpha=0.3)
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


__all__ = ["plot_study", "plot_bands", "plot_tornado", "ensemble_curves", "percentiles",
           "main_effects"]
