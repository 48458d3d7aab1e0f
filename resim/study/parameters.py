"""Study parameters: a key path into a scene and the values it takes.

A key path names one value of a scene the way its TOML spells it, with dots:
``"fluid.oil.viscosity"``, ``"model.rock.permeability.value"`` (the model is the
resolved case's inline ``[model]`` table), ``"schedule.end_pvi"``. A list of tables is
entered by the name of an entry or by its index: ``"wells.I1.rate"`` or
``"wells[0].rate"``, ``"initial.zones[1].water_saturation"``. Values are what the scene
would hold: numbers, strings with units (``"3 cP"``), names.

A parameter is :class:`Levels` (the values listed, for factorial, one-at-a-time and list
designs) or :class:`Range` (a distribution between two quantities, sampled by the Latin
hypercube and Sobol designs). Whether a value is valid for its key is the scene reader's
decision: every member is read before any runs (:mod:`resim.study.members`).
"""

import math
import re
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..scene.units import QUANTITY, parse_quantity

SEGMENT = re.compile(r"^(?P<key>[A-Za-z_][A-Za-z_0-9-]*)(?:\[(?P<index>\d+)\])?$")
DISTRIBUTIONS = ("uniform", "loguniform", "triangular", "normal", "integer")


def split_path(path):
    """The segments of a key path: [(key, index or None), ...]; ValueError naming it."""
    if not isinstance(path, str) or not path.strip():
        raise ValueError(f"study parameter {path!r}: expected a dotted key path such as "
                         "'fluid.oil.viscosity'")
    segments = []
    for part in path.split("."):
        match = SEGMENT.match(part)
        if match is None:
            raise ValueError(f"study parameter {path!r}: {part!r} is not a key (letters, "
                             "digits, '_' and '-', optionally followed by [index])")
        index = match["index"]
        segments.append((match["key"], None if index is None else int(index)))
    return segments


def set_value(scene, path, value):
    """Set the value at ``path`` in the scene dict (in place); missing tables are created.

    A list of tables (``wells``) is entered by an entry's ``name`` (the next segment) or by
    ``[index]``; ValueError naming the path when neither finds an entry.
    """
    segments = split_path(path)
    table = scene
    position = 0
    while position < len(segments) - 1:
        key, index = segments[position]
        table, position = _enter(table, key, index, segments, position, path)
    key, index = segments[-1]
    if index is not None:
        values = table.get(key)
        if not isinstance(values, list) or index >= len(values):
            raise ValueError(f"study parameter {path!r}: {key!r} has no entry [{index}]")
        values[index] = value
    else:
        if not isinstance(table, dict):
            raise ValueError(f"study parameter {path!r}: {key!r} is not inside a table")
        table[key] = value


def get_value(scene, path):
    """The value at ``path`` in the scene dict (None if absent)."""
    segments = split_path(path)
    table = scene
    position = 0
    try:
        while position < len(segments) - 1:
            key, index = segments[position]
            table, position = _enter(table, key, index, segments, position, path, create=False)
    except ValueError:
        return None
    key, index = segments[-1]
    value = table.get(key) if isinstance(table, dict) else None
    if index is not None:
        return value[index] if isinstance(value, list) and index < len(value) else None
    return value


def _enter(table, key, index, segments, position, path, create=True):
    """The table one segment down (and the position of the next segment to read)."""
    if not isinstance(table, dict):
        raise ValueError(f"study parameter {path!r}: {key!r} is not inside a table")
    if key not in table:
        if not create:
            raise ValueError(path)
        table[key] = {}
    child = table[key]
    if isinstance(child, list):
        if index is not None:
            if index >= len(child):
                raise ValueError(f"study parameter {path!r}: {key!r} has {len(child)} "
                                 f"entries, no [{index}]")
            return child[index], position + 1
        name = segments[position + 1][0]
        named = [entry for entry in child if isinstance(entry, dict) and entry.get("name") == name]
        if not named:
            names = [entry.get("name") for entry in child if isinstance(entry, dict)]
            raise ValueError(f"study parameter {path!r}: no entry of {key!r} is named {name!r}; "
                             f"names: {', '.join(map(repr, names)) or 'none'} (or use "
                             f"{key}[index])")
        return named[0], position + 2
    if index is not None:
        raise ValueError(f"study parameter {path!r}: {key!r} is not a list; drop [{index}]")
    return child, position + 1


@dataclass(frozen=True)
class Levels:
    """The values a parameter takes, in order (numbers, strings with units, names)."""

    path: str
    values: tuple

    def __post_init__(self):
        split_path(self.path)
        if len(self.values) == 0:
            raise ValueError(f"study parameter {self.path!r}: no values; give a list such as "
                             "['1 cP', '3 cP']")


@dataclass(frozen=True)
class Range:
    """A distribution between two quantities of one unit (``"1 cP"``, ``"10 cP"``).

    distribution: "uniform", "loguniform" (uniform in the logarithm), "triangular"
    (with ``mode``), "normal" (``low`` and ``high`` its 5 % and 95 % quantiles, so the
    same pair means the same spread; samples outside the key's valid range are refused by
    the reader), "integer" (uniform over low, low + 1, ..., high; for seeds).
    """

    path: str
    low: object
    high: object
    distribution: str = "uniform"
    mode: object = None

    def __post_init__(self):
        split_path(self.path)
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(f"study parameter {self.path!r}: distribution "
                             f"{self.distribution!r} is not valid; valid values: "
                             f"{', '.join(map(repr, DISTRIBUTIONS))}")
        low, high, unit = self._numbers()
        if not low < high:
            raise ValueError(f"study parameter {self.path!r}: low {self.low!r} must be below "
                             f"high {self.high!r}")
        if self.distribution == "loguniform" and not low > 0:
            raise ValueError(f"study parameter {self.path!r}: a loguniform range needs "
                             f"low > 0, got {self.low!r}")
        if self.distribution == "triangular":
            if self.mode is None:
                raise ValueError(f"study parameter {self.path!r}: a triangular range needs "
                                 "its 'mode'")
            mode = _magnitude(self.mode, unit, self.path, "mode")
            if not low <= mode <= high:
                raise ValueError(f"study parameter {self.path!r}: mode {self.mode!r} must lie "
                                 f"between low and high")
        if self.distribution == "integer" and not all(
                isinstance(v, int) and not isinstance(v, bool) for v in (self.low, self.high)):
            raise ValueError(f"study parameter {self.path!r}: an integer range takes integer "
                             f"low and high, got {self.low!r} and {self.high!r}")

    def value_at(self, u):
        """The value at probability ``u`` in [0, 1): a number, or ``"<x> <unit>"``."""
        low, high, unit = self._numbers()
        if self.distribution == "integer":
            return int(min(self.low + math.floor(u * (self.high - self.low + 1)), self.high))
        if self.distribution == "uniform":
            x = low + u * (high - low)
        elif self.distribution == "loguniform":
            x = math.exp(math.log(low) + u * (math.log(high) - math.log(low)))
        elif self.distribution == "triangular":
            mode = _magnitude(self.mode, unit, self.path, "mode")
            x = float(stats.triang.ppf(u, (mode - low) / (high - low), loc=low,
                                       scale=high - low))
        else:
            mean, spread = 0.5 * (low + high), (high - low) / (2 * stats.norm.ppf(0.95))
            x = float(stats.norm.ppf(np.clip(u, 1e-12, 1 - 1e-12), mean, spread))
        return x if unit is None else f"{x!r} {unit}"

    def _numbers(self):
        """(low, high, unit): magnitudes in the unit of ``low`` (None for plain numbers)."""
        unit = _unit(self.low, self.path)
        return (_magnitude(self.low, unit, self.path, "low"),
                _magnitude(self.high, unit, self.path, "high"), unit)


def _unit(value, path):
    """The unit text of a quantity string as written (None for a plain number; psig, a
    pressure above the atmosphere, as the absolute psia it is read as)."""
    if isinstance(value, str):
        _quantity(value, path)
        unit = QUANTITY.match(value)["unit"] or None
        return "psia" if unit == "psig" else unit
    return None


def _quantity(value, path):
    return parse_quantity(value, f"study parameter {path!r}")


def _magnitude(value, unit, path, what):
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"study parameter {path!r}: {what} {value!r} is not a number or a "
                         "quantity")
    if unit is None:
        if isinstance(value, str):
            quantity = _quantity(value, path)
            if not quantity.dimensionless:
                raise ValueError(f"study parameter {path!r}: {what} {value!r} has a unit but "
                                 "low has none")
            return float(quantity.to("dimensionless").magnitude)
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f"study parameter {path!r}: {what} {value!r} needs the unit of low "
                         f"({unit})")
    quantity = _quantity(value, path)
    try:
        return float(quantity.to(unit).magnitude)
    except Exception:
        raise ValueError(f"study parameter {path!r}: {what} {value!r} is not in a unit of "
                         f"the same dimension as low ({unit})") from None


__all__ = ["Levels", "Range", "DISTRIBUTIONS", "split_path", "set_value", "get_value"]
