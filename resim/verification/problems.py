"""The paper's test set-up (Section 5): box, refinement levels, clouds, manufactured problems.

The domain is the square [0, 4.9 m]^2; level k has spacing 0.245 m / 2**k. Particle
distributions are the lattice ("uniform") and lattices whose interior particles are
jittered by a uniform offset of up to ``jitter * spacing`` per axis. The optional circular
inclusion (paper's Fig. 3b) sits at (2.45, 2.45) m with radius 1.2 m.
"""

from dataclasses import dataclass

import numpy as np

from ..meshless.generators import inclusion_lattice, lattice, perturbed_lattice
from .manufactured import (InclusionSolution, PeakSolution, SmoothSolution,
                           constant_tensor_source)

BOX_LENGTH = 4.9
"""Side of the square domain [m]."""

BASE_SPACING = 0.245
"""Particle spacing of level 0 [m]."""

INCLUSION_CENTRE = (2.45, 2.45)
INCLUSION_RADIUS = 1.2

DISTRIBUTIONS = {"uniform": 0.0, "weakly distorted": 0.1, "highly distorted": 0.25}
"""Particle distribution name -> jitter (fraction of the spacing)."""

SEED_BASE = 2017
"""Level k of a jittered cloud uses the random seed SEED_BASE + k."""


def level_spacing(level):
    """Spacing [m] of refinement level k = 0, 1, ...: 0.245 / 2**k."""
    return BASE_SPACING / 2**level


def box_cloud(spacing, jitter=0.0, *, inclusion=False, seed=SEED_BASE, smoothing_ratio):
    """A cloud of the 4.9 m square: lattice, jittered lattice, with or without the inclusion."""
    corners = ((0.0, 0.0), (BOX_LENGTH, BOX_LENGTH))
    if inclusion:
        return inclusion_lattice(*corners, spacing, INCLUSION_CENTRE, INCLUSION_RADIUS,
                                 jitter=jitter, seed=seed, smoothing_ratio=smoothing_ratio)
    if jitter:
        return perturbed_lattice(*corners, spacing, jitter, seed=seed,
                                 smoothing_ratio=smoothing_ratio)
    return lattice(*corners, spacing, smoothing_ratio=smoothing_ratio)


@dataclass(frozen=True, eq=False)
class Problem:
    """A Dirichlet problem with known solution on a cloud.

    mobility (N, 2, 2) [m**2/(Pa s)]; exact (N,) [Pa]; source (N,) [1/s]; dirichlet (N,)
    bool: the particles whose pressure is prescribed (to the exact value); neumann: the
    ``neumann=(mask, normals, flux)`` argument of :func:`resim.solve_pressure` or None.
    """

    cloud: object
    mobility: np.ndarray
    exact: np.ndarray
    source: np.ndarray
    dirichlet: np.ndarray
    neumann: tuple = None

    @property
    def dirichlet_condition(self):
        """The ``dirichlet=(mask, values)`` argument of :func:`resim.solve_pressure`."""
        return self.dirichlet, self.exact[self.dirichlet]


def smooth_problem(cloud, tensor, length=BOX_LENGTH):
    """Constant tensor (2, 2), the smooth manufactured solution, Dirichlet on the box boundary."""
    solution = SmoothSolution(length)
    points = cloud.points
    mobility = np.broadcast_to(np.asarray(tensor, dtype=float), (cloud.n_particles, 2, 2))
    return Problem(cloud, np.ascontiguousarray(mobility), solution.pressure(points),
                   constant_tensor_source(tensor, solution.hessian(points)), cloud.boundary_mask)


def peak_problem(cloud, tensor, length=BOX_LENGTH):
    """Constant tensor (2, 2), the interior-maximum solution :class:`PeakSolution`, Dirichlet
    on the box boundary."""
    solution = PeakSolution(length)
    points = cloud.points
    mobility = np.broadcast_to(np.asarray(tensor, dtype=float), (cloud.n_particles, 2, 2))
    return Problem(cloud, np.ascontiguousarray(mobility), solution.pressure(points),
                   constant_tensor_source(tensor, solution.hessian(points)), cloud.boundary_mask)


def inclusion_problem(cloud, tensor, kappa, centre=INCLUSION_CENTRE, radius=INCLUSION_RADIUS,
                      length=BOX_LENGTH):
    """M = tensor outside, kappa * tensor inside (region 1, interface included); see
    :class:`resim.verification.manufactured.InclusionSolution`."""
    solution = InclusionSolution(tuple(centre), radius, length)
    points = cloud.points
    inside = cloud.region == 1
    scale = np.where(inside, kappa, 1.0)
    mobility = scale[:, None, None] * np.asarray(tensor, dtype=float)
    return Problem(cloud, np.ascontiguousarray(mobility), solution.pressure(points, inside, kappa),
                   constant_tensor_source(tensor, solution.hessian(points)), cloud.boundary_mask)


def distance_to_box_boundary(points, lower=(0.0, 0.0), upper=(BOX_LENGTH, BOX_LENGTH)):
    """(N,) distance [m] from each point (N, d) to the boundary of the box [lower, upper]."""
    return np.minimum(points - np.asarray(lower), np.asarray(upper) - points).min(axis=1)
