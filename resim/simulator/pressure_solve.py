"""The pressure equation of one update solved with its wells and their controls.

With the total mobility tensor M = lambda_t(S) K frozen, a rate-controlled well adds its
rate as a source, a pressure-controlled well the implicit term ``WI lambda_t (p_bhp - p_I)``
(:func:`resim.simulator.wells.well_terms`). After each solve the control rules of
:mod:`resim.simulator.well_controls` are applied and the system is solved again until no
well changes control. The equation itself (phase form, accumulation) comes from
:mod:`resim.simulator.pressure_equation`; an effect that makes the mobility depend on the
pressure makes it nonlinear, and each control iteration then runs Newton or Picard
(:mod:`resim.pressure.nonlinear`).
"""

from dataclasses import dataclass

import numpy as np

from ..pressure.linear_solvers import solve_linear
from ..pressure.nonlinear import newton, picard
from .well_controls import switch_controls
from .wells import well_pressures, well_rates, well_terms

MAX_CONTROL_ITERATIONS = 20
NONLINEAR_TOLERANCE = 1e-10
"""Relative residual of the Newton / Picard pressure iterations: the well rates of a flux
form are the operator's, so this residual sets the run's conservation error (Picard on
stress_sensitive: 1e-9 left 3e-10 of the throughput, 1e-10 leaves 2.3e-11 for 10 % more
iterations)."""


@dataclass
class WellSolveResult:
    """Pressure (N,) [Pa], the assembled operator at the solution
    (:class:`resim.simulator.pressure_equation.AssembledPressure`), the well controls (W,)
    it settled on, well rates (W,) [m^3/s, + injection], BHP (W,) [Pa], the mobility factor
    (N,) of a pressure-dependent run (else None), and the work done. ``change`` (N,) [Pa]:
    the solution's departure from the reference pressure as the linear solve gave it, before
    it was added to the reference (None after a nonlinear iteration): the pressure change of
    a compressible step to full precision, where p - p_old of the rounded pressures keeps
    only the digits below ~1e7 Pa."""

    pressure: np.ndarray
    assembled: object
    controls: np.ndarray
    well_rates: np.ndarray
    well_bhp: np.ndarray
    solves: int
    linear_iterations: int
    nonlinear_iterations: int = 0
    factor: np.ndarray | None = None
    change: np.ndarray | None = None
    heads: list | None = None      # the wells' connection heads (resim.simulator.wells.wellbore_heads)

    @property
    def matrix(self):
        return self.assembled.matrix


class WellPressureProblem:
    """The pressure equation with well terms, frozen at a pressure: the interface of
    :mod:`resim.pressure.nonlinear` (``linear_system(x)``, x the reduced unknowns; x None or no
    ``factor``: the mobility at the reference pressure)."""

    def __init__(self, terms, wells, controls, bulk_volumes, source, heads=None):
        self.terms, self.system = terms, terms.system
        self.wells, self.controls, self.heads = wells, controls, heads
        self.bulk_volumes, self.source = bulk_volumes, source
        self.factor = None
        self._base = None

    def base(self):
        """The operator without pressure dependence, assembled once per pressure update."""
        if self._base is None:
            self._base = self.terms.assemble(None)
        return self._base

    def assembled(self, unknowns):
        if unknowns is None or self.factor is None:
            return self.base(), None
        factor = self.factor(self.system.expand(unknowns))
        return self.terms.assemble(factor), factor

    def linear_system(self, unknowns):
        assembled, factor = self.assembled(unknowns)
        mobility = self.terms.total_mobility_at(factor)
        well_source, diagonal, block = well_terms(self.wells, self.controls, mobility,
                                                  self.bulk_volumes, factor, self.heads)
        if self.terms.accumulation is not None:
            diagonal = diagonal + self.terms.accumulation
        return self.system.reduced_from(
            assembled.with_diagonal(self.system, diagonal),
            self.source + assembled.source + well_source, has_sink=bool(diagonal.any()),
            block=block)


    def departure_rhs(self, reduced, rhs, start):
        """rhs - reduced @ start of :meth:`linear_system` (None) for ``start`` (n_free,) the
        old pressure of a compressible step, formed without the accumulation terms: their
        phi c_t / dt p_old, huge for a short step, cancel exactly instead of leaving
        eps phi c_t / dt |p| in every row."""
        assembled, _ = self.assembled(None)
        mobility = self.terms.total_mobility_at(None)
        well_source, diagonal, block = well_terms(self.wells, self.controls, mobility,
                                                  self.bulk_volumes, None, self.heads)
        plain, plain_rhs = self.system.reduced_from(
            assembled.with_diagonal(self.system, diagonal),
            self.source + (assembled.source - self.terms.accumulation_source) + well_source,
            has_sink=True, block=block)
        # the operator carries no flux for a constant: apply it to start - level (a pressure
        # level of 1e7 Pa would leave its round-off in every row), the wells to the level too
        level = float(np.median(start))
        wells_on_level = diagonal if block is None else \
            diagonal + np.asarray(block.sum(axis=1)).ravel()
        return plain_rhs - plain @ (start - level) - wells_on_level[self.system.free] * level


def solve_with_wells(terms, wells, controls, bulk_volumes, source, solver, effects, heads=None):
    """Solve the pressure equation with well controls; returns a :class:`WellSolveResult`.

    terms: :class:`resim.simulator.pressure_equation.PressureTerms` of this update;
    controls (W,): the controls the update starts from (not changed); bulk_volumes (N,)
    [m^3]; source (N,) other sources per unit volume [1/s]; solver: a solver name or a
    :class:`resim.pressure.linear_solvers.ReusedPreconditioner`; effects: the run's
    :class:`resim.effects.ActiveEffects` (its mobility factor makes the equation nonlinear:
    solved by Newton or Picard from the solution at the reference mobility); heads: the
    wells' connection heads (:func:`resim.simulator.wells.wellbore_heads`) or None.
    """
    controls = np.array(controls, copy=True)
    method = effects.nonlinear_method
    solves = iterations = nonlinear = 0
    shut_now = set()
    problem = WellPressureProblem(terms, wells, controls, bulk_volumes, source, heads)
    for _ in range(MAX_CONTROL_ITERATIONS):
        problem.controls = controls
        unknowns, info, departure = _solve_linearised(solver, terms, problem)
        solves += 1
        iterations += info.iterations
        if method is not None:
            problem.factor = effects.mobility_factor
            iterate = newton if method == "newton" else picard
            unknowns, history = iterate(problem, unknowns, rtol=NONLINEAR_TOLERANCE)
            departure = None
            nonlinear += history.iterations
            solves += history.iterations
        assembled, factor = problem.assembled(unknowns)
        problem.factor = None
        pressure = terms.system.expand(unknowns)
        mobility = terms.total_mobility_at(factor)
        rates, bhp = well_rates(wells, controls, pressure, mobility, factor, heads)
        seen = well_pressures(wells, pressure, mobility, factor, heads)
        controls, changed = switch_controls(wells, controls, seen, rates, bhp, shut_now)
        if not changed:
            change = None
            if departure is not None:
                change = np.zeros(pressure.size)
                change[terms.system.free] = departure
            return WellSolveResult(pressure, assembled, controls, rates, bhp, solves, iterations,
                                   nonlinear, factor, change, heads)
    raise RuntimeError(f"well controls did not settle in {MAX_CONTROL_ITERATIONS} solves: "
                       + ", ".join(f"{w.name}={int(c)}" for w, c in zip(wells, controls)))


def _solve_linearised(solver, terms, problem):
    """(unknowns, info, departure) of the problem's linear system at the reference mobility
    and its controls; the system is let go on return (the next control iteration builds its
    own: two would be alive at once)."""
    matrix, rhs = problem.linear_system(None)
    return _solve_from(solver, matrix, rhs, terms, problem)


def _solve_from(solver, matrix, rhs, terms, problem):
    """(unknowns, info, departure): solve for the departure from ``terms.reference`` when
    there is one (round-off exact for a state at rest,
    :class:`resim.simulator.pressure_equation.PressureTerms`; departure None otherwise)."""
    if terms.reference is None:
        return (*_solve(solver, matrix, rhs), None)
    system, reference = terms.system, terms.reference
    start = reference[system.free]
    bordered = matrix.shape[0] > system.free.size     # by the zero-mean datum
    if bordered:
        volumes = system.volumes
        start = np.append(start - volumes @ reference / volumes.sum(), 0.0)
        residual = rhs - matrix @ start
    elif terms.steps_from_old_pressure:
        residual = problem.departure_rhs(matrix, rhs, start)
    else:
        residual = rhs - matrix @ start
    departure, info = _solve(solver, matrix, residual)
    return start + departure, info, None if bordered else departure


def _solve(solver, matrix, rhs):
    """A solver name (see :mod:`resim.pressure.linear_solvers`) or an object with ``solve(A, b)``."""
    if isinstance(solver, str):
        return solve_linear(matrix, rhs, solver)
    return solver.solve(matrix, rhs)
