"""One verification solve: solver choice, the error norm (eq. 40), failures as data.

A scheme or solver that refuses a case (``ValueError``: too few neighbours, an anisotropic
mobility for ``scalar``; ``RuntimeError``: an iterative solver that did not converge, a
singular LU) is reported with its message instead of stopping the verification.
"""

import time
from dataclasses import dataclass

import numpy as np

from ..pressure.solve import solve_pressure

SOLVER_OVERRIDES = {"tensor": "direct"}
"""Linear solver per scheme where ``auto`` does not work: AMG-preconditioned GMRES does not
converge on the full-tensor scheme's oscillatory two-ring matrix (relative residual 2e-2
after 25,000 iterations at 1,681 particles), so it is factorised directly."""

MAX_DIRECT_PARTICLES = 30_000
"""Largest cloud solved when the solver is ``direct`` (LU of a two-ring stencil at 103,041
particles takes minutes); larger levels are skipped and say so."""


def solver_for(scheme, default="auto"):
    """The linear solver name used for ``scheme``."""
    return SOLVER_OVERRIDES.get(scheme, default)


def skip_reason(scheme, n_particles, default="auto"):
    """Why a solve of ``n_particles`` with ``scheme`` is skipped, or "" if it is run."""
    if solver_for(scheme, default) == "direct" and n_particles > MAX_DIRECT_PARTICLES:
        return (f"skipped: scheme {scheme!r} is solved by LU, limited to "
                f"{MAX_DIRECT_PARTICLES} particles")
    return ""


def l2_error(volumes, exact, approximate):
    """Eq. (40): sqrt(sum_I V_I (p_I - p_h,I)^2) [Pa m**(d/2)]; arrays (N,)."""
    return float(np.sqrt(np.sum(volumes * (exact - approximate) ** 2)))


@dataclass(eq=False)
class SolveOutcome:
    """Pressure (N,) and :class:`resim.PressureSolveInfo` of a solve, or the refusal message;
    seconds: wall time of the call to :func:`resim.solve_pressure`."""

    scheme: str
    pressure: np.ndarray = None
    info: object = None
    message: str = ""
    seconds: float = float("nan")

    @property
    def ok(self):
        return self.pressure is not None


def solve(problem, scheme, *, solver="auto", **options):
    """Solve a :class:`resim.verification.problems.Problem` with ``scheme``; never raises for
    a refused case. Extra ``options`` go to :func:`resim.solve_pressure`."""
    reason = skip_reason(scheme, problem.cloud.n_particles, solver)
    if reason:
        return SolveOutcome(scheme, message=reason)
    start = time.perf_counter()
    try:
        pressure, info = solve_pressure(problem.cloud, problem.mobility,
                                        dirichlet=problem.dirichlet_condition,
                                        neumann=problem.neumann, source=problem.source,
                                        scheme=scheme,
                                        solver=solver_for(scheme, solver), return_info=True,
                                        **options)
    except (ValueError, RuntimeError) as error:
        return SolveOutcome(scheme, message=f"{type(error).__name__}: {error}")
    return SolveOutcome(scheme, pressure, info, seconds=time.perf_counter() - start)


def problem_error(problem, outcome):
    """Eq. (40) error of an outcome (NaN if it failed)."""
    if not outcome.ok:
        return float("nan")
    return l2_error(problem.cloud.volumes, problem.exact, outcome.pressure)
