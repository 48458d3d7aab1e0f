"""A run file on disk: created with h5netcdf (:func:`create_file`), records appended with
HDF5's own calls (h5py's low-level API), and read back whole with h5py
(:func:`read_dataset`).

The writer (:class:`resim.io.netcdf.TimeSeriesWriter`) opens the file for each write so
that readers can open it between writes; going through h5netcdf there cost ~35 ms a record
at 3600 particles (it looks HDF5 groups up ~800 times a record for dimension sizes and
padding checks, more than the simulation of a small run took). :class:`RecordFile` opens
each extended dataset once per open and writes a batch of records (and the per-step well
rows that came with them, :mod:`resim.io.well_series`) as NetCDF-4 needs it:

* every dataset that extends along ``time`` (the record variables, ``record_checksum`` and
  the ``time`` scale) is resized to the new length together, and so is every dataset along
  ``well_step``, so a dimension's size is that of every variable (netCDF-4 readers take the
  longest variable; xarray the scale);
* then the step rows (``step_time`` last), the records' values, their checksums, and their
  times last: until the times are written they are the NaN fill value and the records do
  not count (:func:`resim.io.layout.complete_records`), so the next write overwrites them.

Open the file with :data:`RAW_CHUNK_CACHE` bytes of chunk cache (none): each write then goes
to the file in the order above instead of in the cache's order when the file is flushed.

:func:`read_dataset` reads every variable with h5py and decodes it as xarray's h5netcdf
backend does (the same Dataset): through h5netcdf, the size of an unlimited dimension is
looked up over every variable attached to it for every variable read, 1.5 s for a 60 x 60
run with 101 records against 0.06 s here.
"""

from dataclasses import dataclass

import h5netcdf
import h5py
import numpy as np
import xarray as xr

from .guard import OutputError
from .layout import (CHECKSUM_SPEC, CONNECTION_VARIABLES, COORDINATE_NAMES, RATE_SIGN,
                     RECORD_VARIABLES, STATIC_VARIABLES, TIME_SPEC, WELL_SPEC,
                     WELL_STATIC_VARIABLES, check_increasing, coordinate_spec, count_complete)
from .well_series import STEP_DIMENSION, STEP_TIME, STEP_VARIABLES

CALENDAR = "proleptic_gregorian"
"""The CF calendar of a run's time with a start date."""
RAW_CHUNK_CACHE = 0
"""Bytes of HDF5's raw-data chunk cache (``rdcc_nbytes``) of a file opened to append."""


@dataclass(frozen=True)
class SeriesLayout:
    """The datasets of a run file that extend along ``time`` (the record variables,
    ``record_checksum`` and the ``time`` scale) and along ``well_step`` (the per-step well
    series and the dimension's scale), each with its shape without the extended axis; read once from the file
    (:meth:`of`) and kept for every write."""

    shapes: dict
    step_shapes: dict

    @classmethod
    def of(cls, f):
        """The layout of an open h5py file: the datasets whose first netCDF dimension is
        ``time`` or ``well_step`` (a dataset of a dimension of size 0, such as ``well`` in
        a run without wells, is resizable too but is not extended: it was, giving phantom
        wells as long as the time series)."""
        dimension_ids = {int(f[name].attrs["_Netcdf4Dimid"]): name
                         for name in ("time", STEP_DIMENSION) if name in f}
        extended = {"time": {}, STEP_DIMENSION: {}}
        for name, dataset in f.items():
            if not isinstance(dataset, h5py.Dataset) or dataset.maxshape[:1] != (None,):
                continue
            ids = dataset.attrs.get("_Netcdf4Coordinates", [dataset.attrs.get("_Netcdf4Dimid")])
            first = dimension_ids.get(None if ids[0] is None else int(ids[0]))
            if first is not None:
                extended[first][name] = dataset.shape[1:]
        return cls(extended["time"], extended[STEP_DIMENSION])


class RecordFile:
    """The time series of a run file open for appending (an ``h5py.File``) with its
    :class:`SeriesLayout`; :attr:`n_complete` is the number of complete records (an
    interrupted last one is overwritten by :meth:`append`)."""

    def __init__(self, f, layout):
        self.layout = layout
        self._file = f
        self._datasets = {name: h5py.h5d.open(f.id, name.encode())
                          for name in (*layout.shapes, *layout.step_shapes)}
        times = self._read_times()
        self.n_complete = count_complete(times)
        self._times = times[:self.n_complete]

    def append(self, time_seconds, values, checksum, steps=None, first_step=0):
        """Write the record at ``time_seconds`` [s] (after the last complete one) with
        ``values`` (name -> array of the stored shape without ``time``) and its CRC-32
        ``checksum`` as record :attr:`n_complete` (see :meth:`append_batch`)."""
        self.append_batch([(time_seconds, values, checksum)], steps, first_step)

    def append_batch(self, records, steps=None, first_step=0):
        """Write ``records`` [(time [s], values, checksum)] as records :attr:`n_complete` on,
        and ``steps`` (name -> (S, ...) arrays of :data:`STEP_VARIABLES`, or None) as the
        well step rows ``first_step`` on (the rows after them are cut)."""
        index, count = self.n_complete, len(records)
        times = np.array([time_seconds for time_seconds, _, _ in records], dtype=np.float64)
        check_increasing(self._times, index, float(times[0]))
        if np.any(np.diff(times) <= 0):
            raise ValueError(f"report times must increase: {times.tolist()}")
        names = set().union(*(values for _, values, _ in records))
        missing = sorted(names - set(self.layout.shapes))
        if steps is not None and not self.layout.step_shapes:
            missing.append("well_step series")
        if missing:
            raise OutputError(f"{self._file.filename} has no record variables {missing} (a "
                              "file of another resim version?); nothing was written")
        for name, shape in self.layout.shapes.items():
            self._datasets[name].set_extent((index + count, *shape))
        if steps is not None:
            n_steps = first_step + len(steps[STEP_TIME])
            for name, shape in self.layout.step_shapes.items():
                self._datasets[name].set_extent((n_steps, *shape))
            for name in (*[n for n in STEP_VARIABLES if n != STEP_TIME], STEP_TIME):
                self._write_rows(name, first_step, steps[name], self.layout.step_shapes[name])
        for name in sorted(names):
            self._write_rows(name, index, np.stack([values[name] for _, values, _ in records]),
                             self.layout.shapes[name])
        self._write_rows("record_checksum", index,
                         np.array([checksum for _, _, checksum in records], dtype=np.int64),
                         self.layout.shapes["record_checksum"])
        self._write_rows("time", index, times, self.layout.shapes["time"])
        self._times = np.concatenate((self._times, times))
        self.n_complete = index + count

    def _write_rows(self, name, index, block, shape):
        block = np.ascontiguousarray(block)
        if block.size == 0:
            return
        space = self._datasets[name].get_space()
        space.select_hyperslab((index, *[0] * len(shape)), block.shape)
        self._datasets[name].write(h5py.h5s.create_simple(block.shape), space, block,
                                   _memory_type(block.dtype))

    def _read_times(self):
        dataset = self._datasets["time"]
        times = np.empty(dataset.shape, dtype=np.float64)
        if times.size:
            dataset.read(h5py.h5s.ALL, h5py.h5s.ALL, times)
        return times


_MEMORY_TYPES = {}


def _memory_type(dtype):
    if dtype not in _MEMORY_TYPES:
        _MEMORY_TYPES[dtype] = h5py.h5t.py_create(dtype)
    return _MEMORY_TYPES[dtype]


def create_file(path, positions, names, statics, attrs, extra, time_units=None,
                well_statics=None, connections=None):
    """A new run file at ``path`` without records: particle positions (N, d) [m], well names
    (W,), static per-particle arrays, global attributes (strings) and more attributes of
    record variables (name -> dict); every record and step variable is created empty.
    ``time_units``: CF units of ``time`` and ``step_time`` (with the calendar
    :data:`CALENDAR`), or None ("s"). ``well_statics`` and ``connections``: the per-well and
    per-connection static arrays (:data:`WELL_STATIC_VARIABLES`,
    :data:`CONNECTION_VARIABLES`; the connections' count sizes ``connection``)."""
    n_particles, dimension = positions.shape
    well_statics, connections = well_statics or {}, connections or {}
    n_connections = len(next(iter(connections.values()))) if connections else 0
    with h5netcdf.File(path, "w") as f:
        f.dimensions = {"time": None, "particle": n_particles, "well": len(names),
                        "connection": n_connections, STEP_DIMENSION: None}
        f.attrs.update({"Conventions": "CF-1.8", "rate_sign_convention": RATE_SIGN, **attrs})
        time = _create_variable(f, "time", TIME_SPEC, dimension, fillvalue=np.nan)
        time.attrs["axis"] = "T"
        calendar_time = {} if time_units is None else {"units": time_units,
                                                       "calendar": CALENDAR}
        time.attrs.update(calendar_time)
        _create_variable(f, "well", WELL_SPEC, dimension)[:] = np.array(names, dtype=object)
        for axis, column in zip(COORDINATE_NAMES, positions.T):
            _create_variable(f, axis, coordinate_spec(axis), dimension)[:] = column
        for name, values in statics.items():
            _create_variable(f, name, STATIC_VARIABLES[name], dimension)[:] = values
        for name, values in well_statics.items():
            _create_variable(f, name, WELL_STATIC_VARIABLES[name], dimension)[:] = values
        for name, values in connections.items():
            _create_variable(f, name, CONNECTION_VARIABLES[name], dimension)[:] = values
        for name, spec in RECORD_VARIABLES.items():
            variable = _create_variable(f, name, spec, dimension)
            variable.attrs.update(extra.get(name, {}))
        _create_variable(f, "record_checksum", CHECKSUM_SPEC, dimension)
        for name, spec in STEP_VARIABLES.items():
            variable = _create_variable(f, name, spec, dimension,
                                        fillvalue=None if spec.is_integer else np.nan)
            if name != STEP_TIME:
                variable.attrs["coordinates"] = STEP_TIME
            else:
                variable.attrs.update(calendar_time)
        f.flush()


def _create_variable(f, name, spec, dimension, fillvalue=None):
    dtype = h5py.string_dtype() if spec.dtype == "str" else spec.dtype
    variable = f.create_variable(name, spec.dimensions, dtype, fillvalue=fillvalue)
    variable.attrs["units"] = spec.units.format(dimension=dimension)
    variable.attrs["long_name"] = spec.long_name
    if "particle" in spec.dimensions and name not in COORDINATE_NAMES:
        variable.attrs["coordinates"] = " ".join(COORDINATE_NAMES[:dimension])
    return variable


_NETCDF_INTERNAL = {"DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME", "_Netcdf4Dimid",
                    "_Netcdf4Coordinates", "_NCProperties"}
"""HDF5 attributes that carry netCDF-4's own bookkeeping, not the variables' attributes."""
_PHONY_DIMENSION = "This is a netCDF dimension but not a netCDF variable."


def read_dataset(f, lazy=False, names=None):
    """The whole run file as a CF-decoded ``xarray.Dataset`` from an open h5py file ``f``
    (what ``xarray.open_dataset(path, engine="h5netcdf").load()`` gives): in memory, or
    with ``lazy`` as dask arrays over the open file (which must then stay open); ``names``:
    only these variables (and the dimension coordinates)."""
    dimension_names = {int(dataset.attrs["_Netcdf4Dimid"]): name for name, dataset in f.items()
                       if isinstance(dataset, h5py.Dataset) and "_Netcdf4Dimid" in
                       dataset.attrs and dataset.attrs.get("CLASS") == b"DIMENSION_SCALE"}
    variables = {}
    for name, dataset in f.items():
        if not isinstance(dataset, h5py.Dataset) or \
                _text(dataset.attrs.get("NAME", b"")).startswith(_PHONY_DIMENSION):
            continue
        if names is not None and name not in names and name not in dimension_names.values():
            continue
        dimensions = tuple(dimension_names[int(i)]
                           for i in dataset.attrs["_Netcdf4Coordinates"]) \
            if "_Netcdf4Coordinates" in dataset.attrs else (name,)
        if lazy and dataset.ndim and dataset.dtype.kind != "O":
            import dask.array

            values = dask.array.from_array(dataset, chunks=dataset.chunks or dataset.shape,
                                           lock=True)
            variables[name] = xr.Variable(dimensions, values, _attributes(dataset.attrs))
            continue
        values = dataset[()]
        if values.dtype.kind == "O":        # variable-length strings
            values = np.array([_text(v) for v in values.ravel()], dtype=str).reshape(
                values.shape)
        variables[name] = xr.Variable(dimensions, values, _attributes(dataset.attrs))
    return xr.decode_cf(xr.Dataset(variables, attrs=_attributes(f.attrs)))


def _attributes(attrs):
    return {key: _text(value) for key, value in attrs.items() if key not in _NETCDF_INTERNAL}


def _text(value):
    return value.decode() if isinstance(value, bytes) else value
