"""Compressibility: slightly compressible rock and fluids, an accumulation term in time.

With phi(p) = phi0 (1 + c_r (p - p0)) and rho_a(p) = rho_a0 (1 + c_a (p - p0)), phi0 the
model's porosity at the initial pressure p0, the phase balances to first order in c are

    phi dS_w/dt + phi S_w (c_r + c_w) dp/dt + div u_w = q_w,
    phi c_t dp/dt + div u = q,     c_t = c_r + S_w c_w + (1 - S_w) c_o

(the second is their sum). Each pressure update solves the pressure equation by
backward Euler over the coming interval, (phi c_t / dt)(p - p_n) + (pressure
operator) = q, which adds phi c_t / dt to the diagonal and makes a closed
reservoir solvable; the transport carries the water expansion term at the
interval's constant dp/dt. A closed reservoir produced at a constant rate Q then
declines linearly, dp_avg/dt = -Q / (c_t PV), and a well in a large reservoir
follows the line-source (Theis) solution while it is infinite acting.
"""

from dataclasses import dataclass

from .base import Effect, Parameter


@dataclass
class CompressibilityParameters:
    """Rock, water and oil compressibilities [1/Pa] (constant; the equations are first order
    in c (p - p_initial), the model's porosity that at the initial pressure)."""

    rock: float
    water: float
    oil: float

    def validate(self, where="compressibility"):
        """Raise ValueError when every compressibility is zero."""
        if self.rock + self.water + self.oil <= 0.0:
            raise ValueError(f"{where}: rock, water and oil compressibilities are all zero; give "
                             "at least one positive value or remove the effect")


class Compressibility(Effect):
    """The compressibility effect (arrays (N,))."""

    name = "compressibility"
    terms = ("pressure:accumulation", "transport:expansion")
    schema = tuple(Parameter(key, "inverse pressure", lower=0.0, upper=1e-6)
                   for key in ("rock", "water", "oil"))
    Parameters = CompressibilityParameters
    stores_fluid = True
    time_dependent = True

    @classmethod
    def check_numerics(cls, numerics, mode, where="numerics"):
        if not numerics.pressure_interval:
            raise ValueError(f"{where}.pressure_interval: the compressibility effect needs the "
                             "time step of its pressure equation; give pressure_interval, "
                             "e.g. '1 day'")

    def __init__(self, parameters, context):
        super().__init__(parameters, context)
        self.rock, self.water, self.oil = parameters.rock, parameters.water, parameters.oil
        self.porosity = context.porosity

    def total_compressibility(self, saturation):
        """c_t (N,) [1/Pa] at water saturation (N,)."""
        return self.rock + saturation * self.water + (1.0 - saturation) * self.oil

    def accumulation(self, saturation, dt):
        """phi c_t / dt (N,) [1/(Pa s)]: the diagonal added per unit bulk volume."""
        return self.porosity * self.total_compressibility(saturation) / dt

    def expansion(self, pore_volume, saturation, pressure_rate):
        """(PV (c_r + c_w) dp/dt, PV c_t dp/dt) (N,) [m^3/s]: the water term -(first) S_w of
        PV dS_w/dt, and the volume the particle takes up by compression."""
        return (pore_volume * (self.rock + self.water) * pressure_rate,
                pore_volume * self.total_compressibility(saturation) * pressure_rate)

    def saturation_range(self, lowest, highest):
        """[0, 1]: the expansion of the connate water moves S_w past S_wc legitimately."""
        return 0.0, 1.0
