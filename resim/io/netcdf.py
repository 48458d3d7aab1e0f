"""NetCDF time series of a simulation, appended record by record at every report time.

File layout (HDF5-based NetCDF-4 written with h5netcdf; read with :func:`open_results` or
``xarray.open_dataset(path, engine="h5netcdf")``):

* dimensions ``time`` (unlimited), ``particle`` (N) and ``well`` (W, may be 0);
* coordinates ``time`` [s since the start of the simulation], ``x``, ``y``, ``z`` [m] on
  ``particle`` (as many as the cloud has dimensions; named by every per-particle variable's
  CF ``coordinates`` attribute) and ``well`` (names, strings). The time units are ``"s"``,
  not ``"seconds since start"``, which xarray's CF decoder rejects (its reference is no date);
* static per-particle variables from :data:`STATIC_VARIABLES` (volume, porosity, ...);
* one variable per entry of :data:`RECORD_VARIABLES`, each with ``time`` first;
* every variable carries ``units`` and ``long_name``; global attributes are strings.

Sign convention for well rates: positive = produced out of the reservoir, negative = injected
into it. Rates are surface volumes per second [m3/s]. Field rates and cumulative volumes are
positive. Counters (``pressure_solves``, ``time_steps``, ``nonlinear_iterations``) are
cumulative since the start. A record may omit variables: floats are then stored as NaN and
integers as :data:`MISSING_INTEGER`.

Crash safety: the file is opened, extended by one record, flushed and closed inside every
:meth:`TimeSeriesWriter.append`, so between appends it is a complete, closed file that any
reader can open, and a crash loses nothing already written. The record's time is written last,
so a record interrupted half-way has time NaN. HDF5 refuses to open a file for writing that the
same process holds open for reading: close xarray datasets (``with`` or ``.close()``) before
the next append; :func:`open_results` returns an in-memory copy and closes the file.
"""

import os
from dataclasses import dataclass

import h5netcdf
import h5py
import numpy as np
import xarray as xr

FORMAT_VERSION = "1"
MISSING_INTEGER = -1
"""Stored for an integer record variable that a record did not give."""

RATE_SIGN = "positive = produced out of the reservoir, negative = injected into it"
COORDINATE_NAMES = ("x", "y", "z")


@dataclass(frozen=True)
class VariableSpec:
    """How one NetCDF variable is stored: dimensions, units, long name and type."""

    dimensions: tuple
    units: str
    long_name: str
    dtype: str = "f8"

    @property
    def is_integer(self):
        return np.dtype(self.dtype).kind == "i"


def _per_particle(units, long_name, dtype="f8"):
    return VariableSpec(("time", "particle"), units, long_name, dtype)


def _per_well(units, long_name, dtype="f8"):
    return VariableSpec(("time", "well"), units, long_name, dtype)


def _scalar(units, long_name, dtype="f8"):
    return VariableSpec(("time",), units, long_name, dtype)


RECORD_VARIABLES = {
    "pressure": _per_particle("Pa", "pressure"),
    "water_saturation": _per_particle("1", "water saturation"),
    "well_water_rate": _per_well("m3/s", f"well surface water rate ({RATE_SIGN})"),
    "well_oil_rate": _per_well("m3/s", f"well surface oil rate ({RATE_SIGN})"),
    "well_bhp": _per_well("Pa", "well bottom-hole pressure"),
    "well_water_cut": _per_well("1", "well water cut (water / liquid production rate)"),
    "well_cumulative_water": _per_well("m3", f"well cumulative surface water ({RATE_SIGN})"),
    "well_cumulative_oil": _per_well("m3", f"well cumulative surface oil ({RATE_SIGN})"),
    "well_control": _per_well("1", "well control (0 rate, 1 bottom-hole pressure, 2 shut)",
                              "i4"),
    "pvi": _scalar("1", "pore volumes of water injected"),
    "water_volume_balance": _scalar("m3", "water volume balance error "
                                          "(injected + released - produced - change in place)"),
    "water_volume_balance_relative": _scalar("1", "water volume balance error / pore volume"),
    "field_oil_rate": _scalar("m3/s", "field surface oil production rate"),
    "field_water_rate": _scalar("m3/s", "field surface water production rate"),
    "field_water_cut": _scalar("1", "field water cut (water / liquid production rate)"),
    "cumulative_oil": _scalar("m3", "field cumulative surface oil production"),
    "recovery_factor": _scalar("1", "cumulative oil produced / initial oil in place"),
    "cumulative_water_injected": _scalar("m3", "field cumulative surface water injected"),
    "pressure_solves": _scalar("1", "pressure solves since the start", "i8"),
    "conservation_error": _scalar("1", "largest global imbalance of a pressure update since the "
                                       "start, over the throughput (see the global attribute "
                                       "conservation)"),
    "time_steps": _scalar("1", "time steps since the start", "i8"),
    "nonlinear_iterations": _scalar("1", "nonlinear iterations since the start", "i8"),
    "step_nonlinear_iterations": _scalar(
        "1", "nonlinear iterations of the latest pressure update", "i8"),
    "water_released": _scalar("m3", "water released by expansion and pore compaction since the "
                                    "start (compressible runs; 0 otherwise)"),
    "limiting_effect": _scalar("1", "what limited the latest transport step (codes in the "
                                    "flag_values and flag_meanings attributes)", "i4"),
}
"""Every variable a record may give, by name."""

WELL_CONTROLS = {"rate": 0, "bhp": 1, "shut": 2}
"""Codes of ``well_control``."""

STATIC_VARIABLES = {
    "volume": VariableSpec(("particle",), "m3", "particle bulk volume"),
    "pore_volume": VariableSpec(("particle",), "m3", "particle pore volume"),
    "porosity": VariableSpec(("particle",), "1", "porosity"),
    "permeability": VariableSpec(("particle",), "m2", "permeability (isotropic or trace / d)"),
    "region": VariableSpec(("particle",), "1", "material region label", "i4"),
    "initial_water_saturation": VariableSpec(("particle",), "1", "initial water saturation"),
}
"""Static per-particle arrays a writer may store, by name (volumes are m3 in 2D too: a 2D
model's particles carry its thickness)."""

TIME_SPEC = VariableSpec(("time",), "s", "time since the start of the simulation")
WELL_SPEC = VariableSpec(("well",), "", "well name", "str")


def _coordinate_spec(axis):
    return VariableSpec(("particle",), "m", f"particle {axis} position")


# ----------------------------------------------------------------------------- writer

class TimeSeriesWriter:
    """Appends one record per report time to a NetCDF file (see the module docstring).

    ``TimeSeriesWriter(path, particle_positions (N, d) [m], well_names (W,), global_attrs,
    particle_attrs, variable_attrs)`` creates the file; ``particle_attrs`` maps names of
    :data:`STATIC_VARIABLES` to (N,) arrays; ``global_attrs`` values are stored as strings;
    ``variable_attrs`` maps record variable names to more attributes (e.g. the CF
    ``flag_values`` and ``flag_meanings`` of a code). An existing file is only replaced with
    ``overwrite=True``; continue one with :meth:`reopen`.
    """

    def __init__(self, path, particle_positions, well_names, global_attrs=None,
                 particle_attrs=None, overwrite=False, variable_attrs=None):
        positions = _check_positions(particle_positions)
        names = _check_well_names(well_names)
        statics = _check_particle_attrs(particle_attrs or {}, positions.shape[0])
        attrs = _check_global_attrs(global_attrs or {})
        extra = _check_variable_attrs(variable_attrs or {})
        if os.path.exists(path) and not overwrite:
            raise FileExistsError(f"output file {path!s} exists; pass overwrite=True to replace "
                                  "it or use TimeSeriesWriter.reopen(path) to append to it")
        _create_file(path, positions, names, statics, attrs, extra)
        self._set_layout(path, positions.shape[0], len(names))

    @classmethod
    def reopen(cls, path):
        """A writer appending to the existing time series at ``path``."""
        with _open(path, "r") as f:
            _check_is_time_series(f, path)
            n_particles, n_wells = f.dimensions["particle"].size, f.dimensions["well"].size
        writer = cls.__new__(cls)
        writer._set_layout(path, n_particles, n_wells)
        return writer

    def _set_layout(self, path, n_particles, n_wells):
        self.path = path
        self.n_particles = n_particles
        self.n_wells = n_wells

    @property
    def n_records(self):
        """Complete records in the file now."""
        with _open(self.path, "r") as f:
            return _complete_records(f)

    def append(self, time_seconds, record):
        """Write one record at ``time_seconds`` [s] (> the last time) and close the file.

        ``record`` maps names of :data:`RECORD_VARIABLES` to arrays: (N,) per particle,
        (W,) per well, scalars for the field; unknown names raise ValueError.
        """
        values = _check_record(record, self.n_particles, self.n_wells)
        time_seconds = _check_time(time_seconds)
        with _open(self.path, "a") as f:
            index = _complete_records(f)  # overwrites a record interrupted half-way
            _check_increasing(f, index, time_seconds)
            f.resize_dimension("time", index + 1)
            for name, value in values.items():
                f.variables[name][index, ...] = value
            f.variables["time"][index] = time_seconds
            f.flush()


def _open(path, mode):
    """An h5netcdf file; explains the usual cause when HDF5 refuses to open it."""
    try:
        return h5netcdf.File(path, mode)
    except OSError as error:
        if mode == "r" and not os.path.exists(path):
            raise FileNotFoundError(f"no output file at {path!s}") from error
        raise OSError(f"cannot open {path!s} with mode {mode!r} ({error}); if this process "
                      "holds it open (e.g. an xarray dataset), close that first") from error


def _create_file(path, positions, names, statics, attrs, extra):
    n_particles, dimension = positions.shape
    with h5netcdf.File(path, "w") as f:
        f.dimensions = {"time": None, "particle": n_particles, "well": len(names)}
        f.attrs.update({"Conventions": "CF-1.8", "resim_output_version": FORMAT_VERSION,
                        "rate_sign_convention": RATE_SIGN, **attrs})
        time = _create_variable(f, "time", TIME_SPEC, dimension, fillvalue=np.nan)
        time.attrs["axis"] = "T"
        _create_variable(f, "well", WELL_SPEC, dimension)[:] = np.array(names, dtype=object)
        for axis, column in zip(COORDINATE_NAMES, positions.T):
            _create_variable(f, axis, _coordinate_spec(axis), dimension)[:] = column
        for name, values in statics.items():
            _create_variable(f, name, STATIC_VARIABLES[name], dimension)[:] = values
        for name, spec in RECORD_VARIABLES.items():
            variable = _create_variable(f, name, spec, dimension)
            variable.attrs.update(extra.get(name, {}))
        f.flush()


def _create_variable(f, name, spec, dimension, fillvalue=None):
    dtype = h5py.string_dtype() if spec.dtype == "str" else spec.dtype
    variable = f.create_variable(name, spec.dimensions, dtype, fillvalue=fillvalue)
    variable.attrs["units"] = spec.units.format(dimension=dimension)
    variable.attrs["long_name"] = spec.long_name
    if "particle" in spec.dimensions and name not in COORDINATE_NAMES:
        variable.attrs["coordinates"] = " ".join(COORDINATE_NAMES[:dimension])
    return variable


# ----------------------------------------------------------------------------- validation

def _check_positions(particle_positions):
    positions = np.asarray(particle_positions, dtype=float)
    if positions.ndim != 2 or not 1 <= positions.shape[1] <= 3 or positions.shape[0] == 0:
        raise ValueError(f"particle_positions must have shape (N, d) with N >= 1 and d in "
                         f"1..3; got {positions.shape}")
    if not np.isfinite(positions).all():
        raise ValueError("particle_positions must be finite")
    return positions


def _check_well_names(well_names):
    names = [str(name) for name in well_names]
    if any(not name for name in names):
        raise ValueError(f"well names must be non-empty strings; got {names}")
    if len(set(names)) != len(names):
        duplicates = sorted({name for name in names if names.count(name) > 1})
        raise ValueError(f"well names must be unique; repeated: {duplicates}")
    return names


def _check_particle_attrs(particle_attrs, n_particles):
    checked = {}
    for name, values in particle_attrs.items():
        if name not in STATIC_VARIABLES:
            raise ValueError(f"unknown particle attribute {name!r}; valid names: "
                             f"{sorted(STATIC_VARIABLES)}")
        checked[name] = _check_shape(name, values, (n_particles,), STATIC_VARIABLES[name])
    return checked


def _check_variable_attrs(variable_attrs):
    unknown = sorted(set(variable_attrs) - set(RECORD_VARIABLES))
    if unknown:
        raise ValueError(f"variable attributes for unknown record variables {unknown}; valid "
                         f"names: {sorted(RECORD_VARIABLES)}")
    return variable_attrs


def _check_global_attrs(global_attrs):
    for key in global_attrs:
        if not isinstance(key, str) or not key:
            raise ValueError(f"global attribute names must be non-empty strings; got {key!r}")
    return {key: str(value) for key, value in global_attrs.items()}


def _check_record(record, n_particles, n_wells):
    """All record variables as arrays of their stored shape; missing ones filled."""
    unknown = sorted(set(record) - set(RECORD_VARIABLES))
    if unknown:
        raise ValueError(f"unknown record variables {unknown}; valid names: "
                         f"{sorted(RECORD_VARIABLES)}")
    sizes = {"particle": (n_particles,), "well": (n_wells,), None: ()}
    values = {}
    for name, spec in RECORD_VARIABLES.items():
        shape = sizes[spec.dimensions[1] if len(spec.dimensions) > 1 else None]
        if name in record:
            values[name] = _check_shape(name, record[name], shape, spec)
        else:
            values[name] = np.full(shape, MISSING_INTEGER if spec.is_integer else np.nan)
    return values


def _check_shape(name, values, shape, spec):
    array = np.asarray(values)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}; got {array.shape}")
    if spec.is_integer:
        if not np.all(np.isfinite(array)) or not np.all(array == np.round(array)):
            raise ValueError(f"{name} must hold integers; got {array.tolist()}")
        return array.astype(spec.dtype)
    return array.astype(float)


def _check_time(time_seconds):
    time_seconds = float(time_seconds)
    if not np.isfinite(time_seconds):
        raise ValueError(f"time_seconds must be finite; got {time_seconds!r}")
    return time_seconds


def _check_increasing(f, index, time_seconds):
    if index == 0:
        return
    last = float(f.variables["time"][index - 1])
    if not time_seconds > last:
        raise ValueError(f"report times must increase: time_seconds={time_seconds!r} s is not "
                         f"after the last record's {last!r} s")


def _check_is_time_series(f, path):
    missing = [d for d in ("time", "particle", "well") if d not in f.dimensions]
    if missing or "resim_output_version" not in f.attrs:
        raise ValueError(f"{path!s} is not a resim time series (missing dimensions {missing} "
                         "or attribute resim_output_version)")


# ----------------------------------------------------------------------------- reading

def open_results(path):
    """The whole time series as an in-memory ``xarray.Dataset`` (the file is closed again)."""
    with xr.open_dataset(path, engine="h5netcdf") as dataset:
        return dataset.load()


def read_last_state(path):
    """(time [s], {name: last record's array}, number of records) for a restart.

    Record arrays have the shapes of :data:`RECORD_VARIABLES` without ``time``. Trailing
    records with a NaN time (interrupted appends) are not counted. A file without records
    gives (None, {}, 0).
    """
    with _open(path, "r") as f:
        _check_is_time_series(f, path)
        n_records = _complete_records(f)
        if n_records == 0:
            return None, {}, 0
        last = n_records - 1
        state = {name: np.asarray(f.variables[name][last, ...]) for name in RECORD_VARIABLES}
        return float(f.variables["time"][last]), state, n_records


def _complete_records(f):
    times = np.asarray(f.variables["time"][:])
    finite = np.flatnonzero(np.isfinite(times))
    return int(finite[-1]) + 1 if finite.size else 0
