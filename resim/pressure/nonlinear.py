"""Picard and Newton iterations for a pressure-dependent mobility M(r, p).

Both work on a *problem*: ``problem.linear_system(x) -> (A (n, n), b (n,))`` gives
the system frozen at the unknowns x, so the residual is ``R(x) = A(x) x - b(x)``.

* Picard: ``x <- A(x)^-1 b(x)``.
* Newton: Jacobian-free Newton-Krylov. The Jacobian-vector product is the
  directional difference of R; GMRES solves the Newton system, preconditioned
  by the frozen (Picard) matrix A(x). Each step is damped by backtracking until
  ||R|| decreases (Armijo, factors 1, 1/2, ... 1/64); a step that cannot reduce
  the residual is replaced by a Picard step and recorded as a fallback.

Both measure the residual row-scaled by the diagonal of A(x),
``||D^-1 R|| / ||D^-1 b||``: a mobility driven towards zero cannot fake
convergence by shrinking its own rows. Both record iterations, residual
history, step lengths and linear iterations, and raise
:class:`NonlinearSolverError` when they do not converge.
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse.linalg as spla

from .linear_solvers import choose_solver, make_preconditioner, solve_linear

METHODS = ("picard", "newton")

DIVERGENCE_FACTOR = 1e8
"""Picard stops as diverged when its scaled residual grows by this factor."""


class NonlinearSolverError(RuntimeError):
    """A nonlinear iteration did not converge; ``info`` holds its history."""

    def __init__(self, message, info):
        super().__init__(message)
        self.info = info


@dataclass
class NonlinearInfo:
    """History of a Picard or Newton iteration."""

    method: str
    iterations: int = 0
    residual_history: list = field(default_factory=list)
    step_lengths: list = field(default_factory=list)
    fallbacks: int = 0
    linear_iterations: int = 0
    converged: bool = False


def check_method(method):
    if method not in METHODS:
        raise ValueError(f"unknown nonlinear method {method!r}; valid: {', '.join(METHODS)}")


def picard(problem, x, *, rtol=1e-10, max_iterations=100, linear_solver="auto"):
    """Picard iteration from x (n,); returns (x, NonlinearInfo)."""
    info = NonlinearInfo("picard")
    matrix, rhs = problem.linear_system(x)
    info.residual_history.append(scaled_residual(matrix, rhs, x))
    while info.residual_history[-1] > rtol:
        if info.iterations >= max_iterations:
            _fail(info, max_iterations)
        x, linear = solve_linear(matrix, rhs, linear_solver, rtol=min(1e-12, rtol * 1e-2))
        info.linear_iterations += linear.iterations
        info.iterations += 1
        try:
            matrix, rhs = problem.linear_system(x)
        except (ValueError, ZeroDivisionError, FloatingPointError) as error:
            raise NonlinearSolverError(f"picard diverged at iteration {info.iterations}: the "
                                       f"mobility is not admissible at the iterate ({error})",
                                       info) from error
        info.residual_history.append(scaled_residual(matrix, rhs, x))
        if not np.isfinite(info.residual_history[-1]) or \
                info.residual_history[-1] > DIVERGENCE_FACTOR * info.residual_history[0]:
            raise NonlinearSolverError(
                f"picard diverged: scaled residual {info.residual_history[-1]:.3g} after "
                f"{info.iterations} iterations (started at {info.residual_history[0]:.3g})", info)
    info.converged = True
    return x, info


def newton(problem, x, *, rtol=1e-10, max_iterations=50, linear_solver="auto"):
    """Damped Jacobian-free Newton-Krylov from x (n,); returns (x, NonlinearInfo)."""
    info = NonlinearInfo("newton")
    matrix, rhs = problem.linear_system(x)
    residual = matrix @ x - rhs
    info.residual_history.append(scaled_residual(matrix, rhs, x))
    while info.residual_history[-1] > rtol:
        if info.iterations >= max_iterations:
            _fail(info, max_iterations)
        step, iterations = _newton_step(problem, x, matrix, residual, linear_solver,
                                        forcing=min(1e-2, info.residual_history[-1]))
        info.linear_iterations += iterations
        x, matrix, rhs, residual, length = _line_search(problem, x, step, matrix, rhs, residual)
        if length == 0.0:
            x, linear = solve_linear(matrix, rhs, linear_solver, rtol=1e-12)
            info.linear_iterations += linear.iterations
            info.fallbacks += 1
            matrix, rhs = problem.linear_system(x)
            residual = matrix @ x - rhs
        info.step_lengths.append(length)
        info.iterations += 1
        info.residual_history.append(scaled_residual(matrix, rhs, x))
    info.converged = True
    return x, info


def _newton_step(problem, x, matrix, residual, linear_solver, forcing):
    """Solve J step = -R by GMRES with J v = (R(x + e v) - R(x)) / e."""
    n = x.size

    def jacobian_vector(v):
        norm = np.linalg.norm(v)
        if norm == 0.0:
            return np.zeros(n)
        epsilon = np.sqrt(np.finfo(float).eps) * (1.0 + np.linalg.norm(x)) / norm
        a, b = problem.linear_system(x + epsilon * v)
        return ((a @ (x + epsilon * v) - b) - residual) / epsilon

    operator = spla.LinearOperator((n, n), jacobian_vector)
    method = choose_solver(linear_solver, matrix.nnz)
    if method == "direct":
        factor = spla.splu(matrix.tocsc())
        preconditioner = spla.LinearOperator((n, n), factor.solve)
    else:
        preconditioner = make_preconditioner(matrix, method.split("-")[1])
    count = [0]
    step, _ = spla.gmres(operator, -residual, rtol=forcing, atol=0.0, restart=30, maxiter=10,
                         M=preconditioner, callback=lambda _: count.__setitem__(0, count[0] + 1),
                         callback_type="pr_norm")
    return step, count[0]


def _line_search(problem, x, step, matrix, rhs, residual):
    """Backtrack until the scaled residual decreases; length 0 means no factor worked."""
    merit = scaled_residual(matrix, rhs, x)
    for length in (1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.015625):
        trial = x + length * step
        try:
            trial_matrix, trial_rhs = problem.linear_system(trial)
        except (ValueError, ZeroDivisionError, FloatingPointError):
            continue  # the mobility is not admissible at the trial pressure
        trial_residual = trial_matrix @ trial - trial_rhs
        if np.all(np.isfinite(trial_residual)) and \
                scaled_residual(trial_matrix, trial_rhs, trial) <= (1.0 - 1e-4 * length) * merit:
            return trial, trial_matrix, trial_rhs, trial_residual, length
    return x, matrix, rhs, residual, 0.0


def scaled_residual(matrix, rhs, x):
    """||D^-1 (A x - b)|| / ||D^-1 b|| with D = |diag A| (1 where the diagonal is zero)."""
    diagonal = np.abs(matrix.diagonal())
    diagonal[diagonal == 0] = 1.0
    return np.linalg.norm((matrix @ x - rhs) / diagonal) / max(np.linalg.norm(rhs / diagonal), 1e-300)


def _fail(info, max_iterations):
    raise NonlinearSolverError(
        f"{info.method} did not converge in {max_iterations} iterations: relative residual "
        f"{info.residual_history[-1]:.3g} (history {['%.2g' % r for r in info.residual_history[-5:]]})",
        info)
