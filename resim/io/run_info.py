"""What a run file says of its wells and its saturation end points, for figures and exports.

The file's own variables and attributes come first, when it stores them: per well
``well_type`` ("injector" / "producer") and ``well_x``, ``well_y``, ``well_z`` [m]; global
attributes ``connate_water_saturation``, ``residual_oil_saturation`` and ``vertical_axis``
(the axis the height is measured along: "y" in a vertical 2D section, "z" in 3D). What is
not stored is read from the scene TOML the file carries (the ``scene`` attribute): the
``[relperm]`` end points and the ``[[wells]]`` names, types and positions. Values of the
scene are numbers (SI) or strings of one number and a unit; a length not in metres is
converted with pint. A well's kind missing from both is taken from its rates (an injector
only ever takes water in). Anything that cannot be read is None: a figure then draws
without it, never with a guess.
"""

import re
import tomllib
from dataclasses import dataclass
from functools import cache

import numpy as np

from .layout import COORDINATE_NAMES

INJECTOR, PRODUCER = "injector", "producer"
QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z]*)\s*$")
"""A scene string of one number and an optional unit word, e.g. "600 m" or "1.5 ft"."""


@dataclass(frozen=True)
class WellSite:
    """A well of a run: its name, kind (INJECTOR, PRODUCER or None when unknown) and
    position (d,) [m] in the file's particle coordinates (None when unknown)."""

    name: str
    kind: str | None
    position: np.ndarray | None

    @property
    def is_injector(self):
        return self.kind == INJECTOR


def well_sites(dataset):
    """A :class:`WellSite` per well of ``dataset`` (an ``xarray.Dataset`` of the resim
    layout), in the file's well order."""
    names = [str(name) for name in dataset["well"].values] if "well" in dataset.variables \
        else []
    scene_wells = {str(table.get("name")): table for table in _scene(dataset).get("wells", [])
                   if isinstance(table, dict)}
    dimension = sum(axis in dataset.variables for axis in COORDINATE_NAMES)
    return [WellSite(name, _kind(dataset, index, scene_wells.get(name, {})),
                     _position(dataset, index, scene_wells.get(name, {}), dimension))
            for index, name in enumerate(names)]


def saturation_range(dataset):
    """(S_wc, 1 - S_or) of the run's relative permeabilities, or None when neither the file
    nor its scene gives them (or they are not 0 <= S_wc < 1 - S_or <= 1)."""
    stored = [_number(dataset.attrs.get(key)) for key in ("connate_water_saturation",
                                                           "residual_oil_saturation")]
    swc, sor = stored if None not in stored else _scene_end_points(_scene(dataset))
    if swc is None or sor is None or not 0.0 <= swc < 1.0 - sor <= 1.0:
        return None
    return swc, 1.0 - sor


def vertical_axis(dataset):
    """The coordinate name ("x", "y", "z") the height is measured along, or None (a plan
    view, or a file that does not say)."""
    axis = str(dataset.attrs.get("vertical_axis", "")).strip()
    return axis if axis in COORDINATE_NAMES and axis in dataset.variables else None


def _scene(dataset):
    text = dataset.attrs.get("scene")
    return _parsed(str(text)) if text else {}


@cache
def _parsed(text):
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return {}


def _scene_end_points(scene):
    """(S_wc, S_or) of the scene's [relperm] table (Corey or table model), or (None, None)."""
    relperm = scene.get("relperm", {})
    if not isinstance(relperm, dict):
        return None, None
    if relperm.get("model") == "table":
        columns = [np.asarray([_number(v) for v in relperm.get(key, [])], dtype=float)
                   for key in ("sw", "krw", "kro")]
        sw, krw, kro = columns
        if sw.size < 2 or not all(c.size == sw.size and np.isfinite(c).all() for c in columns):
            return None, None
        water_zero, oil_zero = np.flatnonzero(krw == 0), np.flatnonzero(kro == 0)
        swc = sw[water_zero[-1]] if water_zero.size else sw[0]     # as TableRelPerm
        sor = 1.0 - (sw[oil_zero[0]] if oil_zero.size else sw[-1])
        return float(swc), float(sor)
    return _number(relperm.get("swc")), _number(relperm.get("sor"))


def _kind(dataset, index, table):
    if "well_type" in dataset.variables:
        stored = str(dataset["well_type"].values[index]).strip().lower()
        if stored in (INJECTOR, PRODUCER):
            return stored
    if table.get("type") in (INJECTOR, PRODUCER):
        return table["type"]
    water, oil = (_well_series(dataset, f"well_cumulative_{phase}", index)
                  for phase in ("water", "oil"))
    if (water <= 0).all() and (water < 0).any():
        return INJECTOR
    if (water >= 0).all() and ((water > 0).any() or (oil > 0).any()):
        return PRODUCER
    return None           # never flowed: either


def _well_series(dataset, name, index):
    """The finite values of the (time, well) variable ``name`` for one well."""
    if name not in dataset or dataset[name].dims != ("time", "well"):
        return np.empty(0)
    values = dataset[name].values[:, index]
    return values[np.isfinite(values)]


def _position(dataset, index, table, dimension):
    axes = COORDINATE_NAMES[:dimension]
    if all(f"well_{axis}" in dataset.variables for axis in axes):
        position = np.array([float(dataset[f"well_{axis}"].values[index]) for axis in axes])
    else:
        values = table.get("position")
        if not isinstance(values, list) or len(values) != dimension:
            return None
        position = np.array([_length(value) for value in values], dtype=float)
    return position if np.isfinite(position).all() else None


def _number(value):
    """A dimensionless value (a number or a string of one) as float, else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    match = QUANTITY.match(str(value)) if value is not None else None
    return float(match.group(1)) if match and not match.group(2) else None


def _length(value):
    """A scene length (a number [m] or "<number> <unit>") in metres; NaN if unreadable."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    match = QUANTITY.match(str(value))
    if not match:
        return np.nan
    number, unit = float(match.group(1)), match.group(2)
    if unit in ("", "m"):
        return number
    try:
        return float(_units().Quantity(number, unit).to("m").magnitude)
    except (AttributeError, TypeError, ValueError):   # pint: unknown unit, not a length
        return np.nan


@cache
def _units():
    import pint

    return pint.UnitRegistry()
