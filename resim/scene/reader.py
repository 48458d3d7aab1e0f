"""Scene files: a case TOML in cases/ read into a validated :class:`resim.scene.case.Case`.

A scene names its reservoir model file (``model = "../models/x.toml"``, relative
to the scene file; or gives the model inline as a ``[model]`` table, as a resolved case of
:mod:`resim.scene.writer` does) and gives the fluids, relative permeabilities, wells, face
boundaries, schedule, particle recipe, numerics, initial state and the effects it calls
for. Values are SI numbers or strings with units (:mod:`resim.scene.units`). Reading is
strict: an unknown key is an error suggesting the nearest valid key, a missing required
key or a value of the wrong type or range is an error naming the key.
"""

import os
import tomllib
from pathlib import Path

import numpy as np

from ..effects import effect_class, effect_taking
from ..fluids.phases import Fluid, PhaseFluid
from ..fluids.relperm import CoreyRelPerm, TableRelPerm
from ..meshless.schemes import SCHEMES
from ..pressure.linear_solvers import SOLVERS
from .case import (FACES, TRANSPORTS, Case, FaceBoundary, FaceType, Initial, InitialZone, Mode,
                   Numerics, Schedule, Well, WellType, DEFAULT_WELL_RADIUS,
                   DEFAULT_INITIAL_PRESSURE)
from .effect_sections import SECTION_KEYS, read_effects
from . import schedule_reader
from .model import LAYOUTS, Particles, load_model, read_model
from .point_cloud import read_points_file
from .units import to_si_array, unit_factor
from .toml_values import (check_keys, key_name, read_choice, read_flag, read_integer,
                          read_quantities, read_quantity, read_table, read_tables, read_text)

PHASE_NAMES = ("water", "oil")
RELPERM_MODELS = ("corey", "table")
TOP_LEVEL_KEYS = {"model", "description", "mode", "effects", "relperm", "fluid", "wells",
                  "boundary", "schedule", "particles", "numerics", "initial", *SECTION_KEYS}
REQUIRED_TOP_LEVEL_KEYS = ("model", "relperm", "fluid", "particles")
WELL_KEYS = {"name", "position", "type", "rate", "bhp", "bhp_limit", "radius", "skin",
             "allow_crossflow", "top", "bottom", "trajectory", "datum", "status", "column",
             "layers", "cells"}
WELL_STATUSES = ("open", "shut")


def load_case(path):
    """The validated :class:`~resim.scene.case.Case` of a scene TOML file."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"load_case: expected the path of a scene file (str or os.PathLike), "
                        f"got {type(path).__name__} {path!r:.60}")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: scene file not found")
    return loads_case(read_text_file(path, "scene"), path)


def loads_case(text, path=None):
    """The validated case of scene text (TOML); ``path`` names the scene in errors and
    anchors the model file and file fields (default: the current directory)."""
    where = path if path is not None else "scene"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{where}: not valid TOML: {error}") from None
    try:
        check_keys(data, "", TOP_LEVEL_KEYS, required=REQUIRED_TOP_LEVEL_KEYS)
        model = _scene_model(data, Path(path) if path is not None else None)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    try:
        return read_case(data, model, path, text)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


def read_text_file(path, what):
    """The UTF-8 text of ``path``; ValueError naming it if it is not text (a binary or
    NetCDF file given as a scene or model)."""
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not a text (TOML) {what} file: byte {error.start} is not "
                         "UTF-8") from None
    except OSError as error:
        raise ValueError(f"{path}: cannot read the {what} file ({error.strerror})") from None


def read_case(data, model, path=None, text=""):
    """The validated :class:`~resim.scene.case.Case` of a parsed scene (dict) on a model."""
    check_keys(data, "", TOP_LEVEL_KEYS, required=REQUIRED_TOP_LEVEL_KEYS)
    effects = read_effects(data)
    mode = Mode(read_choice(data, "mode", tuple(Mode), "", default=Mode.TWO_PHASE))
    relperm = read_relperm(read_table(data, "relperm", ""))
    case = Case(
        name=Path(path).stem if path is not None else "case",
        path=None if path is None else Path(path),
        text=text,
        description=read_text(data, "description", "", default=""),
        model=model,
        relperm=relperm,
        fluid=read_fluid(read_table(data, "fluid", "")),
        wells=[read_well(table, model.dimension, f"wells[{index}]")
               for index, table in enumerate(read_tables(data, "wells", ""))],
        boundary=[read_face(table, model.dimension, f"boundary[{index}]")
                  for index, table in enumerate(read_tables(data, "boundary", ""))],
        schedule=read_mode_schedule(data, mode, effects),
        particles=read_particles(read_table(data, "particles", ""), "particles", model,
                                 Path(path).parent if path is not None else None),
        numerics=read_numerics(read_table(data, "numerics", "", default={}), effects),
        initial=read_initial(read_table(data, "initial", "", default={}), relperm,
                             model.dimension),
        effects=effects,
        mode=mode,
    )
    return case.validate()


def read_relperm(table, where="relperm"):
    """:class:`~resim.fluids.relperm.CoreyRelPerm` or ``TableRelPerm`` of the [relperm] table."""
    kind = read_choice(table, "model", RELPERM_MODELS, where)
    if kind == "table":
        check_keys(table, where, {"model", "sw", "krw", "kro"}, required=("sw", "krw", "kro"))
        columns = [read_quantities(table, key, "dimensionless", where)
                   for key in ("sw", "krw", "kro")]
        return _built(TableRelPerm, columns, where)
    check_keys(table, where, {"model", "swc", "sor", "nw", "no", "krw_max", "kro_max"},
               required=("swc", "sor", "nw", "no"))
    values = [read_quantity(table, key, "dimensionless", where) for key in ("swc", "sor", "nw", "no")]
    values += [read_quantity(table, key, "dimensionless", where, default=1.0)
               for key in ("krw_max", "kro_max")]
    return _built(CoreyRelPerm, values, where)


def _built(cls, values, where):
    try:
        return cls(*values)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


def read_fluid(table, where="fluid"):
    """:class:`~resim.fluids.phases.Fluid` of the [fluid.water] and [fluid.oil] tables."""
    check_keys(table, where, set(PHASE_NAMES), required=PHASE_NAMES)
    return Fluid(*(read_phase(read_table(table, name, where), key_name(where, name))
                   for name in PHASE_NAMES))


def read_phase(table, where):
    """:class:`~resim.fluids.phases.PhaseFluid` of a [fluid.<phase>] table."""
    if "density" in table:
        phase = where.rsplit(".", 1)[-1]
        effect = effect_taking(f"{phase}_density")
        section = effect.replace("-", "_")
        raise ValueError(f"{where}.density: densities are parameters of the {effect} effect; add "
                         f"\"{effect}\" to effects = [...] and give {phase}_density in [{section}]")
    check_keys(table, where, {"viscosity"}, required=("viscosity",))
    return PhaseFluid(read_quantity(table, "viscosity", "viscosity", where))


def read_well(table, dimension, where):
    """:class:`~resim.scene.case.Well` of one [[wells]] entry."""
    check_keys(table, where, WELL_KEYS, required=("name", "type"))
    if dimension == 2 or not {"trajectory", "column", "cells"} & set(table):
        check_keys(table, where, WELL_KEYS, required=("position",))
    lengths = (2, 3) if dimension == 3 else (dimension,)
    return Well(
        name=read_text(table, "name", where),
        position=read_quantities(table, "position", "length", where, lengths=lengths,
                                 default=None),
        top=read_quantity(table, "top", "length", where, default=None),
        bottom=read_quantity(table, "bottom", "length", where, default=None),
        trajectory=read_trajectory(table, where),
        datum=read_quantity(table, "datum", "length", where, default=None),
        column=read_cell_indices(table, "column", 2, where),
        layers=read_cell_indices(table, "layers", 2, where),
        cells=read_cell_list(table, where),
        type=WellType(read_choice(table, "type", tuple(WellType), where)),
        rate=read_quantity(table, "rate", "rate", where, default=None),
        bhp=read_quantity(table, "bhp", "pressure", where, default=None),
        bhp_limit=read_quantity(table, "bhp_limit", "pressure", where, default=None),
        radius=read_quantity(table, "radius", "length", where, default=DEFAULT_WELL_RADIUS),
        skin=read_quantity(table, "skin", "dimensionless", where, default=0.0),
        allow_crossflow=read_flag(table, "allow_crossflow", where, default=False),
        status=read_choice(table, "status", WELL_STATUSES, where, default="open"),
    )


def read_cell_indices(table, key, count, where):
    """A tuple of ``count`` 1-based cell indices ``table[key]``, or None."""
    values = table.get(key)
    return None if values is None else _whole_numbers(values, count, f"{where}.{key}")


def read_cell_list(table, where):
    """((i, j, k), ...) of a well's ``cells``, or None."""
    values = table.get("cells")
    if values is None:
        return None
    if not isinstance(values, list) or not values:
        raise ValueError(f"{where}.cells: expected a list of [i, j, k] cells (1-based), got "
                         f"{values!r}")
    return tuple(_whole_numbers(cell, 3, f"{where}.cells[{n}]") for n, cell in enumerate(values))


def _whole_numbers(values, count, key):
    """A tuple of the ``count`` whole numbers (1-based cell indices) of ``values``."""
    if not isinstance(values, list) or len(values) != count or \
            not all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        raise ValueError(f"{key}: expected {count} whole numbers (1-based cell indices), got "
                         f"{values!r}")
    return tuple(values)


def read_trajectory(table, where):
    """(P, 3) [m] of a well's ``trajectory`` (a list of points, each a list of three
    lengths), or None."""
    points = table.get("trajectory")
    if points is None:
        return None
    key = f"{where}.trajectory"
    if isinstance(points, (str, bytes)) or not isinstance(points, list) or \
            not all(isinstance(point, list) for point in points):
        raise ValueError(f"{key}: expected a list of points, each [x, y, z] with units (e.g. "
                         f"[['100 m', '100 m', '-10 m'], ['400 m', '100 m', '-10 m']]), got "
                         f"{points!r}")
    rows = []
    for k, point in enumerate(points):
        row = to_si_array(point, "length", f"{key}[{k}]")
        if row.size != 3:
            raise ValueError(f"{key}[{k}]: expected 3 coordinates (x, y, z), got {row.size}")
        rows.append(row)
    return np.array(rows).reshape(-1, 3)


def read_face(table, dimension, where):
    """:class:`~resim.scene.case.FaceBoundary` of one [[boundary]] entry."""
    check_keys(table, where, {"face", "type", "rate", "pressure"}, required=("face", "type"))
    face = FaceBoundary(read_choice(table, "face", FACES[:2 * dimension], where),
                        FaceType(read_choice(table, "type", tuple(FaceType), where)))
    for key, dimension_name in (("rate", "rate"), ("pressure", "pressure")):
        setattr(face, key, read_quantity(table, key, dimension_name, where, default=None))
    return face


def read_mode_schedule(data, mode, effects):
    """The [schedule] of the mode: required for two-phase runs; a pressure-only scene has
    none (one solve) unless it is time-dependent (then in time: end and report_every)."""
    time_dependent = any(effect_class(name).time_dependent for name in effects)
    if "schedule" in data:
        return read_schedule(read_table(data, "schedule", ""))
    if mode == Mode.TWO_PHASE:
        raise ValueError("schedule: a two-phase scene needs a [schedule] (end or end_pvi, "
                         "report_every or report_every_pvi)")
    if time_dependent:
        raise ValueError("schedule: a compressible pressure-only scene needs a [schedule] "
                         "with end and report_every (times)")
    return Schedule()


def read_schedule(table, where="schedule"):
    """:class:`~resim.scene.case.Schedule` of the [schedule] table (times, dates, calendar
    reports and well events: :mod:`resim.scene.schedule_reader`)."""
    return schedule_reader.read_schedule(table, where)


def read_particles(table, where="particles", model=None, base_dir=None):
    """:class:`~resim.scene.model.Particles` of the [particles] table: a lattice recipe, or
    the user's own points from ``file`` (relative to ``base_dir``; see
    :mod:`resim.scene.point_cloud`)."""
    if "file" in table:
        return _read_own_particles(table, where, model, base_dir)
    if model is not None and model.grid is not None:
        check_keys(table, where, {"spacing", "smoothing", "max_memory"})
        return Particles(
            spacing=read_quantity(table, "spacing", "length", where, default=None),
            smoothing=read_quantity(table, "smoothing", "dimensionless", where,
                                    default=Particles().smoothing),
            max_memory=read_quantity(table, "max_memory", "memory", where, default=None))
    check_keys(table, where, LATTICE_KEYS, required=("spacing",))
    defaults = Particles(spacing=1.0)
    return Particles(
        spacing=read_quantity(table, "spacing", "length", where),
        jitter=read_quantity(table, "jitter", "dimensionless", where, default=defaults.jitter),
        smoothing=read_quantity(table, "smoothing", "dimensionless", where,
                                default=defaults.smoothing),
        layout=read_choice(table, "layout", LAYOUTS, where, default=defaults.layout),
        seed=read_integer(table, "seed", where, default=defaults.seed, minimum=0),
        max_memory=read_quantity(table, "max_memory", "memory", where, default=None),
    )


LATTICE_KEYS = {"spacing", "jitter", "smoothing", "layout", "seed", "max_memory"}
FILE_KEYS = {"file", "permeability_unit", "spacing", "smoothing", "max_memory"}


def _read_own_particles(table, where, model, base_dir):
    lattice_only = sorted(set(table) & (LATTICE_KEYS - FILE_KEYS))
    if lattice_only:
        raise ValueError(f"{where}.{lattice_only[0]}: a cloud read from {where}.file is the "
                         f"file's points; {lattice_only[0]!r} belongs to a generated lattice")
    check_keys(table, where, FILE_KEYS, required=("file",))
    unit = read_text(table, "permeability_unit", where, default="mD")
    factor = unit_factor(unit, "permeability", f"{where}.permeability_unit")
    path = Path(base_dir or Path.cwd()) / read_text(table, "file", where)
    points = read_points_file(path, model.dimension, factor, f"{where}.file")
    points.permeability_unit = unit
    defaults = Particles()
    return Particles(
        spacing=read_quantity(table, "spacing", "length", where, default=None),
        smoothing=read_quantity(table, "smoothing", "dimensionless", where,
                                default=defaults.smoothing),
        max_memory=read_quantity(table, "max_memory", "memory", where, default=None),
        points=points)


def read_numerics(table, effects, where="numerics"):
    """:class:`~resim.scene.case.Numerics` of the [numerics] table (all keys optional); the
    effects may change a default (gravity and capillarity: explicit transport)."""
    defaults = Numerics()
    for name in effects:
        for key, value in effect_class(name).default_numerics.items():
            setattr(defaults, key, value)
    check_keys(table, where, set(vars(defaults)))
    return Numerics(
        scheme=read_choice(table, "scheme", ("default", *SCHEMES), where, default=defaults.scheme),
        cfl=read_quantity(table, "cfl", "dimensionless", where, default=defaults.cfl),
        saturation_change=read_quantity(table, "saturation_change", "dimensionless", where,
                                        default=defaults.saturation_change),
        mobility_change=read_quantity(table, "mobility_change", "dimensionless", where,
                                      default=defaults.mobility_change),
        pressure_interval=read_quantity(table, "pressure_interval", "time", where, default=None),
        linear_solver=read_choice(table, "linear_solver", SOLVERS, where,
                                  default=defaults.linear_solver),
        min_step=read_quantity(table, "min_step", "time", where, default=defaults.min_step),
        max_step=read_quantity(table, "max_step", "time", where, default=None),
        transport=read_choice(table, "transport", TRANSPORTS, where, default=defaults.transport),
        transport_order=table.get("transport_order", defaults.transport_order),
    )


def read_initial(table, relperm, dimension, where="initial"):
    """:class:`~resim.scene.case.Initial` of the [initial] table; water saturation defaults
    to swc. ``[[initial.zones]]`` (lower, upper, water_saturation) set boxes of the model to
    another saturation, e.g. water above oil for a gravity overturn."""
    check_keys(table, where, {"water_saturation", "pressure", "zones"})
    return Initial(
        water_saturation=read_quantity(table, "water_saturation", "dimensionless", where,
                                       default=relperm.swc),
        pressure=read_quantity(table, "pressure", "pressure", where,
                               default=DEFAULT_INITIAL_PRESSURE),
        zones=[read_zone(zone, dimension, f"{where}.zones[{k}]")
               for k, zone in enumerate(read_tables(table, "zones", where))],
    )


def read_zone(table, dimension, where):
    """:class:`~resim.scene.case.InitialZone` of one [[initial.zones]] table."""
    check_keys(table, where, {"lower", "upper", "water_saturation"},
               required=("lower", "upper", "water_saturation"))
    return InitialZone(read_quantities(table, "lower", "length", where, lengths=(dimension,)),
                       read_quantities(table, "upper", "length", where, lengths=(dimension,)),
                       read_quantity(table, "water_saturation", "dimensionless", where))


def _scene_model(data, path):
    """The scene's model: a model file named relative to the scene file
    (``model = "../models/x.toml"``) or an inline ``[model]`` table (a resolved case,
    :mod:`resim.scene.writer`) whose file paths are relative to the scene's folder."""
    if isinstance(data.get("model"), dict):
        anchor = path if path is not None else Path.cwd() / "scene.toml"
        try:
            return read_model(data["model"], anchor)
        except ValueError as error:
            raise ValueError(f"model.{error}") from None
    relative = read_text(data, "model", "")
    base = path.parent if path is not None else Path.cwd()
    model_path = Path(os.path.normpath(base / relative))
    if not model_path.is_file():
        raise ValueError(f"model: file {relative!r} not found (looked for {model_path})")
    return load_model(model_path)


__all__ = ["load_case", "loads_case", "read_case"]
