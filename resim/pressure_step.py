"""One IMPES pressure update: the meshless pressure equation with wells and their controls.

With the total mobility tensor M = lambda_t(S) K frozen, a rate-controlled well
adds its rate as a source, a pressure-controlled well adds the implicit term
``WI lambda_t (p_bhp - p_I)``. After each solve every well is checked against
its limits (a rate producer below its minimum BHP switches to BHP control, a
BHP well whose rate exceeds its target switches back to rate control, a
producer that would inject is shut unless cross-flow is allowed, and reopened
when its particle pressure is above its BHP again), and the system is solved
again until no well changes control. A stress-sensitive permeability
k0 exp(c (p - p0)) (scene section [pressure_dependence]) makes the equation
nonlinear; each control iteration then runs Newton or Picard (:mod:`resim.nonlinear`).
"""

from dataclasses import dataclass

import numpy as np

from .linear_solvers import solve_linear
from .nonlinear import newton, picard
from .wells import BHP, INJECTOR, RATE, SHUT

MAX_CONTROL_ITERATIONS = 20
NONLINEAR_TOLERANCE = 1e-9


@dataclass
class PressureStepResult:
    """Pressure (N,) [Pa], well rates (W,) [m^3/s, + injection], BHP (W,) [Pa], and counts."""

    pressure: np.ndarray
    matrix: object
    well_rates: np.ndarray
    well_bhp: np.ndarray
    solves: int
    linear_iterations: int
    nonlinear_iterations: int = 0


class WellPressureProblem:
    """The pressure system with well terms; with ``dependence`` set, k = k0 exp(c (p - p0)).

    ``linear_system(x)`` is the system frozen at the reduced unknowns x (x None: k = k0),
    the interface of :mod:`resim.nonlinear`.
    """

    def __init__(self, system, tensor, total_mobility, wells, bulk_volumes, source):
        self.system, self.tensor, self.total_mobility = system, tensor, total_mobility
        self.wells, self.bulk_volumes, self.source = wells, bulk_volumes, source
        self.dependence = None
        self._base_matrix = None

    def base_matrix(self):
        """S at k = k0, assembled once per pressure update."""
        if self._base_matrix is None:
            self._base_matrix = self.system.full_matrix(self.tensor)
        return self._base_matrix

    def linear_system(self, unknowns):
        n = self.source.size
        if unknowns is None or self.dependence is None:
            factor = np.ones(n)
            matrix = self.base_matrix()
        else:
            factor = permeability_factor(self.dependence, self.system.expand(unknowns))
            matrix = self.system.full_matrix(self.tensor * factor[:, None, None])
        well_source, diagonal = _well_terms(self.wells, self.total_mobility * factor,
                                            self.bulk_volumes, n)
        return self.system.reduced_from(self.system.with_diagonal(matrix, diagonal),
                                        self.source + well_source, has_sink=bool(diagonal.any()))


def permeability_factor(dependence, pressure):
    """(N,) k(p)/k0 = exp(c (p - p0)), ones without pressure dependence."""
    if dependence is None:
        return np.ones(pressure.size)
    exponent = dependence.permeability_coefficient * (pressure - dependence.reference_pressure)
    return np.exp(np.clip(exponent, -700.0, 700.0))


def solve_pressure_step(system, tensor, total_mobility, wells, bulk_volumes, source, solver,
                        dependence=None):
    """Solve the pressure equation with well controls; updates ``well.control`` in place.

    tensor (N, d, d) = lambda_t K [m^2/(Pa s)]; total_mobility (N,) [1/(Pa s)];
    bulk_volumes (N,) [m^3]; source (N,) other sources per unit volume [1/s];
    solver: a solver name or a :class:`resim.linear_solvers.ReusedPreconditioner`;
    dependence: None, or a stress-sensitive permeability k0 exp(c (p - p0)) (object with
    permeability_coefficient, reference_pressure, method), which makes the equation
    nonlinear: solved by Newton or Picard from the solution with k = k0.
    """
    problem = WellPressureProblem(system, tensor, total_mobility, wells, bulk_volumes, source)
    solves = iterations = nonlinear = 0
    shut_now = set()
    for _ in range(MAX_CONTROL_ITERATIONS):
        reduced, rhs = problem.linear_system(None)
        unknowns, info = _solve(solver, reduced, rhs)
        solves += 1
        iterations += info.iterations
        if dependence is not None:
            problem.dependence = dependence
            iterate = newton if dependence.method == "newton" else picard
            unknowns, history = iterate(problem, unknowns, rtol=NONLINEAR_TOLERANCE)
            problem.dependence = None
            nonlinear += history.iterations
            solves += history.iterations
        pressure = system.expand(unknowns)
        factor = permeability_factor(dependence, pressure)
        mobility = total_mobility * factor
        rates, bhp = well_rates(wells, pressure, mobility)
        if not _switch_controls(wells, pressure, rates, bhp, shut_now):
            matrix = problem.base_matrix() if dependence is None else \
                system.full_matrix(tensor * factor[:, None, None])
            return PressureStepResult(pressure, matrix, rates, bhp, solves, iterations, nonlinear)
    raise RuntimeError(f"well controls did not settle in {MAX_CONTROL_ITERATIONS} solves: "
                       + ", ".join(f"{w.name}={w.control}" for w in wells))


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
