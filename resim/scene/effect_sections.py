"""The effect sections of a scene: ``effects = [...]`` and one section per named effect.

A scene names the physics it wants in the top-level list ``effects`` and gives
each effect's parameters in the section of the same name (``-`` spelled ``_``):

==========================  ======================  =====================================
effect                      section                 parameters
==========================  ======================  =====================================
``"gravity"``               ``[gravity]``           water_density, oil_density [kg/m^3];
                                                    acceleration (9.80665 m/s^2);
                                                    direction (unit vector, default -y
                                                    in 2D (x-z cross-section), -z in 3D)
``"capillarity"``           ``[capillarity]``       model = "brooks-corey" (entry_pressure,
                                                    pore_size_index), "van-genuchten"
                                                    (alpha, n) or "table" (sw, pc);
                                                    max_pressure (the cap); leverett
                                                    (J-function scaling by sqrt(phi/k))
``"compressibility"``       ``[compressibility]``   rock, water, oil [1/Pa] (the model's
                                                    porosity is that at the initial pressure)
``"pressure-dependence"``   ``[pressure_dependence]`` permeability_coefficient c_k and/or
                                                    viscosity_coefficient c_mu [1/Pa],
                                                    reference_pressure, method
==========================  ======================  =====================================

A section without its effect in the list is an error that says which effect to
add; an effect without its section (or a required parameter) is an error naming
what is missing. The values are SI after reading.
"""

from dataclasses import dataclass

import numpy as np

from .units import (check_keys, check_range, read_choice, read_flag, read_quantities,
                    read_quantity, read_table, to_si)

GRAVITY, CAPILLARITY, COMPRESSIBILITY, PRESSURE_DEPENDENCE = (
    "gravity", "capillarity", "compressibility", "pressure-dependence")
EFFECT_NAMES = (GRAVITY, CAPILLARITY, COMPRESSIBILITY, PRESSURE_DEPENDENCE)
"""Names accepted in ``effects = [...]``."""

STANDARD_GRAVITY = 9.80665
"""[m/s^2]"""

CAPILLARY_MODELS = ("brooks-corey", "van-genuchten", "table")


def section_name(effect):
    """The scene section of an effect: its name with '-' written '_'."""
    return effect.replace("-", "_")


SECTIONS = {section_name(name): name for name in EFFECT_NAMES}
"""Section name -> effect name."""


@dataclass
class GravitySpec:
    """[gravity]: phase densities [kg/m^3], acceleration [m/s^2], direction (d,) or None
    (None: the last axis pointing down)."""

    water_density: float
    oil_density: float
    acceleration: float = STANDARD_GRAVITY
    direction: np.ndarray | None = None

    def vector(self, dimension):
        """The gravity vector g (d,) [m/s^2] of a ``dimension``-D model."""
        if self.direction is None:
            unit = np.zeros(dimension)
            unit[-1] = -1.0
        else:
            if self.direction.size != dimension:
                raise ValueError(f"gravity.direction: {self.direction.size} components given for "
                                 f"a {dimension}D model; give {dimension}")
            unit = self.direction / np.linalg.norm(self.direction)
        return self.acceleration * unit


@dataclass
class CapillaritySpec:
    """[capillarity]: the curve model and its parameters (SI), read into ``parameters``."""

    model: str
    parameters: dict


@dataclass
class CompressibilitySpec:
    """[compressibility]: rock, water and oil compressibilities [1/Pa] (constant; the
    equations are first order in c (p - p_initial), the model's porosity that at the
    initial pressure)."""

    rock: float
    water: float
    oil: float


@dataclass
class PressureDependence:
    """[pressure_dependence]: k(p) = k0 exp(c_k (p - p0)) and mu(p) = mu0 exp(c_mu (p - p0))
    (both phases), c_k, c_mu [1/Pa], p0 [Pa]; the nonlinear method "newton" or "picard".

    Both multiply the total mobility by exp((c_k - c_mu)(p - p0)); the fractional flow
    is unchanged because both viscosities scale alike.
    """

    permeability_coefficient: float
    reference_pressure: float
    method: str = "newton"
    viscosity_coefficient: float = 0.0

    @property
    def mobility_coefficient(self):
        """c_k - c_mu [1/Pa]: lambda_t(p) = lambda_t(p0) exp(that * (p - p0))."""
        return self.permeability_coefficient - self.viscosity_coefficient


@dataclass
class EffectSpecs:
    """The effects a scene names (in order) and their parameters (None when absent)."""

    names: list
    gravity: GravitySpec | None = None
    capillarity: CapillaritySpec | None = None
    compressibility: CompressibilitySpec | None = None
    pressure_dependence: PressureDependence | None = None

    def __contains__(self, name):
        return name in self.names


def read_effect_list(data, key="effects"):
    """The list of effect names of the top-level ``effects = [...]``."""
    effects = data.get(key, [])
    if not isinstance(effects, list) or not all(isinstance(name, str) for name in effects):
        raise ValueError(f"{key}: expected a list of effect names, got {effects!r}")
    for name in effects:
        if name not in EFFECT_NAMES:
            raise ValueError(f"{key}: unknown effect {name!r}; available: "
                             f"{', '.join(map(repr, EFFECT_NAMES))}")
    duplicated = sorted({name for name in effects if effects.count(name) > 1})
    if duplicated:
        raise ValueError(f"{key}: effect {duplicated[0]!r} is listed more than once")
    return list(effects)


def read_effects(data):
    """:class:`EffectSpecs` of a parsed scene: the list and every named effect's section."""
    names = read_effect_list(data)
    for section, effect in SECTIONS.items():
        if section in data and effect not in names:
            raise ValueError(f"[{section}]: the scene gives parameters of effect {effect!r} but "
                             f"does not call for it; add {effect!r} to effects = [...] or remove "
                             f"the section")
    specs = EffectSpecs(names)
    for effect in names:
        section = section_name(effect)
        if section not in data:
            raise ValueError(f"effects: {effect!r} is called for but the scene has no [{section}] "
                             f"section; add it with {_REQUIRED[effect]}")
        table = read_table(data, section, "")
        setattr(specs, section, _READERS[effect](table, section))
    return specs


def read_gravity(table, where=GRAVITY):
    """:class:`GravitySpec` of the [gravity] section."""
    check_keys(table, where, {"water_density", "oil_density", "acceleration", "direction"},
               required=("water_density", "oil_density"))
    spec = GravitySpec(
        water_density=read_quantity(table, "water_density", "density", where),
        oil_density=read_quantity(table, "oil_density", "density", where),
        acceleration=read_quantity(table, "acceleration", "acceleration", where,
                                   default=STANDARD_GRAVITY),
        direction=read_quantities(table, "direction", "dimensionless", where, lengths=(1, 2, 3),
                                  default=None),
    )
    for key in ("water_density", "oil_density", "acceleration"):
        check_range(getattr(spec, key), f"{where}.{key}", 0.0, lower_open=True)
    if spec.direction is not None:
        spec.direction = np.asarray(spec.direction, dtype=float)
        if not np.linalg.norm(spec.direction) > 0:
            raise ValueError(f"{where}.direction: {spec.direction.tolist()} has no direction; "
                             "give a non-zero vector, e.g. [0, -1] (down the second axis)")
    return spec


CAPILLARY_KEYS = {
    "brooks-corey": ({"entry_pressure": "pressure", "pore_size_index": "dimensionless",
                      "max_pressure": "pressure"}, ("entry_pressure", "pore_size_index")),
    "van-genuchten": ({"alpha": "compressibility", "n": "dimensionless",
                       "max_pressure": "pressure"}, ("alpha", "n")),
    "table": ({"sw": "dimensionless", "pc": "pressure"}, ("sw", "pc")),
}
"""Model -> (key -> dimension, required keys). van Genuchten's alpha is in 1/Pa."""

LEVERETT_KEYS = {"reference_permeability": "permeability", "reference_porosity": "dimensionless"}
"""Optional keys of every model: with ``leverett = true`` the curve is that of rock with the
reference permeability and porosity (default: their geometric means over the particles),
scaled elsewhere by sqrt(k_ref phi / (k phi_ref)) (Leverett J-function)."""


def read_capillarity(table, where=CAPILLARITY):
    """:class:`CapillaritySpec` of the [capillarity] section (curve checked when built)."""
    model = read_choice(table, "model", CAPILLARY_MODELS, where)
    dimensions, required = CAPILLARY_KEYS[model]
    check_keys(table, where, {"model", "leverett", *dimensions, *LEVERETT_KEYS}, required=required)
    leverett = read_flag(table, "leverett", where, default=False)
    for key in LEVERETT_KEYS:
        if key in table and not leverett:
            raise ValueError(f"{where}.{key}: only used with Leverett scaling; add "
                             f"leverett = true or remove {key}")
    parameters = {"leverett": leverett}
    for key, dimension in LEVERETT_KEYS.items():
        if key in table:
            parameters[key] = check_range(read_quantity(table, key, dimension, where),
                                          f"{where}.{key}", 0.0, 1.0 if key == "reference_porosity"
                                          else None, lower_open=True)
    for key, dimension in dimensions.items():
        if key not in table:
            continue
        if model == "table":
            parameters[key] = np.asarray([to_si(v, dimension, f"{where}.{key}[{k}]")
                                          for k, v in enumerate(_list(table, key, where))])
        else:
            parameters[key] = read_quantity(table, key, dimension, where)
    return CapillaritySpec(model, parameters)


def _list(table, key, where):
    value = table[key]
    if not isinstance(value, list):
        raise ValueError(f"{where}.{key}: expected a list of values, got {value!r}")
    return value


def read_compressibility(table, where=COMPRESSIBILITY):
    """:class:`CompressibilitySpec` of the [compressibility] section."""
    keys = ("rock", "water", "oil")
    check_keys(table, where, set(keys), required=keys)
    spec = CompressibilitySpec(*(read_quantity(table, key, "compressibility", where) for key in keys))
    for key in keys:
        check_range(getattr(spec, key), f"{where}.{key}", 0.0, 1e-6)
    if spec.rock + spec.water + spec.oil <= 0.0:
        raise ValueError(f"{where}: rock, water and oil compressibilities are all zero; give at "
                         "least one positive value or remove the effect")
    return spec


def read_pressure_dependence(table, where=section_name(PRESSURE_DEPENDENCE)):
    """:class:`PressureDependence` of the [pressure_dependence] section."""
    check_keys(table, where, {"permeability_coefficient", "viscosity_coefficient",
                              "reference_pressure", "method"}, required=("reference_pressure",))
    if "permeability_coefficient" not in table and "viscosity_coefficient" not in table:
        raise ValueError(f"{where}: give permeability_coefficient (k = k0 exp(c_k (p - p0))) "
                         "and/or viscosity_coefficient (mu = mu0 exp(c_mu (p - p0))), in 1/Pa")
    dependence = PressureDependence(
        read_quantity(table, "permeability_coefficient", "compressibility", where, default=0.0),
        read_quantity(table, "reference_pressure", "pressure", where),
        read_choice(table, "method", ("newton", "picard"), where, default="newton"),
        read_quantity(table, "viscosity_coefficient", "compressibility", where, default=0.0))
    for key in ("permeability_coefficient", "viscosity_coefficient"):
        check_range(getattr(dependence, key), f"{where}.{key}", -1e-4, 1e-4)
    if dependence.mobility_coefficient == 0.0:
        raise ValueError(f"{where}: permeability_coefficient - viscosity_coefficient is zero, so "
                         "the mobility does not depend on pressure; remove the effect")
    return dependence


_READERS = {GRAVITY: read_gravity, CAPILLARITY: read_capillarity,
            COMPRESSIBILITY: read_compressibility, PRESSURE_DEPENDENCE: read_pressure_dependence}

_REQUIRED = {
    GRAVITY: "water_density and oil_density",
    CAPILLARITY: "model and its parameters (brooks-corey: entry_pressure, pore_size_index; "
                 "van-genuchten: alpha, n; table: sw, pc)",
    COMPRESSIBILITY: "rock, water and oil compressibilities",
    PRESSURE_DEPENDENCE: "reference_pressure and permeability_coefficient and/or "
                         "viscosity_coefficient",
}
