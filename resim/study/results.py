"""A study's results: one dataset with a ``member`` dimension, and a table of indicators.

:func:`member_dataset` opens the finished members' NetCDF files lazily (dask arrays; the
files stay on disk) as one xarray Dataset. Members of a study may differ in their report
times and clouds, so each file's ``time`` dimension becomes an integer ``report`` index
(``time`` and ``pvi`` stay as coordinates on it) and every dimension without an index gets
an integer one; files are then joined on those indices (NaN where a member has fewer
reports, particles or steps). The parameters are coordinates on ``member``, in SI (their
units in the attribute ``units``).

:func:`indicators` is a pandas DataFrame, one row per finished member: the parameters,
breakthrough (the first time the producers' water cut exceeds ``cut``, from the per-step
well series, linear between steps), recovery and water cut at the end and at given PVI,
cumulative oil and water, and per well the peak BHP (an injector's highest, a producer's
lowest) and the number of control switches. Units are in the column names (days, bar,
m³): the table is for reading.
"""

import numpy as np

from ..constants import SECONDS_PER_DAY
from ..io import time_axis
from ..io.run_reader import read_run
from ..io.well_series import STEP_TIME
from ..io.well_series import breakthrough as step_breakthrough

BAR = 1e5
"""[Pa]"""
BREAKTHROUGH_CUT = 0.01
"""Field water cut taken as breakthrough."""
INDICATOR_VARIABLES = ("time", "pvi", "recovery_factor", "field_water_cut", "cumulative_oil",
                       "cumulative_water_injected", "well_cumulative_water", "well_bhp",
                       "well_control", "well", "step_time", "step_pvi", "well_step_water_rate",
                       "well_step_oil_rate", "well_step_bhp", "well_step_control",
                       "well_step_water_cut")
"""What :func:`member_indicators` reads of a run file (no per-particle map)."""


def member_dataset(members, root, lazy=True):
    """The finished members' runs as one Dataset with a ``member`` dimension (dask arrays
    over the open files with ``lazy``; ``dataset.close()`` closes them)."""
    import xarray as xr

    from .status import is_finished

    finished = [m for m in members if is_finished(m.directory(root), m.output_path(root))]
    if not finished:
        raise ValueError(f"study {root}: no member has finished yet; run or resume it first")
    parts = [_indexed(read_run(m.output_path(root), lazy=lazy)) for m in finished]
    dataset = xr.concat(parts, dim="member", join="outer", coords="all", data_vars="all",
                        compat="override", combine_attrs="drop_conflicts")
    coordinates = {"member": [m.name for m in finished]}
    for path in finished[0].coordinates:
        values = [m.coordinates.get(path) for m in finished]
        coordinates[path] = ("member", np.asarray(values),
                             {"units": finished[0].units.get(path, ""),
                              "long_name": f"study parameter {path}"})
    dataset = dataset.assign_coords(coordinates)
    dataset.set_close(lambda: [part.close() for part in parts])
    dataset.attrs.pop("scene", None)      # each member's scene is in its own file and TOML
    return dataset


def _indexed(dataset):
    """A member file with ``report`` for ``time`` and an integer index on every dimension."""
    count = dataset.sizes["time"]
    dataset = dataset.assign_coords(report=("time", np.arange(count))).swap_dims(
        {"time": "report"})
    for dimension in dataset.dims:
        if dimension not in dataset.indexes:
            dataset = dataset.assign_coords({dimension: np.arange(dataset.sizes[dimension])})
    return dataset


def indicators(members, root, at_pvi=(), cut=BREAKTHROUGH_CUT):
    """pandas DataFrame of indicators per finished member (index: member name)."""
    import pandas as pd

    from .status import is_finished

    finished = [m for m in members if is_finished(m.directory(root), m.output_path(root))]
    if not finished:
        raise ValueError(f"study {root}: no member has finished yet; run or resume it first")
    rows = [{**_parameter_columns(member),
             **member_indicators(member.output_path(root), member.case, at_pvi, cut)}
            for member in finished]
    return pd.DataFrame(rows, index=pd.Index([m.name for m in finished], name="member"))


def _parameter_columns(member):
    return {_column(path, member.units.get(path, "")): value
            for path, value in member.coordinates.items()}


def _column(path, unit):
    return f"{path} [{unit}]" if unit not in ("", "1") else path


def member_indicators(path, case, at_pvi=(), cut=BREAKTHROUGH_CUT):
    """{indicator: value} of one run file (see the module docstring)."""
    data = read_run(path, lazy=False, names=INDICATOR_VARIABLES)
    time, pvi = time_axis.seconds(data), data["pvi"].values
    recovery, cut_series = data["recovery_factor"].values, data["field_water_cut"].values
    row = dict(zip(("breakthrough_pvi", "breakthrough_day"), breakthrough(data, cut)))
    row.update({"end_pvi": float(pvi[-1]), "end_day": float(time[-1] / SECONDS_PER_DAY),
                "recovery": float(recovery[-1]), "water_cut": float(cut_series[-1])})
    for target in at_pvi:
        inside = pvi[0] <= target <= pvi[-1]
        row[f"recovery_at_{target:g}_pvi"] = float(np.interp(target, pvi, recovery)) \
            if inside else np.nan
        row[f"water_cut_at_{target:g}_pvi"] = float(np.interp(target, pvi, cut_series)) \
            if inside else np.nan
    row["cumulative_oil_m3"] = float(data["cumulative_oil"].values[-1])
    row["cumulative_water_injected_m3"] = float(data["cumulative_water_injected"].values[-1])
    produced = data["well_cumulative_water"].values[-1]
    row["cumulative_water_produced_m3"] = float(np.sum(np.clip(produced, 0.0, None)))
    row.update(_well_columns(data, case))
    return row


def breakthrough(data, cut=BREAKTHROUGH_CUT):
    """(PVI, days) when the producers' water cut first exceeds ``cut``: from the per-step
    well series (:func:`resim.io.well_series.breakthrough`) when the file has them, else
    linear between the reports; (NaN, NaN) if it never does."""
    if STEP_TIME in data.variables:
        found = step_breakthrough(data, cut=cut)
        return (np.nan, np.nan) if found is None else \
            (found.pvi, found.time / SECONDS_PER_DAY)
    time, pvi, water_cut = (time_axis.seconds(data), data["pvi"].values,
                            data["field_water_cut"].values)
    above = np.flatnonzero(water_cut > cut)
    if above.size == 0:
        return np.nan, np.nan
    k = int(above[0])
    if k == 0:
        return float(pvi[0]), float(time[0] / SECONDS_PER_DAY)
    weight = (cut - water_cut[k - 1]) / (water_cut[k] - water_cut[k - 1])
    return (float(pvi[k - 1] + weight * (pvi[k] - pvi[k - 1])),
            float((time[k - 1] + weight * (time[k] - time[k - 1])) / SECONDS_PER_DAY))


def _well_columns(data, case):
    columns = {}
    bhp, control = data["well_bhp"].values, data["well_control"].values
    names = [str(name) for name in data["well"].values]
    injector = {well.name: well.is_injector for well in case.wells}
    for k, name in enumerate(names):
        series = bhp[:, k]
        finite = series[np.isfinite(series)]
        peak = (finite.max() if injector.get(name, False) else finite.min()) \
            if finite.size else np.nan
        columns[f"peak_bhp_bar[{name}]"] = float(peak / BAR)
        codes = control[:, k]
        columns[f"control_switches[{name}]"] = int(np.count_nonzero(np.diff(codes) != 0))
    return columns


__all__ = ["member_dataset", "indicators", "member_indicators", "breakthrough",
           "BREAKTHROUGH_CUT"]
