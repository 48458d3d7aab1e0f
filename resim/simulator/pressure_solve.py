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
from .wells import well_rates, well_terms

MAX_CONTROL_ITERATIONS = 20
NONLINEAR_TOLERANCE = 1e-9


@dataclass
class WellSolveResult:
    """Pressure (N,) [Pa], the assembled operator at the solution
    (:class:`resim.simulator.pressure_equation.AssembledPressure`), the well controls (W,)
    it settled on, well rates (W,) [m^3/s, + injection], BHP (W,) [Pa], the mobility factor
    (N,) of a pressure-dependent run (else None), and the work done."""

    pressure: np.ndarray
    assembled: object
    controls: np.ndarray
    well_rates: np.ndarray
    well_bhp: np.ndarray
    solves: int
    linear_iterations: int
    nonlinear_iterations: int = 0
    factor: np.ndarray | None = None

    @property
    def matrix(self):
        return self.assembled.matrix


class WellPressureProblem:
    """The pressure equation with well terms, frozen at a pressure: the interface of
    :mod:`resim.pressure.nonlinear` (``linear_system(x)``, x the reduced unknowns; x None or no
    ``factor``: the mobility at the reference pressure)."""

    def __init__(self, terms, wells, controls, bulk_volumes, source):
        self.terms, self.system = terms, terms.system
        self.wells, self.controls = wells, controls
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
        well_source, diagonal = well_terms(self.wells, self.controls, mobility, self.bulk_volumes)
        if self.terms.accumulation is not None:
            diagonal = diagonal + self.terms.accumulation
        return self.system.reduced_from(
            self.system.with_diagonal(assembled.matrix, diagonal),
            self.source + assembled.source + well_source, has_sink=bool(diagonal.any()))


def solve_with_wells(terms, wells, controls, bulk_volumes, source, solver, effects):
    """Solve the pressure equation with well controls; returns a :class:`WellSolveResult`.

    terms: :class:`resim.simulator.pressure_equation.PressureTerms` of this update;
    controls (W,): the controls the update starts from (not changed); bulk_volumes (N,)
    [m^3]; source (N,) other sources per unit volume [1/s]; solver: a solver name or a
    :class:`resim.pressure.linear_solvers.ReusedPreconditioner`; effects: the run's
    :class:`resim.effects.ActiveEffects` (its mobility factor makes the equation nonlinear:
    solved by Newton or Picard from the solution at the reference mobility).
    """
    controls = np.array(controls, copy=True)
    method = effects.nonlinear_method
    solves = iterations = nonlinear = 0
    shut_now = set()
    problem = WellPressureProblem(terms, wells, controls, bulk_volumes, source)
    for _ in range(MAX_CONTROL_ITERATIONS):
        problem.controls = controls
        reduced, rhs = problem.linear_system(None)
        unknowns, info = _solve_from(solver, reduced, rhs, terms)
        solves += 1
        iterations += info.iterations
        if method is not None:
            problem.factor = effects.mobility_factor
            iterate = newton if method == "newton" else picard
            unknowns, history = iterate(problem, unknowns, rtol=NONLINEAR_TOLERANCE)
            nonlinear += history.iterations
            solves += history.iterations
        assembled, factor = problem.assembled(unknowns)
        problem.factor = None
        pressure = terms.system.expand(unknowns)
        rates, bhp = well_rates(wells, controls, pressure, terms.total_mobility_at(factor))
        controls, changed = switch_controls(wells, controls, pressure, rates, bhp, shut_now)
        if not changed:
            return WellSolveResult(pressure, assembled, controls, rates, bhp, solves, iterations,
                                   nonlinear, factor)
    raise RuntimeError(f"well controls did not settle in {MAX_CONTROL_ITERATIONS} solves: "
                       + ", ".join(f"{w.name}={int(c)}" for w, c in zip(wells, controls)))


def _solve_from(solver, matrix, rhs, terms):
    """Solve for the departure from ``terms.reference`` when there is one (round-off exact
    for a state at rest, :class:`resim.simulator.pressure_equation.PressureTerms`)."""
    if terms.reference is None:
        return _solve(solver, matrix, rhs)
    system, reference = terms.system, terms.reference
    start = reference[system.free]
    if matrix.shape[0] > system.free.size:     # bordered by the zero-mean datum
        volumes = system.cloud.volumes
        start = np.append(start - volumes @ reference / volumes.sum(), 0.0)
    departure, info = _solve(solver, matrix, rhs - matrix @ start)
    return start + departure, info


def _solve(solver, matrix, rhs):
    """A solver name (see :mod:`resim.pressure.linear_solvers`) or an object with ``solve(A, b)``."""
    if isinstance(solver, str):
        return solve_linear(matrix, rhs, solver)
    return solver.solve(matrix, rhs)
