"""The reservoir model: box geometry and rock property fields, read from a model TOML file.

A model file has two tables (values SI numbers or strings with units)::

    [geometry]
    lower = ["0 m", "0 m"]        # 2 or 3 coordinates
    upper = ["600 m", "600 m"]
    thickness = "10 m"            # 2D only (default 1 m)

    [rock]
    porosity = 0.2                # or a field table, e.g. {type = "lognormal", ...}
    [rock.permeability]
    type = "constant"             # constant | anisotropic | lognormal | inclusion | file
    value = "300 mD"

(field types: :mod:`resim.scene.property_fields`). :meth:`ReservoirModel.build_cloud`
makes the particle cloud of a :class:`Particles` recipe and
:meth:`ReservoirModel.rock` evaluates the fields at its particles as a :class:`Rock`.
"""

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..meshless.generators import (DEFAULT_SMOOTHING_RATIO, inclusion_lattice, lattice,
                                   perturbed_lattice)
from .memory import (MEMORY_BASE, MEMORY_PER_PARTICLE, MEMORY_SHARE, check_memory,  # noqa: F401
                     machine_memory, particle_count)
from .grid_deck import grid_cloud, read_grid_deck
from .point_cloud import PointData, check_own_points, point_cloud
from .units import unit_factor
from .property_fields import (PERMEABILITY_TYPES, POROSITY_TYPES, ConstantField, InclusionField,
                              isotropic_tensors, read_field)
from .toml_values import (check_keys, check_range, read_quantities, read_quantity, read_table,
                          read_text)

LAYOUTS = ("cell", "vertex")
DEFAULT_THICKNESS = 1.0
"""Thickness [m] of a 2D model that gives none."""


@dataclass(frozen=True, eq=False)
class Rock:
    """Rock properties at the particles of a cloud.

    porosity (N,) [1]; permeability (N, d, d) [m**2], symmetric positive
    definite (2x2 for a 2D model); thickness [m] of a 2D model (1.0 in 3D,
    where volumes are already m**3).
    """

    porosity: np.ndarray
    permeability: np.ndarray
    thickness: float
    volumes: np.ndarray | None = None   # (N,) [m**d] the particles' own, from a points file

    def bulk_volumes(self, volumes):
        """(N,) bulk volumes [m**3] of particle volumes (N,) [m**d] (the operator's), times
        the thickness in 2D; the particles' own volumes instead when they came with them."""
        return (volumes if self.volumes is None else self.volumes) * self.thickness

    def pore_volumes(self, volumes):
        """(N,) pore volumes porosity * bulk volume [m**3] of particle volumes (N,) [m**d]."""
        return self.porosity * self.bulk_volumes(volumes)


MAX_THICKNESS = 1e4
"""Largest 2D model thickness [m] accepted (10 km; beyond it the value is a units mistake)."""

MAX_PERMEABILITY = 1e-6
"""Largest permeability [m^2] accepted (about 1e6 D; beyond it the value is a units mistake)."""


@dataclass
class Geometry:
    """The model box [lower, upper] (each (d,), m, d = 2 or 3) and the 2D thickness [m]."""

    lower: np.ndarray
    upper: np.ndarray
    thickness: float = DEFAULT_THICKNESS

    @property
    def dimension(self):
        return self.lower.shape[0]

    @property
    def lengths(self):
        """(d,) box side lengths [m]."""
        return self.upper - self.lower

    def contains(self, point):
        """True if the (d,) point lies in the closed box."""
        return bool(np.all(point >= self.lower) and np.all(point <= self.upper))

    def validate(self, where="geometry"):
        """Raise ValueError naming the key of a box that is not finite or not ordered, or a
        thickness outside (0, MAX_THICKNESS]."""
        lower, upper = np.asarray(self.lower, dtype=float), np.asarray(self.upper, dtype=float)
        if lower.shape != upper.shape or lower.ndim != 1 or lower.size not in (2, 3):
            raise ValueError(f"{where}: lower and upper must have 2 or 3 coordinates each; got "
                             f"{lower.tolist()} and {upper.tolist()}")
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and
                np.all(upper > lower)):
            raise ValueError(f"{where}.upper: {upper.tolist()} must be finite and exceed lower "
                             f"{lower.tolist()} on every axis")
        check_range(self.thickness, f"{where}.thickness", 0.0, MAX_THICKNESS, lower_open=True)


@dataclass
class Particles:
    """Recipe of the particle cloud.

    spacing dx [m]; jitter: interior offsets up to jitter*dx (0 = regular
    lattice); smoothing: c = h/dx; layout "cell" (points at cell centres) or
    "vertex" (points on the box boundary too); seed of the jitter. ``points``: the user's
    own particles (:class:`resim.scene.point_cloud.PointData`, from ``[particles] file``
    or arrays) instead of a lattice; spacing is then the nominal spacing of the kernel
    schemes (None: estimated, :func:`resim.meshless.generators.estimated_spacing`).
    """

    spacing: float | None = None
    jitter: float = 0.0
    smoothing: float = DEFAULT_SMOOTHING_RATIO
    layout: str = "cell"
    seed: int = 0
    max_memory: float | None = None     # [bytes] allowed for the run (None: MEMORY_SHARE of RAM)
    points: object = None               # PointData of the user's particles, or None


@dataclass
class ReservoirModel:
    """Geometry and rock property fields (see :mod:`resim.scene.property_fields`)."""

    geometry: Geometry
    porosity: object
    permeability: object
    path: Path | None = None
    text: str = field(default="", repr=False)
    description: str = ""
    grid: object = None        # GridCells of a corner-point deck: its cells are the particles

    @property
    def dimension(self):
        return self.geometry.dimension

    @property
    def inclusion(self):
        """The :class:`InclusionField` that shapes the cloud, or None."""
        for candidate in (self.permeability, self.porosity):
            if isinstance(candidate, InclusionField):
                return candidate
        return None

    def build_cloud(self, particles):
        """The :class:`resim.Cloud` of a :class:`Particles` recipe over the model box.

        A model with an inclusion gets :func:`resim.inclusion_lattice` (vertex
        layout, particles on the circle); otherwise a lattice, jittered if asked.
        """
        check_particles(self, particles)
        lower, upper = self.geometry.lower, self.geometry.upper
        if particles.points is not None:
            return point_cloud(particles, lower, upper)
        if self.grid is not None:
            return grid_cloud(self.grid, particles, lower, upper)
        inclusion = self.inclusion
        if inclusion is not None:
            return inclusion_lattice(lower, upper, particles.spacing, inclusion.centre,
                                     inclusion.radius, jitter=particles.jitter, seed=particles.seed,
                                     smoothing_ratio=particles.smoothing)
        if particles.jitter > 0:
            return perturbed_lattice(lower, upper, particles.spacing, particles.jitter,
                                     seed=particles.seed, smoothing_ratio=particles.smoothing,
                                     layout=particles.layout)
        return lattice(lower, upper, particles.spacing, smoothing_ratio=particles.smoothing,
                       layout=particles.layout)

    def build(self, particles):
        """(cloud, rock) of the model for a :class:`Particles` recipe."""
        cloud = self.build_cloud(particles)
        own = particles.points if particles.points is not None or self.grid is None else \
            self.grid.points
        return cloud, self.rock(cloud, own)

    def rock(self, cloud, points=None):
        """:class:`Rock` of the model at the particles of ``cloud``; the per-point porosity,
        permeability and volumes of ``points`` (PointData) replace the model's fields."""
        if cloud.dimension != self.dimension:
            raise ValueError(f"the cloud is {cloud.dimension}D but the model is {self.dimension}D")
        lower, upper = self.geometry.lower, self.geometry.upper
        given = points if points is not None else PointData(cloud.points)
        porosity = given.porosity if given.porosity is not None else \
            self.porosity.sample(cloud, lower, upper)
        _check_porosity(porosity)
        permeability = given.permeability if given.permeability is not None else \
            self.permeability.sample(cloud, lower, upper)
        if permeability.ndim == 1:
            permeability = isotropic_tensors(permeability, cloud.dimension)
        _check_positive_definite(permeability)
        _check_permeability_size(permeability)
        thickness = self.geometry.thickness if self.dimension == 2 else 1.0
        return Rock(porosity, permeability, thickness, given.volumes)


def load_model(path):
    """The :class:`ReservoirModel` of a model TOML file."""
    path = Path(path)
    text = _read_file_text(path)
    try:
        return read_model(tomllib.loads(text), path, text)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def read_model(data, path=None, text=""):
    """The :class:`ReservoirModel` of a parsed model file (dict); ``path`` anchors file paths."""
    if "grid" in data:
        return read_grid_model(data, path, text)
    check_keys(data, "", {"geometry", "rock", "description"}, required=("geometry", "rock"))
    geometry = read_geometry(read_table(data, "geometry", ""))
    base_dir = Path(path).parent if path is not None else Path.cwd()
    porosity, permeability = read_rock(read_table(data, "rock", ""), geometry, base_dir)
    description = read_text(data, "description", "", default="")
    return ReservoirModel(geometry, porosity, permeability, None if path is None else Path(path),
                          text, description)


def read_grid_model(data, path=None, text=""):
    """The :class:`ReservoirModel` of a model file with a ``[grid]`` table: a corner-point
    deck's active cells (:mod:`resim.scene.grid_deck`) in the box of their corners."""
    check_keys(data, "", {"grid", "description"}, required=("grid",))
    table = read_table(data, "grid", "")
    check_keys(table, "grid", {"file", "permeability_unit"}, required=("file",))
    unit = read_text(table, "permeability_unit", "grid", default="mD")
    factor = unit_factor(unit, "permeability", "grid.permeability_unit")
    base_dir = Path(path).parent if path is not None else Path.cwd()
    cells = read_grid_deck(base_dir / read_text(table, "file", "grid"), factor, unit)
    geometry = Geometry(cells.lower, cells.upper)
    return ReservoirModel(geometry, None, None, None if path is None else Path(path), text,
                          read_text(data, "description", "", default=""), cells)


def read_geometry(table, where="geometry"):
    """:class:`Geometry` of the [geometry] table."""
    check_keys(table, where, {"lower", "upper", "thickness"}, required=("lower", "upper"))
    lower = read_quantities(table, "lower", "length", where, lengths=(2, 3))
    upper = read_quantities(table, "upper", "length", where, lengths=(lower.size,))
    if not np.all(upper > lower):
        raise ValueError(f"{where}.upper: {upper.tolist()} must exceed lower {lower.tolist()} "
                         "on every axis")
    if lower.size == 3 and "thickness" in table:
        raise ValueError(f"{where}.thickness: a 3D model has no thickness (its z extent is "
                         "upper[2] - lower[2]); remove the key")
    thickness = read_quantity(table, "thickness", "length", where, default=DEFAULT_THICKNESS)
    geometry = Geometry(lower, upper, thickness)
    geometry.validate(where)
    return geometry


def read_rock(table, geometry, base_dir, where="rock"):
    """(porosity field, permeability field) of the [rock] table."""
    check_keys(table, where, {"porosity", "permeability"}, required=("porosity", "permeability"))
    box = (geometry.lower, geometry.upper, base_dir)
    porosity = read_field(table["porosity"], f"{where}.porosity", "dimensionless", POROSITY_TYPES, *box)
    _check_constant_porosity(porosity, f"{where}.porosity")
    permeability = read_field(read_table(table, "permeability", where), f"{where}.permeability",
                              "permeability", PERMEABILITY_TYPES, *box)
    _check_same_inclusion(porosity, permeability, where)
    return porosity, permeability


def check_particles(model, particles, where="particles"):
    """Raise ValueError if the :class:`Particles` recipe cannot tile the model box, or if
    its cloud would not fit in memory (:func:`check_memory`)."""
    if particles.points is not None:
        return check_own_points(model, particles, where)
    if model.grid is not None:
        return check_own_points(model, replace(particles, points=model.grid.points), where)
    if particles.spacing is None:
        raise TypeError(f"{where}.spacing: expected a length [m], got None; a generated "
                        f"lattice needs its spacing (or give {where}.file with the "
                        "particles' positions)")
    check_range(particles.spacing, f"{where}.spacing", 0.0, lower_open=True)
    ratio = model.geometry.lengths / particles.spacing
    if np.any(np.abs(ratio - np.rint(ratio)) > 1e-6 * ratio) or np.any(np.rint(ratio) < 2):
        raise ValueError(f"{where}.spacing: {particles.spacing:g} m must divide the box lengths "
                         f"{model.geometry.lengths.tolist()} m into at least 2 intervals each")
    if particles.max_memory is not None:
        check_range(particles.max_memory, f"{where}.max_memory", 0.0, lower_open=True)
    check_memory(model, particles, where)
    check_range(particles.jitter, f"{where}.jitter", 0.0, 0.5, upper_open=True)
    check_range(particles.smoothing, f"{where}.smoothing", 0.0, lower_open=True)
    if particles.layout not in LAYOUTS:
        raise ValueError(f"{where}.layout: {particles.layout!r} is not valid; valid values: "
                         f"{', '.join(repr(name) for name in LAYOUTS)}")
    inclusion = model.inclusion
    if inclusion is None:
        return
    if particles.layout != "vertex":
        raise ValueError(f"{where}.layout: a model with an inclusion is built by "
                         "resim.inclusion_lattice on a vertex lattice; set layout = \"vertex\"")
    clearance = np.min(np.concatenate([inclusion.centre - inclusion.radius - model.geometry.lower,
                                       model.geometry.upper - inclusion.centre - inclusion.radius]))
    if clearance < particles.spacing:
        raise ValueError(f"{where}.spacing: the inclusion must lie at least one spacing "
                         f"({particles.spacing:g} m) from the box boundary; it is {clearance:g} m away")


def _read_file_text(path):
    if not path.is_file():
        raise ValueError(f"{path}: file not found")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not a text (TOML) model file: byte {error.start} is not "
                         "UTF-8") from None


def _check_constant_porosity(porosity, where):
    if isinstance(porosity, ConstantField):
        check_range(porosity.value, where, 0.0, 1.0, lower_open=True)
    if isinstance(porosity, InclusionField):
        check_range(porosity.background, f"{where}.background", 0.0, 1.0, lower_open=True)
        check_range(porosity.inclusion, f"{where}.inclusion", 0.0, 1.0, lower_open=True)


def _check_same_inclusion(porosity, permeability, where):
    if not (isinstance(porosity, InclusionField) and isinstance(permeability, InclusionField)):
        return
    if not (np.allclose(porosity.centre, permeability.centre) and
            np.isclose(porosity.radius, permeability.radius)):
        raise ValueError(f"{where}.porosity: an inclusion in both porosity and permeability must "
                         "have the same centre and radius (the cloud has one interface)")


def _check_porosity(porosity):
    bad = ~((porosity > 0.0) & (porosity <= 1.0))
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise ValueError(f"rock.porosity: the field gives porosity {porosity[index]:g} at particle "
                         f"{index} ({int(bad.sum())} particle(s) in all); porosity must lie in (0, 1]")


def _check_permeability_size(permeability):
    largest = np.linalg.eigvalsh(permeability)[:, -1]
    bad = ~(largest <= MAX_PERMEABILITY)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise ValueError(f"rock.permeability: the field gives {largest[index]:.3g} m^2 "
                         f"({largest[index] / 9.869233e-16:.3g} mD) at particle {index}; the "
                         f"largest accepted is {MAX_PERMEABILITY:g} m^2 (about 1e6 D): check "
                         "the field's units")


def _check_positive_definite(permeability):
    smallest = np.linalg.eigvalsh(permeability)[:, 0]
    if not np.all(smallest > 0):
        index = int(np.argmin(smallest))
        raise ValueError(f"rock.permeability: the tensor at particle {index} is not positive "
                         f"definite (smallest eigenvalue {smallest[index]:g} m^2)")


__all__ = ["Rock", "Geometry", "Particles", "ReservoirModel", "load_model", "read_model",
           "read_geometry", "read_rock", "check_particles", "LAYOUTS"]
