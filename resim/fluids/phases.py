"""The two phases and their fluid properties.

:class:`Phase` names the phases (usable as array indices); :class:`PhaseFluid` holds a
phase's viscosity and :class:`Fluid` the pair, as a case carries them
(``case.fluid.oil.viscosity``). Densities are parameters of the gravity effect.
"""

from dataclasses import dataclass
from enum import IntEnum

from .validation import check_positive


class Phase(IntEnum):
    """The two fluid phases; usable as array indices."""

    WATER = 0
    OIL = 1


WATER = Phase.WATER
OIL = Phase.OIL
PHASES = (WATER, OIL)


@dataclass
class PhaseFluid:
    """One incompressible phase: viscosity [Pa s]."""

    viscosity: float

    def validate(self, name="viscosity"):
        """Raise ValueError unless the viscosity is a finite positive number."""
        self.viscosity = check_positive(name, self.viscosity)


@dataclass
class Fluid:
    """The water and oil phases."""

    water: PhaseFluid
    oil: PhaseFluid

    def validate(self):
        """Raise ValueError (naming fluid.water / fluid.oil) for an invalid viscosity."""
        self.water.validate("fluid.water.viscosity")
        self.oil.validate("fluid.oil.viscosity")
