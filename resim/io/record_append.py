"""Records appended to an open run file with HDF5's own calls (h5py's low-level API).

The writer (:class:`resim.io.netcdf.TimeSeriesWriter`) reopens the file at every report so
that readers can open it between reports; going through h5netcdf there cost ~35 ms a record
at 3600 particles (it looks HDF5 groups up ~800 times a record for dimension sizes and
padding checks, more than the simulation of a small run took). :class:`RecordFile` opens
each time-extended dataset once per open and writes a record as NetCDF-4 needs it:

* every dataset that extends along ``time`` (the file's only unlimited dimension: the record
  variables, ``record_checksum`` and the ``time`` scale) is resized to the new length
  together, so the dimension's size is that of every variable (netCDF-4 readers take the
  longest variable; xarray the scale);
* then the values, the record's checksum, and its time last: until the time is written the
  record's time is the NaN fill value and the record does not count
  (:func:`resim.io.layout.complete_records`), so the next append overwrites it.

Open the file with :data:`RAW_CHUNK_CACHE` bytes of chunk cache (none): each write then goes
to the file in the order above instead of in the cache's order when the file is flushed.
"""

from dataclasses import dataclass, field

import h5py
import numpy as np

from .guard import OutputError
from .layout import check_increasing, count_complete

RAW_CHUNK_CACHE = 0
"""Bytes of HDF5's raw-data chunk cache (``rdcc_nbytes``) of a file opened to append."""


@dataclass(frozen=True)
class SeriesLayout:
    """The datasets of a run file that extend along ``time`` (its only unlimited dimension:
    the record variables, ``record_checksum`` and the ``time`` scale), each with its shape
    without ``time``; read once from the file (:meth:`of`) and kept for every append."""

    shapes: dict
    rows: dict = field(default_factory=dict, compare=False)    # shape -> memory dataspace

    @classmethod
    def of(cls, f):
        """The layout of an open h5py file."""
        return cls({name: dataset.shape[1:] for name, dataset in f.items()
                    if isinstance(dataset, h5py.Dataset) and dataset.maxshape[:1] == (None,)})

    def row_space(self, shape):
        """The memory dataspace of one record of a variable of ``shape`` (without time)."""
        if shape not in self.rows:
            self.rows[shape] = h5py.h5s.create_simple((1, *shape))
        return self.rows[shape]


class RecordFile:
    """The time series of a run file open for appending (an ``h5py.File``) with its
    :class:`SeriesLayout`; :attr:`n_complete` is the number of complete records (an
    interrupted last one is overwritten by :meth:`append`)."""

    def __init__(self, f, layout):
        self.layout = layout
        self._file = f
        self._datasets = {name: h5py.h5d.open(f.id, name.encode()) for name in layout.shapes}
        times = self._read_times()
        self.n_complete = count_complete(times)
        self._times = times[:self.n_complete]

    def append(self, time_seconds, values, checksum):
        """Write the record at ``time_seconds`` [s] (after the last complete one) with
        ``values`` (name -> array of the stored shape without ``time``) and its CRC-32
        ``checksum`` as record :attr:`n_complete`."""
        index = self.n_complete
        check_increasing(self._times, index, time_seconds)
        missing = sorted(set(values) - set(self._datasets))
        if missing:
            raise OutputError(f"{self._file.filename} has no record variables {missing} (a "
                              "file of another resim version?); nothing was written")
        for name, dataset in self._datasets.items():
            dataset.set_extent((index + 1, *self.layout.shapes[name]))
        for name, value in values.items():
            self._write_row(name, index, value)
        self._write_row("record_checksum", index, np.int64(checksum))
        self._write_row("time", index, np.float64(time_seconds))
        self._times = np.append(self._times, time_seconds)
        self.n_complete = index + 1

    def _write_row(self, name, index, value):
        shape = self.layout.shapes[name]
        space = self._datasets[name].get_space()
        space.select_hyperslab((index, *[0] * len(shape)), (1, *shape))
        row = np.ascontiguousarray(value)
        self._datasets[name].write(self.layout.row_space(shape), space, row,
                                   _memory_type(row.dtype))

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
