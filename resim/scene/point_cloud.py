"""The user's own particles: points (and per-point rock) from a file or from arrays.

``[particles] file = "points.csv"`` (or ``.npy``) replaces the generated lattice by the
file's points. A CSV file has a header row naming its columns (case-insensitive), a
``.npy`` file is a structured array with those field names or a plain (N, d) array of
coordinates:

===========================================  =================================================
columns                                      meaning
===========================================  =================================================
``x``, ``y`` (2D model), ``z`` (3D model)    coordinates [m], inside the model box
``porosity``                                 per-point porosity (else the model's field)
``permeability``                             per-point scalar permeability, or the diagonal
                                             ``kx, ky[, kz]``, or the full symmetric tensor
                                             ``kxx, kxy, kyy`` (2D) / ``kxx, kxy, kxz, kyy,
                                             kyz, kzz`` (3D); in ``permeability_unit``
                                             (default mD); else the model's field
``volume``                                   the point's bulk volume [m**d: m2 in a 2D model,
                                             times its thickness; m3 in 3D]; else the
                                             operator's (the conservative scheme's Voronoi
                                             cell of the point in the model box)
===========================================  =================================================

Python builds the same from arrays with :meth:`PointData.from_arrays` and
``case.particles = Particles(points=PointData...)``. Every problem is a ValueError naming
the file (or array), the column and the row: a missing or unknown column, a value that is
not a finite number, a point outside the model box, two points at the same place, a
porosity outside (0, 1], a permeability that is not positive definite, a volume that is
not positive, fewer than d + 1 points.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..meshless.cloud import build_cloud
from ..meshless.generators import estimated_spacing, shepard_volumes
from .memory import check_memory
from .toml_values import check_range

AXES = ("x", "y", "z")
TENSOR_COLUMNS = {2: ("kxx", "kxy", "kyy"), 3: ("kxx", "kxy", "kxz", "kyy", "kyz", "kzz")}
DUPLICATE_TOLERANCE = 1e-9
"""Points closer than this fraction of the box's diagonal are the same point."""


@dataclass(eq=False)
class PointData:
    """Particles and their own rock, SI: points (N, d) [m]; porosity (N,) or None;
    permeability (N, d, d) [m**2] or None; volumes (N,) [m**d] or None; path of the file
    they came from (None for arrays) and the file's permeability unit."""

    points: np.ndarray
    porosity: np.ndarray | None = None
    permeability: np.ndarray | None = None
    volumes: np.ndarray | None = None
    path: Path | None = None
    permeability_unit: str = "mD"
    axis_scale: np.ndarray | None = None      # (d,) the metric's scale per axis (grids)
    local_spacing: np.ndarray | None = None   # (N,) each point's spacing in that metric
    cell_index: np.ndarray | None = None      # (N, 3) a grid cell's (i, j, k), zero-based

    @classmethod
    def from_arrays(cls, points, porosity=None, permeability=None, volumes=None):
        """PointData of arrays: points (N, d) [m]; porosity (N,); permeability (N,) scalar,
        (N, d) diagonal or (N, d, d) tensors [m**2]; volumes (N,) [m**d]."""
        points = _finite(np.asarray(points, dtype=float), "points")
        if points.ndim != 2 or points.shape[1] not in (2, 3):
            raise ValueError(f"points: expected shape (N, 2) or (N, 3), got {points.shape}")
        n, d = points.shape
        data = cls(points)
        if porosity is not None:
            data.porosity = _finite(_shaped(porosity, (n,), "porosity"), "porosity")
        if permeability is not None:
            data.permeability = tensors(_finite(np.asarray(permeability, float), "permeability"),
                                        d, "permeability")
        if volumes is not None:
            data.volumes = _finite(_shaped(volumes, (n,), "volumes"), "volumes")
        return data

    @property
    def n_points(self):
        return self.points.shape[0]

    def validate(self, lower, upper, where):
        """Raise ValueError naming ``where`` (the file or key) and the row of a bad point."""
        n, d = self.points.shape
        if d != len(lower):
            raise ValueError(f"{where}: the points have {d} coordinates but the model is "
                             f"{len(lower)}D")
        if n < d + 1:
            raise ValueError(f"{where}: {n} points; a {d}D cloud needs at least {d + 1}")
        outside = np.any((self.points < lower) | (self.points > upper), axis=1)
        if outside.any():
            row = int(np.flatnonzero(outside)[0])
            raise ValueError(f"{where}: point {row} at {self.points[row].tolist()} m is outside "
                             f"the model box {list(lower)} - {list(upper)} m "
                             f"({int(outside.sum())} points outside)")
        _check_duplicates(self.points, np.linalg.norm(np.asarray(upper) - lower), where)
        if self.porosity is not None:
            bad = ~((self.porosity > 0) & (self.porosity <= 1))
            if bad.any():
                row = int(np.flatnonzero(bad)[0])
                raise ValueError(f"{where}: porosity {self.porosity[row]:g} at point {row} is "
                                 "outside (0, 1]")
        if self.volumes is not None and not np.all(self.volumes > 0):
            row = int(np.flatnonzero(~(self.volumes > 0))[0])
            raise ValueError(f"{where}: volume {self.volumes[row]:g} at point {row} is not "
                             "positive")
        if self.permeability is not None:
            smallest = np.linalg.eigvalsh(self.permeability)[:, 0]
            if not np.all(smallest > 0):
                row = int(np.argmin(smallest))
                raise ValueError(f"{where}: the permeability at point {row} is not positive "
                                 f"definite (smallest eigenvalue {smallest[row]:g} m^2)")


def read_points_file(path, dimension, permeability_factor, where):
    """:class:`PointData` of a CSV or .npy points file (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{where}: file {str(path)!r} not found")
    columns = _columns(path, dimension, where)
    names = set(columns)
    axes = AXES[:dimension]
    missing = [axis for axis in axes if axis not in names]
    if missing:
        raise ValueError(f"{where}: {path.name} has no column {missing[0]!r}; a {dimension}D "
                         f"model needs {', '.join(axes)} (columns found: "
                         f"{', '.join(sorted(names))})")
    allowed = set(axes) | {"porosity", "permeability", "volume", *(f"k{a}" for a in axes),
                           *TENSOR_COLUMNS[dimension]}
    unknown = sorted(names - allowed)
    if unknown:
        raise ValueError(f"{where}: {path.name} has an unknown column {unknown[0]!r}; valid "
                         f"columns: {', '.join(sorted(allowed))}")
    data = PointData(np.column_stack([columns[a] for a in axes]), path=path)
    data.porosity = columns.get("porosity")
    data.volumes = columns.get("volume")
    data.permeability = _file_permeability(columns, dimension, where, path.name)
    if data.permeability is not None:
        data.permeability = data.permeability * permeability_factor
    return data


def tensors(values, dimension, where):
    """(N, d, d) tensors of scalar (N,), diagonal (N, d) or full (N, d, d) values."""
    if values.ndim == 1:
        return values[:, None, None] * np.eye(dimension)
    if values.ndim == 2 and values.shape[1] == dimension:
        return values[:, :, None] * np.eye(dimension)
    if values.ndim == 3 and values.shape[1:] == (dimension, dimension):
        if not np.allclose(values, np.swapaxes(values, 1, 2), rtol=1e-12, atol=0):
            raise ValueError(f"{where}: the tensors must be symmetric")
        return values
    raise ValueError(f"{where}: expected (N,) scalars, (N, {dimension}) diagonals or "
                     f"(N, {dimension}, {dimension}) tensors, got shape {values.shape}")


def _columns(path, dimension, where):
    """{lower-case column name: (N,) floats} of the file; every value checked finite."""
    if path.suffix == ".npy":
        try:
            array = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as error:
            raise ValueError(f"{where}: {path} is not a readable .npy array "
                             f"({str(error).splitlines()[0][:120]})") from None
        if array.dtype.names:
            raw = {name.lower(): np.asarray(array[name], dtype=float) for name in array.dtype.names}
        elif array.ndim == 2 and array.shape[1] == dimension:
            raw = {axis: np.asarray(array[:, k], dtype=float)
                   for k, axis in enumerate(AXES[:dimension])}
        else:
            raise ValueError(f"{where}: {path.name} holds an array of shape {array.shape}; "
                             f"give a structured array with named fields or an (N, "
                             f"{dimension}) array of coordinates")
    elif path.suffix == ".csv":
        import pandas as pd

        try:
            table = pd.read_csv(path, skipinitialspace=True)
        except (ValueError, OSError, pd.errors.ParserError) as error:
            raise ValueError(f"{where}: {path} is not a readable CSV table ({error})") from None
        raw = {}
        for name in table.columns:
            column = pd.to_numeric(table[name], errors="coerce").to_numpy(dtype=float)
            text = table[name].astype(str).to_numpy()
            bad = np.flatnonzero(np.isnan(column) & (np.char.lower(text.astype(str)) != "nan"))
            if bad.size:
                raise ValueError(f"{where}: {path.name} row {int(bad[0])} column {name!r}: "
                                 f"{text[bad[0]]!r} is not a number")
            raw[str(name).strip().lower()] = column
    else:
        raise ValueError(f"{where}: expected a .csv or .npy file, got {path.name!r}")
    for name, values in raw.items():
        _finite(values, f"{path.name} column {name!r}", where)
    return raw


def _file_permeability(columns, dimension, where, name):
    axes = AXES[:dimension]
    given = [key for key in ("permeability",) if key in columns]
    diagonal = [f"k{a}" for a in axes]
    full = TENSOR_COLUMNS[dimension]
    kinds = [bool(given), any(k in columns for k in diagonal if k not in full),
             any(k in columns for k in full if k not in diagonal)]
    if sum(kinds) > 1:
        raise ValueError(f"{where}: {name} gives permeability in more than one form; give "
                         f"either 'permeability', or {', '.join(diagonal)}, or "
                         f"{', '.join(full)}")
    if given:
        return tensors(columns["permeability"], dimension, f"{where}: {name}")
    if kinds[1] or all(k in columns for k in diagonal):
        missing = [k for k in diagonal if k not in columns]
        if missing:
            raise ValueError(f"{where}: {name} gives a diagonal permeability without "
                             f"{missing[0]!r} (needs {', '.join(diagonal)})")
        return tensors(np.column_stack([columns[k] for k in diagonal]), dimension, where)
    if kinds[2]:
        missing = [k for k in full if k not in columns]
        if missing:
            raise ValueError(f"{where}: {name} gives a full permeability tensor without "
                             f"{missing[0]!r} (needs {', '.join(full)})")
        n = len(columns[full[0]])
        tensor = np.empty((n, dimension, dimension))
        upper = [(i, j) for i in range(dimension) for j in range(i, dimension)]
        for key, (i, j) in zip(full, upper):
            tensor[:, i, j] = tensor[:, j, i] = columns[key]
        return tensor
    return None


def _check_duplicates(points, diagonal, where):
    pairs = cKDTree(points).query_pairs(DUPLICATE_TOLERANCE * diagonal, output_type="ndarray")
    if len(pairs):
        first, second = sorted(int(k) for k in pairs[0])
        raise ValueError(f"{where}: points {first} and {second} are at the same place "
                         f"{points[first].tolist()} m ({len(pairs)} such pairs); every "
                         "particle needs its own position")


def _shaped(values, shape, where):
    array = np.asarray(values, dtype=float)
    if array.shape != shape:
        raise ValueError(f"{where}: expected shape {shape}, got {array.shape}")
    return array


def _finite(values, what, where=None):
    bad = ~np.isfinite(values)
    if bad.any():
        row = int(np.flatnonzero(bad.reshape(len(values), -1).any(axis=1))[0])
        prefix = f"{where}: " if where else ""
        raise ValueError(f"{prefix}{what}: row {row} is not a finite number "
                         f"({int(bad.reshape(len(values), -1).any(axis=1).sum())} rows in all)")
    return values


def check_own_points(model, particles, where="particles"):
    """Raise ValueError naming the file (or ``where``) for the user's own points that do not
    fit the model: outside its box, duplicated, bad rock values, too many for the memory."""
    points = particles.points
    source = str(points.path) if points.path is not None else f"{where}.points"
    points.validate(model.geometry.lower, model.geometry.upper, source)
    if model.inclusion is not None:
        raise ValueError(f"{where}.file: a model with an inclusion shapes its own cloud "
                         "(resim.inclusion_lattice); the user's points need another field")
    if particles.spacing is not None:
        check_range(particles.spacing, f"{where}.spacing", 0.0, lower_open=True)
    check_range(particles.smoothing, f"{where}.smoothing", 0.0, lower_open=True)
    if particles.max_memory is not None:
        check_range(particles.max_memory, f"{where}.max_memory", 0.0, lower_open=True)
    check_memory(model, particles, where)


def point_cloud(particles, lower, upper):
    """The :class:`resim.Cloud` of the user's own points over the model box [lower, upper]
    (the conservative scheme's cells fill the box); volumes: the points' own, else the
    Shepard estimate of the kernel schemes."""
    points = particles.points
    provisional = np.ones(points.n_points) if points.volumes is None else points.volumes
    if points.local_spacing is not None:
        spacing = particles.spacing or float(points.local_spacing.min())
        cloud = build_cloud(points.points, provisional, spacing, particles.smoothing,
                            lower=lower, upper=upper, axis_scale=points.axis_scale,
                            local_spacing=points.local_spacing)
    else:
        spacing = particles.spacing or estimated_spacing(points.points, points.volumes)
        cloud = build_cloud(points.points, provisional, spacing, particles.smoothing,
                            lower=lower, upper=upper)
    return cloud if points.volumes is not None else cloud.with_volumes(shepard_volumes(cloud))


__all__ = ["PointData", "read_points_file", "tensors", "check_own_points", "point_cloud"]
