"""One pressure update of the stepper: the equation of the state solved with its wells, the
upwind directions of the phase form settled, and the volume balance made exact.

:func:`update_pressure` builds the pressure equation of the state
(:mod:`resim.simulator.pressure_equation`, with whatever effects are active), solves it
with the wells (:mod:`resim.simulator.pressure_solve`) and then makes it consistent with
the transport:

* incompressible, no prescribed pressure: the BHP wells absorb the small rate imbalance of
  the meshless operator (it is not a flux form), so injection equals production;
* time-dependent (compressible), no prescribed pressure: the pressure change is corrected
  where it moves so that the volume taken up by compression equals the net inflow exactly;
* phase form (gravity, capillarity): the upwind directions of the phase operators are
  iterated until the solution agrees with them at the first update and at report times,
  and lagged (those of the previous solution) in between.

It reads the state and returns what it found (:class:`PressureUpdate`); the stepper
writes the state.
"""

from dataclasses import dataclass

import numpy as np

from ..constants import SECONDS_PER_DAY
from .errors import IllPosedError, NonPhysicalError
from .pressure_equation import PressureTerms
from .pressure_solve import solve_with_wells
from .schedule import pressure_step_length
from .wells import WellControl, connection_flows, wellbore_heads, well_rates

MAX_UPWIND_SOLVES = 4
"""Phase form, first pressure update (no previous pressure): solves until the upwind
particles of the phase operators agree with the potentials of the solution. Later
updates take the directions of the previous solution (lagged, one solve)."""

CORRECTION_SPREAD = 1e-9
"""Share of the largest pressure change given to every particle by the volume correction of a
closed compressible reservoir (see _conserve_volume)."""


@dataclass
class PressureUpdate:
    """One solved pressure update (arrays (N,) or (W,)).

    result: the :class:`resim.simulator.pressure_solve.WellSolveResult` (pressure, operator,
    the controls it settled on); rates: balanced well rates [m^3/s]; correction: the
    relative correction they needed; length [s] and pressure_rate dp/dt [Pa/s] of a
    time-dependent step (else None); solves, nonlinear_iterations: the work of the update.
    """

    result: object
    rates: np.ndarray
    correction: float
    solves: int
    nonlinear_iterations: int
    length: float | None = None
    pressure_rate: np.ndarray | None = None
    flows: list | None = None      # per well its connection flows (C,) [m^3/s] summing to rates

    @property
    def controls(self):
        return self.result.controls

    @property
    def step_nonlinear_iterations(self):
        return self.result.nonlinear_iterations


def update_pressure(setup, state, consistent=False):
    """:class:`PressureUpdate` at the state's saturation (and pressure, if time-dependent).

    consistent: in phase form, iterate the upwind directions until the solution agrees
    with them (always at the first update); otherwise they are those of the last solution.
    A pressure that is not positive somewhere stops the run (:class:`NonPhysicalError`).
    The update's connection flows (:func:`resim.simulator.wells.connection_flows`) sum to
    its balanced rates.
    """
    update = _update_pressure(setup, state, consistent)
    _check_positive(setup, update.result.pressure, state.time)
    result = update.result
    mobility = setup.mobility.total(state.saturation)
    if result.factor is not None:
        mobility = mobility * result.factor
    update.flows = connection_flows(setup.wells, update.controls, update.rates, result.well_bhp,
                                    result.pressure, mobility, result.factor, result.heads)
    return update


def _check_positive(setup, pressure, time):
    absolute = pressure + setup.pressure_level
    particle = int(np.argmin(absolute))
    if absolute[particle] > 0:
        return
    raise NonPhysicalError(
        f"at t = {time / SECONDS_PER_DAY:.6g} day the pressure falls to "
        f"{absolute[particle] / 1e5:.6g} bar at particle {particle} "
        f"{np.round(setup.cloud.points[particle], 3).tolist()} m: a reservoir's pressure is "
        "positive. A well draws it down below zero (give producers a higher 'bhp' or "
        "'bhp_limit', injectors less rate) or the initial pressure is too low for the column")


def _update_pressure(setup, state, consistent):
    effects = setup.effects
    lam_w, lam_o = setup.mobility.phases(state.saturation)
    length = pressure_step_length(setup, state.time) if effects.time_dependent else None
    source = np.zeros(setup.cloud.n_particles)
    directions, controls = state.pressure, state.controls
    heads = well_heads(setup, lam_w, lam_o)
    solves = nonlinear = 0
    for _ in range(MAX_UPWIND_SOLVES):
        terms = PressureTerms(setup.system, setup.permeability, effects, state.saturation,
                              lam_w, lam_o, state.pressure, length, previous_pressure=directions)
        result = solve_with_wells(terms, setup.wells, controls, setup.bulk_volume, source,
                                  setup.pressure_solver, effects, heads)
        if not np.all(np.isfinite(result.pressure)):
            raise FloatingPointError("the pressure solution is not finite")
        solves += result.solves
        nonlinear += result.nonlinear_iterations
        if not terms.phase_form or (state.pressure is not None and not consistent) or \
                terms.same_upwinding(result.pressure):
            break
        directions, controls = result.pressure, result.controls
    check_pressure_datum(setup, result.controls, state.time)
    if setup.system.conservative:
        return _conservative_update(setup, terms, result, state.pressure, length, solves,
                                    nonlinear)
    if effects.time_dependent:
        pressure_rate, correction = _conserve_volume(setup, terms, result, state.pressure, length)
        return PressureUpdate(result, result.well_rates, correction, solves, nonlinear, length,
                              pressure_rate)
    rates, correction = _balanced_rates(setup, result.well_rates, result.controls,
                                        _rate_floor(setup, terms, result))
    return PressureUpdate(result, rates, correction, solves, nonlinear)


def well_heads(setup, lam_w, lam_o):
    """The wells' connection heads (:func:`resim.simulator.wells.wellbore_heads`) at the
    phase mobilities (N,), or None without gravity (no code runs for them then)."""
    weight = setup.effects.wellbore_weight()
    if weight is None or not any(w.potential_offsets is not None for w in setup.wells):
        return None
    return wellbore_heads(setup.wells, lam_w, lam_o, weight[1], weight[2])


CONTROL_NAMES = {WellControl.RATE: "rate", WellControl.BHP: "bhp", WellControl.SHUT: "shut"}


def check_pressure_datum(setup, controls, time):
    """Raise :class:`IllPosedError` if nothing fixes the pressure level of an
    incompressible run: no open BHP well and no pressure face (a closed reservoir without
    wells, driven by gravity or capillarity, keeps its level from the initial pressure)."""
    if setup.effects.time_dependent or setup.fixed_pressure.any() or not setup.wells:
        return
    if any(int(c) == WellControl.BHP for c in controls):
        return
    wells = ", ".join(f"{w.name}: {CONTROL_NAMES[WellControl(int(c))]}"
                      for w, c in zip(setup.wells, controls))
    scheme = setup.system.scheme.name
    hint = "" if setup.system.conservative else (
        f" (the scheme {scheme!r} is not a flux form: a BHP well's computed rate can take the "
        "wrong sign and shut it; the default scheme 'conservative' has the operator's own "
        "rates)")
    raise IllPosedError(
        f"at t = {time / SECONDS_PER_DAY:.6g} day no open well holds a bottom-hole pressure "
        f"({wells}) and no boundary face fixes a pressure: the pressure of an incompressible "
        "reservoir then has no level, and a net rate has nowhere to go. Give a well a 'bhp', "
        "let a shut producer cross-flow (allow_crossflow = true), add a [[boundary]] of type "
        f"'pressure', or make the reservoir compressible (effects){hint}")


def _conservative_update(setup, terms, result, old_pressure, length, solves, nonlinear):
    """A flux form needs no correction: its well rates are the operator's. What is left is
    the linear solve's error in the global balance (sources, wells, faces and storage sum to
    the solver's tolerance, not to zero); without a prescribed pressure it is taken out, so
    that every particle balances exactly, and ``correction`` reports it relative to the
    throughput. A time-dependent step shifts the pressure level (a constant carries no
    flux; it changes the storage and the BHP wells' rates), a steady one lets the BHP wells
    take it."""
    if length is None:
        rates, correction = _balanced_rates(setup, result.well_rates, result.controls,
                                        _rate_floor(setup, terms, result))
        return PressureUpdate(result, rates, correction, solves, nonlinear)
    correction = 0.0
    if not setup.fixed_pressure.any():
        correction = _shift_level(setup, terms, result, old_pressure)
    change = result.change if result.change is not None and terms.steps_from_old_pressure \
        else result.pressure - old_pressure
    return PressureUpdate(result, result.well_rates, correction, solves, nonlinear, length,
                          change / length)


def _shift_level(setup, terms, result, old_pressure):
    """Shift the pressure of a compressible step by the constant that closes the global
    balance (storage = net inflow); returns the imbalance over the throughput."""
    capacity = setup.bulk_volume * terms.accumulation     # phi c_t V / dt [m^3/(Pa s)]
    mobility = terms.total_mobility_at(result.factor)
    change = result.change if result.change is not None and terms.steps_from_old_pressure \
        else result.pressure - old_pressure
    bhp_response = sum(w.productivity(mobility, result.factor)
                       for w, control in zip(setup.wells, result.controls)
                       if control == WellControl.BHP)
    inflow = result.well_rates.sum() + setup.face_inflow.sum()
    imbalance = inflow - float(capacity @ change)
    shift = imbalance / (capacity.sum() + bhp_response)
    result.pressure = result.pressure + shift
    result.change = change + shift
    result.well_rates, result.well_bhp = well_rates(setup.wells, result.controls, result.pressure,
                                                    mobility, result.factor, result.heads)
    scale = max(float(np.abs(result.well_rates).sum() + np.abs(setup.face_inflow).sum()),
                float(np.abs(capacity * change).sum()), 1e-300)
    return float(abs(imbalance) / scale)


def _conserve_volume(setup, terms, result, old_pressure, length):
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
    mobility = terms.total_mobility_at(result.factor)
    change = result.pressure - old_pressure
    weight = np.abs(change) + CORRECTION_SPREAD * np.abs(change).max() + 1e-300
    bhp_response = sum(_weighted_response(w, mobility, result.factor, weight)
                       for w, control in zip(setup.wells, result.controls)
                       if control == WellControl.BHP)
    inflow = result.well_rates.sum() + setup.face_inflow.sum()
    imbalance = inflow - capacity @ change
    result.pressure = result.pressure + imbalance / (capacity @ weight + bhp_response) * weight
    result.well_rates, result.well_bhp = well_rates(setup.wells, result.controls, result.pressure,
                                                    mobility, result.factor, result.heads)
    scale = max(abs(inflow), float(np.abs(capacity * change).sum()), 1e-300)
    return (result.pressure - old_pressure) / length, float(abs(imbalance) / scale)


def _weighted_response(well, mobility, factor, weight):
    """d(rate)/d(eps) [m^3/(Pa s)] of a BHP well when its particles' pressures move by
    eps weight (N,)."""
    if well.by_drawdown:
        return float(well.transmissibilities(mobility, factor) @ weight[well.particles])
    return well.productivity(mobility, factor) * float(well.weights @ weight[well.particles])


RATE_RESOLUTION = 1e-6
"""Throughputs below this fraction of J lambda |p_bhp| (a drawdown of 15 Pa at 150 bar) are a
reservoir at rest: the conservation error is taken over this floor, not over a throughput of
round-off (both wells of a closed square at 150 bar reported 1.0 before, 2.7e-9 with it)."""


def _rate_floor(setup, terms, result):
    """[m^3/s] the smallest throughput the rates resolve: RATE_RESOLUTION J lambda |p_bhp|
    of the BHP wells (a reservoir at rest, wells at its pressure, has no throughput and its
    imbalance is round-off of that size)."""
    mobility = terms.total_mobility_at(result.factor)
    return RATE_RESOLUTION * sum(w.productivity(mobility, result.factor) * abs(w.active_bhp)
                                 for w, control in zip(setup.wells, result.controls)
                                 if control == WellControl.BHP)


def _balanced_rates(setup, rates, controls, floor=0.0):
    """Rates whose sum balances the domain: the BHP wells absorb the imbalance, discrete
    (non-conservative schemes) or the solve's round-off (flux forms); the relative
    correction is taken over the throughput, at least ``floor`` [m^3/s]."""
    if setup.fixed_pressure.any():
        return rates, 0.0
    imbalance = rates.sum() + setup.face_inflow.sum()
    scale = max(np.abs(rates).sum() + setup.face_inflow.sum(), floor)
    free = (np.asarray(controls) == WellControl.BHP) & (rates != 0)
    if not free.any() or scale == 0:
        return rates, 0.0
    adjusted = rates.copy()
    adjusted[free] -= imbalance * np.abs(rates[free]) / np.abs(rates[free]).sum()
    return adjusted, float(abs(imbalance) / scale)
