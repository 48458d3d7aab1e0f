"""Work-precision: error against wall time per scheme, smoothing ratio c and disorder.

The problem is Table 1's non-diagonal tensor without inclusion (smooth manufactured
solution). Times [s] per solve: building the cloud and its neighbour lists, the scheme's
setup (geometry + pattern, ``info.setup_seconds``), assembly and linear solve. Before
timing, each scheme is run once on a tiny cloud so that compiled kernels are loaded.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from .convergence import TENSORS
from .problems import SEED_BASE, box_cloud, level_spacing, smooth_problem
from .solving import problem_error, solve

WORK_TENSOR = "non-diagonal"


@dataclass(frozen=True)
class WorkPrecisionConfig:
    """Schemes, smoothing ratios c, jitters and refinement levels to time."""

    levels: tuple
    schemes: tuple
    smoothing_ratios: tuple = (1.2, 1.5, 2.0)
    jitters: tuple = (0.0, 0.25)
    solver: str = "auto"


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

    @property
    def total_seconds(self):
        """Cloud + setup + assembly + solve [s]."""
        return self.cloud_seconds + self.setup_seconds + self.assembly_seconds + self.solve_seconds


@dataclass
class WorkLine:
    """One scheme at one (c, jitter) over the levels."""

    scheme: str
    smoothing_ratio: float
    jitter: float
    points: list = field(default_factory=list)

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


def warm_up(schemes, smoothing_ratios):
    """Solve once per scheme and c on a tiny cloud so compilation is not timed."""
    for c in smoothing_ratios:
        problem = smooth_problem(box_cloud(level_spacing(0), 0.1, smoothing_ratio=c),
                                 TENSORS[WORK_TENSOR])
        for scheme in schemes:
            solve(problem, scheme)


def timed_cloud(level, jitter, smoothing_ratio):
    """(cloud, seconds to build it with its neighbour lists)."""
    start = time.perf_counter()
    cloud = box_cloud(level_spacing(level), jitter, seed=SEED_BASE + level,
                      smoothing_ratio=smoothing_ratio)
    return cloud, time.perf_counter() - start


def work_point(cloud, cloud_seconds, level, scheme, solver):
    """:class:`WorkPoint` of one scheme on a timed cloud."""
    problem = smooth_problem(cloud, TENSORS[WORK_TENSOR])
    outcome = solve(problem, scheme, solver=solver)
    point = WorkPoint(level, cloud.n_particles, problem_error(problem, outcome), cloud_seconds,
                      message=outcome.message)
    if outcome.ok:
        info = outcome.info
        point.setup_seconds, point.assembly_seconds = info.setup_seconds, info.assembly_seconds
        point.solve_seconds, point.nnz = info.solve_seconds, info.nnz
    return point


def run_work_precision(config, progress=None):
    """All lines of the study; list of :class:`WorkLine`. ``progress(text)`` per cloud."""
    warm_up(config.schemes, config.smoothing_ratios)
    lines = {(s, c, j): WorkLine(s, c, j) for c in config.smoothing_ratios
             for j in config.jitters for s in config.schemes}
    for c in config.smoothing_ratios:
        for jitter in config.jitters:
            for level in config.levels:
                cloud, seconds = timed_cloud(level, jitter, c)
                if progress:
                    progress(f"work-precision: c={c:g}, jitter={jitter:g}, level {level} "
                             f"({cloud.n_particles} particles)")
                for scheme in config.schemes:
                    lines[scheme, c, jitter].points.append(
                        work_point(cloud, seconds, level, scheme, config.solver))
    return list(lines.values())
