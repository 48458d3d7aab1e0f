"""Hard case f: the discrete maximum principle under strong anisotropy (1000:1) at several
angles, on a lattice and a jittered cloud of the unit square.

Three problems, no source unless said, K = R(angle) diag(1, 1e-3) R(angle)^T:

* ``Dirichlet, fixed square``: p = 0 on the box boundary, p = 1 at the particles inside the
  central square [4/9, 5/9]^2 (the oblique-anisotropy test of the monotone finite-volume
  literature, with the hole's particles fixed instead of removed); bounds [0, 1];
* ``no-flow, two fixed``: no flow through the box boundary, p = 0 at the particle nearest
  (0.3, 0.5) and p = 1 at the one nearest (0.7, 0.5); bounds [0, 1];
* ``no-flow, well pair``: no flow through the box boundary, an injector (a source of
  WELL_RATE m^2/s per unit thickness at the particle nearest (0.3, 0.5), g = rate / V) and a
  producer at fixed p = 0 (the particle nearest (0.7, 0.5)). A positive source may only raise
  the pressure: the lower bound is 0, there is no upper bound, and the largest pressure sits
  at the injector (no particle without a source is above all its neighbours).

Each row gives the range of the free particles' pressures, whether it is inside the bounds
(to BOUND_TOLERANCE), the monotone scheme's Picard iterations, and the conservation numbers
of :mod:`resim.verification.conservation`.
"""

from dataclasses import dataclass, field

import numpy as np

from ..meshless.generators import lattice, perturbed_lattice
from .conservation import outcome_conservation
from .manufactured import rotated_tensor
from .problems import SEED_BASE, Problem
from .solving import solve

RATIO = 1e-3
"""Smallest over largest principal mobility of every case."""

ANGLES = (0.0, 22.5, 30.0, 45.0, 67.5)
"""Angles [degrees] of the large principal axis to the x axis."""

FIXED_SQUARE = (4.0 / 9.0, 5.0 / 9.0)
"""Corners (lower, upper) of the fixed central square of the Dirichlet case, on both axes."""

LOW_POINT, HIGH_POINT = (0.7, 0.5), (0.3, 0.5)
"""Where the no-flow cases fix p = 0 and p = 1 (or inject)."""

WELL_RATE = 0.1
"""Injection rate of the well-pair case [m^2/s per unit thickness]."""

BOUND_TOLERANCE = 1e-12
"""How far outside its bounds a pressure may be and still count as inside (the range is 1)."""

CASES = ("Dirichlet, fixed square", "no-flow, two fixed", "no-flow, well pair")


@dataclass
class MonotoneRow:
    """One scheme on one case, angle and cloud; NaN / None where it refused."""

    case: str
    angle: float
    cloud: str
    n_particles: int
    scheme: str
    lower: float
    upper: float
    minimum: float = float("nan")
    maximum: float = float("nan")
    peak_at_source: bool = None
    iterations: int = None
    converged: bool = None
    last_change: float = float("nan")
    """The monotone scheme's largest change in its last Picard step, over the pressure range."""
    limited_faces: int = None
    particle_balance: float = float("nan")
    rate_imbalance: float = float("nan")
    seconds: float = float("nan")
    message: str = ""
    points: np.ndarray = field(default=None, repr=False)
    """(N, 2) the cloud's positions, fixed (N,) the prescribed-pressure mask, pressure (N,)
    the solution (None if refused): for the figure."""
    fixed: np.ndarray = field(default=None, repr=False)
    pressure: np.ndarray = field(default=None, repr=False)

    @property
    def inside(self):
        """True when every free pressure lies within [lower, upper] to BOUND_TOLERANCE (None
        if refused)."""
        if self.message:
            return None
        return bool(self.minimum >= self.lower - BOUND_TOLERANCE
                    and self.maximum <= self.upper + BOUND_TOLERANCE)


def monotone_clouds(intervals, smoothing_ratio, jitter=0.25):
    """{name: unit-square cloud}: the lattice and the jittered lattice with ``intervals``."""
    name = f"{intervals + 1}x{intervals + 1}"
    return {f"lattice {name}": lattice((0, 0), (1, 1), 1.0 / intervals,
                                       smoothing_ratio=smoothing_ratio),
            f"jitter {jitter:g} {name}": perturbed_lattice(
                (0, 0), (1, 1), 1.0 / intervals, jitter, seed=SEED_BASE,
                smoothing_ratio=smoothing_ratio)}


def nearest(cloud, point):
    """Index of the particle nearest ``point`` (2,)."""
    return int(np.argmin(np.linalg.norm(cloud.points - np.asarray(point), axis=1)))


def no_flow(cloud):
    """``neumann`` argument of a no-flow box boundary."""
    wall = cloud.boundary_mask
    return wall, cloud.boundary_normals[wall], 0.0


def monotone_problem(case, cloud, angle):
    """(Problem, upper bound) of a case; Problem.exact holds the prescribed values (and zero
    elsewhere: there is no exact solution)."""
    n = cloud.n_particles
    mobility = np.ascontiguousarray(np.broadcast_to(rotated_tensor(angle, (1.0, RATIO)),
                                                    (n, 2, 2)))
    values, source, fixed = np.zeros(n), np.zeros(n), np.zeros(n, bool)
    neumann = None
    if case == CASES[0]:
        low, high = FIXED_SQUARE
        inner = np.all((cloud.points >= low) & (cloud.points <= high), axis=1)
        fixed = cloud.boundary_mask | inner
        values[inner] = 1.0
    else:
        low, high = nearest(cloud, LOW_POINT), nearest(cloud, HIGH_POINT)
        fixed[low] = True
        neumann = no_flow(cloud)
        if case == CASES[1]:
            fixed[high], values[high] = True, 1.0
        else:
            source[high] = WELL_RATE / cloud.volumes[high]
    upper = np.inf if source.any() else 1.0
    return Problem(cloud, mobility, values, source, fixed, neumann), upper


def monotone_row(case, angle, cloud_name, problem, upper, scheme):
    """:class:`MonotoneRow` of one solve."""
    outcome = solve(problem, scheme)
    row = MonotoneRow(case, angle, cloud_name, problem.cloud.n_particles, scheme, 0.0, upper,
                      message=outcome.message, points=problem.cloud.points,
                      fixed=problem.dirichlet, pressure=outcome.pressure)
    if not outcome.ok:
        return row
    free = ~problem.dirichlet
    pressure = outcome.pressure
    row.minimum, row.maximum = float(pressure[free].min()), float(pressure[free].max())
    if problem.source.any():
        row.peak_at_source = bool(int(np.argmax(pressure)) in np.flatnonzero(problem.source))
    limited = outcome.info.nonlinear
    if limited is not None and hasattr(limited, "limited_faces"):
        row.iterations, row.converged = limited.iterations, bool(limited.converged)
        row.limited_faces = limited.limited_faces
        row.last_change = float(limited.history[-1]) if limited.history else 0.0
    balance = outcome_conservation(problem, outcome)
    row.particle_balance, row.rate_imbalance = balance.particle, balance.imbalance
    row.seconds = outcome.seconds
    return row


def maximum_principle(schemes, smoothing_ratio, intervals=44, angles=ANGLES, cases=CASES,
                      progress=None):
    """Case f for every scheme, case, angle and cloud; list of :class:`MonotoneRow`."""
    rows = []
    for cloud_name, cloud in monotone_clouds(intervals, smoothing_ratio).items():
        for case in cases:
            if progress:
                progress(f"maximum principle: {case}, {cloud_name}")
            for angle in angles:
                problem, upper = monotone_problem(case, cloud, angle)
                rows += [monotone_row(case, angle, cloud_name, problem, upper, scheme)
                         for scheme in schemes]
    return rows
