"""Manufactured solutions, error norms and rate fits shared by the tests.

A manufactured solution is a pressure p(r) with its gradient and Hessian; for a
constant mobility M the source is g = -M : Hess(p) (so that -div(M grad p) = g).
"""

import numpy as np


def fitted_rate(spacings, errors):
    """Slope of log(error) against log(spacing), by np.polyfit."""
    return float(np.polyfit(np.log(spacings), np.log(errors), 1)[0])


def relative_l2_error(cloud, pressure, exact):
    """Volume-weighted discrete L2 error of eq. (40), relative to the exact field."""
    volumes = cloud.volumes
    return float(np.sqrt(volumes @ (pressure - exact) ** 2 / (volumes @ exact**2)))


def source_for(mobility, hessian):
    """g = -M : Hess(p) for a constant mobility (d, d) and hessians (N, d, d)."""
    return -np.einsum("ab,nab->n", mobility, hessian)


def on_face(cloud, axis, side):
    """(N,) particles on the box face x_axis = min (side 0) or max (side 1)."""
    coordinate = cloud.points[:, axis]
    target = coordinate.min() if side == 0 else coordinate.max()
    return cloud.boundary_mask & (np.abs(coordinate - target) < 1e-9 * cloud.spacing)


def rotation(angle_degrees):
    """2D rotation matrix."""
    t = np.deg2rad(angle_degrees)
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


class SinCosh:
    """p = sin(a x) cosh(b y) [cos(c z)] / 10, a = 1.3 pi/L, b = 0.9 pi/L, c = 0.7 pi/L.

    In 1D only the sine factor is kept; NUMERICS.md item 3 uses the 2D form on L = 4.9.
    """

    def __init__(self, length, dimension=2):
        self.a, self.b, self.c = 1.3 * np.pi / length, 0.9 * np.pi / length, 0.7 * np.pi / length
        self.dimension = dimension

    def _factors(self, x):
        a, b, c = self.a, self.b, self.c
        ones = np.ones(len(x))
        fx = (np.sin(a * x[:, 0]), a * np.cos(a * x[:, 0]), -a * a * np.sin(a * x[:, 0]))
        fy = (np.cosh(b * x[:, 1]), b * np.sinh(b * x[:, 1]), b * b * np.cosh(b * x[:, 1])) \
            if self.dimension > 1 else (ones, 0 * ones, 0 * ones)
        fz = (np.cos(c * x[:, 2]), -c * np.sin(c * x[:, 2]), -c * c * np.cos(c * x[:, 2])) \
            if self.dimension > 2 else (ones, 0 * ones, 0 * ones)
        return [fx, fy, fz][: self.dimension]

    def value(self, x):
        return np.prod([f[0] for f in self._factors(x)], axis=0) / 10.0

    def gradient(self, x):
        factors = self._factors(x)
        d = self.dimension
        out = np.empty((len(x), d))
        for a in range(d):
            out[:, a] = np.prod([f[1] if k == a else f[0] for k, f in enumerate(factors)], axis=0)
        return out / 10.0

    def hessian(self, x):
        factors = self._factors(x)
        d = self.dimension
        out = np.empty((len(x), d, d))
        for a in range(d):
            for b in range(d):
                terms = []
                for k, f in enumerate(factors):
                    order = (k == a) + (k == b)
                    terms.append(f[order])
                out[:, a, b] = np.prod(terms, axis=0)
        return out / 10.0


class CosExp:
    """p = cos(1.7 x) exp(0.8 y) on the unit square (used with prescribed fluxes)."""

    def value(self, x):
        return np.cos(1.7 * x[:, 0]) * np.exp(0.8 * x[:, 1])

    def gradient(self, x):
        e = np.exp(0.8 * x[:, 1])
        return np.column_stack([-1.7 * np.sin(1.7 * x[:, 0]) * e, 0.8 * np.cos(1.7 * x[:, 0]) * e])

    def hessian(self, x):
        e = np.exp(0.8 * x[:, 1])
        s, c = np.sin(1.7 * x[:, 0]), np.cos(1.7 * x[:, 0])
        out = np.empty((len(x), 2, 2))
        out[:, 0, 0] = -1.7**2 * c * e
        out[:, 1, 1] = 0.64 * c * e
        out[:, 0, 1] = out[:, 1, 0] = -1.7 * 0.8 * s * e
        return out
