"""A property field from scattered samples: values measured at points, interpolated.

``{type = "samples", path = "perm_samples.csv", unit = "mD", interpolation = "linear"}``:
a CSV (header ``x, y[, z], value``) or ``.npy`` (structured, same names) of samples
anywhere in the model box, in ``unit`` (default mD for permeability, 1 for porosity).
Between samples the value is interpolated linearly on their Delaunay triangulation
(``scipy.interpolate.LinearNDInterpolator``) — in its logarithm for permeability, so that
halfway between 10 and 1000 mD lies their geometric mean, 100 mD — or taken from the
nearest sample (``interpolation = "nearest"``); outside the samples' convex hull, the
nearest sample's value. At least d + 1 samples not all on one line (plane in 3D).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator

from .point_cloud import AXES, _columns

INTERPOLATIONS = ("linear", "nearest")


@dataclass(eq=False)
class SampledField:
    """Samples at points (M, d) [m] with values (M,) (SI); ``logarithmic``: interpolate
    ln(value) (permeability); ``unit``: the file's unit."""

    points: np.ndarray
    values: np.ndarray
    path: Path
    unit: str
    interpolation: str = "linear"
    logarithmic: bool = False

    def sample(self, cloud, lower, upper):
        """(N,) values at the particles."""
        values = np.log(self.values) if self.logarithmic else self.values
        nearest = NearestNDInterpolator(self.points, values)(cloud.points)
        if self.interpolation == "linear":
            linear = LinearNDInterpolator(self.points, values)(cloud.points)
            nearest = np.where(np.isfinite(linear), linear, nearest)
        return np.exp(nearest) if self.logarithmic else nearest


def read_sampled_field(path, unit, factor, interpolation, dimension_count, logarithmic, where):
    """The :class:`SampledField` of a samples file; ValueError naming ``where`` and the row."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{where}: file {str(path)!r} not found")
    columns = _columns(path, dimension_count, where)
    needed = [*AXES[:dimension_count], "value"]
    missing = [name for name in needed if name not in columns]
    if missing:
        raise ValueError(f"{where}: {path.name} has no column {missing[0]!r}; a samples file "
                         f"has the columns {', '.join(needed)}")
    unknown = sorted(set(columns) - set(needed))
    if unknown:
        raise ValueError(f"{where}: {path.name} has an unknown column {unknown[0]!r}; valid "
                         f"columns: {', '.join(needed)}")
    points = np.column_stack([columns[a] for a in AXES[:dimension_count]])
    values = columns["value"] * factor
    if not np.all(values > 0):
        row = int(np.flatnonzero(~(values > 0))[0])
        raise ValueError(f"{where}: {path.name} row {row}: value {values[row]:g} is not "
                         "positive")
    if points.shape[0] < dimension_count + 1 or \
            np.linalg.matrix_rank(points - points.mean(axis=0)) < dimension_count:
        raise ValueError(f"{where}: {path.name} has {points.shape[0]} samples that do not "
                         f"span the {dimension_count}D box (all on one line or plane); give "
                         f"at least {dimension_count + 1} samples around the model")
    return SampledField(points, values, path, unit, interpolation, logarithmic)


__all__ = ["SampledField", "read_sampled_field", "INTERPOLATIONS"]
