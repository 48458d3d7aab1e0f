"""Units at the edge: scene and model values to SI floats, read from checked tables.

A value in a scene or model file is either a number, taken as already SI, or a
string of one number and a unit such as ``"100 mD"``, ``"5 cP"``, ``"200 bar"``,
``"500 m3/day"``, ``"30 day"``, ``"40 deg"`` or ``"1000 kg/m3"``, the unit parsed by
one module-level pint registry :data:`UNITS` (the string is checked to be a number and a
unit expression first: pint would evaluate any arithmetic, and ``"9**9**9 m3/day"`` hung
the process). The reservoir engineers' spellings are read their way: ``mD``/``md`` is the
millidarcy (pint alone reads them as the milli-debye and the milliday), ``D`` the darcy,
``cp`` the centipoise (pint: the cup); a digit after a unit name is a power (``m3`` =
m**3, ``m2`` = m**2). Oilfield units: ``bbl`` = ``barrel`` = ``STB`` = 42 US gallons =
0.158987294928 m**3 (pint's barrel is 31.5 gallons), ``Mstb``, ``MMstb``; ``scf`` = 1 ft**3
at standard conditions, ``Mscf`` = 1e3 scf, ``MMscf`` = 1e6 scf (M is the Roman thousand,
not mega); ``psia`` = psi and ``psig`` = psi above the standard atmosphere (14.6959 psi =
101325 Pa, :data:`resim.constants.STANDARD_ATMOSPHERE`). Surface volumes (STB, scf) are
taken as volumes; resim's fluids have no formation volume factors, so a surface rate is a
reservoir rate. An angle is refused where a dimensionless number is meant (pint counts a
degree as dimensionless: ``porosity = "20 deg"`` would be 0.349).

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


from ..constants import STANDARD_ATMOSPHERE


def _import_pint():
    """pint, imported with dask hidden unless the host has imported dask already: pint
    imports dask whenever it is installed (for quantities of dask arrays, which resim never
    makes), and that cost every run 67 MB and 0.1 s (dask is installed for studies). The
    host's ``sys.modules`` is left as it was."""
    import sys

    if "dask" in sys.modules or "pint" in sys.modules:
        import pint
        return pint
    sys.modules["dask"] = None           # "import dask" raises ImportError meanwhile
    try:
        import pint
    finally:
        del sys.modules["dask"]
    return pint


pint = _import_pint()


def _reservoir_spellings(text):
    """Rewrite ``mD``/``md``/``D``/``cp`` as millidarcy/darcy/centipoise and ``m3`` as
    ``m**3`` before pint parses."""
    text = re.sub(r"(?<![\w.])m[Dd](?!\w)", "millidarcy", text)
    text = re.sub(r"(?<![\w.])D(?!\w)", "darcy", text)
    text = re.sub(r"(?<![\w.])cp(?!\w)", "centipoise", text)
    return re.sub(r"\b([A-Za-z]+)([23])\b", r"\1**\2", text)


UNITS = pint.UnitRegistry(preprocessors=[_reservoir_spellings], on_redefinition="ignore")
"""The one unit registry of resim (pint), with the reservoir spellings and oilfield units
of the module docstring."""

for _definition in ("barrel = 42 * gallon = bbl", "STB = barrel = stb", "Mstb = 1000 * STB",
                    "MMstb = 1000000 * STB", "scf = foot ** 3", "Mscf = 1000 * scf",
                    "MMscf = 1000000 * scf", "psia = psi"):
    UNITS.define(_definition)

PSIG_OFFSET = STANDARD_ATMOSPHERE / float(UNITS.Quantity(1, "psi").to("Pa").magnitude)
"""The standard atmosphere in psi (14.6959...): ``x psig`` is ``x + PSIG_OFFSET`` psia."""

ANGLE_UNITS = frozenset({"radian", "degree", "arcminute", "arcsecond", "turn", "gradian",
                         "steradian", "revolution"})
"""Units pint counts as dimensionless that are refused where a dimensionless number is meant."""

QUANTITY = re.compile(r"^\s*(?P<number>[-+]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|nan|inf))"
                      r"\s*(?P<unit>.*?)\s*$", re.IGNORECASE)
_FACTOR = r"[A-Za-z_%][A-Za-z_0-9%]*(?:\s*(?:\*\*|\^)\s*-?\d{1,2})?"
UNIT_EXPRESSION = re.compile(rf"^(?:1\s*/\s*)?{_FACTOR}(?:\s*[*/]?\s*{_FACTOR})*$")
"""A unit: names with small integer powers, multiplied or divided (``m3/day``, ``1/bar``,
``kg/m^3``); no numbers or arithmetic of any other kind."""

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
    quantity = _quantity(text, dimension, example, key)
    target = UNITS.Quantity(1, si_unit)
    if quantity.dimensionality != target.dimensionality:
        raise ValueError(f"{key}: {text!r} has dimension of {dimension_name(quantity)}, "
                         f"expected {dimension} (e.g. '{example}')")
    if dimension == "dimensionless" and \
            any(name in ANGLE_UNITS for name, _ in quantity.unit_items()):
        raise ValueError(f"{key}: {text!r} is an angle, expected a dimensionless number "
                         f"(e.g. '{example}' or '20 %')")
    return float(quantity.to(si_unit).magnitude)


def _quantity(text, dimension, example, key):
    """The pint quantity of ``text``: one number and a unit expression (or none)."""
    return parse_quantity(text, key, f"(expected a {dimension} as a number and a unit, e.g. "
                                     f"'{example}')")


def parse_quantity(text, key, expected="(expected a number and a unit, e.g. '3 cP')"):
    """The pint quantity of ``text``, one number and a unit expression (or none), of any
    dimension (``psig`` read as psi above the standard atmosphere); ValueError naming
    ``key`` otherwise."""
    invalid = f"{key}: {text!r} is not a valid quantity"
    match = QUANTITY.match(text)
    unit = match["unit"] if match else None
    if match is None or (unit and not UNIT_EXPRESSION.match(unit)):
        raise ValueError(f"{invalid} {expected}")
    number = float(match["number"])
    if unit == "psig":
        return UNITS.Quantity(number + PSIG_OFFSET, "psi")
    try:
        return UNITS.Quantity(number, unit) if unit else UNITS.Quantity(number)
    except Exception as error:  # pint raises several unrelated types for bad units
        raise ValueError(f"{invalid}: {error} {expected}") from None


def _check_bare_number(number, dimension, example, key):
    limit = BARE_NUMBER_LIMITS.get(dimension)
    if limit is not None and abs(number) > limit:
        si_unit = DIMENSIONS[dimension][0]
        raise ValueError(f"{key}: a bare number is taken as SI, and {number:g} {si_unit} is not a "
                         f"plausible {dimension}; give the unit, e.g. '{example}'")


__all__ = ["UNITS", "DIMENSIONS", "to_si", "to_si_array", "unit_factor", "dimension_name",
           "parse_quantity"]
