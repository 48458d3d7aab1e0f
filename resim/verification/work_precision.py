"""Work-precision: error against wall time per scheme, smoothing ratio c and disorder.

Two problems (:data:`WORK_PROBLEMS`): Table 1's non-diagonal tensor without inclusion (the
smooth manufactured solution, every scheme but ``scalar``, every c) and a strongly
anisotropic one, K = R(30 deg) diag(12, 0.012) R^T with the interior-maximum solution
p = sin(pi x/L) sin(pi y/L) (the linear schemes and the monotone one at one c), where the
monotone scheme's limiter acts near the maximum, so that the cost of monotonicity shows.
Times [s] per solve: building the cloud and its neighbour lists, the scheme's setup
(geometry + pattern, ``info.setup_seconds``), assembly and the solve (the monotone scheme:
its whole Picard iteration). Before timing, each scheme is run once on a tiny cloud of each
problem so that compiled kernels are loaded.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from .convergence import TENSORS
from .manufactured import rotated_tensor
from .problems import SEED_BASE, box_cloud, level_spacing, peak_problem, smooth_problem
from .solving import problem_error, solve

WORK_TENSOR = "non-diagonal"

ANISOTROPIC_TENSOR = rotated_tensor(30.0, (12.0, 0.012))
"""K = R(30 deg) diag(12, 0.012) R(30 deg)^T of the anisotropic work-precision problem."""

WORK_PROBLEMS = {
    "smooth": lambda cloud: smooth_problem(cloud, TENSORS[WORK_TENSOR]),
    "anisotropic peak": lambda cloud: peak_problem(cloud, ANISOTROPIC_TENSOR),
}
"""Problem name -> Problem(cloud) of the study."""


@dataclass(frozen=True)
class WorkPrecisionConfig:
    """Schemes, smoothing ratios c, jitters and refinement levels to time; the anisotropic
    problem's levels, schemes and single c."""

    levels: tuple
    schemes: tuple
    smoothing_ratios: tuple = (1.2, 1.5, 2.0)
    jitters: tuple = (0.0, 0.25)
    solver: str = "auto"
    anisotropic_levels: tuple = ()
    anisotropic_schemes: tuple = ("consistent", "conservative", "monotone")
    anisotropic_smoothing_ratio: float = 1.5


@dataclass
class WorkPoint:
    """One solve: error (eq. 40) and its cost [s]; NaN error with a message if refused."""

    level: int
    n_particles: int
    error: float
    cloud_seconds: float
    setup_seconds: float = float("nan")
    assembly_seconds: float = float("nan")
    solve_seconds: float = float("nan")
    nnz: int = 0
    message: str = ""
    iterations: int = None
    """Picard iterations of the monotone scheme (None for a linear scheme)."""
    converged: bool = None

    @property
    def total_seconds(self):
        """Cloud + setup + assembly + solve [s]."""
        return self.cloud_seconds + self.setup_seconds + self.assembly_seconds + self.solve_seconds


@dataclass
class WorkLine:
    """One scheme at one (c, jitter) over the levels of one problem."""

    scheme: str
    smoothing_ratio: float
    jitter: float
    points: list = field(default_factory=list)
    problem: str = "smooth"

    @property
    def label(self):
        return f"{self.scheme}, c={self.smoothing_ratio:g}, jitter={self.jitter:g}"


def seconds_per_digit(line):
    """(slope of log10 error vs log10 time, time factor per extra digit = 10**(-1/slope)).

    The factor is NaN when fewer than two solves succeeded and inf when the error does not
    fall with time (slope >= 0).
    """
    usable = [p for p in line.points if np.isfinite(p.error) and p.error > 0]
    if len(usable) < 2:
        return float("nan"), float("nan")
    slope, _ = np.polyfit(np.log10([p.total_seconds for p in usable]),
                          np.log10([p.error for p in usable]), 1)
    factor = 10.0 ** (-1.0 / slope) if slope < 0 else float("inf")
    return float(slope), float(factor)


def warm_up(schemes, smoothing_ratios, problem="smooth"):
    """Solve once per scheme and c on a tiny cloud so compilation is not timed."""
    for c in smoothing_ratios:
        built = WORK_PROBLEMS[problem](box_cloud(level_spacing(0), 0.25, smoothing_ratio=c))
        for scheme in schemes:
            solve(built, scheme)


def timed_cloud(level, jitter, smoothing_ratio):
    """(cloud, seconds to build it with its neighbour lists)."""
    start = time.perf_counter()
    cloud = box_cloud(level_spacing(level), jitter, seed=SEED_BASE + level,
                      smoothing_ratio=smoothing_ratio)
    return cloud, time.perf_counter() - start


def work_point(cloud, cloud_seconds, level, scheme, solver, problem="smooth"):
    """:class:`WorkPoint` of one scheme on a timed cloud."""
    problem = WORK_PROBLEMS[problem](cloud)
    outcome = solve(problem, scheme, solver=solver)
    point = WorkPoint(level, cloud.n_particles, problem_error(problem, outcome), cloud_seconds,
                      message=outcome.message)
    if outcome.ok:
        info = outcome.info
        point.setup_seconds, point.assembly_seconds = info.setup_seconds, info.assembly_seconds
        point.solve_seconds, point.nnz = info.solve_seconds, info.nnz
        if hasattr(info.nonlinear, "limited_faces"):
            point.iterations = info.nonlinear.iterations
            point.converged = bool(info.nonlinear.converged)
    return point


def run_lines(problem, schemes, smoothing_ratios, jitters, levels, solver, progress=None):
    """The lines of one problem; list of :class:`WorkLine`."""
    warm_up(schemes, smoothing_ratios, problem)
    lines = {(s, c, j): WorkLine(s, c, j, problem=problem) for c in smoothing_ratios
             for j in jitters for s in schemes}
    for c in smoothing_ratios:
        for jitter in jitters:
            for level in levels:
                cloud, seconds = timed_cloud(level, jitter, c)
                if progress:
                    progress(f"work-precision, {problem}: c={c:g}, jitter={jitter:g}, level "
                             f"{level} ({cloud.n_particles} particles)")
                for scheme in schemes:
                    lines[scheme, c, jitter].points.append(
                        work_point(cloud, seconds, level, scheme, solver, problem))
    return list(lines.values())


def run_work_precision(config, progress=None):
    """All lines of the study (both problems); list of :class:`WorkLine`. ``progress(text)``
    per cloud."""
    lines = run_lines("smooth", config.schemes, config.smoothing_ratios, config.jitters,
                      config.levels, config.solver, progress)
    if config.anisotropic_levels:
        lines += run_lines("anisotropic peak", config.anisotropic_schemes,
                           (config.anisotropic_smoothing_ratio,), config.jitters,
                           config.anisotropic_levels, config.solver, progress)
    return lines
