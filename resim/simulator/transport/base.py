"""What both forms of the transport share: the fixed-flux operator of an interval and the
external terms the stepper's bookkeeping reads."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class TransportStep:
    """One transport step (arrays (N,)): the new saturation, the fractional flow the
    external outflow carried and the saturation the expansion term used (the stepper's
    cumulative volumes read both)."""

    saturation: np.ndarray
    fraction: np.ndarray
    expansion_saturation: np.ndarray
    pair_water: np.ndarray | None = None   # (P,) the phase form's pair water fluxes [m^3/s]


class Transport:
    """Base of :class:`~resim.simulator.transport.upwind.UpwindTransport` and
    :class:`~resim.simulator.transport.phase.PhaseTransport`; ``operator`` holds the
    interval's fixed-flux data."""

    operator = None
    pairs = None
    cfl_factor = 1.0
    """The fraction of the first-order stable step this form may take."""
    local_cfl = False
    """True if the step's CFL rates depend on its saturation (:meth:`advection_rates_at`)."""

    def advection_rates_at(self, saturation, fraction):
        """(N,) the CFL rates of the advection [1/s] for a step from ``saturation`` with f_w
        ``fraction`` (N,): here the interval's fixed ``advection_rates``."""
        return self.advection_rates

    @property
    def external_outflow(self):
        """(N,) total leaving each particle to outside (wells, outlets) [m^3/s]."""
        return self.operator.external_outflow

    @property
    def expansion(self):
        """(N,) PV (c_r + c_w) dp/dt [m^3/s] of a time-dependent interval, or None."""
        return self.operator.expansion
