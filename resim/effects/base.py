"""What every effect shares: its parameters' description, the context it is built on, and
the hooks through which it changes the pressure equation and the transport.

An :class:`Effect` subclass declares

* ``name`` (the scene's name for it, e.g. ``"gravity"``) and ``terms`` (what it adds, for the
  run's attributes);
* ``schema``: the :class:`Parameter` s of its scene section (key, physical dimension,
  default, valid range) and ``Parameters``, the dataclass they fill (SI values), with
  ``validate(where)`` for what the schema cannot say;
* scene-level rules (class attributes and class methods): ``drives_flow`` (it moves fluid
  in a closed reservoir without wells), ``stores_fluid`` (rates need not balance),
  ``default_numerics`` and :meth:`check_numerics`;
* run-time hooks, each neutral in this base class so that an effect defines only those it
  needs. The stepper calls them through :class:`resim.effects.ActiveEffects`; an effect that
  a scene does not name is never imported or built, so it runs no code.

Arrays are (N,) per particle unless noted; SI units.
"""

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

class StepLimit(StrEnum):
    """What limits a transport step besides the effects' own limits (named by the effect)."""

    REPORT = "report"
    MAX_STEP = "max_step"
    PRESSURE_STEP = "pressure step"
    ADVECTION = "advection"


REQUIRED = object()
"""Default of a :class:`Parameter` that the scene must give."""


@dataclass(frozen=True)
class Parameter:
    """One key of an effect's scene section.

    kind: "quantity" (a number or a string with units of ``dimension``), "quantities" (a
    list of them, of a length in ``lengths`` if given), "choice" (one of ``choices``) or
    "flag" (true / false); ``default`` (REQUIRED if the key must be given); the valid range
    ``lower`` .. ``upper`` (open ends if asked), checked on the SI value.
    """

    key: str
    dimension: str = "dimensionless"
    default: object = REQUIRED
    kind: str = "quantity"
    choices: tuple = ()
    lengths: tuple | None = None
    lower: float | None = None
    upper: float | None = None
    lower_open: bool = False
    upper_open: bool = False


@dataclass(frozen=True, eq=False)
class EffectContext:
    """What effects are built on: the cloud, porosity (N,) [-], permeability (N, d, d) [m^2],
    the relative permeability model and the phase mobilities
    (:class:`resim.fluids.mobility.PhaseMobility`)."""

    cloud: object
    porosity: np.ndarray
    permeability: np.ndarray
    relperm: object
    mobility: object


class Effect:
    """Base class of the physical effects (see the module docstring)."""

    name = ""
    terms = ()
    schema = ()
    variants = {}
    """For a section whose keys depend on a choice: {value of the first schema key: more
    :class:`Parameter` s}."""
    Parameters = None
    drives_flow = False
    stores_fluid = False
    default_numerics = {}
    shifts_potentials = False
    shifts_depend_on_saturation = False
    time_dependent = False
    """True when the pressure is a state integrated in time (backward-Euler pressure steps)."""
    step_limit = None
    """Name of the explicit step limit the effect adds (None: none)."""
    saturation_dependent_limit = False

    @classmethod
    def section(cls):
        """The scene section of the effect: its name with '-' written '_'."""
        return cls.name.replace("-", "_")

    @classmethod
    def check_numerics(cls, numerics, mode, where="numerics"):
        """Raise ValueError unless the numerics suit the effect (``mode``: "two-phase" or
        "pressure")."""

    def __init__(self, parameters, context):
        self.parameters = parameters
        self.context = context

    # ----- pressure equation
    def potential_shifts(self, saturation):
        """(water (N,), oil (N,)) [Pa] with Phi_a = p - shift_a, or None."""
        return None

    def accumulation(self, saturation, dt):
        """(N,) [1/(Pa s)] added to the diagonal per unit bulk volume over a step dt, or None."""
        return None

    def mobility_factor(self, pressure):
        """(N,) factor of the total mobility at pressure (N,) [Pa], or None."""
        return None

    nonlinear_method = None
    """"newton" or "picard" when :meth:`mobility_factor` makes the equation nonlinear."""

    def hydrostatic_head(self, particles, saturation):
        """(N,) [Pa] the pressure below the shallowest of ``particles`` (N,) bool adds to it at
        rest, with the fluid at ``saturation`` (N,); None when the effect adds none."""
        return None

    def wellbore_weight(self):
        """(body force per mass g (d,) [m/s^2], water density, oil density [kg/m^3]) that
        weighs the fluid in a wellbore (its hydrostatic head to each connection), or None."""
        return None

    # ----- transport
    def expansion(self, pore_volume, saturation, pressure_rate):
        """(water (N,), total (N,)) [m^3/s] released at a pressure rate dp/dt (N,) [Pa/s]:
        the water term -water * S_w of PV dS_w/dt and the volume taken up; or None."""
        return None

    def saturation_range(self, lowest, highest):
        """The accepted water saturations given the mobile range [lowest, highest]."""
        return lowest, highest

    def step_rates(self, pairs, pore_volume, saturation):
        """(N,) [1/s] the effect's share of the explicit step limit (dt <= cfl / sum of the
        rates), on the pair list (:class:`resim.simulator.transport.phase.PairList`), or None."""
        return None


def check_phase_form_numerics(name, numerics, mode, where):
    """The phase form needs a flux form (its phase operators upwind every face's flux) and, in
    a two-phase run, the explicit transport (phase-potential upwinding has no local implicit
    step)."""
    if numerics.scheme not in ("default", "conservative"):
        raise ValueError(f"{where}.scheme: {name} needs a flux form for its phase operators; "
                         f"{numerics.scheme!r} is not one. Use 'conservative' (the default)")
    if mode == "two-phase" and numerics.transport != "explicit":
        raise ValueError(f"{where}.transport: 'local-implicit' is not available with {name} "
                         "(its phase-potential upwind transport is explicit); use 'explicit' or "
                         "leave the key out")
