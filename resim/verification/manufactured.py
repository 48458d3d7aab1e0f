"""Exact solutions used by the verification: pressures, gradients, Hessians, mobility fields.

Everything here is closed-form and vectorised over points (N, 2) [m]; pressures are in Pa,
gradients (N, 2) in Pa/m, Hessians (N, 2, 2) in Pa/m**2. The source of a manufactured
problem with mobility M is ``g = -div(M grad p) = -(div M) . grad p - M : Hess p`` [1/s].
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Polynomial:
    """p = constant + gradient . r + 1/2 r^T hessian r (at most quadratic), in 2D."""

    constant: float
    linear: tuple
    quadratic: tuple = ((0.0, 0.0), (0.0, 0.0))
    description: str = ""

    def pressure(self, points):
        """(N,) p at points (N, 2)."""
        hessian = np.asarray(self.quadratic, dtype=float)
        return (self.constant + points @ np.asarray(self.linear, dtype=float)
                + 0.5 * np.einsum("na,ab,nb->n", points, hessian, points))

    def gradient(self, points):
        """(N, 2) grad p."""
        return np.asarray(self.linear, dtype=float) + points @ np.asarray(self.quadratic, dtype=float)

    def hessian(self, points):
        """(N, 2, 2) Hess p (constant)."""
        return np.broadcast_to(np.asarray(self.quadratic, dtype=float), (points.shape[0], 2, 2))


FIG1_PRESSURE = Polynomial(17.0, (11.0, 5.0), description="p = 11x + 5y + 17")
"""The linear pressure of the paper's Fig. 1."""

FIG2_PRESSURE = Polynomial(8.5, (0.0, 0.0), ((11.0, 0.0), (0.0, 5.0)),
                           description="p = (11x^2 + 5y^2 + 17) / 2")
"""The quadratic pressure of the paper's Fig. 2."""


@dataclass(frozen=True)
class LinearTensorField:
    """M(r) = constant + x slope_x + y slope_y, each (2, 2) symmetric [m**2/(Pa s)]."""

    constant: tuple
    slope_x: tuple = ((0.0, 0.0), (0.0, 0.0))
    slope_y: tuple = ((0.0, 0.0), (0.0, 0.0))
    description: str = ""

    def values(self, points):
        """(N, 2, 2) M at points (N, 2)."""
        return (np.asarray(self.constant, dtype=float)
                + points[:, 0, None, None] * np.asarray(self.slope_x, dtype=float)
                + points[:, 1, None, None] * np.asarray(self.slope_y, dtype=float))

    def divergence(self):
        """(2,) (div M)_b = d M_xb / dx + d M_yb / dy (constant for a linear field)."""
        return np.asarray(self.slope_x, dtype=float)[0] + np.asarray(self.slope_y, dtype=float)[1]

    def operator(self, solution, points):
        """(N,) exact div(M grad p) for a solution with ``gradient`` and ``hessian``."""
        return (solution.gradient(points) @ self.divergence()
                + np.einsum("nab,nab->n", self.values(points), solution.hessian(points)))


FIG1_CONSTANT = LinearTensorField(((6.0, 3.0), (3.0, 5.0)), description="M = [[6, 3], [3, 5]]")
"""Eq. (33a): homogeneous anisotropic mobility."""

FIG1_LINEAR = LinearTensorField(
    ((10.0, 2.0), (2.0, 4.0)), ((10.0, 2.0), (2.0, 4.0)), ((6.0, 2.0), (2.0, 1.0)),
    description="M = [[10+10x+6y, 2+2x+2y], [2+2x+2y, 4+4x+y]]")
"""Eq. (33b): linear heterogeneous mobility (div(M grad p) = 147 for the Fig. 1 pressure)."""


@dataclass(frozen=True)
class SmoothSolution:
    """p = amplitude sin(1.3 pi x / L) cosh(0.9 pi y / L), L the box length [m]."""

    length: float
    amplitude: float = 0.1

    @property
    def description(self):
        return f"p = sin(1.3 pi x/L) cosh(0.9 pi y/L) * {self.amplitude:g}, L = {self.length:g} m"

    def _rates(self):
        return 1.3 * np.pi / self.length, 0.9 * np.pi / self.length

    def pressure(self, points):
        """(N,) p."""
        a, b = self._rates()
        return self.amplitude * np.sin(a * points[:, 0]) * np.cosh(b * points[:, 1])

    def gradient(self, points):
        """(N, 2) grad p."""
        a, b = self._rates()
        x, y = points[:, 0], points[:, 1]
        return self.amplitude * np.column_stack([a * np.cos(a * x) * np.cosh(b * y),
                                                 b * np.sin(a * x) * np.sinh(b * y)])

    def hessian(self, points):
        """(N, 2, 2) Hess p."""
        a, b = self._rates()
        x, y = points[:, 0], points[:, 1]
        value = self.amplitude * np.sin(a * x) * np.cosh(b * y)
        mixed = self.amplitude * a * b * np.cos(a * x) * np.sinh(b * y)
        return np.stack([np.stack([-a * a * value, mixed], axis=-1),
                         np.stack([mixed, b * b * value], axis=-1)], axis=-2)


@dataclass(frozen=True)
class InclusionSolution:
    """phi = (|r - c|^2 - R^2) s(r) with s = 1 + 1/2 * smooth(r); p = phi outside, phi/kappa inside.

    With M_inside = kappa M_outside, p is continuous (phi = 0 on the circle) and so is the
    normal flux M grad p, for any constant M; the source ``-M : Hess phi`` is one expression
    on both sides.
    """

    centre: tuple
    radius: float
    length: float

    @property
    def description(self):
        return ("p = phi outside, phi/kappa inside, phi = (|r-c|^2 - R^2) s, "
                f"s = 1 + 0.5 sin(1.3 pi x/L) cosh(0.9 pi y/L)/10, c = {tuple(self.centre)}, "
                f"R = {self.radius:g} m")

    def _parts(self, points):
        smooth = SmoothSolution(self.length)
        offset = points - np.asarray(self.centre, dtype=float)
        q = np.einsum("na,na->n", offset, offset) - self.radius**2
        s = 1.0 + 0.5 * smooth.pressure(points)
        return q, 2.0 * offset, s, 0.5 * smooth.gradient(points), 0.5 * smooth.hessian(points)

    def potential(self, points):
        """(N,) phi."""
        q, _, s, _, _ = self._parts(points)
        return q * s

    def pressure(self, points, inside, kappa):
        """(N,) p = phi / kappa where ``inside`` (N,) bool, phi elsewhere."""
        return self.potential(points) / np.where(inside, kappa, 1.0)

    def hessian(self, points):
        """(N, 2, 2) Hess phi = s Hess q + grad q (x) grad s + grad s (x) grad q + q Hess s."""
        q, grad_q, s, grad_s, hess_s = self._parts(points)
        cross = np.einsum("na,nb->nab", grad_q, grad_s)
        return (2.0 * s[:, None, None] * np.eye(2) + cross + np.swapaxes(cross, 1, 2)
                + q[:, None, None] * hess_s)


def constant_tensor_source(tensor, hessian):
    """(N,) g = -M : Hess p for a constant tensor (2, 2) and Hessians (N, 2, 2)."""
    return -np.einsum("ab,nab->n", np.asarray(tensor, dtype=float), hessian)


def rotated_tensor(angle_degrees, principal):
    """(2, 2) R(angle) diag(principal) R(angle)^T."""
    angle = np.deg2rad(angle_degrees)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return rotation @ np.diag(principal) @ rotation.T


@dataclass(frozen=True)
class PeakSolution:
    """p = sin(pi x / L) sin(pi y / L): zero on the box boundary, an interior maximum 1 at the
    centre (where a limiter has to act), L the box length [m]."""

    length: float

    @property
    def description(self):
        return f"p = sin(pi x/L) sin(pi y/L), L = {self.length:g} m"

    def pressure(self, points):
        """(N,) p."""
        a = np.pi / self.length
        return np.sin(a * points[:, 0]) * np.sin(a * points[:, 1])

    def hessian(self, points):
        """(N, 2, 2) Hess p."""
        a = np.pi / self.length
        x, y = points[:, 0], points[:, 1]
        value = np.sin(a * x) * np.sin(a * y)
        mixed = a * a * np.cos(a * x) * np.cos(a * y)
        return np.stack([np.stack([-a * a * value, mixed], axis=-1),
                         np.stack([mixed, -a * a * value], axis=-1)], axis=-2)
