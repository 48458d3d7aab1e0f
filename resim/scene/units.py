"""Units at the edge: scene and model values to SI floats, read from checked tables.

A value in a scene or model file is either a number, taken as already SI, or a
string with units such as ``"100 mD"``, ``"5 cP"``, ``"200 bar"``,
``"500 m3/day"``, ``"30 day"``, ``"40 deg"`` or ``"1000 kg/m3"``, parsed by one
module-level pint registry :data:`UNITS`. Two spellings common in reservoir
engineering are read the reservoir way: ``mD`` is the millidarcy (pint alone reads
it as the milli-debye) and ``D`` the darcy; a digit after a unit name is a power
(``m3`` = m**3, ``m2`` = m**2).

Each value is checked against one of the named :data:`DIMENSIONS`; a string pint
cannot read, or of another dimension, raises ValueError naming the key.

The ``read_*`` functions take one value out of a parsed TOML table (a dict),
check its type, convert it and name the key (``where.key``) in every error;
:func:`check_keys` rejects unknown keys with the nearest valid one suggested and
names missing required keys.

SI targets: length m, area/permeability m**2, viscosity Pa s, pressure Pa, rate
m**3/s, volume m**3, time s, density kg/m**3, angle rad, dimensionless 1, compressibility 1/Pa.
"""

import difflib
import math
import re
from numbers import Real

import numpy as np
import pint


def _reservoir_spellings(text):
    """Rewrite ``mD``/``D`` as millidarcy/darcy and ``m3`` as ``m**3`` before pint parses."""
    text = re.sub(r"(?<![\w.])mD(?!\w)", "millidarcy", text)
    text = re.sub(r"(?<![\w.])D(?!\w)", "darcy", text)
    return re.sub(r"\b([A-Za-z]+)([23])\b", r"\1**\2", text)


UNITS = pint.UnitRegistry(preprocessors=[_reservoir_spellings])
"""The one unit registry of resim (pint), with the reservoir spellings above."""

DIMENSIONS = {
    "length": ("m", "10 m"),
    "area": ("m**2", "1 m^2"),
    "permeability": ("m**2", "100 mD"),
    "viscosity": ("Pa*s", "1 cP"),
    "pressure": ("Pa", "100 bar"),
    "rate": ("m**3/s", "100 m3/day"),
    "volume": ("m**3", "100 m3"),
    "time": ("s", "30 day"),
    "density": ("kg/m**3", "1000 kg/m3"),
    "angle": ("radian", "30 deg"),
    "dimensionless": ("dimensionless", "0.2"),
    "compressibility": ("1/Pa", "1e-5 1/bar"),
    "acceleration": ("m/s**2", "9.80665 m/s^2"),
}
"""Dimension name -> (SI unit, example shown in error messages)."""

LOWERCASE_TRAPS = {"cp": "'cP' (pint reads 'cp' as the cup)",
                   "md": "'mD' (pint reads 'md' as the milliday)"}
"""Lower-case field-unit spellings that pint reads as something else -> the fix."""

BARE_NUMBER_LIMITS = {"permeability": 1e-6, "angle": 2 * math.pi}
"""Largest magnitude a bare (SI) number may have for these dimensions.

A bare permeability of 300 is 300 m**2 and a bare angle of 30 is 30 rad, both
almost surely meant as "300 mD" and "30 deg"; such numbers are refused.
"""


def to_si(value, dimension, key):
    """The SI float of ``value`` (a number, taken as SI, or a string with units).

    dimension: a name in :data:`DIMENSIONS`; key: the dotted name of the value
    in its file (e.g. ``"wells[1].rate"``), used in error messages.
    """
    si_unit, example = _dimension(dimension)
    if isinstance(value, bool) or not isinstance(value, (Real, str)):
        raise ValueError(f"{key}: expected a number or a string with units (e.g. '{example}'), "
                         f"got {type(value).__name__} {value!r}")
    if isinstance(value, str):
        number = _parsed(value, dimension, si_unit, example, key)
    else:
        number = float(value)
        _check_bare_number(number, dimension, example, key)
    if not math.isfinite(number):
        raise ValueError(f"{key}: {value!r} is not a finite {dimension}")
    return number


def to_si_array(values, dimension, key):
    """(n,) SI floats of a list of values (e.g. a position ``["10 m", "20 m"]`` or ``[10, 20]``)."""
    if isinstance(values, (str, bytes)) or not isinstance(values, (list, tuple, np.ndarray)):
        raise ValueError(f"{key}: expected a list of values (e.g. ['{_dimension(dimension)[1]}', "
                         f"...]), got {type(values).__name__} {values!r}")
    return np.array([to_si(item, dimension, f"{key}[{index}]") for index, item in enumerate(values)],
                    dtype=float)


def unit_factor(unit, dimension, key):
    """SI value of one ``unit`` (a unit string such as ``"mD"``), to scale arrays given in it."""
    if not isinstance(unit, str):
        raise ValueError(f"{key}: expected a unit name such as 'mD', got {type(unit).__name__} {unit!r}")
    return to_si(f"1 {unit}", dimension, key)


def dimension_name(quantity):
    """Name in :data:`DIMENSIONS` of a pint quantity's dimension, else pint's own description."""
    for name, (si_unit, _) in DIMENSIONS.items():
        if quantity.dimensionality == UNITS.Quantity(1, si_unit).dimensionality:
            return name
    return str(quantity.dimensionality)


def _dimension(dimension):
    if dimension not in DIMENSIONS:
        raise ValueError(f"unknown dimension {dimension!r}; valid dimensions: {', '.join(DIMENSIONS)}")
    return DIMENSIONS[dimension]


def _parsed(text, dimension, si_unit, example, key):
    try:
        quantity = UNITS.Quantity(text)
    except Exception as error:  # pint raises several unrelated types for bad strings
        raise ValueError(f"{key}: {text!r} is not a valid quantity: {error} "
                         f"(expected a {dimension}, e.g. '{example}')") from None
    if not isinstance(quantity, UNITS.Quantity):
        quantity = UNITS.Quantity(quantity)
    target = UNITS.Quantity(1, si_unit)
    if quantity.dimensionality != target.dimensionality:
        raise ValueError(f"{key}: {text!r} has dimension of {dimension_name(quantity)}, "
                         f"expected {dimension} (e.g. '{example}'){_trap_hint(text)}")
    return float(quantity.to(si_unit).magnitude)


def _trap_hint(text):
    words = re.findall(r"[A-Za-z]+", text)
    fixes = [fix for trap, fix in LOWERCASE_TRAPS.items() if trap in words]
    return "".join(f"; did you mean {fix}?" for fix in fixes)


def _check_bare_number(number, dimension, example, key):
    limit = BARE_NUMBER_LIMITS.get(dimension)
    if limit is not None and abs(number) > limit:
        si_unit = DIMENSIONS[dimension][0]
        raise ValueError(f"{key}: a bare number is taken as SI, and {number:g} {si_unit} is not a "
                         f"plausible {dimension}; give the unit, e.g. '{example}'")


REQUIRED = object()
"""Default of a ``read_*`` call whose key must be present."""


def key_name(where, key):
    """Dotted key name ``where.key`` (just ``key`` at the top level)."""
    return f"{where}.{key}" if where else str(key)


def check_keys(table, where, allowed, required=()):
    """Raise ValueError for a key of ``table`` not in ``allowed`` or a missing ``required`` key."""
    for key in table:
        if key not in allowed:
            raise ValueError(f"{key_name(where, key)}: unknown key{_suggestion(key, allowed)}; "
                             f"valid keys{_here(where)}: {', '.join(sorted(allowed))}")
    for key in required:
        if key not in table:
            raise ValueError(f"{key_name(where, key)}: missing required key")


def read_quantity(table, key, dimension, where, default=REQUIRED):
    """SI float of ``table[key]`` (see :func:`to_si`), or ``default`` if absent."""
    value = _present(table, key, where, default)
    return value if value is default else to_si(value, dimension, key_name(where, key))


def read_quantities(table, key, dimension, where, lengths=None, default=REQUIRED):
    """(n,) SI floats of the list ``table[key]``, n in ``lengths`` if given, or ``default``."""
    value = _present(table, key, where, default)
    if value is default:
        return value
    array = to_si_array(value, dimension, key_name(where, key))
    if lengths is not None and array.size not in lengths:
        expected = " or ".join(str(n) for n in lengths)
        raise ValueError(f"{key_name(where, key)}: expected {expected} values, got {array.size}")
    return array


def read_choice(table, key, choices, where, default=REQUIRED):
    """``table[key]``, a string among ``choices``, or ``default``."""
    value = _present(table, key, where, default)
    if value is default:
        return value
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{key_name(where, key)}: {value!r} is not valid{_suggestion(value, choices)}; "
                         f"valid values: {', '.join(repr(c) for c in choices)}")
    return value


def read_text(table, key, where, default=REQUIRED):
    """``table[key]``, a non-empty string, or ``default``."""
    value = _present(table, key, where, default)
    if value is not default and (not isinstance(value, str) or not value.strip()):
        raise ValueError(f"{key_name(where, key)}: expected a non-empty string, got {value!r}")
    return value


def read_integer(table, key, where, default=REQUIRED, minimum=None):
    """``table[key]``, an integer >= ``minimum`` (if given), or ``default``."""
    value = _present(table, key, where, default)
    if value is default:
        return value
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{key_name(where, key)}: expected an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{key_name(where, key)}: must be at least {minimum}, got {value}")
    return value


def read_flag(table, key, where, default=REQUIRED):
    """``table[key]``, true or false, or ``default``."""
    value = _present(table, key, where, default)
    if value is not default and not isinstance(value, bool):
        raise ValueError(f"{key_name(where, key)}: expected true or false, got {value!r}")
    return value


def read_table(table, key, where, default=REQUIRED):
    """``table[key]``, a sub-table (dict), or ``default``."""
    value = _present(table, key, where, default)
    if value is not default and not isinstance(value, dict):
        raise ValueError(f"{key_name(where, key)}: expected a table ([{key_name(where, key)}]), "
                         f"got {type(value).__name__} {value!r}")
    return value


def read_tables(table, key, where):
    """``table[key]``, a list of sub-tables ([[key]] entries); [] if absent."""
    value = table.get(key, [])
    if not isinstance(value, list) or not all(isinstance(item, dict) for item in value):
        raise ValueError(f"{key_name(where, key)}: expected a list of tables ([[{key}]] entries), "
                         f"got {value!r}")
    return value


def check_range(value, key, lower=None, upper=None, *, lower_open=False, upper_open=False):
    """Raise ValueError naming ``key`` unless lower <= value <= upper (open ends if asked)."""
    too_low = lower is not None and (value <= lower if lower_open else value < lower)
    too_high = upper is not None and (value >= upper if upper_open else value > upper)
    if too_low or too_high:
        left = "-inf" if lower is None else f"{lower:g}"
        right = "inf" if upper is None else f"{upper:g}"
        interval = f"{'(' if lower_open or lower is None else '['}{left}, {right}" \
                   f"{')' if upper_open or upper is None else ']'}"
        raise ValueError(f"{key}: {value:g} is out of range; valid values lie in {interval}")
    return value


def _present(table, key, where, default):
    if key in table:
        return table[key]
    if default is REQUIRED:
        raise ValueError(f"{key_name(where, key)}: missing required key")
    return default


def _suggestion(word, options):
    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _here(where):
    return f" in [{where}]" if where else " at the top level"


__all__ = ["UNITS", "DIMENSIONS", "REQUIRED", "to_si", "to_si_array", "unit_factor",
           "dimension_name", "key_name", "check_keys", "check_range", "read_quantity",
           "read_quantities", "read_choice", "read_text", "read_integer", "read_flag",
           "read_table", "read_tables"]
