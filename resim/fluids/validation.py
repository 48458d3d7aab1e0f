"""Checks shared by the fluid property models: fractions, positive numbers, table columns.

Each raises ValueError naming the quantity and saying what would be valid.
"""

import numpy as np


def check_fraction(name, value, lower_open=False):
    """A float in [0, 1] (or (0, 1] when ``lower_open``); ValueError naming ``name`` otherwise."""
    value = float(value)
    low_ok = value > 0 if lower_open else value >= 0
    if not (np.isfinite(value) and low_ok and value <= 1):
        valid = "(0, 1]" if lower_open else "[0, 1]"
        raise ValueError(f"{name} must be in {valid}; got {value!r}")
    return value


def check_positive(name, value):
    """A finite float > 0; ValueError naming ``name`` otherwise."""
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return value


def check_end_points(swc, sor):
    """(swc, sor) as fractions with swc + sor < 1 (a mobile saturation range must remain)."""
    swc, sor = check_fraction("swc", swc), check_fraction("sor", sor)
    if not swc + sor < 1:
        raise ValueError(f"swc + sor must be < 1 (a mobile saturation range must remain); "
                         f"got swc={swc!r}, sor={sor!r}, swc + sor={swc + sor!r}")
    return swc, sor


def table_column(name, values, unit_interval=True):
    """A finite 1-D float column of >= 2 entries (in [0, 1] if ``unit_interval``)."""
    column = np.array(values, dtype=float)
    if column.ndim != 1 or column.size < 2:
        raise ValueError(f"table column {name} must be 1-D with at least 2 entries; "
                         f"got shape {column.shape}")
    if not np.isfinite(column).all():
        raise ValueError(f"table column {name} must be finite; got {column.tolist()}")
    if unit_interval and (column.min() < 0 or column.max() > 1):
        raise ValueError(f"table column {name} must lie in [0, 1]; got values from "
                         f"{column.min()!r} to {column.max()!r}")
    return column


def check_monotone(name, column, ok, requirement):
    """Raise ValueError at the first False of ``ok`` (N - 1,): ``column`` is not ``requirement``."""
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise ValueError(f"table column {name} must be {requirement}; entries {i} and {i + 1} "
                         f"are {float(column[i])!r} and {float(column[i + 1])!r}")
