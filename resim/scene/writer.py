"""A case written back as a scene: the resolved TOML of what actually runs.

:func:`case_to_scene` turns a validated :class:`~resim.scene.case.Case` (read from a file,
changed in Python, or a study member) into the scene dict the reader reads, and
:func:`case_to_toml` into its text: one self-contained file, the model inline as a
``[model]`` table (file fields by absolute path), every value in SI with its unit named
(``"0.005 Pa*s"``, ``"2.96e-13 m**2"``), every numerics key written out (so no default of
a later version changes it), floats by their shortest exact repr. Reading the text back
with :func:`resim.scene.reader.loads_case` gives a case equal to the original in every
value, bit for bit; the run of either is the same run. A run file stores this text in its
``scene`` attribute.

Field types and relative-permeability models the reader does not know (a Python object
put into a case by hand) raise TypeError naming the key: such a case has no scene.
"""

import hashlib
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import tomli_w

from .. import __version__
from ..effects import effect_class
from ..fluids.relperm import CoreyRelPerm, TableRelPerm
from .layered_field import LayeredField
from .property_fields import (AnisotropicField, ConstantField, FileField, InclusionField,
                              LognormalField)
from .sampled_field import SampledField
from .dates import CALENDAR_WORDS
from .units import DIMENSIONS


def case_to_toml(case, header=True):
    """The resolved scene text (TOML) of ``case``; ``header`` adds comment lines naming the
    resim version, the time and the source of the case, and hashes of the files it reads."""
    text = tomli_w.dumps(case_to_scene(case), multiline_strings=False)
    return (_header(case) + text) if header else text


def case_to_scene(case):
    """The scene dict of ``case`` (what :func:`resim.scene.reader.read_case` reads)."""
    scene = {
        "description": case.description or f"resolved case {case.name}",
        "mode": str(case.mode),
        "effects": list(case.effects),
        "model": model_table(case.model),
        "relperm": relperm_table(case.relperm),
        "fluid": {name: {"viscosity": quantity(getattr(case.fluid, name).viscosity,
                                               "viscosity")} for name in ("water", "oil")},
    }
    if case.wells:
        scene["wells"] = [well_table(well) for well in case.wells]
    if case.boundary:
        scene["boundary"] = [_without_none({"face": face.face, "type": str(face.type),
                                            "rate": quantity(face.rate, "rate"),
                                            "pressure": quantity(face.pressure, "pressure")})
                             for face in case.boundary]
    schedule = _schedule_table(case.schedule)
    if schedule:
        scene["schedule"] = schedule
    scene["particles"] = particles_table(case.particles, case.model)
    scene["numerics"] = _numerics_table(case.numerics)
    scene["initial"] = _initial_table(case.initial)
    for name, parameters in case.effects.items():
        scene[effect_class(name).section()] = effect_table(effect_class(name), parameters)
    return scene


def quantity(value, dimension):
    """``"<repr> <SI unit>"`` of an SI value of ``dimension`` (a bare float when
    dimensionless; None stays None)."""
    if value is None:
        return None
    if dimension == "dimensionless":
        return float(value)
    return f"{float(value)!r} {DIMENSIONS[dimension][0]}"


def quantities(values, dimension):
    """A list of :func:`quantity` of an array."""
    return [quantity(value, dimension) for value in np.asarray(values, dtype=float).ravel()]


def particles_table(particles, model=None):
    """The ``[particles]`` table: a lattice recipe, the file of the user's own points, or
    the few keys of a grid model's (its cells are the particles)."""
    common = {"spacing": quantity(particles.spacing, "length"),
              "smoothing": float(particles.smoothing),
              "max_memory": quantity(particles.max_memory, "memory")}
    points = particles.points
    if points is None and model is not None and model.grid is not None:
        return _without_none(common)
    if points is None:
        return _without_none({**common, "jitter": float(particles.jitter),
                              "layout": particles.layout, "seed": int(particles.seed)})
    if points.path is None:
        raise TypeError("particles.points: particles given as arrays have no scene form; "
                        "write them to a file (CSV or .npy, see resim.scene.point_cloud) and "
                        "give [particles] file")
    return _without_none({"file": str(Path(points.path).resolve()),
                          "permeability_unit": points.permeability_unit, **common})


def model_table(model):
    """The inline ``[model]`` table: description, geometry and rock fields (or the grid)."""
    if model.grid is not None:
        table = {"grid": {"file": str(Path(model.grid.path).resolve()),
                          "permeability_unit": model.grid.permeability_unit}}
        if model.description:
            table["description"] = model.description
        return table
    geometry = {"lower": quantities(model.geometry.lower, "length"),
                "upper": quantities(model.geometry.upper, "length")}
    if model.dimension == 2:
        geometry["thickness"] = quantity(model.geometry.thickness, "length")
    table = {"geometry": geometry,
             "rock": {"porosity": field_table(model.porosity, "dimensionless", "rock.porosity"),
                      "permeability": field_table(model.permeability, "permeability",
                                                  "rock.permeability")}}
    if model.description:
        table["description"] = model.description
    return table


def field_table(field, dimension, where):
    """The table of a property field (:mod:`resim.scene.property_fields`)."""
    if isinstance(field, ConstantField):
        return {"type": "constant", "value": quantity(field.value, dimension)}
    if isinstance(field, LayeredField):
        return _without_none({"type": "layers",
                              "thickness": quantities(field.thicknesses, "length"),
                              "values": quantities(field.values, dimension),
                              "kv_kh": quantity(field.kv_kh, "dimensionless")})
    if isinstance(field, AnisotropicField):
        return _without_none({"type": "anisotropic", "k_max": quantity(field.k_max, dimension),
                              "k_min": quantity(field.k_min, dimension),
                              "angle": quantity(field.angle, "angle"),
                              "k_vertical": quantity(field.k_vertical, dimension)})
    if isinstance(field, LognormalField):
        return _without_none({"type": "lognormal", "mean": quantity(field.mean, dimension),
                              "sigma_log": float(field.sigma_log),
                              "correlation_length": quantity(field.correlation_length, "length"),
                              "seed": int(field.seed),
                              "grid_spacing": quantity(field.grid_spacing, "length"),
                              "interpolation": field.interpolation})
    if isinstance(field, InclusionField):
        return {"type": "inclusion", "background": quantity(field.background, dimension),
                "inclusion": quantity(field.inclusion, dimension),
                "centre": quantities(field.centre, "length"),
                "radius": quantity(field.radius, "length")}
    if isinstance(field, FileField):
        if field.unit is None:
            raise TypeError(f"{where}: a FileField made without its file's unit has no scene "
                            "form; give unit= (e.g. 'mD')")
        return _without_none({"type": "file", "path": str(Path(field.path).resolve()),
                              "unit": field.unit, "interpolation": field.interpolation})
    if isinstance(field, SampledField):
        return {"type": "samples", "path": str(Path(field.path).resolve()), "unit": field.unit,
                "interpolation": field.interpolation}
    raise TypeError(f"{where}: a {type(field).__name__} has no scene form; use one of the "
                    "field types of resim.scene.property_fields")


def relperm_table(relperm):
    """The ``[relperm]`` table of a Corey or table model."""
    if isinstance(relperm, CoreyRelPerm):
        return {"model": "corey", "swc": float(relperm.swc), "sor": float(relperm.sor),
                "nw": float(relperm.nw), "no": float(relperm.no),
                "krw_max": float(relperm.krw_max), "kro_max": float(relperm.kro_max)}
    if isinstance(relperm, TableRelPerm):
        return {"model": "table", **{key: [float(v) for v in getattr(relperm, key)]
                                     for key in ("sw", "krw", "kro")}}
    raise TypeError(f"relperm: a {type(relperm).__name__} has no scene form")


def well_table(well):
    """One ``[[wells]]`` entry."""
    return _without_none({
        "name": well.name, "type": str(well.type),
        "position": None if well.position is None else quantities(well.position, "length"),
        "top": quantity(well.top, "length"), "bottom": quantity(well.bottom, "length"),
        "trajectory": None if well.trajectory is None else
        [quantities(point, "length") for point in np.asarray(well.trajectory, float)],
        "datum": quantity(well.datum, "length"),
        "column": None if well.column is None else list(well.column),
        "layers": None if well.layers is None else list(well.layers),
        "cells": None if well.cells is None else [list(cell) for cell in well.cells],
        "rate": quantity(well.rate, "rate"), "bhp": quantity(well.bhp, "pressure"),
        "bhp_limit": quantity(well.bhp_limit, "pressure"),
        "radius": quantity(well.radius, "length"), "skin": float(well.skin),
        "allow_crossflow": bool(well.allow_crossflow), "status": str(well.status)})


def effect_table(cls, parameters):
    """An effect's section: every key of its schema (and of its chosen variant)."""
    schema = list(cls.schema)
    if cls.variants:
        schema += list(cls.variants[getattr(parameters, schema[0].key)])
    table = {}
    for parameter in schema:
        value = getattr(parameters, parameter.key)
        if value is None:
            continue
        if parameter.kind == "choice":
            table[parameter.key] = str(value)
        elif parameter.kind == "flag":
            table[parameter.key] = bool(value)
        elif parameter.kind == "quantities":
            table[parameter.key] = quantities(value, parameter.dimension)
        else:
            table[parameter.key] = quantity(value, parameter.dimension)
    return table


def _schedule_table(schedule):
    months = {count: word for word, count in CALENDAR_WORDS.items()}
    every = quantity(schedule.report_every, "time") if schedule.report_months is None else \
        months.get(schedule.report_months, f"{schedule.report_months} month")
    return _without_none({"start_date": schedule.start_date,
                          "end": quantity(schedule.end, "time"),
                          "end_pvi": quantity(schedule.end_pvi, "dimensionless"),
                          "report_every": every,
                          "report_every_pvi": quantity(schedule.report_every_pvi,
                                                       "dimensionless"),
                          "report_times": None if schedule.report_times is None else
                          [quantity(time, "time") for time in schedule.report_times],
                          "events": [event_table(event) for event in schedule.events] or None})


def event_table(event):
    """One ``[[schedule.events]]`` entry (its time in seconds since the start)."""
    dimensions = {"rate": "rate", "bhp": "pressure", "bhp_limit": "pressure"}
    return {"time": quantity(event.time, "time"), "well": event.well,
            **{key: quantity(value, dimensions[key]) if key in dimensions else str(value)
               for key, value in event.changes().items()}}


def _numerics_table(numerics):
    if numerics.mobility_change is None:
        raise TypeError("numerics.mobility_change: None (no mobility limit) has no scene "
                        "form; give a tolerance, e.g. 0.02")
    return _without_none({
        "scheme": numerics.scheme, "cfl": float(numerics.cfl),
        "saturation_change": float(numerics.saturation_change),
        "mobility_change": float(numerics.mobility_change),
        "pressure_interval": quantity(numerics.pressure_interval, "time"),
        "linear_solver": numerics.linear_solver,
        "min_step": quantity(numerics.min_step, "time"),
        "max_step": quantity(numerics.max_step, "time"),
        "transport": numerics.transport, "transport_order": int(numerics.order)})


def _initial_table(initial):
    table = {"water_saturation": float(initial.water_saturation),
             "pressure": quantity(initial.pressure, "pressure")}
    if initial.zones:
        table["zones"] = [{"lower": quantities(zone.lower, "length"),
                           "upper": quantities(zone.upper, "length"),
                           "water_saturation": float(zone.water_saturation)}
                          for zone in initial.zones]
    return table


def _without_none(table):
    return {key: value for key, value in table.items() if value is not None}


def _header(case):
    lines = [f"# Resolved case {case.name!r}: what ran, every value in SI with its unit named.",
             f"# Written by resim {__version__} on "
             f"{datetime.now(timezone.utc).isoformat(timespec='seconds')}"]
    if case.path is not None:
        lines.append(f"# From the scene {Path(case.path).resolve()}")
    files = [("rock.porosity", getattr(case.model.porosity, "path", None)),
             ("rock.permeability", getattr(case.model.permeability, "path", None)),
             ("particles.file", getattr(case.particles.points, "path", None)),
             ("grid.file", getattr(case.model.grid, "path", None))]
    for where, path in files:
        if path is not None and Path(path).is_file():
            digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
            lines.append(f"# {where}: {Path(path).resolve()} sha256 {digest}")
    return "\n".join(lines) + "\n\n"


__all__ = ["case_to_toml", "case_to_scene", "quantity", "quantities"]
