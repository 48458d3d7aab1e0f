"""Linear solvers for the (non-symmetric) meshless pressure systems.

=================  ==========================================================
name               method
=================  ==========================================================
``direct``         sparse LU (SuperLU through scipy)
``gmres-amg``      restarted GMRES, classical (Ruge-Stueben) AMG V-cycle preconditioner (pyamg)
``bicgstab-amg``   BiCGSTAB, the same AMG preconditioner
``gmres-ilu``      restarted GMRES, incomplete-LU preconditioner (scipy spilu)
``bicgstab-ilu``   BiCGSTAB, incomplete-LU preconditioner
``auto``           ``direct`` up to :data:`DIRECT_LIMIT` non-zeros, else ``gmres-amg``
=================  ==========================================================

Every solve returns the solution and a :class:`LinearSolveInfo` (method,
iterations, relative residual, setup and solve seconds). An iterative solve
that does not reach its tolerance raises :class:`LinearSolverError`.
"""

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .amg import AMGHierarchy, right_gmres

DIRECT_LIMIT = 50_000
"""Most non-zeros solved directly by ``auto``: above it AMG-preconditioned GMRES is
faster: the LU fill of a 20-neighbour stencil grows quickly (3600 particles: LU 57 ms,
AMG setup + solve 25 ms; measured crossover near 2500 particles, benchmarks/)."""

SOLVERS = ("auto", "direct", "gmres-amg", "bicgstab-amg", "gmres-ilu", "bicgstab-ilu")


class LinearSolverError(RuntimeError):
    """An iterative solve failed to reach its tolerance."""


@dataclass
class LinearSolveInfo:
    """What one linear solve did."""

    method: str
    iterations: int
    residual: float
    setup_seconds: float
    solve_seconds: float



REFINE_ABOVE = 1e-15
"""Relative residual of a direct solve above which one refinement step follows."""

def check_solver_name(method):
    """Raise ValueError for an unknown solver name."""
    if method not in SOLVERS:
        raise ValueError(f"unknown linear solver {method!r}; valid solvers: {', '.join(SOLVERS)}")


SMALLEST_RTOL = 1e-15
"""The smallest relative residual a float64 solve is asked for."""


def check_rtol(rtol, smallest=0.0):
    """Raise ValueError unless the relative tolerance is a finite number in (0, 1) (and at
    least ``smallest``: :data:`SMALLEST_RTOL` for what a user asks)."""
    try:
        value = float(rtol)
    except (TypeError, ValueError):
        raise ValueError(f"rtol must be a number in (0, 1), the relative residual the solve "
                         f"stops at (e.g. 1e-10); got {rtol!r}") from None
    if not (math.isfinite(value) and 0.0 < value < 1.0):
        raise ValueError(f"rtol must lie in (0, 1), the relative residual the solve stops at "
                         f"(e.g. 1e-10); got {rtol!r}: a tolerance <= 0 can never be reached, "
                         "one >= 1 accepts any iterate")
    if value < smallest:
        raise ValueError(f"rtol {rtol!r} is below {SMALLEST_RTOL:g}, which float64 residuals "
                         "cannot reach (the round-off of a residual is ~1e-16 of its terms); "
                         f"use rtol >= {SMALLEST_RTOL:g}")


def choose_solver(method, nnz):
    """Resolve ``auto`` by the number of non-zeros; validate other names."""
    check_solver_name(method)
    if method != "auto":
        return method
    return "direct" if nnz <= DIRECT_LIMIT else "gmres-amg"


FALLBACK_LIMIT = 20_000_000
"""Most non-zeros for which ``auto`` falls back to the direct solver when AMG fails."""


def solve_linear(matrix, rhs, method="auto", *, rtol=1e-10, x0=None, max_iterations=10):
    """Solve matrix (n, n) x = rhs (n,); returns (x (n,), LinearSolveInfo).

    ``auto`` takes the direct solver for small systems and for systems with a zero
    diagonal entry (the bordered zero-mean system), else AMG-preconditioned GMRES,
    falling back to the direct solver when that fails (the two-ring schemes are not
    AMG-friendly). max_iterations counts GMRES restarts of 50, or BiCGSTAB steps.
    """
    check_rtol(rtol)
    matrix = sp.csr_matrix(matrix)
    if method == "auto":
        chosen = choose_solver(method, matrix.nnz)
        if chosen == "direct" or np.any(matrix.diagonal() == 0):
            return _solve_named(matrix, rhs, "direct", rtol, x0, max_iterations)
        try:
            return _solve_named(matrix, rhs, chosen, rtol, x0, max_iterations)
        except (LinearSolverError, RuntimeError, ZeroDivisionError):
            if matrix.nnz > FALLBACK_LIMIT:
                raise
            return _solve_named(matrix, rhs, "direct", rtol, x0, max_iterations)
    return _solve_named(matrix, rhs, method, rtol, x0, max_iterations)


def _solve_named(matrix, rhs, method, rtol, x0, max_iterations):
    method = choose_solver(method, matrix.nnz)
    start = time.perf_counter()
    if method == "direct":
        factor = spla.splu(matrix.tocsc())
        setup = time.perf_counter() - start
        x = factor.solve(rhs)
        info_iterations = 1
        if _relative_residual(matrix, x, rhs) > REFINE_ABOVE:
            # one step of iterative refinement: LU without pivoting for stability leaves
            # cond * eps (1e-12 on a compressible step) in the residual
            x = x + factor.solve(rhs - matrix @ x)
            info_iterations = 2
    else:
        preconditioner = make_preconditioner(matrix, method.split("-")[1])
        setup = time.perf_counter() - start
        x, info_iterations = _krylov(matrix, rhs, preconditioner, method.split("-")[0],
                                     rtol, x0, max_iterations)
    elapsed = time.perf_counter() - start - setup
    residual = _relative_residual(matrix, x, rhs)
    if method != "direct" and not residual <= 10 * rtol:
        raise LinearSolverError(
            f"{method} stopped at relative residual {residual:.3g} after {info_iterations} "
            f"iterations (tolerance {rtol:g}); try solver 'direct' or a smaller system")
    return x, LinearSolveInfo(method, info_iterations, residual, setup, elapsed)


STRUCTURE_SLOWDOWN = 1.5
"""A reused AMG structure (coarse grids, interpolations) is rebuilt before the next solve
once a solve's convergence rate (residual decades per iteration) has fallen below
1 / STRUCTURE_SLOWDOWN of the rate measured when it was built: a build costs about six
V-cycles more than a refresh (14,400 particles: 18 ms against 5 ms, a cycle 2.2 ms), and a
fresh solve takes about nine."""

TRIAL_ALLOWANCE = 2.0
"""A solve with a reused structure is given TRIAL_ALLOWANCE times the iterations its build
rate predicts (plus two); a structure that has stopped working is rebuilt there and the
solve continues from the iterate it reached (nothing is solved twice)."""


class ReusedPreconditioner:
    """An iterative solver that keeps its preconditioner across a sequence of similar systems.

    In a time loop the pressure matrix changes slowly (mobility moves with the saturation
    front). The AMG structure built for an earlier matrix is kept and only its Galerkin
    operators are recomputed for every new matrix (:meth:`AMGHierarchy.refresh`); the
    structure is rebuilt when it stops working: when a solve's convergence rate falls
    below 1 / :data:`STRUCTURE_SLOWDOWN` of its rate at the build (rebuilt before the next
    solve), or when a solve overruns its :data:`TRIAL_ALLOWANCE` (rebuilt at once, the solve
    continuing from its iterate), or when the shape changes. An ILU factor is kept as it
    is, under the same rule. Each solve starts from the previous solution when that is
    closer than zero (the pressure of the last update). Results are checked against the
    current matrix and tolerance, so reuse never changes what is solved. ``builds`` counts
    structure builds, ``refreshes`` the reuses, ``solves`` the calls.
    """

    def __init__(self, method="auto", rtol=1e-10):
        check_solver_name(method)
        self.method, self.rtol = method, rtol
        self._preconditioner = None
        self._kind = None
        self._rate = None
        self._stale = False
        self._previous = None
        self.builds = self.refreshes = self.solves = 0

    def solve(self, matrix, rhs, x0=None):
        """x (n,) and LinearSolveInfo, as :func:`solve_linear`."""
        matrix = sp.csr_matrix(matrix)
        method = choose_solver(self.method, matrix.nnz)
        if method == "direct" or np.any(matrix.diagonal() == 0):
            return solve_linear(matrix, rhs, "direct", rtol=self.rtol)
        self.solves += 1
        start = time.perf_counter()
        krylov, kind = method.split("-")
        fresh = not self._reusable(matrix, kind)
        operator = self._prepare(matrix, kind, fresh)
        setup = time.perf_counter() - start
        x0, initial = self._start(operator, rhs, x0)
        budget = None if fresh else self._budget(initial, self.rtol * np.linalg.norm(rhs))
        x, iterations = self._iterate(operator, rhs, x0, krylov, budget)
        residual = _relative_residual(operator, x, rhs)
        limit = self.rtol if krylov == "gmres" else 10 * self.rtol
        if not fresh and not residual <= limit:
            # the structure stopped working: rebuild it and go on from the iterate reached
            rebuild = time.perf_counter()
            operator = self._prepare(matrix, kind, True)
            setup += time.perf_counter() - rebuild
            x, more = self._iterate(operator, rhs, x, krylov, None)
            iterations += more
            residual = _relative_residual(operator, x, rhs)
            fresh = True
        self._judge(fresh, initial, residual * np.linalg.norm(rhs), iterations)
        if not residual <= 10 * self.rtol:
            self._preconditioner = None
            if self.method == "auto":
                return solve_linear(matrix, rhs, "direct", rtol=self.rtol)
            raise LinearSolverError(f"{method} stopped at relative residual {residual:.3g} after "
                                    f"{iterations} iterations (tolerance {self.rtol:g})")
        self._previous = x
        elapsed = time.perf_counter() - start - setup
        return x, LinearSolveInfo(method, iterations, residual, setup, elapsed)

    def _reusable(self, matrix, kind):
        """True if the kept preconditioner may serve ``matrix``: same kind, not stale, built
        for its shape (an AMG structure: for its pattern, :meth:`AMGHierarchy.fits`)."""
        kept = self._preconditioner
        if self._stale or self._kind != kind or kept is None:
            return False
        return kept.fits(matrix) if kind == "amg" else kept.shape == matrix.shape

    def _prepare(self, matrix, kind, fresh):
        """The operator to iterate on, with the preconditioner built (fresh) or refreshed for
        it (an ILU factor is kept as it is)."""
        if fresh:
            self._preconditioner = AMGHierarchy(matrix) if kind == "amg" else \
                make_preconditioner(matrix, kind)
            self._kind, self._stale = kind, False
            self.builds += 1
        elif kind == "amg":
            self._preconditioner.refresh(matrix)
            self.refreshes += 1
        return matrix

    def _iterate(self, matrix, rhs, x0, krylov, budget):
        """(x, iterations) of the Krylov method from x0 (None: zero), at most ``budget``
        iterations (None: 20 restarts of 50)."""
        if krylov != "gmres":
            return _krylov(matrix, rhs, self._operator, krylov, self.rtol, x0, 20, budget)
        apply = self._preconditioner.cycle if isinstance(self._preconditioner, AMGHierarchy) \
            else self._preconditioner.matvec
        return right_gmres(matrix, rhs, apply, x0, self.rtol * np.linalg.norm(rhs),
                           1000 if budget is None else budget)

    def _start(self, matrix, rhs, x0):
        """(x0 or None, |rhs - A x0|): the given start, else the previous solution when it is
        closer to the solution than zero."""
        scale = float(np.linalg.norm(rhs))
        if x0 is None and self._previous is not None and self._previous.shape == rhs.shape:
            x0 = self._previous
        if x0 is None:
            return None, scale
        initial = float(np.linalg.norm(rhs - matrix @ x0))
        return (x0, initial) if initial < scale else (None, scale)

    def _budget(self, initial, target):
        """Iterations a reused structure is given: TRIAL_ALLOWANCE times what its build rate
        predicts for the decades from ``initial`` to ``target`` (residual norms), plus two."""
        decades = math.log10(max(initial, 1e-300) / max(target, 1e-300))
        return math.ceil(TRIAL_ALLOWANCE * max(decades, 0.0) / self._rate) + 2

    def _judge(self, fresh, initial, final, iterations):
        """Record the build's convergence rate, or mark the structure stale when a reused
        one has slowed below 1 / STRUCTURE_SLOWDOWN of it."""
        if iterations == 0 or not final > 0 or not initial > 0:
            return
        rate = math.log10(initial / final) / iterations
        if fresh:
            self._rate = max(rate, 1e-3)
        elif rate < self._rate / STRUCTURE_SLOWDOWN:
            self._stale = True

    @property
    def _operator(self):
        if isinstance(self._preconditioner, AMGHierarchy):
            return self._preconditioner.preconditioner()
        return self._preconditioner


def make_preconditioner(matrix, kind):
    """A LinearOperator approximating matrix^-1: kind "amg" (one V-cycle of
    :class:`AMGHierarchy`) or "ilu"."""
    if kind == "amg":
        return AMGHierarchy(matrix).preconditioner()
    if kind == "ilu":
        factor = spla.spilu(matrix.tocsc(), drop_tol=1e-5, fill_factor=10)
        return spla.LinearOperator(matrix.shape, factor.solve)
    raise ValueError(f"unknown preconditioner {kind!r}; valid: 'amg', 'ilu'")


def _krylov(matrix, rhs, preconditioner, kind, rtol, x0, max_iterations, budget=None):
    """(x, iterations); ``budget`` caps the total iterations (a reused preconditioner's trial)."""
    if budget is not None:
        restart = max(int(budget), 1)
        if kind == "gmres":
            count = [0]
            x, _ = spla.gmres(matrix, rhs, x0=x0, rtol=rtol, atol=0.0, restart=restart,
                              maxiter=1, M=preconditioner,
                              callback=lambda _: count.__setitem__(0, count[0] + 1),
                              callback_type="pr_norm")
            return x, count[0]
        max_iterations = restart
    count = [0]

    def callback(_):
        count[0] += 1

    if kind == "gmres":
        x, _ = spla.gmres(matrix, rhs, x0=x0, rtol=rtol, atol=0.0, restart=50,
                          maxiter=max_iterations, M=preconditioner, callback=callback,
                          callback_type="pr_norm")
    else:
        x, _ = spla.bicgstab(matrix, rhs, x0=x0, rtol=rtol, atol=0.0,
                             maxiter=max_iterations, M=preconditioner, callback=callback)
    return x, count[0]


def _relative_residual(matrix, x, rhs):
    scale = np.linalg.norm(rhs)
    residual = np.linalg.norm(matrix @ x - rhs)
    return residual / scale if scale > 0 else residual
