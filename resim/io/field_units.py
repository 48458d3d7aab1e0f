"""A run's output in oilfield units: the same dataset with rates in bbl/day, volumes in bbl,
pressures in psia, lengths in ft, permeability in mD and times in days.

resim computes and stores in SI (a run file stays SI: its restart reads it back). ``resim run
--units field`` also writes ``<output>_field.nc``, made by :func:`to_field_units`: every
variable whose ``units`` attribute is one of :data:`FIELD_UNITS` is converted and its
attribute renamed; dimensionless ones and codes are unchanged; the global attribute
``units_system`` says which units are used. Factors (:mod:`resim.constants`): bbl = 42 US
gal = 0.158987294928 m^3 (STB: resim's fluids have no formation volume factor, so a surface
barrel is a reservoir barrel), ft = 0.3048 m, psi = 6894.757 Pa (absolute), mD =
9.869233e-16 m^2, day = 86400 s.
"""

from ..constants import BARREL, FOOT, MILLIDARCY, PSI, SECONDS_PER_DAY

FIELD_UNITS = {
    "m3/s": ("bbl/day", SECONDS_PER_DAY / BARREL),
    "m3": ("bbl", 1.0 / BARREL),
    "Pa": ("psia", 1.0 / PSI),
    "m": ("ft", 1.0 / FOOT),
    "m2": ("mD", 1.0 / MILLIDARCY),
    "s": ("day", 1.0 / SECONDS_PER_DAY),
}
"""SI units attribute -> (field units attribute, factor: field value = factor * SI value)."""

UNITS_SYSTEM = "field (bbl = 42 US gal, psia, ft, mD, day)"


def to_field_units(dataset):
    """A copy of a run's Dataset in oilfield units (see the module docstring)."""
    converted = dataset.copy(deep=True)
    coordinates, data = {}, {}
    for name, variable in dataset.variables.items():
        spec = FIELD_UNITS.get(variable.attrs.get("units"))
        if spec is None:
            continue
        unit, factor = spec
        entry = (variable.dims, variable.values * factor, {**variable.attrs, "units": unit})
        (coordinates if name in dataset.coords else data)[name] = entry
    converted = converted.assign_coords(coordinates).assign(data)
    converted.attrs = {**dataset.attrs, "units_system": UNITS_SYSTEM}
    return converted


def field_path(output):
    """``<output>_field.nc`` beside a run file."""
    from pathlib import Path

    output = Path(output)
    return output.with_name(f"{output.stem}_field{output.suffix or '.nc'}")


def write_field_units(output, overwrite=False):
    """Write the run file ``output`` in oilfield units to :func:`field_path`; returns the
    path. An existing file there is replaced only if it is such a file of resim (or with
    ``overwrite``); anything else raises :class:`resim.io.guard.OutputError`."""
    import xarray as xr

    from .guard import OutputError
    from .netcdf import open_results

    target = field_path(output)
    if target.exists() and not overwrite:
        try:
            with xr.open_dataset(target, engine="h5netcdf") as existing:
                ours = str(existing.attrs.get("units_system", "")).startswith("field") and \
                    "resim_output_version" in existing.attrs
        except Exception:
            ours = False
        if not ours:
            raise OutputError(f"{target} exists and is not a field-units copy of a resim run; "
                              "resim never replaces a file that is not its own (remove it, or "
                              "pass --overwrite)")
    to_field_units(open_results(output)).to_netcdf(target, engine="h5netcdf")
    return target


__all__ = ["FIELD_UNITS", "UNITS_SYSTEM", "to_field_units", "field_path", "write_field_units"]
