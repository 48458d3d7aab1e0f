"""The cubic-spline smoothing kernel of eq. (10), with the corrected normalisation.

``W(z, h) = Xi_n / h**n * f(z)``, ``z = |r_I - r_J| / h``, support ``z < 2``::

    f(z) = 1 - 3/2 z**2 + 3/4 z**3   for 0 <= z <= 1
         = 1/4 (2 - z)**3            for 1 <= z <= 2

The normalisation constants are ``Xi_1 = 2/3`` (the paper prints 3/2, a typo),
``Xi_2 = 10/(7 pi)`` and ``Xi_3 = 1/pi``, so that ``W`` integrates to one.

The kernel gradient is taken with respect to ``r_I`` of ``W(|r_I - r_J|, h)``
(``docs/numerics.md``): ``grad W = F_IJ * (r_J - r_I)`` with the
non-negative pair factor ``F_IJ = -W'(r) / r`` returned by :func:`pair_factor`.
All functions are numba kernels on scalars, usable from other kernels.
"""

import math

import numba

SUPPORT_RATIO = 2.0
"""The kernel support radius in units of the smoothing length h."""

NORMALISATION = (0.0, 2.0 / 3.0, 10.0 / (7.0 * math.pi), 1.0 / math.pi)
"""``Xi_n`` of eq. (10), indexed by dimension n = 1, 2, 3."""


@numba.njit(cache=True)
def kernel_value(distance, smoothing, dimension):
    """W(|r|, h) of eq. (10) [1/m**n]."""
    z = distance / smoothing
    if z >= 2.0:
        return 0.0
    if z <= 1.0:
        shape = 1.0 - 1.5 * z * z + 0.75 * z * z * z
    else:
        shape = 0.25 * (2.0 - z) ** 3
    return NORMALISATION[dimension] / smoothing**dimension * shape


@numba.njit(cache=True)
def pair_factor_scale(smoothing, dimension):
    """Constant Xi_n / h**(n+2) of :func:`pair_factor`."""
    return NORMALISATION[dimension] / smoothing ** (dimension + 2)


@numba.njit(cache=True)
def pair_factor(distance, smoothing, scale):
    """F = -W'(r)/r >= 0, so that grad W (w.r.t. r_I) = F * (r_J - r_I) [1/m**(n+2)].

    ``scale`` is :func:`pair_factor_scale` (h, n), hoisted out of pair loops:
    F = scale * (-f'(z)/z) with -f'(z)/z = 3 - 9z/4 (z <= 1), 3(2 - z)**2/(4z) (1 < z < 2).
    """
    z = distance / smoothing
    if z >= 2.0 or distance <= 0.0:
        return 0.0
    if z <= 1.0:
        return scale * (3.0 - 2.25 * z)
    return scale * 0.75 * (2.0 - z) * (2.0 - z) / z
