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

Reading values out of parsed TOML tables, with the key named in every error, is
:mod:`resim.scene.toml_values`.

SI targets: length m, area/permeability m**2, viscosity Pa s, pressure Pa, rate
m**3/s, volume m**3, time s, density kg/m**3, angle rad, dimensionless 1, inverse pressure 1/Pa.
"""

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
    "inverse pressure": ("1/Pa", "1e-5 1/bar"),
    "acceleration": ("m/s**2", "9.80665 m/s^2"),
    "memory": ("byte", "16 GiB"),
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


__all__ = ["UNITS", "DIMENSIONS", "to_si", "to_si_array", "unit_factor", "dimension_name"]
