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

import numpy as np

from ..fluids import capillary_pressure as cp


class Capillarity:
    """The capillarity effect of a scene's [capillarity] section (arrays (N,))."""

    name = "capillarity"
    terms = ("pressure:capillary", "transport:capillary-diffusion")
    saturation_dependent_limit = True

    def __init__(self, spec, context):
        self.curve = build_curve(spec, context.relperm)
        self.scale = leverett_scale(spec.parameters, context) if spec.parameters.get("leverett") \
            else 1.0
        self.context = context
        self._diffusion_table = None

    @property
    def max_mobility_slope(self):
        return self.context.max_mobility_slope

    @property
    def diffusion_table(self):
        """(saturations, D(S)) of the step limit, tabulated when the transport first asks."""
        if self._diffusion_table is None:
            relperm = self.context.relperm
            self._diffusion_table = cp.capillary_diffusion_table(
                self.curve, self.context.water_mobility, self.context.oil_mobility,
                relperm.swc, 1.0 - relperm.sor)
        return self._diffusion_table

    def potential_shifts(self, saturation):
        """(p_c(S) (N,), 0): Phi_w = p - p_c, Phi_o = p."""
        return self.scale * self.curve.pressure(saturation), 0.0

    def step_rates(self, context):
        """(N,) [1/s]: the diffusion limit of the module docstring at context.saturation."""
        pairs, saturation = context.pairs, context.saturation
        diffusion = self.scale * cp.lookup(self.diffusion_table, saturation)
        pc = self.scale * self.curve.pressure(saturation)
        weight = pairs.transmissibility * (
            np.maximum(diffusion[pairs.rows], diffusion[pairs.cols])
            + self.max_mobility_slope * np.abs(pc[pairs.rows] - pc[pairs.cols]))
        return pairs.per_particle_sum(weight) / context.pore_volume


def leverett_scale(parameters, context):
    """(N,) sqrt(k_ref phi / (k phi_ref)): the J-function scaling of each particle's curve.

    k is the isotropic equivalent tr(K)/d; the references default to the geometric means.
    """
    permeability = np.trace(context.permeability, axis1=1, axis2=2) / context.cloud.dimension
    porosity = np.broadcast_to(context.porosity, permeability.shape)
    k_ref = parameters.get("reference_permeability", float(np.exp(np.log(permeability).mean())))
    phi_ref = parameters.get("reference_porosity", float(np.exp(np.log(porosity).mean())))
    return np.sqrt(k_ref * porosity / (permeability * phi_ref))


def build_curve(spec, relperm):
    """The capillary pressure curve of a [capillarity] spec, normalised by the relperm end points."""
    parameters, where = spec.parameters, "capillarity"
    parameters = {key: value for key, value in parameters.items() if key not in
                  ("leverett", "reference_permeability", "reference_porosity")}
    try:
        if spec.model == "brooks-corey":
            return cp.BrooksCorey(parameters["entry_pressure"], parameters["pore_size_index"],
                                  relperm.swc, relperm.sor, parameters.get("max_pressure"))
        if spec.model == "van-genuchten":
            return cp.VanGenuchten(parameters["alpha"], parameters["n"], relperm.swc, relperm.sor,
                                   parameters.get("max_pressure"))
        return cp.TablePc(parameters["sw"], parameters["pc"])
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
