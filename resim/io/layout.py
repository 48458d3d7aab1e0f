"""The layout of a resim run file: its variables, their units and shapes, and the checks of
what is written into them (see :mod:`resim.io.netcdf` for the file as a whole).

:data:`RECORD_VARIABLES` and :data:`STATIC_VARIABLES` name every variable with its
dimensions, units and long name; :func:`record_checksum` is the CRC-32 stored with each
record; the ``check_*`` functions turn a caller's arrays into what is stored, or raise
ValueError naming the variable, the shape or the value.
"""

import zlib
from dataclasses import dataclass

import numpy as np

FORMAT_VERSION = "5"
"""5: the wells' connections (dimension ``connection``: their particles, indices and rates)
and the wells' positions; 4: the per-step well series (dimension ``well_step``); 3: records
carry the state at the start of their pressure interval (interval_*)."""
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


def _per_connection(units, long_name, dtype="f8"):
    return VariableSpec(("time", "connection"), units, long_name, dtype)


def _scalar(units, long_name, dtype="f8"):
    return VariableSpec(("time",), units, long_name, dtype)


RECORD_VARIABLES = {
    "pressure": _per_particle("Pa", "pressure"),
    "water_saturation": _per_particle("1", "water saturation"),
    "well_water_rate": _per_well("m3/s", f"well surface water rate ({RATE_SIGN})"),
    "well_oil_rate": _per_well("m3/s", f"well surface oil rate ({RATE_SIGN})"),
    "well_bhp": _per_well("Pa", "well bottom-hole pressure (at its datum)"),
    "connection_rate": _per_connection("m3/s", f"connection total rate ({RATE_SIGN})"),
    "connection_water_rate": _per_connection("m3/s", f"connection water rate ({RATE_SIGN})"),
    "well_water_cut": _per_well("1", "well water cut (water / liquid production rate)"),
    "well_cumulative_water": _per_well("m3", f"well cumulative surface water ({RATE_SIGN})"),
    "well_cumulative_oil": _per_well("m3", f"well cumulative surface oil ({RATE_SIGN})"),
    "well_control": _per_well("1", "well control (0 rate, 1 bottom-hole pressure, 2 shut)",
                              "i4"),
    "pvi": _scalar("1", "pore volumes of water injected"),
    "water_volume_balance": _scalar("m3", "water volume balance error "
                                          "(injected + released - produced - change in place)"),
    "water_volume_balance_relative": _scalar("1", "water volume balance error / pore volume"),
    "field_oil_rate": _scalar("m3/s", "field surface oil production rate, net of oil "
                                             "put back (a cross-flowing producer)"),
    "field_water_rate": _scalar("m3/s", "field surface water production rate"),
    "field_water_cut": _scalar("1", "field water cut (water / liquid production rate)"),
    "cumulative_oil": _scalar("m3", "field cumulative surface oil production, net "
                                          "of oil put back"),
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
    # the state at the start of the record's pressure interval, which a restart continues from
    "interval_start_time": _scalar("s", "start of the pressure interval in force (restart)"),
    "interval_water_saturation": _per_particle(
        "1", "water saturation at the start of the pressure interval in force (restart)"),
    "interval_upwind_pressure": _per_particle(
        "Pa", "pressure whose potentials set the phase upwind directions of the interval's "
        "update (the phase-potential form; restart)"),
    "interval_well_cumulative_water": _per_well(
        "m3", "well cumulative surface water at the start of the pressure interval (restart)"),
    "interval_well_cumulative_oil": _per_well(
        "m3", "well cumulative surface oil at the start of the pressure interval (restart)"),
    "interval_well_control": _per_well(
        "1", "well control before the pressure update of the interval (restart)", "i4"),
    "interval_water_injected": _scalar("m3", "cumulative water injected at the start of the "
                                             "pressure interval (restart)"),
    "interval_water_produced": _scalar("m3", "cumulative water produced at the start of the "
                                             "pressure interval (restart)"),
    "interval_water_released": _scalar("m3", "water released at the start of the pressure "
                                             "interval (restart)"),
    "interval_cumulative_oil": _scalar("m3", "cumulative oil at the start of the pressure "
                                             "interval (restart)"),
    "interval_time_steps": _scalar("1", "time steps at the start of the pressure interval "
                                        "(restart)", "i8"),
    "interval_pressure_solves": _scalar("1", "pressure solves at the start of the pressure "
                                             "interval (restart)", "i8"),
    "interval_nonlinear_iterations": _scalar("1", "nonlinear iterations at the start of the "
                                                  "pressure interval (restart)", "i8"),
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

WELL_STATIC_VARIABLES = {
    **{f"well_{axis}": VariableSpec(("well",), "m", f"well {axis} position (the top of a 3D "
                                    "well's completion)") for axis in COORDINATE_NAMES},
}
"""Static per-well arrays (d of them: the coordinates of the model)."""

CONNECTION_VARIABLES = {
    "connection_well": VariableSpec(("connection",), "1", "index of the connection's well "
                                    "(along the well dimension)", "i4"),
    "connection_particle": VariableSpec(("connection",), "1", "the connected particle", "i8"),
    "connection_index": VariableSpec(("connection",), "m3", "well index of the connection "
                                     "(a 2D group well's: its share of the group index)"),
    "connection_length": VariableSpec(("connection",), "m", "length of the completion in the "
                                      "particle (a 2D well's: the model thickness)"),
}
"""Static per-connection arrays: every well's connections, well after well."""

TIME_SPEC = VariableSpec(("time",), "s", "time since the start of the simulation")
CHECKSUM_SPEC = VariableSpec(("time",), "1", "CRC-32 of the record's values (see "
                             "resim.io.netcdf.record_checksum)", "i8")
WELL_SPEC = VariableSpec(("well",), "", "well name", "str")


def coordinate_spec(axis):
    return VariableSpec(("particle",), "m", f"particle {axis} position")


def record_checksum(time_seconds, values):
    """CRC-32 of a record: its time and its values (the stored dtypes) in the order of
    :data:`RECORD_VARIABLES`."""
    checksum = zlib.crc32(np.float64(time_seconds).tobytes())
    for name, spec in RECORD_VARIABLES.items():
        array = np.ascontiguousarray(np.asarray(values[name]).astype(spec.dtype))
        checksum = zlib.crc32(array.tobytes(), checksum)
    return checksum


# ----------------------------------------------------------------------------- validation

def check_positions(particle_positions):
    positions = np.asarray(particle_positions, dtype=float)
    if positions.ndim != 2 or not 1 <= positions.shape[1] <= 3 or positions.shape[0] == 0:
        raise ValueError(f"particle_positions must have shape (N, d) with N >= 1 and d in "
                         f"1..3; got {positions.shape}")
    if not np.isfinite(positions).all():
        raise ValueError("particle_positions must be finite")
    return positions


def check_well_tables(well_statics, connections, n_wells, n_particles):
    """The per-well and per-connection static arrays (name -> array) checked: known names,
    (W,) and (C,) shapes, connections pointing at existing wells and particles."""
    well_statics, connections = dict(well_statics or {}), dict(connections or {})
    for table, known in ((well_statics, WELL_STATIC_VARIABLES),
                         (connections, CONNECTION_VARIABLES)):
        unknown = sorted(set(table) - set(known))
        if unknown:
            raise ValueError(f"unknown static variables {unknown}; valid names: {sorted(known)}")
    for name, values in well_statics.items():
        well_statics[name] = check_shape(name, values, (n_wells,), WELL_STATIC_VARIABLES[name])
    sizes = {np.asarray(values).shape for values in connections.values()}
    if len(sizes) > 1 or any(len(size) != 1 for size in sizes):
        raise ValueError(f"connection arrays must share one shape (C,); got {sorted(sizes)}")
    count = sizes.pop()[0] if sizes else 0
    for name, values in connections.items():
        connections[name] = check_shape(name, values, (count,), CONNECTION_VARIABLES[name])
    if count and set(CONNECTION_VARIABLES) - set(connections):
        raise ValueError(f"connection arrays missing: {sorted(set(CONNECTION_VARIABLES) - set(connections))}")
    if count and not (np.all((connections["connection_well"] >= 0) &
                             (connections["connection_well"] < n_wells)) and
                      np.all((connections["connection_particle"] >= 0) &
                             (connections["connection_particle"] < n_particles))):
        raise ValueError("connection_well and connection_particle must index the file's wells "
                         f"(0 .. {n_wells - 1}) and particles (0 .. {n_particles - 1})")
    return well_statics, connections, count


def check_well_names(well_names):
    names = [str(name) for name in well_names]
    if any(not name for name in names):
        raise ValueError(f"well names must be non-empty strings; got {names}")
    if len(set(names)) != len(names):
        duplicates = sorted({name for name in names if names.count(name) > 1})
        raise ValueError(f"well names must be unique; repeated: {duplicates}")
    return names


def check_particle_attrs(particle_attrs, n_particles):
    checked = {}
    for name, values in particle_attrs.items():
        if name not in STATIC_VARIABLES:
            raise ValueError(f"unknown particle attribute {name!r}; valid names: "
                             f"{sorted(STATIC_VARIABLES)}")
        checked[name] = check_shape(name, values, (n_particles,), STATIC_VARIABLES[name])
    return checked


def dimension_sizes(f):
    """(particles, wells, connections) of an open run file (no connections before version 5)."""
    sizes = {name: f.dimensions[name].size for name in ("particle", "well", "connection")
             if name in f.dimensions}
    return sizes["particle"], sizes["well"], sizes.get("connection", 0)


def record_bytes(n_particles, n_wells, n_connections):
    """Bytes of one record (its values, time and checksum)."""
    sizes = {"particle": n_particles, "well": n_wells, "connection": n_connections}
    return 8 * (len(RECORD_VARIABLES) + 2 + sum(sizes.get(spec.dimensions[-1], 0)
                                                for spec in RECORD_VARIABLES.values()))


def check_variable_attrs(variable_attrs):
    unknown = sorted(set(variable_attrs) - set(RECORD_VARIABLES))
    if unknown:
        raise ValueError(f"variable attributes for unknown record variables {unknown}; valid "
                         f"names: {sorted(RECORD_VARIABLES)}")
    return variable_attrs


def check_global_attrs(global_attrs):
    for key in global_attrs:
        if not isinstance(key, str) or not key:
            raise ValueError(f"global attribute names must be non-empty strings; got {key!r}")
    return {key: str(value) for key, value in global_attrs.items()}


def check_record(record, n_particles, n_wells, n_connections=0):
    """All record variables as arrays of their stored shape; missing ones filled."""
    unknown = sorted(set(record) - set(RECORD_VARIABLES))
    if unknown:
        raise ValueError(f"unknown record variables {unknown}; valid names: "
                         f"{sorted(RECORD_VARIABLES)}")
    sizes = {"particle": (n_particles,), "well": (n_wells,), "connection": (n_connections,),
             None: ()}
    values = {}
    for name, spec in RECORD_VARIABLES.items():
        shape = sizes[spec.dimensions[1] if len(spec.dimensions) > 1 else None]
        if name in record:
            values[name] = check_shape(name, record[name], shape, spec)
        else:
            values[name] = np.full(shape, MISSING_INTEGER if spec.is_integer else np.nan)
    return values


def check_shape(name, values, shape, spec):
    array = np.asarray(values)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}; got {array.shape}")
    if spec.is_integer:
        if not np.all(np.isfinite(array)) or not np.all(array == np.round(array)):
            raise ValueError(f"{name} must hold integers; got {array.tolist()}")
        return array.astype(spec.dtype)
    return array.astype(float)


def check_time(time_seconds):
    time_seconds = float(time_seconds)
    if not np.isfinite(time_seconds):
        raise ValueError(f"time_seconds must be finite; got {time_seconds!r}")
    return time_seconds


def check_increasing(times, index, time_seconds):
    """times: the stored times (an array or a file's ``time`` variable) of records
    0 .. index - 1."""
    if index == 0:
        return
    last = float(times[index - 1])
    if not time_seconds > last:
        raise ValueError(f"report times must increase: time_seconds={time_seconds!r} s is not "
                         f"after the last record's {last!r} s")


def check_is_time_series(f, path):
    missing = [d for d in ("time", "particle", "well") if d not in f.dimensions]
    if missing or "resim_output_version" not in f.attrs:
        raise ValueError(f"{path!s} is not a resim time series (missing dimensions {missing} "
                         "or attribute resim_output_version)")


def complete_records(f):
    """Records of an open file (h5netcdf or h5py) up to its last with a finite time."""
    return count_complete(f["time"][:])


def count_complete(times):
    """Records up to the last finite one of the stored ``times``: a record whose time is
    NaN (the fill value) was interrupted before its time was written."""
    finite = np.flatnonzero(np.isfinite(np.asarray(times)))
    return int(finite[-1]) + 1 if finite.size else 0
