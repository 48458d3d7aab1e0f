"""One solved pressure update of the stepper: well controls, upwind directions, volume balance.

:func:`solve_pressure` builds the pressure equation of the state
(:mod:`resim.pressure_terms`, with whatever effects are active), solves it with the
wells (:mod:`resim.pressure_step`) and then makes it consistent with the transport:

* incompressible, no prescribed pressure: the BHP wells absorb the small rate imbalance of
  the meshless operator (it is not a flux form), so injection equals production;
* compressible, no prescribed pressure: the pressure change is corrected where it moves so
  that the volume taken up by compression equals the net inflow exactly;
* phase form (gravity, capillarity): the upwind directions of the phase operators are
  iterated until the solution agrees with them at the first update and at report times,
  and lagged (those of the previous solution) in between.
"""

from dataclasses import dataclass

import numpy as np

from .pressure_step import solve_pressure_step, well_rates
from .pressure_equation import PressureTerms
from .wells import BHP

MAX_UPWIND_SOLVES = 4
"""Phase form, first pressure update (no previous pressure): solves until the upwind
particles of the phase operators agree with the potentials of the solution. Later
updates take the directions of the previous solution (lagged, one solve)."""

CORRECTION_SPREAD = 1e-9
"""Share of the largest pressure change given to every particle by the volume correction of a
closed compressible reservoir (see _conserve_mass)."""


@dataclass
class PressureSolution:
    """One solved pressure update: the step result, balanced well rates (W,) [m^3/s], the
    relative correction they needed, and for a compressible step its length [s] and
    dp/dt (N,) [Pa/s] (else None)."""

    result: object
    rates: np.ndarray
    correction: float
    length: float | None = None
    pressure_rate: np.ndarray | None = None


def solve_pressure(setup, state, consistent=False):
    """:class:`PressureSolution` at the state's saturation (and pressure, if compressible).

    consistent: in phase form, iterate the upwind directions until the solution agrees
    with them (always at the first update); otherwise they are those of the last solution.
    """
    effects = setup.effects
    lam_w, lam_o = setup.mobilities(state.saturation)
    length = _pressure_step_length(setup, state) if effects.compressibility else None
    source = np.zeros(setup.cloud.n_particles)
    directions = state.pressure
    for _ in range(MAX_UPWIND_SOLVES):
        terms = PressureTerms(setup, state.saturation, lam_w, lam_o, state.pressure, length,
                              previous_pressure=directions)
        result = solve_pressure_step(terms, setup.wells, setup.bulk_volume, source,
                                     setup.pressure_solver, effects.pressure_dependence)
        if not np.all(np.isfinite(result.pressure)):
            raise FloatingPointError("the pressure solution is not finite")
        if not terms.phase_form or (state.pressure is not None and not consistent) or \
                terms.same_upwinding(result.pressure):
            break
        state.pressure_solves += result.solves
        state.nonlinear_iterations += result.nonlinear_iterations
        directions = result.pressure
    state.pressure_solves += result.solves
    state.nonlinear_iterations += result.nonlinear_iterations
    state.step_nonlinear_iterations = result.nonlinear_iterations
    if effects.compressibility is not None:
        pressure_rate, correction = _conserve_mass(setup, terms, result, state.pressure, length)
        return PressureSolution(result, result.well_rates, correction, length, pressure_rate)
    rates, correction = _balanced_rates(setup, result.well_rates)
    return PressureSolution(result, rates, correction)


def _pressure_step_length(setup, state):
    """Backward-Euler step [s] of a compressible pressure update: the pressure interval,
    cut at the next report time and the end (reports in PVI stop the transport earlier)."""
    schedule = setup.case.schedule
    length = setup.case.numerics.pressure_interval
    if schedule.report_every:
        k = np.floor(state.time / schedule.report_every + 1e-9) + 1
        length = min(length, k * schedule.report_every - state.time)
    if schedule.end:
        length = min(length, schedule.end - state.time)
    return max(length, setup.case.numerics.min_step)


def _conserve_mass(setup, terms, result, old_pressure, length):
    """(dp/dt (N,) [Pa/s], relative correction): correct the pressure change so the volume
    taken up by compression equals the net inflow exactly.

    The meshless operator is not a flux form, so sum_I V_I (S p)_I is not exactly zero and
    the solved pressure gains or loses a little volume. Without a prescribed pressure the
    change is corrected by delta_I = eps w_I, w_I = |dp_I| + CORRECTION_SPREAD max|dp|: the
    correction goes where the pressure moves (a far corner that has not felt the well yet
    is left alone) and eps is fixed by the exact balance, BHP well rates following.
    """
    if setup.fixed_pressure.any():
        return (result.pressure - old_pressure) / length, 0.0
    capacity = setup.bulk_volume * terms.accumulation     # [m^3/(Pa s)]
    mobility = terms.total_mobility if result.factor is None else \
        terms.total_mobility * result.factor
    change = result.pressure - old_pressure
    weight = np.abs(change) + CORRECTION_SPREAD * np.abs(change).max() + 1e-300
    bhp_response = sum(w.index * mobility[w.particle] * weight[w.particle]
                       for w in setup.wells if w.control == BHP)
    inflow = result.well_rates.sum() + setup.face_inflow.sum()
    imbalance = inflow - capacity @ change
    result.pressure = result.pressure + imbalance / (capacity @ weight + bhp_response) * weight
    result.well_rates, result.well_bhp = well_rates(setup.wells, result.pressure, mobility)
    scale = max(abs(inflow), float(np.abs(capacity * change).sum()), 1e-300)
    return (result.pressure - old_pressure) / length, float(abs(imbalance) / scale)


def _balanced_rates(setup, rates):
    """Rates whose sum balances the domain: the BHP wells absorb the discrete imbalance."""
    if setup.fixed_pressure.any():
        return rates, 0.0
    imbalance = rates.sum() + setup.face_inflow.sum()
    scale = np.abs(rates).sum() + setup.face_inflow.sum()
    free = np.array([w.control == BHP for w in setup.wells], dtype=bool) & (rates != 0)
    if not free.any() or scale == 0:
        return rates, 0.0
    adjusted = rates.copy()
    adjusted[free] -= imbalance * np.abs(rates[free]) / np.abs(rates[free]).sum()
    return adjusted, float(abs(imbalance) / scale)
