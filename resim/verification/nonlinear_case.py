"""Hard case e: pressure-dependent mobility M(p) = m(p) I, Picard against damped Newton.

Unit square, p = 0 on x = 0 and p = 1 on x = 1, no flow through y = 0 and y = 1, no source,
start p = 0. The solution is one-dimensional: with the Kirchhoff potential
F(p) = int_0^p m, F(p(x)) = x F(1). With m = 1e-2 + p^4 the mobility is 100x smaller at
the start than at the outlet, and Newton needs damping.
"""

from dataclasses import dataclass

import numpy as np

from ..meshless.generators import lattice
from ..pressure.solve import solve_pressure
from .conservation import conservation

NONLINEAR_SPACING = 1.0 / 20
"""Lattice spacing of case e on the unit square [m]."""

MOBILITIES = {
    "(1e-2 + p^4) I": (lambda p: 1e-2 + p**4, lambda p: 1e-2 * p + p**5 / 5),
    "exp(8p) I": (lambda p: np.exp(8.0 * p), lambda p: np.expm1(8.0 * p) / 8.0),
}
"""Name -> (m(p), Kirchhoff potential F(p) = int_0^p m)."""

METHODS = ("picard", "newton")


@dataclass
class NonlinearRow:
    """One scheme, mobility and method: the iteration summary (NaN / None where the solve
    stopped before recording a history)."""

    mobility: str
    scheme: str
    method: str
    converged: bool
    iterations: int
    residual: float
    damped_steps: int
    smallest_step: float
    fallbacks: int
    max_error: float
    max_difference: float = float("nan")
    message: str = ""
    particle_balance: float = float("nan")
    rate_imbalance: float = float("nan")


def kirchhoff_solution(potential, x, iterations=80):
    """(N,) p(x) in [0, 1] solving F(p) = x F(1) by bisection (F increasing), x (N,) in [0, 1]."""
    target = x * potential(1.0)
    low, high = np.zeros_like(x), np.ones_like(x)
    for _ in range(iterations):
        middle = 0.5 * (low + high)
        below = potential(middle) < target
        low, high = np.where(below, middle, low), np.where(below, high, middle)
    return 0.5 * (low + high)


def nonlinear_conditions(cloud):
    """(dirichlet, neumann) arguments: 0 / 1 on x = 0 / 1, zero flux on the rest of the boundary."""
    x = cloud.points[:, 0]
    left, right = np.isclose(x, 0.0), np.isclose(x, 1.0)
    fixed = left | right
    wall = cloud.boundary_mask & ~fixed
    return (fixed, right[fixed].astype(float)), (wall, cloud.boundary_normals[wall], 0.0)


def iteration_row(name, scheme, method, info, pressure, exact, message=""):
    """:class:`NonlinearRow` from a NonlinearInfo (or None) and a pressure (or None)."""
    if info is None:
        return NonlinearRow(name, scheme, method, None, None, float("nan"), None, None, None,
                            float("nan"), message=message)
    steps = np.asarray(info.step_lengths, dtype=float)
    error = float(np.abs(pressure - exact).max()) if pressure is not None else float("nan")
    return NonlinearRow(name, scheme, method, bool(info.converged), info.iterations,
                        float(info.residual_history[-1]), int(np.sum(steps < 1.0)),
                        float(steps.min()) if steps.size else 1.0, info.fallbacks, error,
                        message=message)


def run_method(cloud, name, scheme, method):
    """(NonlinearRow, pressure or None) of one nonlinear solve; failures become rows."""
    rate, potential = MOBILITIES[name]
    dirichlet, neumann = nonlinear_conditions(cloud)
    exact = kirchhoff_solution(potential, cloud.points[:, 0])

    def mobility(points, pressure):
        return rate(pressure)[:, None, None] * np.eye(2)

    try:
        with np.errstate(over="ignore", invalid="ignore"):
            pressure, info = solve_pressure(cloud, mobility, dirichlet=dirichlet, neumann=neumann,
                                            scheme=scheme, nonlinear=method, return_info=True)
    except (ValueError, RuntimeError, ArithmeticError) as error:
        history = getattr(error, "info", None)
        return iteration_row(name, scheme, method, history, None, exact,
                             f"{type(error).__name__}: {error}"), None
    row = iteration_row(name, scheme, method, info.nonlinear, pressure, exact)
    balance = conservation(cloud, scheme, mobility(cloud.points, pressure), np.zeros(len(pressure)),
                           dirichlet[0], neumann, pressure, info)
    row.particle_balance, row.rate_imbalance = balance.particle, balance.imbalance
    return row, pressure


def nonlinear_mobility(schemes, smoothing_ratio, mobilities=tuple(MOBILITIES)):
    """Case e for every scheme and mobility; list of :class:`NonlinearRow` (Picard, Newton)."""
    cloud = lattice((0, 0), (1, 1), NONLINEAR_SPACING, smoothing_ratio=smoothing_ratio)
    rows = []
    for name in mobilities:
        for scheme in schemes:
            pair = [run_method(cloud, name, scheme, method) for method in METHODS]
            if pair[0][1] is not None and pair[1][1] is not None:
                difference = float(np.abs(pair[0][1] - pair[1][1]).max())
                for row, _ in pair:
                    row.max_difference = difference
            rows += [row for row, _ in pair]
    return rows
