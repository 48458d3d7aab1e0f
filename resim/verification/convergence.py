"""Table 1: convergence rates ||p - p_h|| = C_p h^alpha_p under refinement.

Dirichlet problems on the 4.9 m square (every box-boundary particle prescribed) with
manufactured solutions (:mod:`resim.verification.problems`): the smooth solution without
the inclusion, the inclusion solution (kappa = 0.1) with it. The paper's quadratic boundary
data (eq. 38) are not a solution of its equation, so the paper's C_p are not comparable;
the random perturbation of eq. (39) is left out because a white-noise mobility has no
continuum limit to converge to.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from .conservation import outcome_conservation
from .problems import (DISTRIBUTIONS, SEED_BASE, box_cloud, inclusion_problem, level_spacing,
                       smooth_problem)
from .solving import problem_error, solve

TENSORS = {"diagonal": ((12.0, 0.0), (0.0, 12.0)), "non-diagonal": ((12.0, 5.0), (5.0, 12.0))}
"""Mean mobility tensors [m**2/(Pa s)]: diag(12, 12) and the mean of eq. (39)."""

PAPER_TABLE1 = {
    ("diagonal", "uniform"): (0.348, 1.991),
    ("diagonal", "weakly distorted"): (0.231, 1.923),
    ("diagonal", "highly distorted"): (0.257, 1.732),
    ("non-diagonal", "uniform"): (0.391, 1.990),
    ("non-diagonal", "weakly distorted"): (0.272, 1.919),
    ("non-diagonal", "highly distorted"): (0.293, 1.727),
}
"""(tensor, distribution) -> (C_p, alpha_p) of the paper's Table 1 (no inclusion rows)."""

INCLUSION_KAPPA = 0.1
"""M_inside / M_outside of the inclusion cases."""


@dataclass(frozen=True)
class ConvergenceConfig:
    """What to run: refinement levels, schemes, c = h/dx, inclusion contrast."""

    levels: tuple
    schemes: tuple
    smoothing_ratio: float
    kappa: float = INCLUSION_KAPPA
    solver: str = "auto"


@dataclass(frozen=True)
class ConvergenceCase:
    """One row of Table 1 for one scheme."""

    scheme: str
    tensor: str
    distribution: str
    inclusion: bool


@dataclass
class LevelResult:
    """Error (eq. 40) at one level; NaN with a message if the solve was refused or skipped;
    the solve's conservation (:mod:`resim.verification.conservation`)."""

    level: int
    spacing: float
    n_particles: int
    error: float
    seconds: float
    message: str = ""
    particle_balance: float = float("nan")
    rate_imbalance: float = float("nan")


@dataclass
class ConvergenceSeries:
    """A case's results over the levels and its least-squares fit."""

    case: ConvergenceCase
    levels: list = field(default_factory=list)

    @property
    def fit(self):
        """(C_p, alpha_p) of log e = log C + alpha log h over the levels with an error."""
        return fit_rate([r.spacing for r in self.levels], [r.error for r in self.levels])


def fit_rate(spacings, errors):
    """(C, alpha) with error ~ C h^alpha (np.polyfit in log-log); NaNs if < 2 usable levels."""
    spacings, errors = np.asarray(spacings, float), np.asarray(errors, float)
    usable = np.isfinite(errors) & (errors > 0)
    if usable.sum() < 2:
        return float("nan"), float("nan")
    alpha, log_c = np.polyfit(np.log(spacings[usable]), np.log(errors[usable]), 1)
    return float(np.exp(log_c)), float(alpha)


def schemes_for(tensor, schemes):
    """The schemes that apply to a tensor: ``scalar`` only for the diagonal one."""
    return tuple(s for s in schemes if s != "scalar" or tensor == "diagonal")


def convergence_cases(schemes):
    """Every (scheme, tensor, distribution, inclusion) of Table 1."""
    return [ConvergenceCase(scheme, tensor, distribution, inclusion)
            for tensor in TENSORS for distribution in DISTRIBUTIONS for inclusion in (False, True)
            for scheme in schemes_for(tensor, schemes)]


def build_problem(cloud, case, kappa):
    """The manufactured :class:`Problem` of a case on a cloud."""
    tensor = TENSORS[case.tensor]
    return inclusion_problem(cloud, tensor, kappa) if case.inclusion else smooth_problem(cloud, tensor)


def run_level(cloud, case, level, config):
    """:class:`LevelResult` of one case on one cloud."""
    problem = build_problem(cloud, case, config.kappa)
    start = time.perf_counter()
    outcome = solve(problem, case.scheme, solver=config.solver)
    seconds = time.perf_counter() - start
    balance = outcome_conservation(problem, outcome)
    return LevelResult(level, cloud.spacing, cloud.n_particles, problem_error(problem, outcome),
                       seconds, outcome.message, balance.particle, balance.imbalance)


def run_convergence(config, progress=None):
    """All :func:`convergence_cases`; list of :class:`ConvergenceSeries`.

    Each cloud (distribution, inclusion, level; seed SEED_BASE + level) is built once and
    shared by every scheme and tensor. ``progress(text)`` is called once per cloud.
    """
    series = {case: ConvergenceSeries(case) for case in convergence_cases(config.schemes)}
    for distribution, jitter in DISTRIBUTIONS.items():
        for inclusion in (False, True):
            for level in config.levels:
                cloud = box_cloud(level_spacing(level), jitter, inclusion=inclusion,
                                  seed=SEED_BASE + level, smoothing_ratio=config.smoothing_ratio)
                if progress:
                    progress(f"table 1: {distribution}, inclusion={inclusion}, level {level} "
                             f"({cloud.n_particles} particles)")
                for case, result in series.items():
                    if (case.distribution, case.inclusion) == (distribution, inclusion):
                        result.levels.append(run_level(cloud, case, level, config))
    return list(series.values())
