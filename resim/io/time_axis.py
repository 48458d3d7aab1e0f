"""A run file's time as seconds since the start, whether xarray decoded it to dates or not.

A run with a start date stores its ``time`` and ``step_time`` as CF time ("seconds since
2027-01-01 00:00:00", calendar proleptic_gregorian), which xarray decodes to
``datetime64``; a run without one stores seconds ("s"), which stay floats. resim's own
readers need seconds either way: :func:`seconds` gives them from a dataset as it was
opened, :func:`start_date` the start (None without one).
"""

import numpy as np

from ..constants import SECONDS_PER_DAY


def start_date(dataset):
    """The run's start date as ``numpy.datetime64``, or None (times are seconds since the
    start): the global attribute ``start_date``, else the CF units of ``time``."""
    text = dataset.attrs.get("start_date")
    if text is None and "time" in dataset.variables:
        units = str(dataset["time"].encoding.get("units", dataset["time"].attrs.get("units",
                                                                                    "")))
        if " since " in units:
            text = units.split(" since ", 1)[1]
    return None if text is None else np.datetime64(str(text).strip().replace(" ", "T"), "ns")


def file_start_date(path):
    """The ``start_date`` attribute of the run file at ``path`` (ISO text), or None."""
    import h5py

    with h5py.File(path, "r") as f:
        value = f.attrs.get("start_date")
    return None if value is None else (value.decode() if isinstance(value, bytes)
                                       else str(value))


def seconds(dataset, name="time"):
    """(T,) float [s] since the start of the variable ``name`` (``time`` or ``step_time``):
    decoded dates converted back (NaT -> NaN), floats as they are."""
    values = np.asarray(dataset[name].values)
    if not np.issubdtype(values.dtype, np.datetime64):
        return values.astype(float)
    start = start_date(dataset)
    if start is None:
        raise ValueError(f"{name}: dates without a start date (no 'start_date' attribute and "
                         "no CF units): not a resim run file")
    elapsed = (values.astype("datetime64[ns]") - start).astype("timedelta64[ns]")
    result = elapsed.astype(np.int64) / 1e9
    return np.where(np.isnat(values), np.nan, result)


def days(dataset, name="time"):
    """:func:`seconds` in days."""
    return seconds(dataset, name) / SECONDS_PER_DAY


__all__ = ["days", "file_start_date", "seconds", "start_date"]
