"""The error a run raises when it cannot continue."""


class SimulationError(RuntimeError):
    """The run cannot continue (e.g. a step below the minimum); what it reported is kept."""


class IllPosedError(SimulationError):
    """The run is not well posed at some time (e.g. nothing fixes the pressure level)."""


class NonPhysicalError(SimulationError):
    """The run reached a state that is not physical (e.g. a pressure below zero)."""
