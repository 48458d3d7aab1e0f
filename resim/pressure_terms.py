"""The pressure equation of one IMPES pressure update, composed from the active effects.

Plain form (no gravity, no capillarity): ``S(lambda_t K) p = q``.

Phase form (gravity and/or capillarity): with the phase potentials
Phi_a = p - shift_a (shift_w = p_c + rho_w g.x, shift_o = rho_o g.x) the total
flux is the sum of the phase fluxes, so the equation is::

    [S(lambda_w K) + S(lambda_o K)] p = q + S(lambda_w K) shift_w + S(lambda_o K) shift_o

Every phase operator annihilates constants, so a state at rest (each mobile phase at
constant potential: a hydrostatic column, a segregated column, capillary-gravity
equilibrium) solves it to round-off. An immobile phase (lambda_a = 0) gets the
relative floor :data:`PHASE_FLOOR` so the pair means stay finite; its operator then
contributes 1e-30 of the other's. Compressibility adds ``phi c_t / dt`` to the
diagonal and ``phi c_t / dt p_n`` to the source; pressure dependence multiplies
every mobility by ``factor(p)`` (:mod:`resim.effects.pressure_dependence`).
Sources are per unit bulk volume [1/s], S in [1/(Pa s)].
"""

from dataclasses import dataclass

import numpy as np

PHASE_FLOOR = 1e-30
"""Floor of a phase mobility relative to the largest total mobility (phase form only)."""


@dataclass(frozen=True, eq=False)
class AssembledPressure:
    """S (N, N) without wells and accumulation, its extra source (N,) [1/s], and the
    pieces [(S_a (N, N), shift_a (N,) or None)] whose potentials p - shift_a give the fluxes."""

    matrix: object
    source: np.ndarray
    pieces: list


class PressureTerms:
    """Operator pieces of one pressure update (see module docstring).

    saturation, lam_w, lam_o: (N,) [-], [1/(Pa s)]; old_pressure (N,) [Pa] and dt [s]:
    the backward-Euler step of a compressible run (None otherwise).

    ``reference`` (N,) [Pa] or None: a pressure close to the solution that the linear
    solve starts from (it solves for p - reference): the mobility-weighted hydrostatic
    shift in phase form, the old pressure of a compressible step. A state at rest then
    has a zero right-hand side and comes out exact to round-off, whatever the condition
    number of the system.
    """

    def __init__(self, setup, saturation, lam_w, lam_o, old_pressure=None, dt=None):
        self.system, self.permeability = setup.system, setup.permeability
        self.total_mobility = lam_w + lam_o
        n = saturation.size
        if setup.effects.phase_form:
            floor = PHASE_FLOOR * float(self.total_mobility.max())
            self.mobilities = [np.maximum(lam_w, floor), np.maximum(lam_o, floor)]
            shifts = setup.effects.potential_shifts(saturation)
            self.shifts = [np.broadcast_to(np.asarray(s, dtype=float), (n,)) for s in shifts]
        else:
            self.mobilities, self.shifts = [self.total_mobility], [None]
        self.accumulation = None
        self.accumulation_source = np.zeros(n)
        self.reference = None
        compressibility = setup.effects.compressibility
        if compressibility is not None:
            self.accumulation = compressibility.accumulation(saturation, dt)
            self.accumulation_source = self.accumulation * old_pressure
            self.reference = old_pressure
        if setup.effects.phase_form:
            self.reference = (lam_w * self.shifts[0] + lam_o * self.shifts[1]) / self.total_mobility

    @classmethod
    def plain(cls, system, permeability, total_mobility):
        """The plain form for a permeability (N, d, d) [m^2] and a total mobility (N,)."""
        terms = cls.__new__(cls)
        terms.system, terms.permeability = system, permeability
        terms.total_mobility = np.asarray(total_mobility, dtype=float)
        terms.mobilities, terms.shifts = [terms.total_mobility], [None]
        terms.accumulation, terms.accumulation_source = None, np.zeros(terms.total_mobility.size)
        terms.reference = None
        return terms

    def assemble(self, factor=None):
        """:class:`AssembledPressure` at the mobility factor (N,) (None: 1)."""
        datas = [self.system.fill_data(self.permeability * self._scaled(mobility, factor))
                 for mobility in self.mobilities]
        total = datas[0] if len(datas) == 1 else sum(datas)
        matrix = self.system.matrix_from(total)
        source = self.accumulation_source.copy()
        pieces = []
        for data, shift in zip(datas, self.shifts):
            piece = matrix if len(datas) == 1 else self.system.scheme.matrix(data)
            if shift is not None:
                source += piece @ shift
            pieces.append((piece, shift))
        return AssembledPressure(matrix, source, pieces)

    @staticmethod
    def _scaled(mobility, factor):
        scaled = mobility if factor is None else mobility * factor
        return scaled[:, None, None]
