"""When the stepper updates the pressure: the tolerances on the change of the total mobility
and of the saturation since the last update, and the longest pressure interval
(``numerics.mobility_change``, ``saturation_change``, ``pressure_interval``; see
:mod:`resim.simulator.stepper`)."""

import numpy as np


def update_due(setup, interval, state, start_mobility, mobilities=None):
    """True when the interval's fluxes are stale: total mobility or saturation changed
    beyond the tolerances since the update, or the pressure interval is over
    (``mobilities``: the phase mobilities (2, N) at the state's saturation, if known)."""
    numerics = setup.case.numerics
    if np.abs(state.saturation - interval.start_saturation).max() > numerics.saturation_change:
        return True
    if numerics.mobility_change is not None and \
            mobility_change(setup, start_mobility, state.saturation, mobilities) > \
            numerics.mobility_change:
        return True
    return bool(numerics.pressure_interval) and \
        state.time - interval.start_time >= numerics.pressure_interval


def mobility_change(setup, start_mobility, saturation, mobilities=None):
    """The change of the total mobility (N,) since ``start_mobility`` (N,) [1/(Pa s)] that
    ``numerics.mobility_change`` bounds: the larger of its pore-volume weighted mean relative
    change and, for every well, its mean weighted as the well's rate feels it
    (:attr:`~resim.simulator.setup.Setup.well_sensitivity`: V / r^2 about the well, each
    decade of distance counting alike, as in the radial inflow p(r) ~ ln r / lambda);
    ``mobilities``: (lambda_w, lambda_o) at ``saturation``, if the caller has them."""
    if mobilities is None:
        mobilities = setup.mobility.phases(saturation)
    total = mobilities[0] + mobilities[1]
    relative = np.abs(total - start_mobility) / start_mobility
    change = float(setup.pore_volume @ relative) / setup.total_pore_volume
    if setup.well_sensitivity is not None:
        change = max(change, float((setup.well_sensitivity @ relative).max()))
    return change


__all__ = ["mobility_change", "update_due"]
