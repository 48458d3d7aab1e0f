"""Rock property fields of a reservoir model, and their reading from the model file.

A field describes porosity [1] or permeability [m**2] over the model box
``[lower, upper]`` (each (d,), m); ``field.sample(cloud, lower, upper)`` evaluates
it at the particles: an (N,) array of scalars, or (N, d, d) tensors for the
anisotropic permeability. A scalar permeability is isotropic (k I).

=================  ===========================================================
type               field
=================  ===========================================================
``constant``       ``value`` everywhere
``anisotropic``    (permeability) the rotated tensor R diag(k_max, k_min) R^T,
                   k_max along ``angle`` from x, counter-clockwise; in 3D
                   ``k_vertical`` (default k_min) along z
``lognormal``      exp(ln(mean) + sigma_log z): z is a standard normal random
                   field with covariance exp(-r**2 / correlation_length**2),
                   made on a regular grid over the box (independent of the
                   particles) and interpolated at the particles
``inclusion``      ``inclusion`` in the sphere |r - centre| <= radius (particles
                   of region 1 and on the interface), ``background`` elsewhere
``file``           a .npy array of cell values on a regular grid over the box
``samples``        scattered samples (x, y[, z], value) interpolated onto the
                   particles (:mod:`resim.scene.sampled_field`)
``layers``         horizontal layers along the last axis (z in 3D), listed from
                   the top down: ``thickness`` (L,) summing to the box height and
                   ``values`` (L,); a permeability's ``kv_kh`` makes the tensor
                   diag(k, k, kv_kh k) (vertical along the last axis)
=================  ===========================================================
"""

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .toml_values import (REQUIRED, check_keys, check_range, key_name, read_choice, read_integer,
                          read_quantities, read_quantity, read_text)
from .units import to_si, unit_factor

COVARIANCE_CUTOFF = 5.0
"""The random field is padded by this many correlation lengths (exp(-25) ~ 1e-11)."""

GRID_POINTS_PER_CORRELATION_LENGTH = 4
"""Default random-field grid spacing = correlation_length / this."""

MAX_GRID_NODES = 2**23
"""Largest padded random-field grid (nodes) generated."""

INTERPOLATIONS = ("linear", "nearest")


@dataclass(eq=False)
class RegularGrid:
    """Values on a regular grid over the box [lower, upper] (each (d,), m).

    values (n_1, ..., n_d); ``cell_centred`` places value i at the centre of
    cell i of n equal cells, otherwise at node i of n - 1 equal intervals
    (the nodes include the box faces).
    """

    lower: np.ndarray
    upper: np.ndarray
    values: np.ndarray
    cell_centred: bool

    def sample(self, points, interpolation="linear"):
        """(N,) values at points (N, d): multilinear or nearest; clamped at the box faces."""
        first, step = self._origin_and_step()
        counts = np.array(self.values.shape)
        fractional = np.clip((points - first) / step, 0.0, counts - 1)
        if interpolation == "nearest":
            return self.values[tuple(np.rint(fractional).astype(np.int64).T)]
        if interpolation != "linear":
            raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, got {interpolation!r}")
        return _multilinear(self.values, fractional, counts)

    def _origin_and_step(self):
        counts = np.array(self.values.shape, dtype=float)
        length = self.upper - self.lower
        if self.cell_centred:
            step = length / counts
            return self.lower + 0.5 * step, step
        return self.lower, length / np.maximum(counts - 1, 1)


@dataclass
class ConstantField:
    """The same ``value`` (SI) at every particle."""

    value: float

    def sample(self, cloud, lower, upper):
        """(N,) copies of the value."""
        return np.full(cloud.n_particles, self.value)


@dataclass
class AnisotropicField:
    """Constant rotated permeability tensor [m**2]; ``angle`` [rad] of the k_max axis from x."""

    k_max: float
    k_min: float
    angle: float
    k_vertical: float | None = None

    def tensor(self, dimension):
        """(d, d) tensor R diag(k_max, k_min[, k_vertical]) R^T, R the rotation about z."""
        cos, sin = np.cos(self.angle), np.sin(self.angle)
        rotation = np.array([[cos, -sin], [sin, cos]])
        planar = rotation @ np.diag([self.k_max, self.k_min]) @ rotation.T
        if dimension == 2:
            return planar
        tensor = np.zeros((3, 3))
        tensor[:2, :2] = planar
        tensor[2, 2] = self.k_min if self.k_vertical is None else self.k_vertical
        return tensor

    def sample(self, cloud, lower, upper):
        """(N, d, d) copies of the tensor."""
        return np.broadcast_to(self.tensor(cloud.dimension),
                               (cloud.n_particles, cloud.dimension, cloud.dimension)).copy()


@dataclass
class LognormalField:
    """Correlated log-normal field: geometric ``mean`` (SI), ``sigma_log`` = std of ln(value).

    The Gaussian covariance exp(-r**2 / correlation_length**2) [m] is realised
    from white noise of generator ``seed`` on a grid of ``grid_spacing`` [m]
    (default correlation_length / 4) over the model box, so a refined cloud
    samples the same field.
    """

    mean: float
    sigma_log: float
    correlation_length: float
    seed: int = 0
    grid_spacing: float | None = None
    interpolation: str = "linear"

    def grid_shape(self, lower, upper):
        """Node counts (d,) of the field's grid over the box."""
        spacing = self.grid_spacing or self.correlation_length / GRID_POINTS_PER_CORRELATION_LENGTH
        return np.ceil((np.asarray(upper) - np.asarray(lower)) / spacing - 1e-9).astype(int) + 1

    def grid(self, lower, upper):
        """The field's :class:`RegularGrid` of node values over the box."""
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        shape = self.grid_shape(lower, upper)
        steps = (upper - lower) / (shape - 1)
        normal = gaussian_random_field(tuple(shape), steps, self.correlation_length, self.seed)
        return RegularGrid(lower, upper, np.log(self.mean) + self.sigma_log * normal, False)

    def sample(self, cloud, lower, upper):
        """(N,) field values at the particles (ln values interpolated, then exponentiated)."""
        return np.exp(self.grid(lower, upper).sample(cloud.points, self.interpolation))


@dataclass
class InclusionField:
    """``inclusion`` value in the sphere (centre (d,) [m], radius [m]), ``background`` outside.

    Inside means region 1 or on the interface, as tagged by
    :func:`resim.meshless.generators.inclusion_lattice`.
    """

    background: float
    inclusion: float
    centre: np.ndarray
    radius: float

    def sample(self, cloud, lower, upper):
        """(N,) values; the cloud must come from :func:`resim.inclusion_lattice`."""
        inside = (cloud.region == 1) | cloud.interface
        if not inside.any():
            raise ValueError("the model has a circular inclusion but no particle of the cloud lies "
                             "in it (region 1): build the cloud with ReservoirModel.build_cloud, "
                             "which uses resim.inclusion_lattice")
        return np.where(inside, self.inclusion, self.background)


@dataclass(eq=False)
class FileField:
    """Cell values (n_1, ..., n_d) (SI) read from ``path``, on a regular grid over the box."""

    values: np.ndarray
    path: Path
    interpolation: str = "nearest"
    unit: str | None = None     # the unit the file's numbers are in (values are SI)

    def sample(self, cloud, lower, upper):
        """(N,) values at the particles."""
        grid = RegularGrid(np.asarray(lower, float), np.asarray(upper, float), self.values, True)
        return grid.sample(cloud.points, self.interpolation)


def gaussian_random_field(shape, steps, correlation_length, seed):
    """Standard normal field (shape (n_1, ..., n_d)) with covariance exp(-r**2 / l**2).

    steps (d,) grid spacings [m]; correlation_length l [m]. Circulant embedding:
    white noise on a grid padded by :data:`COVARIANCE_CUTOFF` l is filtered with
    the square root of the FFT of the periodised covariance, then cropped.
    """
    steps = np.asarray(steps, dtype=float)
    margin = np.ceil(COVARIANCE_CUTOFF * correlation_length / steps).astype(int)
    padded = tuple(int(n + m) for n, m in zip(shape, margin))
    lags = np.meshgrid(*[step * np.minimum(np.arange(m), m - np.arange(m))
                         for step, m in zip(steps, padded)], indexing="ij", sparse=True)
    covariance = np.exp(-sum(lag**2 for lag in lags) / correlation_length**2)
    spectrum = np.clip(np.fft.rfftn(covariance).real, 0.0, None)
    noise = np.random.default_rng(seed).standard_normal(padded)
    field = np.fft.irfftn(np.sqrt(spectrum) * np.fft.rfftn(noise), s=padded, axes=range(len(padded)))
    return field[tuple(slice(0, n) for n in shape)]


def padded_grid_nodes(shape, steps, correlation_length):
    """Number of nodes of the padded grid :func:`gaussian_random_field` generates."""
    margin = np.ceil(COVARIANCE_CUTOFF * correlation_length / np.asarray(steps, float))
    return int(np.prod(np.asarray(shape) + margin))


def isotropic_tensors(values, dimension):
    """(N, d, d) tensors k I of (N,) scalars k."""
    return values[:, None, None] * np.eye(dimension)


# ---------------------------------------------------------------------------- reading from TOML

POROSITY_TYPES = ("constant", "lognormal", "inclusion", "file", "samples", "layers")
PERMEABILITY_TYPES = ("constant", "anisotropic", "lognormal", "inclusion", "file", "samples",
                      "layers")
DEFAULT_FILE_UNITS = {"permeability": "mD", "dimensionless": "dimensionless"}


def read_field(spec, where, dimension, types, lower, upper, base_dir):
    """The field of a model-file entry: a number/string (constant) or a table with ``type``.

    where: dotted key (e.g. ``"rock.permeability"``); dimension: the unit
    dimension of the values; types: the allowed ``type`` names; lower, upper
    (d,) the box [m]; base_dir: folder that file paths are relative to.
    """
    if isinstance(spec, list):
        raise ValueError(f"{where}: expected a value or a table with a 'type' key, got {spec!r}")
    if not isinstance(spec, dict):
        return ConstantField(_positive_value(to_si(spec, dimension, where), where))
    kind = read_choice(spec, "type", types, where)
    reader = {"constant": _read_constant, "anisotropic": _read_anisotropic,
              "lognormal": _read_lognormal, "inclusion": _read_inclusion, "file": _read_file,
              "samples": _read_samples, "layers": _read_layers}[kind]
    return reader(spec, where, dimension, np.asarray(lower, float), np.asarray(upper, float), base_dir)


def _read_constant(spec, where, dimension, lower, upper, base_dir):
    check_keys(spec, where, {"type", "value"}, required=("value",))
    return ConstantField(_positive(spec, "value", dimension, where))


def _read_anisotropic(spec, where, dimension, lower, upper, base_dir):
    allowed = {"type", "k_max", "k_min", "angle"} | ({"k_vertical"} if len(lower) == 3 else set())
    check_keys(spec, where, allowed, required=("k_max", "k_min", "angle"))
    field = AnisotropicField(_positive(spec, "k_max", dimension, where),
                             _positive(spec, "k_min", dimension, where),
                             read_quantity(spec, "angle", "angle", where),
                             _positive(spec, "k_vertical", dimension, where, default=None))
    check_range(field.k_min, key_name(where, "k_min"), 0.0, field.k_max, lower_open=True)
    return field


def _read_lognormal(spec, where, dimension, lower, upper, base_dir):
    check_keys(spec, where, {"type", "mean", "sigma_log", "correlation_length", "seed",
                             "grid_spacing", "interpolation"},
               required=("mean", "sigma_log", "correlation_length"))
    field = LognormalField(_positive(spec, "mean", dimension, where),
                           read_quantity(spec, "sigma_log", "dimensionless", where),
                           _positive(spec, "correlation_length", "length", where),
                           read_integer(spec, "seed", where, default=0, minimum=0),
                           _positive(spec, "grid_spacing", "length", where, default=None),
                           read_choice(spec, "interpolation", INTERPOLATIONS, where, default="linear"))
    check_range(field.sigma_log, key_name(where, "sigma_log"), 0.0)
    _check_grid_size(field, where, lower, upper)
    return field


def _check_grid_size(field, where, lower, upper):
    shape = field.grid_shape(lower, upper)
    nodes = padded_grid_nodes(shape, (upper - lower) / (shape - 1), field.correlation_length)
    if nodes > MAX_GRID_NODES:
        raise ValueError(f"{key_name(where, 'grid_spacing')}: the random-field grid would have "
                         f"{nodes} nodes (limit {MAX_GRID_NODES}); give a larger grid_spacing")


def _read_inclusion(spec, where, dimension, lower, upper, base_dir):
    check_keys(spec, where, {"type", "background", "inclusion", "centre", "radius"},
               required=("background", "inclusion", "centre", "radius"))
    field = InclusionField(_positive(spec, "background", dimension, where),
                           _positive(spec, "inclusion", dimension, where),
                           read_quantities(spec, "centre", "length", where, lengths=(len(lower),)),
                           _positive(spec, "radius", "length", where))
    if np.any(field.centre - field.radius <= lower) or np.any(field.centre + field.radius >= upper):
        raise ValueError(f"{key_name(where, 'radius')}: the inclusion (centre {field.centre.tolist()}, "
                         f"radius {field.radius:g} m) must lie inside the box {lower.tolist()} - "
                         f"{upper.tolist()}")
    return field


def _read_file(spec, where, dimension, lower, upper, base_dir):
    check_keys(spec, where, {"type", "path", "unit", "interpolation"}, required=("path",))
    path = Path(base_dir) / read_text(spec, "path", where)
    unit = read_text(spec, "unit", where, default=DEFAULT_FILE_UNITS.get(dimension, "dimensionless"))
    factor = unit_factor(unit, dimension, key_name(where, "unit"))
    values = _load_grid_values(path, key_name(where, "path"), len(lower)) * factor
    if not values.min() > 0:
        raise ValueError(f"{key_name(where, 'path')}: values must be positive; the array in "
                         f"{str(path)!r} has minimum {values.min():g}")
    return FileField(values, path,
                     read_choice(spec, "interpolation", INTERPOLATIONS, where, default="nearest"),
                     unit)


def _read_layers(spec, where, dimension, lower, upper, base_dir):
    from .layered_field import read_layered_field

    return read_layered_field(spec, where, dimension, lower, upper)


def _read_samples(spec, where, dimension, lower, upper, base_dir):
    from .sampled_field import INTERPOLATIONS as SAMPLE_INTERPOLATIONS
    from .sampled_field import read_sampled_field

    check_keys(spec, where, {"type", "path", "unit", "interpolation"}, required=("path",))
    unit = read_text(spec, "unit", where, default=DEFAULT_FILE_UNITS.get(dimension, "dimensionless"))
    factor = unit_factor(unit, dimension, key_name(where, "unit"))
    return read_sampled_field(Path(base_dir) / read_text(spec, "path", where), unit, factor,
                              read_choice(spec, "interpolation", SAMPLE_INTERPOLATIONS, where,
                                          default="linear"),
                              len(lower), dimension == "permeability", key_name(where, "path"))


def _load_grid_values(path, key, dimension):
    if path.suffix != ".npy":
        raise ValueError(f"{key}: expected a .npy file, got {str(path)!r}")
    if not path.is_file():
        raise ValueError(f"{key}: file {str(path)!r} not found")
    try:
        values = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as error:
        raise ValueError(f"{key}: {str(path)!r} is not a readable .npy array of numbers "
                         f"({str(error).splitlines()[0][:120]})") from None
    if np.iscomplexobj(values):
        raise ValueError(f"{key}: the array in {str(path)!r} is complex; give real values")
    if values.ndim != dimension or not np.issubdtype(values.dtype, np.number) or \
            values.size == 0:
        raise ValueError(f"{key}: expected a non-empty {dimension}-dimensional numeric array "
                         f"over the box, got shape {values.shape} of {values.dtype}")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{key}: the array in {str(path)!r} has non-finite values")
    return np.asarray(values, dtype=float)


def _positive(spec, key, dimension, where, default=REQUIRED):
    value = read_quantity(spec, key, dimension, where, default=default)
    return value if value is default else _positive_value(value, key_name(where, key))


def _positive_value(value, key):
    return check_range(value, key, 0.0, lower_open=True)


def _multilinear(values, fractional, counts):
    """(N,) multilinear interpolation of grid values at fractional indices (N, d)."""
    base = np.clip(np.floor(fractional).astype(np.int64), 0, np.maximum(counts - 2, 0))
    weight = fractional - base
    result = np.zeros(fractional.shape[0])
    for corner in itertools.product((0, 1), repeat=fractional.shape[1]):
        corner = np.array(corner)
        corner_weight = np.prod(np.where(corner == 1, weight, 1.0 - weight), axis=1)
        index = np.minimum(base + corner, counts - 1)
        result += corner_weight * values[tuple(index.T)]
    return result


__all__ = ["RegularGrid", "ConstantField", "AnisotropicField", "LognormalField",
           "InclusionField", "FileField", "gaussian_random_field", "isotropic_tensors",
           "read_field", "POROSITY_TYPES", "PERMEABILITY_TYPES"]
