"""Values out of parsed TOML tables (dicts), checked and converted, the key named in every error.

The ``read_*`` functions take one value out of a table, check its type, convert it to SI
(:mod:`resim.scene.units`) and name the key (``where.key``) in every error;
:func:`check_keys` rejects unknown keys with the nearest valid one suggested and names
missing required keys; :func:`check_range` checks a converted value.
"""

import difflib
import math

import numpy as np

from ..effects.base import REQUIRED
from .units import to_si, to_si_array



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
    """Raise ValueError naming ``key`` unless ``value`` is a finite real number with
    lower <= value <= upper (open ends if asked); TypeError for what is not a number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{key}: expected a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{key}: {value!r} is not a finite number")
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


__all__ = ["REQUIRED", "key_name", "check_keys", "check_range", "read_quantity",
           "read_quantities", "read_choice", "read_text", "read_integer", "read_flag",
           "read_table", "read_tables"]
