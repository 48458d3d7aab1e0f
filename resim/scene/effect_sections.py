"""The effect sections of a scene: ``effects = [...]`` and one section per named effect.

A scene names the physics it wants in the top-level list ``effects`` and gives each
effect's parameters in the section of the same name (``-`` spelled ``_``). The keys, their
units, defaults and ranges are each effect's ``schema`` (:mod:`resim.effects`); this module
reads any section generically against it and builds the effect's own ``Parameters``.
A section without its effect in the list is an error that says which effect to add; an
effect without its section (or a required parameter) is an error naming what is missing.
The values are SI after reading.
"""

from ..effects import EFFECT_NAMES, effect_class, section_names
from ..effects.base import REQUIRED
from .toml_values import (check_keys, check_range, key_name, read_choice, read_flag,
                          read_quantities, read_quantity, read_table)

SECTION_KEYS = tuple(section_names())
"""The scene sections of the registered effects."""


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
    """{effect name: its Parameters} of a parsed scene, in the order of ``effects = [...]``."""
    names = read_effect_list(data)
    for section, effect in section_names().items():
        if section in data and effect not in names:
            raise ValueError(f"[{section}]: the scene gives parameters of effect {effect!r} but "
                             f"does not call for it; add {effect!r} to effects = [...] or remove "
                             f"the section")
    parameters = {}
    for name in names:
        cls = effect_class(name)
        section = cls.section()
        if section not in data:
            raise ValueError(f"effects: {name!r} is called for but the scene has no [{section}] "
                             f"section; add it with {_required_keys(cls)}")
        parameters[name] = read_parameters(cls, read_table(data, section, ""), section)
    return parameters


def read_parameters(cls, table, where):
    """The effect class's ``Parameters`` from its section table, checked against its schema."""
    schema = list(cls.schema)
    if cls.variants:
        choice = _read(schema[0], table, where)
        schema += list(cls.variants[choice])
    check_keys(table, where, {p.key for p in schema},
               required=[p.key for p in schema if p.default is REQUIRED])
    values = {p.key: _read(p, table, where) for p in schema}
    parameters = cls.Parameters(**values)
    parameters.validate(where)
    return parameters


def _read(parameter, table, where):
    key = parameter.key
    if parameter.kind == "choice":
        return read_choice(table, key, parameter.choices, where, default=parameter.default)
    if parameter.kind == "flag":
        return read_flag(table, key, where, default=parameter.default)
    if parameter.kind == "quantities":
        value = read_quantities(table, key, parameter.dimension, where, lengths=parameter.lengths,
                                default=parameter.default)
        return value
    value = read_quantity(table, key, parameter.dimension, where, default=parameter.default)
    if value is not None and (parameter.lower is not None or parameter.upper is not None):
        check_range(value, key_name(where, key), parameter.lower, parameter.upper,
                    lower_open=parameter.lower_open, upper_open=parameter.upper_open)
    return value


def _required_keys(cls):
    required = [p.key for p in cls.schema if p.default is REQUIRED]
    text = " and ".join(required)
    if cls.variants:
        options = "; ".join(f"{choice}: " + ", ".join(p.key for p in group if p.default is REQUIRED)
                            for choice, group in cls.variants.items())
        text += f" and its parameters ({options})"
    return text


__all__ = ["SECTION_KEYS", "read_effect_list", "read_effects", "read_parameters"]
