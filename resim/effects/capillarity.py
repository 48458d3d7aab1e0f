"""Capillary pressure: p_c(S_w) = p_o - p_w from a Brooks-Corey, van Genuchten or table curve.

With p the oil pressure, the water potential is Phi_w = p - p_c(S_w) (- rho_w g.x
with gravity): the pressure equation takes it through the meshless operator of
the water mobility, the transport through the pair flux
G T (psi_I - psi_J), G = lambda_w lambda_o / lambda_t, psi = Phi_o - Phi_w, which
is a nonlinear diffusion of saturation. Its explicit step obeys the diffusion limit

    dt sum_J T_IJ (max(D(S_I), D(S_J)) + max|lambda'| |p_c,I - p_c,J|) <= cfl PV_I,

D(S) = G(S) |p_c'(S)| (tabulated once on [S_wc, 1 - S_or]), evaluated at the current
saturations before every sub-step, beside the CFL limit of the advection.
"""

from dataclasses import dataclass

import numpy as np

from ..fluids import capillary_pressure as cp
from ..fluids.tables import lookup
from .base import Effect, Parameter, check_phase_form_numerics

MODELS = ("brooks-corey", "van-genuchten", "table")


@dataclass
class CapillarityParameters:
    """The curve ``model`` and its parameters (SI; those of other models None); ``leverett``:
    J-function scaling sqrt(k_ref phi / (k phi_ref)) with the reference permeability [m^2]
    and porosity (default: their geometric means over the particles). van Genuchten's
    alpha is in 1/Pa."""

    model: str
    leverett: bool = False
    reference_permeability: float | None = None
    reference_porosity: float | None = None
    entry_pressure: float | None = None
    pore_size_index: float | None = None
    alpha: float | None = None
    n: float | None = None
    max_pressure: float | None = None
    sw: np.ndarray | None = None
    pc: np.ndarray | None = None

    def validate(self, where="capillarity"):
        """Raise ValueError for Leverett references given without Leverett scaling."""
        for key in ("reference_permeability", "reference_porosity"):
            if getattr(self, key) is not None and not self.leverett:
                raise ValueError(f"{where}.{key}: only used with Leverett scaling; add "
                                 f"leverett = true or remove {key}")

    def curve(self, relperm):
        """The capillary pressure curve, normalised by the relperm end points."""
        try:
            if self.model == "brooks-corey":
                return cp.BrooksCorey(self.entry_pressure, self.pore_size_index, relperm.swc,
                                      relperm.sor, self.max_pressure)
            if self.model == "van-genuchten":
                return cp.VanGenuchten(self.alpha, self.n, relperm.swc, relperm.sor,
                                       self.max_pressure)
            return cp.TablePc(self.sw, self.pc)
        except ValueError as error:
            raise ValueError(f"capillarity: {error}") from None


class Capillarity(Effect):
    """The capillarity effect (arrays (N,))."""

    name = "capillarity"
    terms = ("pressure:capillary", "transport:capillary-diffusion")
    schema = (Parameter("model", kind="choice", choices=MODELS),
              Parameter("leverett", kind="flag", default=False),
              Parameter("reference_permeability", "permeability", None, lower=0.0,
                        lower_open=True),
              Parameter("reference_porosity", "dimensionless", None, lower=0.0, upper=1.0,
                        lower_open=True))
    variants = {
        "brooks-corey": (Parameter("entry_pressure", "pressure"),
                         Parameter("pore_size_index"),
                         Parameter("max_pressure", "pressure", None)),
        "van-genuchten": (Parameter("alpha", "inverse pressure"), Parameter("n"),
                          Parameter("max_pressure", "pressure", None)),
        "table": (Parameter("sw", kind="quantities"),
                  Parameter("pc", "pressure", kind="quantities")),
    }
    Parameters = CapillarityParameters
    drives_flow = True
    default_numerics = {"transport": "explicit"}
    shifts_potentials = True
    shifts_depend_on_saturation = True
    step_limit = "capillarity"
    saturation_dependent_limit = True

    @classmethod
    def check_numerics(cls, numerics, mode, where="numerics"):
        check_phase_form_numerics(cls.name, numerics, mode, where)

    def __init__(self, parameters, context):
        super().__init__(parameters, context)
        self.curve = parameters.curve(context.relperm)
        self.scale = leverett_scale(parameters, context) if parameters.leverett else 1.0
        self._diffusion_table = None

    @property
    def diffusion_table(self):
        """(saturations, D(S)) of the step limit, tabulated when the transport first asks."""
        if self._diffusion_table is None:
            mobility = self.context.mobility
            self._diffusion_table = cp.capillary_diffusion_table(
                self.curve, mobility.water, mobility.oil, mobility.lowest, mobility.highest)
        return self._diffusion_table

    def potential_shifts(self, saturation):
        """(p_c(S) (N,), 0): Phi_w = p - p_c, Phi_o = p."""
        return self.scale * self.curve.pressure(saturation), 0.0

    def step_rates(self, pairs, pore_volume, saturation):
        """(N,) [1/s]: the diffusion limit of the module docstring at ``saturation``."""
        diffusion = self.scale * lookup(self.diffusion_table, saturation)
        pc = self.scale * self.curve.pressure(saturation)
        weight = pairs.transmissibility * (
            np.maximum(diffusion[pairs.rows], diffusion[pairs.cols])
            + self.context.mobility.max_mobility_slope * np.abs(pc[pairs.rows] - pc[pairs.cols]))
        return pairs.per_particle_sum(weight) / pore_volume


def leverett_scale(parameters, context):
    """(N,) sqrt(k_ref phi / (k phi_ref)): the J-function scaling of each particle's curve.

    k is the isotropic equivalent tr(K)/d; the references default to the geometric means.
    """
    permeability = np.trace(context.permeability, axis1=1, axis2=2) / context.cloud.dimension
    porosity = np.broadcast_to(context.porosity, permeability.shape)
    k_ref = parameters.reference_permeability
    if k_ref is None:
        k_ref = float(np.exp(np.log(permeability).mean()))
    phi_ref = parameters.reference_porosity
    if phi_ref is None:
        phi_ref = float(np.exp(np.log(porosity).mean()))
    return np.sqrt(k_ref * porosity / (permeability * phi_ref))
