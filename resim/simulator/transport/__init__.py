"""Saturation transport between two pressure updates, behind one interface.

Two forms share it: :class:`~resim.simulator.transport.upwind.UpwindTransport` (total-flux
upwinding, with the local implicit particles) and
:class:`~resim.simulator.transport.phase.PhaseTransport` (phase-potential upwinding with
gravity or capillarity). Each is built from an interval's pair fluxes and external terms
and gives (with ``numerics.transport_order = 2`` wrapped in
:class:`~resim.simulator.transport.second_order.SecondOrderTransport`)

* ``advection_rates`` (N,) [1/s]: the CFL rate of the advection at max f_w', and
  ``advection_rates_at(saturation, fraction)`` the rates of a step from there (the plain
  form's local CFL, :mod:`~resim.simulator.transport.local_cfl`; ``local_cfl`` says if
  they depend on the saturation);
* ``advance(saturation, mobilities, fraction, dt)``: the
  :class:`~resim.simulator.transport.base.TransportStep` of one step;
* ``implicit`` (the particles updated implicitly, possibly none), ``pairs`` (the pair list
  the effects' step limits use, or None), ``external_outflow`` and ``expansion``.

:func:`build_transport` chooses the form from the active effects.
"""

from .phase import PhaseTransport
from .second_order import SecondOrderTransport
from .upwind import UpwindTransport


def build_transport(setup, flux, external, expansion, pressure, factor, saturation):
    """The transport of one interval.

    flux (N, N) CSR pair fluxes [m^3/s]; external: (water entering, total entering, total
    leaving) (N,) [m^3/s]; expansion: the water expansion (N,) [m^3/s] or None; pressure
    (N,) [Pa] (orders the implicit particles); factor: the pressure update's mobility factor
    (N,) or None; saturation (N,) at the start of the interval.
    """
    water_source, total_source, outflow = external
    derivative = setup.mobility.max_fractional_flow_derivative
    effects = setup.effects
    if effects.phase_form:
        pairs = setup.pairs if factor is None else setup.pairs.scaled(factor)
        psi = None
        if not effects.shifts_depend_on_saturation:
            shift_w, shift_o = effects.potential_shifts(saturation)
            psi = shift_w - shift_o
        base = PhaseTransport(pairs, flux, water_source, total_source, outflow,
                              setup.pore_volume, expansion, derivative, effects, psi)
    else:
        local = setup.case.numerics.transport == "local-implicit"
        base = UpwindTransport(flux, water_source, total_source, outflow, setup.pore_volume,
                               expansion, derivative, pressure,
                               setup.mobility.fractional_flow_table, local,
                               setup.mobility.fractional_flow_secants)
    if setup.stencil is None:
        return base
    return SecondOrderTransport(base, setup.stencil, flux, setup.mobility)


__all__ = ["PhaseTransport", "SecondOrderTransport", "UpwindTransport", "build_transport"]
