"""A run's NetCDF time series as files ParaView (or any VTK viewer) opens: the particles and
the wells at every report time.

:func:`export` writes one of two formats (``run`` stands for the output's stem):

* ``"vtu"`` (the default): ``run.pvd``, the particles' time series, and ``run_wells.pvd``,
  the wells', each a ParaView collection of one VTK XML ``.vtu`` file per report time in
  ``run_vtu/``. ParaView and VTK read both with their own built-in readers (PVD is
  ParaView's collection format), a step is one self-contained file, and the wells' names
  are a VTK string array ParaView can label points with.
* ``"xdmf"``: ``run.xdmf`` and ``run_wells.xdmf``, XDMF 3 temporal collections whose
  arrays are in one HDF5 file ``run.h5``; XDMF has no string arrays, so a well is named by
  its ``well_number`` in the order of the ``well_names`` Information element.

Particles are VTK vertex cells at (x, y, z) [m] (z = 0, and y = 0, for 2D and 1D clouds).
Point data, SI with the unit in the name: ``pressure_Pa``, ``water_saturation``,
``oil_saturation`` (1 - S_w), and the static arrays the file stores (``porosity``,
``permeability_m2``, ``volume_m3``, ``pore_volume_m3``, ``region``,
``initial_water_saturation``). Wells are one vertex per well at its position
(:mod:`resim.io.run_info`; a well whose position neither the file nor its scene gives is
left out and reported) with ``well_number``, ``injector`` (1, 0 producer, -1 unknown), rates
[m3/s] (positive produced, negative injected, as in the NetCDF), ``bhp_Pa``, ``water_cut``,
cumulative volumes [m3] and ``control`` (0 rate, 1 BHP, 2 shut). Times are days since the
start. Variables the exporter does not know are ignored.

Existing files are replaced only if an earlier ``resim export`` wrote them (each carries
:data:`MARKER`); any other file in the way is refused, and so is an output equal to the run
file (:func:`resim.io.guard.check_output_path`).
"""

import os
import re
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import xarray as xr

from . import time_axis
from .guard import check_output_path
from .layout import COORDINATE_NAMES
from .netcdf import describe, open_results
from .run_info import INJECTOR, PRODUCER, well_sites
from .xdmf import write_xdmf

MARKER = "resim export"
"""Written into every exported file; a file without it is never overwritten."""
FORMATS = {"vtu": ".pvd", "xdmf": ".xdmf"}
"""Format -> suffix of the file to open."""

RECORD_FIELDS = {"pressure": "pressure_Pa", "water_saturation": "water_saturation"}
STATIC_FIELDS = {"porosity": "porosity", "permeability": "permeability_m2",
                 "volume": "volume_m3", "pore_volume": "pore_volume_m3", "region": "region",
                 "initial_water_saturation": "initial_water_saturation"}
WELL_FIELDS = {"well_water_rate": "water_rate_m3_per_s", "well_oil_rate": "oil_rate_m3_per_s",
               "well_bhp": "bhp_Pa", "well_water_cut": "water_cut",
               "well_cumulative_water": "cumulative_water_m3",
               "well_cumulative_oil": "cumulative_oil_m3", "well_control": "control"}
"""NetCDF variable -> exported point-data name (values unchanged)."""


@dataclass(frozen=True)
class Exported:
    """What :func:`export` wrote: ``opens`` (the particles' file to open in ParaView),
    ``wells`` (the wells' file, None without placed wells), every file written, and the
    names of the wells left out for want of a position."""

    opens: Path
    wells: Path | None
    files: tuple
    unplaced_wells: tuple


def export(dataset_or_path, output, format="vtu"):
    """Write the run ``dataset_or_path`` (a NetCDF path or an ``xarray.Dataset`` of the
    resim layout) to ``output`` (ending in .pvd for "vtu", .xdmf for "xdmf"); returns an
    :class:`Exported`. ValueError names the problem: not a resim run, no records, an
    unknown format, a wrong suffix, a file in the way that an export did not write."""
    if format not in FORMATS:
        raise ValueError(f"format {format!r} is unknown; valid formats: {', '.join(FORMATS)}")
    output = Path(output)
    if output.suffix != FORMATS[format]:
        raise ValueError(f"output {output}: a {format} export is opened through a "
                         f"{FORMATS[format]} file; name it e.g. {output.with_suffix(FORMATS[format])}")
    source = None if isinstance(dataset_or_path, xr.Dataset) else Path(dataset_or_path)
    dataset = _run_dataset(dataset_or_path)
    frames = _frames(dataset)
    writer = _write_vtu if format == "vtu" else _write_xdmf
    planned = _planned_files(output, format, frames.n_records)
    for path in planned:
        if path.parent.exists() or path.parent == output.parent:   # not a new vtu directory
            check_output_path(path, inputs=(source,))
        _check_ours(path)
    wells_path = output.with_name(f"{output.stem}_wells{output.suffix}")
    files = writer(output, wells_path, frames)
    _remove_stale(output, format, files)
    return Exported(output, wells_path if frames.well_points is not None else None,
                    tuple(files), frames.unplaced)


# ----------------------------------------------------------------------------- reading

def _run_dataset(dataset_or_path):
    if isinstance(dataset_or_path, xr.Dataset):
        dataset = dataset_or_path
        where = "the dataset"
        missing = [d for d in ("time", "particle") if d not in dataset.sizes]
        if missing or "resim_output_version" not in dataset.attrs:
            raise ValueError(f"{where} is not a resim run (missing dimensions {missing} or "
                             "attribute resim_output_version)")
    else:
        path = Path(dataset_or_path)
        try:
            describe(path)
        except (OSError, ValueError) as error:
            raise ValueError(f"{path} is not a resim run file: {error}") from None
        dataset = open_results(path)
        where = str(path)
    complete = np.isfinite(time_axis.seconds(dataset))
    if not complete.any():
        raise ValueError(f"{where} holds no records to export")
    return dataset.isel(time=np.flatnonzero(complete))


@dataclass(frozen=True)
class _Frames:
    """The exported arrays: times [d] (T,), particle points (N, 3), static fields, per-time
    fields (name -> (T, N)), well points (W', 3) or None, well names, per-time well fields
    (name -> (T, W')), static well fields and the unplaced well names."""

    days: np.ndarray
    points: np.ndarray
    static: dict
    fields: dict
    well_points: np.ndarray | None
    well_names: list
    well_fields: dict
    well_static: dict
    unplaced: tuple

    @property
    def n_records(self):
        return self.days.size


def _frames(dataset):
    points = _points3d([dataset[axis].values for axis in COORDINATE_NAMES
                        if axis in dataset.variables], dataset.sizes["particle"])
    static = {name: dataset[variable].values for variable, name in STATIC_FIELDS.items()
              if variable in dataset and dataset[variable].dims == ("particle",)}
    fields = {name: dataset[variable].values for variable, name in RECORD_FIELDS.items()
              if variable in dataset and dataset[variable].dims == ("time", "particle")}
    if "water_saturation" in fields:
        fields["oil_saturation"] = 1.0 - fields["water_saturation"]
    sites = well_sites(dataset)
    placed = [index for index, site in enumerate(sites) if site.position is not None]
    unplaced = tuple(site.name for site in sites if site.position is None)
    well_points = None
    if placed:
        well_points = _points3d(np.array([sites[i].position for i in placed]).T, len(placed))
    well_fields = {name: dataset[variable].values[:, placed]
                   for variable, name in WELL_FIELDS.items()
                   if variable in dataset and dataset[variable].dims == ("time", "well")}
    codes = {INJECTOR: 1, PRODUCER: 0, None: -1}
    well_static = {"well_number": np.array(placed, dtype=np.int32),
                   "injector": np.array([codes[sites[i].kind] for i in placed], dtype=np.int32)}
    return _Frames(time_axis.days(dataset), points, static, fields,
                   well_points, [sites[i].name for i in placed], well_fields, well_static,
                   unplaced)


def _points3d(columns, count):
    """(count, 3) points from 1-3 coordinate columns, missing axes zero."""
    points = np.zeros((count, 3))
    for axis, column in enumerate(columns):
        points[:, axis] = column
    return points


# ----------------------------------------------------------------------------- ownership

def _planned_files(output, format, n_records):
    wells = output.with_name(f"{output.stem}_wells{output.suffix}")
    if format == "xdmf":
        return [output, wells, output.with_suffix(".h5")]
    directory = _vtu_directory(output)
    if directory.exists() and not directory.is_dir():
        raise ValueError(f"{directory} exists and is not a directory; resim export needs that "
                         "name for the .vtu files: move it or choose another output")
    steps = [directory / f"{kind}_{k:04d}.vtu" for kind in ("particles", "wells")
             for k in range(n_records)]
    return [output, wells, *steps]


def _vtu_directory(output):
    return output.with_name(f"{output.stem}_vtu")


def _check_ours(path):
    """ValueError unless ``path`` is absent or a file an export wrote."""
    if path.exists() and not _is_ours(path):
        raise ValueError(f"{path} exists and was not written by resim export; it is never "
                         "overwritten: move it or choose another output (-o)")


def _is_ours(path):
    if path.suffix == ".h5":
        import h5py
        try:
            with h5py.File(path, "r") as f:
                return f.attrs.get("written_by") == MARKER
        except OSError:
            return False
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    return MARKER.encode() in head


def _remove_stale(output, format, written):
    """Step files of an earlier, longer export to the same output (ours only)."""
    if format != "vtu":
        return
    keep = {Path(path) for path in written}
    pattern = re.compile(r"(particles|wells)_\d{4,}\.vtu")
    for path in _vtu_directory(output).iterdir():
        if path not in keep and pattern.fullmatch(path.name) and _is_ours(path):
            path.unlink()


# ----------------------------------------------------------------------------- writers

def _write_vtu(output, wells_path, frames):
    directory = _vtu_directory(output)
    directory.mkdir(exist_ok=True)
    files, steps, well_steps = [], [], []
    for k, day in enumerate(frames.days):
        path = directory / f"particles_{k:04d}.vtu"
        _write_particles_vtu(path, frames, k)
        files.append(path)
        steps.append((day, path))
        if frames.well_points is not None:
            well_path = directory / f"wells_{k:04d}.vtu"
            _write_wells_vtu(well_path, frames, k)
            files.append(well_path)
            well_steps.append((day, well_path))
    _write_pvd(output, steps, "particles")
    files.insert(0, output)
    if well_steps:
        _write_pvd(wells_path, well_steps, "wells")
        files.insert(1, wells_path)
    return files


def _write_particles_vtu(path, frames, k):
    """The particles at record k with meshio (binary, zlib), the marker comment added after
    the XML declaration."""
    import meshio

    cells = [("vertex", np.arange(frames.points.shape[0]).reshape(-1, 1))]
    data = {**frames.static, **{name: values[k] for name, values in frames.fields.items()}}
    temporary = path.with_name(path.name + ".tmp")
    meshio.write(temporary, meshio.Mesh(frames.points, cells, point_data=data),
                 file_format="vtu")
    declaration, _, rest = temporary.read_bytes().partition(b"\n")
    comment = f"<!-- {MARKER}: the particles of a resim run at t = {float(frames.days[k])!r} day -->"
    temporary.write_bytes(declaration + b"\n" + comment.encode() + b"\n" + rest)
    os.replace(temporary, path)


def _write_wells_vtu(path, frames, k):
    """The wells at record k: ASCII VTK XML (meshio cannot write the names' string array);
    floats are written with repr, so they read back exactly."""
    n_wells = frames.well_points.shape[0]
    arrays = {**frames.well_static, **{name: values[k] for name, values in
                                       frames.well_fields.items()}}
    point_data = [_string_array("well_name", frames.well_names)]
    point_data += [_data_array(name, values) for name, values in arrays.items()]
    text = f"""<?xml version="1.0"?>
<!-- {MARKER}: the wells of a resim run at t = {float(frames.days[k])!r} day -->
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian">
  <UnstructuredGrid>
    <Piece NumberOfPoints="{n_wells}" NumberOfCells="{n_wells}">
      <Points>
{_data_array("Points", frames.well_points, components=3)}
      </Points>
      <Cells>
{_data_array("connectivity", np.arange(n_wells, dtype=np.int64))}
{_data_array("offsets", np.arange(1, n_wells + 1, dtype=np.int64))}
{_data_array("types", np.ones(n_wells, dtype=np.uint8))}
      </Cells>
      <PointData>
{chr(10).join(point_data)}
      </PointData>
    </Piece>
  </UnstructuredGrid>
</VTKFile>
"""
    path.write_text(text)


VTK_TYPES = {"f": "Float64", "i": "Int64", "u": "UInt8"}


def _data_array(name, values, components=None):
    values = np.asarray(values)
    kind = VTK_TYPES[values.dtype.kind]
    values = values.astype({"Float64": np.float64, "Int64": np.int64, "UInt8": np.uint8}[kind])
    text = " ".join(repr(float(v)) if kind == "Float64" else str(int(v)) for v in values.ravel())
    extra = f' NumberOfComponents="{components}"' if components else ""
    return (f'        <DataArray type="{kind}" Name={quoteattr(name)}{extra} format="ascii">'
            f"{text}</DataArray>")


def _string_array(name, strings):
    """A VTK string array in ASCII: each string's bytes as numbers, each ended by a 0."""
    codes = " ".join(" ".join([*(str(b) for b in s.encode()), "0"]) for s in strings)
    return f'        <Array type="String" Name={quoteattr(name)} format="ascii">{codes}</Array>'


def _write_pvd(path, steps, what):
    lines = "\n".join(f'    <DataSet timestep="{float(day)!r}" part="0" '
                      f'file={quoteattr(os.path.relpath(file, path.parent))}/>'
                      for day, file in steps)
    _replace(path, f"""<?xml version="1.0"?>
<!-- {MARKER}: the {what} of a resim run; timestep = days since the start -->
<VTKFile type="Collection" version="0.1">
  <Collection>
{lines}
  </Collection>
</VTKFile>
""")


def _write_xdmf(output, wells_path, frames):
    well_arrays = None
    if frames.well_points is not None:
        well_arrays = (frames.well_points, frames.well_names, frames.well_static,
                       frames.well_fields)
    return write_xdmf(output, wells_path, frames.days, (frames.points, frames.static,
                      frames.fields), well_arrays, MARKER)


def _replace(path, text):
    """Write ``text`` to ``path`` through a temporary file renamed over it."""
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)

