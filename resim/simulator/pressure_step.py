"""One IMPES pressure update: the meshless pressure equation with wells and their controls.

With the total mobility tensor M = lambda_t(S) K frozen, a rate-controlled well
adds its rate as a source, a pressure-controlled well adds the implicit term
``WI lambda_t (p_bhp - p_I)``. After each solve every well is checked against
its limits (a rate producer below its minimum BHP switches to BHP control, a
BHP well whose rate exceeds its target switches back to rate control, a
producer that would inject is shut unless cross-flow is allowed, and reopened
when its particle pressure is above its BHP again), and the system is solved
again until no well changes control. The equation itself (phase form,
accumulation) comes from :mod:`resim.pressure_terms`; the pressure-dependence
effect makes it nonlinear, and each control iteration then runs Newton or
Picard (:mod:`resim.nonlinear`).
"""

from dataclasses import dataclass

import numpy as np

from ..pressure.linear_solvers import solve_linear
from ..pressure.nonlinear import newton, picard
from .wells import BHP, INJECTOR, RATE, SHUT

MAX_CONTROL_ITERATIONS = 20
NONLINEAR_TOLERANCE = 1e-9


@dataclass
class PressureStepResult:
    """Pressure (N,) [Pa], the assembled operator at the solution
    (:class:`resim.pressure_terms.AssembledPressure`), well rates (W,) [m^3/s, + injection],
    BHP (W,) [Pa], the mobility factor (N,) of a pressure-dependent run (else None), counts."""

    pressure: np.ndarray
    assembled: object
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
    :mod:`resim.nonlinear` (``linear_system(x)``, x the reduced unknowns; x None or no
    ``dependence``: the mobility at the reference pressure)."""

    def __init__(self, terms, wells, bulk_volumes, source):
        self.terms, self.system = terms, terms.system
        self.wells, self.bulk_volumes, self.source = wells, bulk_volumes, source
        self.dependence = None
        self._base = None

    def base(self):
        """The operator without pressure dependence, assembled once per pressure update."""
        if self._base is None:
            self._base = self.terms.assemble(None)
        return self._base

    def assembled(self, unknowns):
        if unknowns is None or self.dependence is None:
            return self.base(), None
        factor = self.dependence.factor(self.system.expand(unknowns))
        return self.terms.assemble(factor), factor

    def linear_system(self, unknowns):
        assembled, factor = self.assembled(unknowns)
        mobility = self.terms.total_mobility if factor is None else \
            self.terms.total_mobility * factor
        well_source, diagonal = _well_terms(self.wells, mobility, self.bulk_volumes,
                                            self.source.size)
        if self.terms.accumulation is not None:
            diagonal = diagonal + self.terms.accumulation
        return self.system.reduced_from(
            self.system.with_diagonal(assembled.matrix, diagonal),
            self.source + assembled.source + well_source, has_sink=bool(diagonal.any()))


def solve_pressure_step(terms, wells, bulk_volumes, source, solver, dependence=None):
    """Solve the pressure equation with well controls; updates ``well.control`` in place.

    terms: :class:`resim.pressure_terms.PressureTerms` of this update; bulk_volumes (N,)
    [m^3]; source (N,) other sources per unit volume [1/s]; solver: a solver name or a
    :class:`resim.linear_solvers.ReusedPreconditioner`; dependence: None, or the
    pressure-dependence effect (``factor(p)``, ``method``), which makes the equation
    nonlinear: solved by Newton or Picard from the solution at the reference mobility.
    """
    problem = WellPressureProblem(terms, wells, bulk_volumes, source)
    solves = iterations = nonlinear = 0
    shut_now = set()
    for _ in range(MAX_CONTROL_ITERATIONS):
        reduced, rhs = problem.linear_system(None)
        unknowns, info = _solve_from(solver, reduced, rhs, terms)
        solves += 1
        iterations += info.iterations
        if dependence is not None:
            problem.dependence = dependence
            iterate = newton if dependence.method == "newton" else picard
            unknowns, history = iterate(problem, unknowns, rtol=NONLINEAR_TOLERANCE)
            nonlinear += history.iterations
            solves += history.iterations
        assembled, factor = problem.assembled(unknowns)
        problem.dependence = None
        pressure = terms.system.expand(unknowns)
        mobility = terms.total_mobility if factor is None else terms.total_mobility * factor
        rates, bhp = well_rates(wells, pressure, mobility)
        if not _switch_controls(wells, pressure, rates, bhp, shut_now):
            return PressureStepResult(pressure, assembled, rates, bhp, solves, iterations,
                                      nonlinear, factor)
    raise RuntimeError(f"well controls did not settle in {MAX_CONTROL_ITERATIONS} solves: "
                       + ", ".join(f"{w.name}={w.control}" for w in wells))


def _solve_from(solver, matrix, rhs, terms):
    """Solve for the departure from ``terms.reference`` when there is one (round-off exact
    for a state at rest, :class:`resim.pressure_terms.PressureTerms`)."""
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
    """A solver name (see :mod:`resim.linear_solvers`) or an object with ``solve(A, b)``."""
    if isinstance(solver, str):
        return solve_linear(matrix, rhs, solver)
    return solver.solve(matrix, rhs)


def _well_terms(wells, total_mobility, bulk_volumes, n):
    source = np.zeros(n)
    diagonal = np.zeros(n)
    for well in wells:
        i = well.particle
        if well.control == RATE:
            source[i] += well.sign * well.rate / bulk_volumes[i]
        elif well.control == BHP:
            coefficient = well.index * total_mobility[i] / bulk_volumes[i]
            diagonal[i] += coefficient
            source[i] += coefficient * well.active_bhp
    return source, diagonal


def well_rates(wells, pressure, total_mobility):
    """Rates (W,) [m^3/s, + into the reservoir] and BHP (W,) [Pa] at the given pressure."""
    rates = np.zeros(len(wells))
    bhp = np.zeros(len(wells))
    for k, well in enumerate(wells):
        p = pressure[well.particle]
        productivity = well.index * total_mobility[well.particle]
        if well.control == RATE:
            rates[k] = well.sign * well.rate
            bhp[k] = p + rates[k] / productivity
        elif well.control == BHP:
            bhp[k] = well.active_bhp
            rates[k] = productivity * (bhp[k] - p)
        else:
            bhp[k] = p
    return rates, bhp


def _switch_controls(wells, pressure, rates, bhp, shut_now):
    """Apply the control rules; True if any well changed.

    A well shut during this pressure update stays shut until the next update
    (``shut_now`` holds their indices): reopening it at once would cycle.
    """
    changed = False
    for k, well in enumerate(wells):
        if k in shut_now:
            continue
        new = _next_control(well, pressure[well.particle], rates[k], bhp[k])
        if new == SHUT:
            shut_now.add(k)
        if new != well.control:
            well.history.append((well.control, new))
            well.control = new
            changed = True
    return changed


def _next_control(well, particle_pressure, rate, bhp):
    injector = well.kind == INJECTOR
    if well.control == RATE:
        if well.bhp_limit is not None and ((injector and bhp > well.bhp_limit) or
                                           (not injector and bhp < well.bhp_limit)):
            return BHP
        return RATE
    if well.control == BHP:
        wrong_way = (rate < 0) if injector else (rate > 0)
        if wrong_way and not well.allow_crossflow:
            return SHUT
        if well.rate is not None and abs(rate) > well.rate:
            return RATE
        return BHP
    reopen = particle_pressure < well.active_bhp if injector else particle_pressure > well.active_bhp
    return BHP if reopen else SHUT
