"""An interval: what one pressure update fixes for the transport sub-steps that follow it.

From a :class:`resim.simulator.pressure_update.PressureUpdate` it recovers balanced pair
fluxes (:mod:`resim.simulator.fluxes`), adds the wells', faces' and outlets' external
terms, builds the transport (:mod:`resim.simulator.transport`) and its step limit.
"""

from dataclasses import dataclass

import numpy as np

from ..effects import ADVECTION
from .fluxes import operator_fluxes, recover_phase_fluxes
from .transport import build_transport
from .well_phases import external_terms


@dataclass
class Interval:
    """What one pressure update fixes for the transport (arrays (N,) or (W,))."""

    pressure: np.ndarray
    well_rates: np.ndarray       # [m^3/s], + into the reservoir
    well_bhp: np.ndarray         # [Pa]
    transport: object            # UpwindTransport or PhaseTransport
    injection_rate: float        # total water entering from outside [m^3/s]
    start_saturation: np.ndarray
    start_time: float
    balance_correction: float    # relative global imbalance the BHP wells took
    stable_step: float = np.inf
    limiting_particle: int = 0
    limiting_effect: str = ADVECTION
    end_time: float = np.inf     # a time-dependent interval's planned end [s]
    start_pressure: np.ndarray | None = None
    pressure_rate: np.ndarray | None = None   # (N,) dp/dt over a time-dependent interval [Pa/s]
    oil_injection_rate: float = 0.0  # oil entering from outside [m^3/s] (a cross-flowing
                                     # producer, a pressure face taking fluid in)
    start_state: object = None   # the State the update was solved at (a restart's start)
    consistent: bool = False     # solved with consistent upwinding (pressure_interval)
    well_flows: list = None      # per well its connection flows (C,) [m^3/s], summing to
                                 # well_rates (resim.simulator.wells.connection_flows)
    wells: tuple = ()            # the PlacedWells in force over the interval (after the
                                 # well events before it: resim.simulator.events)

    def pressure_at(self, time):
        """(N,) [Pa] the pressure at ``time`` [s]: p_n + (t - t_n) dp/dt in a time-dependent
        interval, else the interval's pressure."""
        if self.pressure_rate is None:
            return self.pressure
        return self.start_pressure + (time - self.start_time) * self.pressure_rate


def build_interval(setup, state, update):
    """The :class:`Interval` of a pressure update at the state it was solved for."""
    result, rates, pressure_rate = update.result, update.rates, update.pressure_rate
    n = setup.cloud.n_particles
    fraction = setup.fractional_flow(state.saturation)
    water_in, total_in, leaving = external_terms(setup.wells, rates, fraction, n, update.flows)
    water_source, total_source = setup.face_inflow + water_in, setup.face_inflow + total_in
    net_outflow = total_source - leaving
    water_expansion = None
    if pressure_rate is not None:
        water_expansion, total_expansion = setup.effects.expansion(setup.pore_volume,
                                                                   state.saturation, pressure_rate)
        net_outflow = net_outflow - total_expansion
    if setup.system.conservative:
        fluxes = operator_fluxes(setup, result.assembled, result.pressure, net_outflow)
    else:
        fluxes = recover_phase_fluxes(result.assembled.pieces, result.pressure,
                                      setup.bulk_volume, net_outflow, setup.fixed_pressure,
                                      setup.recovery_solver)
    external = _outlet_terms(setup, fluxes, water_source, total_source, leaving)
    transport = build_transport(setup, fluxes.flux, external, water_expansion, result.pressure,
                                result.factor, state.saturation)
    interval = Interval(result.pressure, rates, result.well_bhp, transport,
                        float(external[0].sum()), state.saturation.copy(), state.time,
                        update.correction)
    interval.oil_injection_rate = float((external[1] - external[0]).sum())
    interval.well_flows = update.flows
    interval.wells = setup.wells
    if pressure_rate is not None:
        interval.end_time = state.time + update.length
        interval.start_pressure = state.pressure.copy()
        interval.pressure_rate = pressure_rate
    interval.stable_step, interval.limiting_particle, interval.limiting_effect = \
        step_limit(setup, interval, state.saturation)
    return interval


def step_limit(setup, interval, saturation, mobilities=None):
    """(stable step [s], limiting particle, limiting effect name) at ``saturation`` (N,)
    (``mobilities``: the phase mobilities there, if known).

    The step obeys cfl * (the transport's ``cfl_factor``) / (sum of every active limit's
    rate) at every particle; the name is that of the largest share at the limiting particle.
    """
    transport = interval.transport
    advection = transport.advection_rates
    if transport.local_cfl:
        lam_w, lam_o = setup.mobility.phases(saturation) if mobilities is None else mobilities
        advection = transport.advection_rates_at(saturation, lam_w / (lam_w + lam_o))
    rates = {ADVECTION: advection}
    if transport.pairs is not None:
        rates.update(setup.effects.step_rates(transport.pairs, setup.pore_volume, saturation))
    total = sum(rates.values())
    particle = int(np.argmax(total))
    if not total[particle] > 0:
        return np.inf, particle, ADVECTION
    name = max(rates, key=lambda key: rates[key][particle])
    cfl = setup.case.numerics.cfl * transport.cfl_factor
    return cfl / total[particle], particle, name


def _outlet_terms(setup, fluxes, water, total, outflow):
    """Pressure-face particles take what the fluxes bring or draw."""
    fixed = setup.fixed_pressure
    if not fixed.any():
        return water, total, outflow
    net = fluxes.net_outflow()
    leaving = np.where(fixed, np.maximum(-net, 0.0), 0.0)
    entering = np.where(fixed, np.maximum(net, 0.0), 0.0)
    fraction = setup.fractional_flow(np.full(1, setup.outlet_saturation))[0]
    return water + entering * fraction, total + entering, outflow + leaving
