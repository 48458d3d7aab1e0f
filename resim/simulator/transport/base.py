"""What both forms of the transport share: the fixed-flux operator of an interval and the
external terms the stepper's bookkeeping reads."""


class Transport:
    """Base of :class:`~resim.simulator.transport.upwind.UpwindTransport` and
    :class:`~resim.simulator.transport.phase.PhaseTransport`; ``operator`` holds the
    interval's fixed-flux data."""

    operator = None
    pairs = None

    @property
    def external_outflow(self):
        """(N,) total leaving each particle to outside (wells, outlets) [m^3/s]."""
        return self.operator.external_outflow

    @property
    def expansion(self):
        """(N,) PV (c_r + c_w) dp/dt [m^3/s] of a time-dependent interval, or None."""
        return self.operator.expansion
