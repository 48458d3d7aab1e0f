"""NetCDF time series of a simulation, appended record by record at every report time.

File layout (HDF5-based NetCDF-4 written with h5netcdf; read with :func:`open_results` or
``xarray.open_dataset(path, engine="h5netcdf")``):

* dimensions ``time`` (unlimited), ``particle`` (N) and ``well`` (W, may be 0);
* coordinates ``time`` [s since the start of the simulation], ``x``, ``y``, ``z`` [m] on
  ``particle`` (as many as the cloud has dimensions; named by every per-particle variable's
  CF ``coordinates`` attribute) and ``well`` (names, strings). The time units are ``"s"``,
  not ``"seconds since start"``, which xarray's CF decoder rejects (its reference is no date);
  a run with a start date has CF time instead, ``"seconds since 2027-01-01 00:00:00"``
  (calendar ``proleptic_gregorian``, on ``time`` and ``step_time``; the global attribute
  ``start_date``), which xarray decodes to datetimes; the stored values are the same seconds
  (:mod:`resim.io.time_axis` reads either as seconds);
* static per-particle variables from :data:`STATIC_VARIABLES` (volume, porosity, ...);
* one variable per entry of :data:`RECORD_VARIABLES`, each with ``time`` first;
* the per-step well series (:mod:`resim.io.well_series`): one row per transport step on the
  unlimited dimension ``well_step`` (``step_time`` [s], ``step_pvi``, ``well_step_*`` per
  well), written with the report that follows the steps;
* every variable carries ``units`` and ``long_name``; global attributes are strings.

Sign convention for well rates: positive = produced out of the reservoir, negative = injected
into it. Rates are surface volumes per second [m3/s]. Field rates and cumulative volumes are
positive, except the field oil rate and cumulative oil when a producer cross-flows oil back
into the reservoir (they are net of it). Counters (``pressure_solves``, ``time_steps``, ``nonlinear_iterations``) are
cumulative since the start. A record may omit variables: floats are then stored as NaN and
integers as :data:`MISSING_INTEGER`.

Crash safety: the file is opened, extended, flushed and closed at every write, so between
writes it is a complete, closed file that any reader can open, and a crash (even ``kill
-9``) loses nothing already written. A writer writes at every append, or (``write_every``
> 0, as ``resim.run`` does: :data:`WRITE_EVERY`) keeps the records in memory and writes them
together once that many seconds have passed since its last write (and at the end): a crash
then loses at most the records of those seconds, which a restart computes again. Writes go
to HDF5 directly
(:mod:`resim.io.record_append`: every time-extended dataset resized together, so the
unlimited ``time`` dimension has one size for every reader); h5netcdf creates the file and
reads it. The record's time is written last,
so a record interrupted half-way has time NaN and is not counted; each record carries a
CRC-32 of its values (``record_checksum``), so a record damaged on disk (e.g. zero-filled by
a full filesystem) is recognised. Before an append, the room on disk is checked
(:func:`resim.io.guard.check_room`): an HDF5 write that fails half way can damage the
metadata of the whole file, so a full disk is refused before anything is written.

Readers: HDF5 locks a file while it is open, so a reader that holds the file open (an open
``xarray`` dataset) makes an append wait; the writer retries with back-off, then buffers the
records in memory and writes them at a later report once the file is free; at the run's end
it waits :data:`READER_WAIT` s, then writes them without HDF5's lock (the reader keeps the
view it opened and sees them when it reopens), so a reader never stops a run or loses a
record. To read a live
run, open, read and close (``with xr.open_dataset(...) as ds: ds.load()``) or use
:func:`open_results`, which returns an in-memory copy and closes the file.

Run status: the global attributes ``run_status`` ("running", "complete", "stopped: ...",
"failed: ...") and ``run_fingerprint`` (a JSON map of the run's parts to hashes, from the
simulator) tell a restart whether the file is the same case and whether it has ended.
"""

import logging
import os
import time as clock
from dataclasses import dataclass

import h5netcdf
import h5py
import numpy as np
import xarray as xr

from .file_errors import FileBusy, cause, is_lock_error, writing
from .guard import FileIdentity, OutputError, check_room
from .layout import (CHECKSUM_SPEC, COORDINATE_NAMES, FORMAT_VERSION, MISSING_INTEGER,
                     RATE_SIGN, RECORD_VARIABLES, STATIC_VARIABLES, TIME_SPEC, WELL_CONTROLS,
                     WELL_SPEC, VariableSpec, check_global_attrs, check_is_time_series,
                     check_particle_attrs, check_positions, check_record, check_time,
                     check_variable_attrs, check_well_names, check_well_tables,
                     complete_records, dimension_sizes, record_bytes, record_checksum)
from .record_append import (RAW_CHUNK_CACHE, RecordFile, SeriesLayout, create_file,
                            read_dataset)
from .well_series import STEP_TIME, STEP_VARIABLES, check_rows, rows_after

log = logging.getLogger("resim")

WRITE_EVERY = 2.0
"""[s] wall time a run's records wait in memory before they are written together (the first
at once): one open of the file per write instead of one per report."""
PENDING_BYTES = 64 << 20
"""Records waiting in memory beyond this many bytes are written at once."""


RETRY_DELAYS = (0.05, 0.1, 0.2, 0.4, 0.8)
"""Back-off [s] of an append that finds the file held open by another process."""
READER_WAIT = 10.0
"""Wait [s] at the end of a run for a reader to release the file; after it the records are
written without HDF5's lock (the reader keeps its own view and sees them when it reopens)."""
STATUS_RUNNING = "running"
STATUS_COMPLETE = "complete"

__all__ = ["CHECKSUM_SPEC", "COORDINATE_NAMES", "FORMAT_VERSION", "MISSING_INTEGER",
           "RATE_SIGN", "RECORD_VARIABLES", "STATIC_VARIABLES", "TIME_SPEC", "WELL_CONTROLS",
           "WELL_SPEC", "VariableSpec", "TimeSeriesWriter", "RunFileInfo", "describe",
           "open_results", "read_last_state", "record_checksum", "set_attributes"]

class TimeSeriesWriter:
    """Appends one record per report time to a NetCDF file (see the module docstring).

    ``TimeSeriesWriter(path, particle_positions (N, d) [m], well_names (W,), global_attrs,
    particle_attrs, variable_attrs)`` creates the file; ``particle_attrs`` maps names of
    :data:`STATIC_VARIABLES` to (N,) arrays; ``global_attrs`` values are stored as strings;
    ``variable_attrs`` maps record variable names to more attributes (e.g. the CF
    ``flag_values`` and ``flag_meanings`` of a code). An existing file is only replaced with
    ``overwrite=True``; continue one with :meth:`reopen`. Whether a path may be written at
    all is the caller's decision (:mod:`resim.io.guard`). ``write_every`` [s]: how long
    appended records may wait in memory (0: each is written at once; see the module
    docstring). ``time_units``: CF units of ``time`` and ``step_time`` ("seconds since
    2027-01-01 00:00:00", calendar proleptic_gregorian: xarray decodes them to datetimes;
    the stored values are seconds since the start either way), default "s". ``well_statics``,
    ``connections``: names of the layout's well and connection tables to (W,), (C,) arrays.

    Errors of the file system (no room, the file deleted or replaced, permission, damage)
    raise :class:`resim.io.guard.OutputError`, never pass silently; a reader holding the
    file only delays records (:attr:`pending`), written by a later :meth:`append` or by
    :meth:`close`.
    """

    def __init__(self, path, particle_positions, well_names, global_attrs=None,
                 particle_attrs=None, overwrite=False, variable_attrs=None, write_every=0.0,
                 time_units=None, well_statics=None, connections=None):
        positions = check_positions(particle_positions)
        names = check_well_names(well_names)
        statics = check_particle_attrs(particle_attrs or {}, positions.shape[0])
        well_statics, connections, n_connections = check_well_tables(well_statics, connections,
                                                                     len(names), len(positions))
        attrs = check_global_attrs(global_attrs or {})
        extra = check_variable_attrs(variable_attrs or {})
        if os.path.exists(path) and not overwrite:
            raise FileExistsError(f"output file {path!s} exists; pass overwrite=True to replace "
                                  "it or use TimeSeriesWriter.reopen(path) to append to it")
        check_room(path, positions.nbytes + sum(np.asarray(v).nbytes for v in statics.values()))
        with writing(path, "creating"):
            create_file(path, positions, names, statics,
                        {"resim_output_version": FORMAT_VERSION, "run_status": STATUS_RUNNING,
                         **attrs}, extra, time_units, well_statics, connections)
        self._set_layout(path, positions.shape[0], len(names), 0, 0, write_every, n_connections)

    @classmethod
    def reopen(cls, path, steps_after=None, write_every=0.0):
        """A writer appending to the existing time series at ``path``; steps_after [s]: the
        per-step rows after this time are cut at the next write (a restart from it writes
        them again; None: every complete row is kept)."""
        with _open(path, "r") as f:
            check_is_time_series(f, path)
            n_particles, n_wells, n_connections = dimension_sizes(f)
            n_records = complete_records(f)
            times = f.variables[STEP_TIME][:] if STEP_TIME in f.variables else np.zeros(0)
        n_steps = rows_after(times, np.inf if steps_after is None else steps_after)
        writer = cls.__new__(cls)
        writer._set_layout(path, n_particles, n_wells, n_records, n_steps, write_every, n_connections)
        return writer

    def _set_layout(self, path, n_particles, n_wells, n_records, n_steps, write_every,
                    n_connections=0):
        self.path = path
        self.n_particles = n_particles
        self.n_wells = n_wells
        self.n_connections = n_connections
        self.written = n_records
        self.steps_written = n_steps
        self.write_every = float(write_every)
        self.pending = []
        self.last_time = None
        self._last_write = -np.inf
        self._busy = False          # the last write found the file held by a reader
        self._layout = None         # the file's time-extended datasets, read at a write
        self._identity = FileIdentity.of(path)
        self._record_bytes = record_bytes(n_particles, n_wells, n_connections)

    @property
    def n_records(self):
        """Complete records in the file now."""
        with _open(self.path, "r") as f:
            return complete_records(f)

    def append(self, time_seconds, record, steps=None):
        """Append one record at ``time_seconds`` [s] (> the last time), written at once or
        within ``write_every`` s (the file is closed after every write).

        ``record`` maps names of :data:`RECORD_VARIABLES` to arrays: (N,) per particle,
        (W,) per well, scalars for the field; unknown names raise ValueError. ``steps``: the
        per-step well rows since the last record (name -> (S,) or (S, W) arrays of
        :data:`resim.io.well_series.STEP_VARIABLES`), or None. While another process holds
        the file open the record waits in :attr:`pending`.
        """
        values = check_record(record, self.n_particles, self.n_wells, self.n_connections)
        time_seconds = check_time(time_seconds)
        if steps is not None:
            steps = check_rows(steps, self.n_wells)
        if self.last_time is not None and not time_seconds > self.last_time:
            raise ValueError(f"report times must increase: time_seconds={time_seconds!r} s is "
                             f"not after the last record's {self.last_time!r} s")
        self.pending.append((time_seconds, values, steps))
        self.last_time = time_seconds
        waited = clock.monotonic() - self._last_write
        if waited >= self.write_every or self._pending_bytes() > PENDING_BYTES:
            self.flush(delays=() if self._busy else RETRY_DELAYS)

    def flush(self, delays=RETRY_DELAYS):
        """Write the pending records; True when none is left. ``delays`` [s]: the back-off
        while another process holds the file (then the records stay pending)."""
        if not self.pending:
            return True
        for delay in (*delays, None):
            try:
                self._write_pending()
                self._busy = False
                return True
            except FileBusy as busy:
                self._busy = True
                if delay is None:
                    log.warning("output %s is held open by another process (%s); %d record(s) "
                                "kept in memory until it is free", self.path, busy,
                                len(self.pending))
                    return False
                clock.sleep(delay)

    def close(self, wait=READER_WAIT, force=True):
        """Write what is pending, waiting up to ``wait`` [s] for a reader to release the
        file, then (``force``) without HDF5's lock; raises :class:`OutputError` if records
        could not be written."""
        if not self.pending:
            return
        deadline = clock.monotonic() + wait
        delay = RETRY_DELAYS[0]
        if not self.flush(delays=()):
            log.warning("waiting up to %.0f s for the process holding %s to close it", wait,
                        self.path)
        while self.pending and clock.monotonic() < deadline:
            clock.sleep(min(delay, max(deadline - clock.monotonic(), 0.0)))
            delay = min(2 * delay, 2.0)
            self.flush(delays=())
        if self.pending and force:
            log.warning("output %s is still open in another process: writing %d record(s) "
                        "without HDF5's file lock (the reader sees them when it reopens the "
                        "file)", self.path, len(self.pending))
            self._write_pending(locking=False)
        if self.pending:
            first, last = self.pending[0][0], self.pending[-1][0]
            raise OutputError(f"output {self.path} stayed open in another process for {wait:.0f} "
                              f"s: {len(self.pending)} record(s) from t = {first:.6g} s to "
                              f"{last:.6g} s were not written ({self.written} records are in "
                              "the file); close the reader and continue with --restart")

    def _pending_bytes(self):
        return sum(self._record_bytes + (0 if steps is None else
                                         sum(a.nbytes for a in steps.values()))
                   for _, _, steps in self.pending)

    def _write_pending(self, locking=True):
        """Write every pending record (and its step rows) in one open of the file."""
        self._identity.check(self.path, f"{self.written} records")
        check_room(self.path, self._pending_bytes())
        records = [(time_seconds, values, record_checksum(time_seconds, values))
                   for time_seconds, values, _ in self.pending]
        blocks = [steps for _, _, steps in self.pending if steps is not None]
        steps = {name: np.concatenate([block[name] for block in blocks])
                 for name in STEP_VARIABLES} if blocks else None
        with writing(self.path, f"record {self.written}"), \
                _open(self.path, "a", locking, raw=True) as f:
            if self._layout is None:
                self._layout = SeriesLayout.of(f)
            series = RecordFile(f, self._layout)    # an interrupted record is overwritten
            series.append_batch(records, steps, self.steps_written)
            f.flush()
        self.pending = []
        self.written = series.n_complete
        self.steps_written += 0 if steps is None else len(steps[STEP_TIME])
        self._last_write = clock.monotonic()
        self._identity = FileIdentity.of(self.path)


def set_attributes(path, delays=RETRY_DELAYS, **attrs):
    """Set global attributes (strings) of a run file, retrying while a reader holds it, then
    without HDF5's lock (the reader keeps its view)."""
    for delay in (*delays, None):
        try:
            with writing(path, "its attributes"), _open(path, "a", locking=delay is not None) \
                    as f:
                f.attrs.update({key: str(value) for key, value in attrs.items()})
            return True
        except FileBusy:
            clock.sleep(delay)


def _open(path, mode, locking=True, raw=False):
    """An h5netcdf file (``raw``: the h5py file under it), with the usual causes named when
    it cannot be opened (locking False: without HDF5's file lock)."""
    if mode == "r" and not os.path.exists(path):
        raise FileNotFoundError(f"no output file at {path!s}")
    if mode != "r" and not os.path.exists(path):
        raise OutputError(f"output {path!s} does not exist (deleted?)")
    if mode != "r" and not os.access(path, os.W_OK):
        raise OutputError(f"output {path!s} is not writable (permissions); make it writable or "
                          "choose another output")
    try:
        options = {} if locking else {"locking": False}
        if raw:
            return h5py.File(path, mode, rdcc_nbytes=RAW_CHUNK_CACHE, **options)
        return h5netcdf.File(path, mode, **options)
    except OSError as error:
        if is_lock_error(error):
            if mode == "r":
                raise OutputError(f"cannot open {path!s}: another process is writing it; try "
                                  "again in a moment") from error
            raise FileBusy(str(error).split("(")[0].strip()) from None
        if not h5py.is_hdf5(path):
            raise OutputError(f"{path!s} is not a NetCDF-4/HDF5 file (or it is truncated)"
                              ) from None
        raise OutputError(f"cannot open {path!s} with mode {mode!r}: {cause(error)}; the file "
                          "may be damaged") from error


# ----------------------------------------------------------------------------- reading

def open_results(path):
    """The whole time series as an in-memory ``xarray.Dataset`` (the file is closed again):
    what ``xarray.open_dataset(path, engine="h5netcdf").load()`` gives, read with h5py
    (:func:`resim.io.record_append.read_dataset`, 25 times faster)."""
    with _open(path, "r", raw=True) as f:
        if str(f.attrs.get("resim_output_version", "")) == FORMAT_VERSION:
            return read_dataset(f)
    # older files: a run without wells had its `well` variable extended with the records
    with xr.open_dataset(path, engine="h5netcdf") as dataset:
        return dataset.load()


@dataclass(frozen=True)
class RunFileInfo:
    """What a run file says of itself: its format version, ``run_status``, the parsed
    ``run_fingerprint`` (dict, or None in files written before it existed), dimensions,
    complete records and the last record's time [s] (None without records)."""

    version: str
    status: str | None
    fingerprint: dict | None
    n_particles: int
    n_wells: int
    n_records: int
    last_time: float | None


def describe(path):
    """The :class:`RunFileInfo` of the run file at ``path``; FileNotFoundError,
    :class:`OutputError` (not NetCDF, truncated, damaged) or ValueError (not a resim time
    series) with the reason otherwise."""
    import json

    with _open(path, "r") as f:
        check_is_time_series(f, path)
        n_records = complete_records(f)
        last = float(f.variables["time"][n_records - 1]) if n_records else None
        text = f.attrs.get("run_fingerprint")
        try:
            fingerprint = json.loads(text) if text is not None else None
        except ValueError:
            raise OutputError(f"{path!s}: its run_fingerprint attribute is not valid JSON; the "
                              "file is damaged") from None
        return RunFileInfo(str(f.attrs["resim_output_version"]), f.attrs.get("run_status"),
                           fingerprint, f.dimensions["particle"].size,
                           f.dimensions["well"].size, n_records, last)


def read_last_state(path):
    """(time [s], {name: last record's array}, number of records) for a restart.

    Record arrays have the shapes of :data:`RECORD_VARIABLES` without ``time``. Trailing
    records with a NaN time (interrupted appends) are not counted. A file without records
    gives (None, {}, 0). A last record whose values do not match its ``record_checksum``
    raises :class:`OutputError`.
    """
    with _open(path, "r") as f:
        check_is_time_series(f, path)
        n_records = complete_records(f)
        if n_records == 0:
            return None, {}, 0
        last = n_records - 1
        try:
            state = {name: np.asarray(f.variables[name][last, ...]) for name in RECORD_VARIABLES}
            time_seconds = float(f.variables["time"][last])
            stored = (int(f.variables["record_checksum"][last])
                      if "record_checksum" in f.variables else None)
        except (OSError, RuntimeError, KeyError) as error:
            raise OutputError(f"record {last} of {path!s} cannot be read ({cause(error)}): the "
                              "file is damaged") from error
        if stored is not None and stored != record_checksum(time_seconds, state):
            raise OutputError(f"record {last} (t = {time_seconds:.6g} s) of {path!s} is damaged: "
                              "its values do not match their checksum (e.g. zero-filled by a "
                              "full disk)")
        return time_seconds, state, n_records


