"""Hard cases beyond the paper: each function returns a list of plain result rows.

a. :func:`rotated_anisotropy`: strong rotated anisotropy, discrete maximum principle;
b. :func:`high_contrast_inclusion`: the inclusion solution with contrast 1e-4 and 1e4;
c. :func:`distorted_clouds`: jitter 0.4 and a smoothly distorted lattice;
d. :func:`degenerate_neighbourhoods`: an isolated particle, a collinear neighbourhood.
The pressure-dependent mobility case (e) is :mod:`resim.verification.nonlinear_case`, the
maximum principle under strong anisotropy (f) :mod:`resim.verification.monotonicity`.
"""

from dataclasses import dataclass, field

import numpy as np

from ..meshless.generators import cloud_from_points, distorted_lattice, lattice, perturbed_lattice
from .conservation import outcome_conservation
from .convergence import TENSORS, fit_rate, schemes_for
from .manufactured import rotated_tensor
from .problems import (BOX_LENGTH, SEED_BASE, Problem, box_cloud, inclusion_problem,
                       level_spacing, smooth_problem)
from .solving import problem_error, solve

ANISOTROPY = rotated_tensor(40.0, (1.0, 1e-3))
"""K = R(40 deg) diag(1, 1e-3) R(40 deg)^T of case a."""

CONTRASTS = (1e-4, 1e4)
"""kappa = M_inside / M_outside of case b."""


# --- a. rotated anisotropy -------------------------------------------------------------

@dataclass
class AnisotropyRow:
    """Interior pressure range of one scheme on one unit-square cloud (NaN if refused), its
    conservation (:mod:`resim.verification.conservation`) and the monotone scheme's Picard
    iterations (None for a linear scheme)."""

    cloud: str
    n_particles: int
    scheme: str
    minimum: float
    maximum: float
    message: str = ""
    particle_balance: float = float("nan")
    rate_imbalance: float = float("nan")
    iterations: int = None

    @property
    def bounded(self):
        """True when every interior pressure lies in [0, 1] (to 1e-10)."""
        return bool(self.minimum >= -1e-10 and self.maximum <= 1.0 + 1e-10)


def anisotropy_boundary_values(points):
    """(N,) boundary pressure of case a: 1 near the corner (0, 0), 0 near (1, 1), 0.5 elsewhere."""
    x, y = points[:, 0], points[:, 1]
    high = (np.isclose(y, 0.0) & (x <= 0.2)) | (np.isclose(x, 0.0) & (y <= 0.2))
    low = (np.isclose(y, 1.0) & (x >= 0.8)) | (np.isclose(x, 1.0) & (y >= 0.8))
    return np.where(high, 1.0, np.where(low, 0.0, 0.5))


def anisotropy_clouds(intervals, jitter, smoothing_ratio):
    """{name: unit-square cloud} for each number of intervals, lattice and jittered."""
    clouds = {}
    for n in intervals:
        clouds[f"lattice {n + 1}x{n + 1}"] = lattice((0, 0), (1, 1), 1.0 / n,
                                                     smoothing_ratio=smoothing_ratio)
        clouds[f"jitter {jitter:g} {n + 1}x{n + 1}"] = perturbed_lattice(
            (0, 0), (1, 1), 1.0 / n, jitter, seed=SEED_BASE, smoothing_ratio=smoothing_ratio)
    return clouds


def anisotropy_problem(cloud):
    """Case a on a cloud: no source, Dirichlet on the whole boundary (exact unknown)."""
    values = anisotropy_boundary_values(cloud.points)
    mobility = np.ascontiguousarray(np.broadcast_to(ANISOTROPY, (cloud.n_particles, 2, 2)))
    return Problem(cloud, mobility, values, np.zeros(cloud.n_particles), cloud.boundary_mask)


def rotated_anisotropy(schemes, smoothing_ratio, intervals=(32, 64), jitter=0.2):
    """Case a for every scheme but ``scalar``; list of :class:`AnisotropyRow`."""
    rows = []
    for name, cloud in anisotropy_clouds(intervals, jitter, smoothing_ratio).items():
        problem = anisotropy_problem(cloud)
        interior = ~cloud.boundary_mask
        for scheme in (s for s in schemes if s != "scalar"):
            outcome = solve(problem, scheme)
            low, high = ((float(outcome.pressure[interior].min()),
                          float(outcome.pressure[interior].max())) if outcome.ok
                         else (float("nan"), float("nan")))
            balance = outcome_conservation(problem, outcome)
            rows.append(AnisotropyRow(name, cloud.n_particles, scheme, low, high, outcome.message,
                                      balance.particle, balance.imbalance,
                                      picard_iterations(outcome)))
    return rows


def picard_iterations(outcome):
    """Picard iterations of a monotone solve (None for a linear scheme or a refusal)."""
    limited = outcome.info.nonlinear if outcome.ok else None
    return limited.iterations if hasattr(limited, "limited_faces") else None


# --- b. high-contrast inclusion ----------------------------------------------------------

@dataclass
class ContrastRow:
    """Error and range of one scheme at one level and contrast (NaN if refused)."""

    kappa: float
    level: int
    n_particles: int
    scheme: str
    error: float
    relative_error: float
    minimum: float
    maximum: float
    exact_minimum: float
    exact_maximum: float
    message: str = ""
    particle_balance: float = float("nan")
    rate_imbalance: float = float("nan")
    iterations: int = None


def contrast_row(problem, scheme, kappa, level):
    """:class:`ContrastRow` of one solve."""
    outcome = solve(problem, scheme)
    error = problem_error(problem, outcome)
    norm = float(np.sqrt(np.sum(problem.cloud.volumes * problem.exact**2)))
    low, high = ((float(outcome.pressure.min()), float(outcome.pressure.max())) if outcome.ok
                 else (float("nan"), float("nan")))
    balance = outcome_conservation(problem, outcome)
    return ContrastRow(kappa, level, problem.cloud.n_particles, scheme, error, error / norm,
                       low, high, float(problem.exact.min()), float(problem.exact.max()),
                       outcome.message, balance.particle, balance.imbalance,
                       picard_iterations(outcome))


def high_contrast_inclusion(schemes, smoothing_ratio, levels=(0, 1, 2), contrasts=CONTRASTS):
    """Case b: M = I outside, kappa I inside, on the uniform inclusion lattice."""
    rows = []
    for level in levels:
        cloud = box_cloud(level_spacing(level), inclusion=True, smoothing_ratio=smoothing_ratio)
        for kappa in contrasts:
            problem = inclusion_problem(cloud, np.eye(2), kappa)
            rows += [contrast_row(problem, scheme, kappa, level) for scheme in schemes]
    return rows


# --- c. highly distorted clouds ----------------------------------------------------------

DISTORTED_CLOUDS = {
    "jitter 0.4": lambda spacing, seed, c: perturbed_lattice(
        (0, 0), (BOX_LENGTH, BOX_LENGTH), spacing, 0.4, seed=seed, smoothing_ratio=c),
    "distorted 0.2": lambda spacing, seed, c: distorted_lattice(
        (0, 0), (BOX_LENGTH, BOX_LENGTH), spacing, 0.2, smoothing_ratio=c),
}
"""Cloud name -> generator(spacing, seed, smoothing_ratio) of case c."""


@dataclass
class DistortedRow:
    """Errors of one scheme over the levels of one distorted cloud family, and their fit."""

    cloud: str
    tensor: str
    scheme: str
    spacings: list
    errors: list
    messages: list
    imbalances: list = field(default_factory=list)
    """Rate imbalance per level (:mod:`resim.verification.conservation`)."""

    @property
    def fit(self):
        """(C_p, alpha_p) of the errors (see :func:`resim.verification.convergence.fit_rate`)."""
        return fit_rate(self.spacings, self.errors)


def distorted_clouds(schemes, smoothing_ratio, levels=(0, 1, 2)):
    """Case c: the smooth solution with both Table 1 tensors; list of :class:`DistortedRow`."""
    rows = {(name, tensor, scheme): DistortedRow(name, tensor, scheme, [], [], [])
            for name in DISTORTED_CLOUDS for tensor in TENSORS
            for scheme in schemes_for(tensor, schemes)}
    for name, generator in DISTORTED_CLOUDS.items():
        for level in levels:
            cloud = generator(level_spacing(level), SEED_BASE + level, smoothing_ratio)
            for (cloud_name, tensor, scheme), row in rows.items():
                if cloud_name != name:
                    continue
                problem = smooth_problem(cloud, TENSORS[tensor])
                outcome = solve(problem, scheme)
                row.spacings.append(cloud.spacing)
                row.errors.append(problem_error(problem, outcome))
                row.messages.append(outcome.message)
                row.imbalances.append(outcome_conservation(problem, outcome).imbalance)
    return list(rows.values())


# --- d. degenerate neighbourhoods --------------------------------------------------------

DEGENERATE_SPACING = 0.05
"""Lattice spacing of case d on the unit square [m]."""

NEAR_COLLINEAR_OFFSET = 1e-7
"""Zig-zag offset (fraction of the spacing) that makes a row of neighbours nearly collinear."""


@dataclass
class DegenerateRow:
    """What a scheme did with a degenerate cloud: refused (message) or solved (fallbacks)."""

    case: str
    smoothing_ratio: float
    scheme: str
    outcome: str
    fallback_particles: int = 0
    finite: bool = False
    max_error: float = float("nan")
    message: str = ""


def isolated_particle_points():
    """(points (N, 2), boundary mask (N,)): the unit-square lattice and one particle 10 dx away."""
    base = lattice((0, 0), (1, 1), DEGENERATE_SPACING)
    points = np.vstack([base.points, [[1.5, 0.5]]])
    return points, np.append(base.boundary_mask, False)


def collinear_neighbourhood_points(smoothing_ratio):
    """(points, boundary mask): the lattice with every particle within 2h of the centre
    removed except its own row, which zig-zags by NEAR_COLLINEAR_OFFSET spacings."""
    base = lattice((0, 0), (1, 1), DEGENERATE_SPACING)
    offset = base.points - 0.5
    row = np.abs(offset[:, 1]) < 1e-9
    keep = (np.linalg.norm(offset, axis=1) >= 2 * smoothing_ratio * DEGENERATE_SPACING) | row
    points, mask = base.points[keep].copy(), base.boundary_mask[keep]
    on_row = row[keep] & ~mask
    parity = np.rint(offset[keep][on_row, 0] / DEGENERATE_SPACING) % 2
    points[on_row, 1] += NEAR_COLLINEAR_OFFSET * DEGENERATE_SPACING * np.where(parity == 0, 1, -1)
    return points, mask


def degenerate_row(case, points, mask, smoothing_ratio, scheme):
    """Solve p = 1 + x + 2y (exact for every scheme on a regular cloud) with M = I."""
    exact = 1.0 + points[:, 0] + 2.0 * points[:, 1]
    try:
        cloud = cloud_from_points(points, mask, spacing=DEGENERATE_SPACING,
                                  smoothing_ratio=smoothing_ratio)
    except ValueError as error:
        return DegenerateRow(case, smoothing_ratio, scheme, "ValueError", message=str(error))
    problem = Problem(cloud, np.ascontiguousarray(np.broadcast_to(np.eye(2), (len(points), 2, 2))),
                      exact, np.zeros(len(points)), mask)
    outcome = solve(problem, scheme)
    if not outcome.ok:
        return DegenerateRow(case, smoothing_ratio, scheme, outcome.message.split(":")[0],
                             message=outcome.message.split(": ", 1)[-1])
    fallbacks = outcome.info.fallback_particles.size
    return DegenerateRow(case, smoothing_ratio, scheme,
                         "solved with fallback" if fallbacks else "solved", fallbacks,
                         bool(np.all(np.isfinite(outcome.pressure))),
                         float(np.abs(outcome.pressure - exact).max()))


def degenerate_neighbourhoods(schemes, smoothing_ratio, collinear_ratios=(1.2, 2.0)):
    """Case d; list of :class:`DegenerateRow` (never NaN: a refusal or a finite solution)."""
    cases = [("isolated particle", *isolated_particle_points(), smoothing_ratio)]
    cases += [("collinear neighbourhood", *collinear_neighbourhood_points(c), c)
              for c in collinear_ratios]
    return [degenerate_row(case, points, mask, c, scheme)
            for case, points, mask, c in cases for scheme in schemes]
