"""Functions of the water saturation tabulated on a uniform grid: built in numpy, read in numba.

A table is ``(saturations (K,), values (K,))`` on K uniform points of an interval,
:data:`resim.constants.SATURATION_TABLE_POINTS` by default. :func:`table_lookup` is the
numba kernel (scalar in, scalar out), :func:`lookup` its vectorised numpy twin; both
interpolate linearly and hold the end values beyond the ends.
"""

import numba
import numpy as np

from ..constants import SATURATION_TABLE_POINTS


def uniform_table(function, lowest, highest, points=SATURATION_TABLE_POINTS):
    """(saturations (points,), function(saturations) (points,)) on [lowest, highest]."""
    lowest, highest = float(lowest), float(highest)
    if not (np.isfinite(lowest) and np.isfinite(highest) and lowest < highest):
        raise ValueError(f"lowest and highest must be finite with lowest < highest; got "
                         f"lowest={lowest!r}, highest={highest!r}")
    if int(points) != points or points < 2:
        raise ValueError(f"points must be an integer >= 2; got {points!r}")
    saturations = np.linspace(lowest, highest, int(points))
    return saturations, np.asarray(function(saturations), dtype=float)


def lookup(table, saturation):
    """Table values (N,) at saturations (N,) [-]; ``table`` = (table_s (K,), table_v (K,))."""
    table_s, table_v = table
    return np.interp(np.asarray(saturation, dtype=float), table_s, table_v)


@numba.njit(cache=True)
def table_lookup(s, table_s, table_v):
    """Value at ``s`` of the table (table_s (K,) uniform, table_v (K,)), clamped.

    Linear interpolation between the grid points; table_v[0] below table_s[0] and
    table_v[K - 1] above table_s[K - 1]. Scalar in, scalar out.
    """
    n = table_s.shape[0]
    position = (s - table_s[0]) / (table_s[n - 1] - table_s[0]) * (n - 1)
    if position <= 0.0:
        return table_v[0]
    if position >= n - 1:
        return table_v[n - 1]
    k = int(position)
    w = position - k
    return (1.0 - w) * table_v[k] + w * table_v[k + 1]


@numba.njit(cache=True)
def secant_bounds(table_s, table_v):
    """(up (K,), down (K,)): at every point k of a non-decreasing table the largest secant
    slope to a point above, max over m > k of (v_m - v_k) / (s_m - s_k), and to a point
    below, max over m < k of (v_k - v_m) / (s_k - s_m) (0 at the ends that have none).

    For the table's piecewise linear function the secant from any s between two points to
    any point above (below) is at most the larger ``up`` (``down``) of those two points: on
    a linear piece a secant to a fixed point is monotone in s.
    """
    n = table_s.shape[0]
    up = np.zeros(n)
    down = np.zeros(n)
    for k in range(n):
        for m in range(k + 1, n):
            slope = (table_v[m] - table_v[k]) / (table_s[m] - table_s[k])
            if slope > up[k]:
                up[k] = slope
            if slope > down[m]:
                down[m] = slope
    return up, down
