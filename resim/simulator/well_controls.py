"""The control rules of the wells, applied after each pressure solve of an update.

A rate well whose BHP passes its limit (an injector above it, a producer below it)
switches to BHP control; a BHP well whose rate exceeds its target switches back to rate
control; a BHP well that would flow the wrong way (a producer injecting, an injector
producing) is shut unless cross-flow is allowed, and a shut well reopens when its
particle pressure is on the right side of its BHP again. A well shut during a pressure
update stays shut until the next update: reopening it at once would cycle. A well the scene
or a schedule event shut (``status = "shut"``) stays shut whatever the rules would do, until
an event opens it (:mod:`resim.simulator.events`).
"""

import numpy as np

from .wells import WellControl

DRAWDOWN_RESOLUTION = 1e-9
"""A BHP well flows the wrong way only when its drawdown has the wrong sign by more than this
fraction of its BHP (0.015 Pa at 150 bar; the solved pressures carry ~1e-12 of round-off):
both wells of a closed reservoir at their common BHP were otherwise shut by the sign of
round-off, leaving nothing to hold the pressure."""


def switch_controls(wells, controls, seen, rates, bhp, shut_now):
    """(new controls (W,), changed) after the rules; seen (W,) [Pa]: the reservoir pressure
    each well sees (resim.simulator.wells.well_pressures); shut_now: indices of wells shut
    in this update (updated in place)."""
    new_controls = controls.copy()
    for k, well in enumerate(wells):
        if k in shut_now:
            continue
        new = next_control(well, controls[k], seen[k], rates[k], bhp[k])
        if new == WellControl.SHUT:
            shut_now.add(k)
        new_controls[k] = new
    return new_controls, not np.array_equal(new_controls, controls)


def next_control(well, control, particle_pressure, rate, bhp):
    """The control of ``well`` after one solve at its particle pressure, rate and BHP."""
    if shut_by_schedule(well):
        return WellControl.SHUT
    injector = well.is_injector
    if control == WellControl.RATE:
        if well.bhp_limit is not None and ((injector and bhp > well.bhp_limit) or
                                           (not injector and bhp < well.bhp_limit)):
            return WellControl.BHP
        return WellControl.RATE
    if control == WellControl.BHP:
        # the drawdown's sign, beyond the pressures' round-off (a well at the reservoir's
        # pressure is not flowing the wrong way)
        drawdown = bhp - particle_pressure
        slack = DRAWDOWN_RESOLUTION * abs(bhp)
        wrong_way = (drawdown < -slack) if injector else (drawdown > slack)
        if wrong_way and not well.allow_crossflow:
            return WellControl.SHUT
        if well.rate is not None and abs(rate) > well.rate:
            return WellControl.RATE
        return WellControl.BHP
    reopen = particle_pressure < well.active_bhp if injector else particle_pressure > well.active_bhp
    return WellControl.BHP if reopen else WellControl.SHUT


def shut_by_schedule(well):
    """True for a (placed) well whose scene well is shut (``status = "shut"``: by the scene
    or a schedule event)."""
    return getattr(getattr(well, "spec", None), "status", "open") == "shut"
