"""The pressure equation of one IMPES pressure update, composed from the active effects.

Plain form (no gravity, no capillarity): ``S(lambda_t K) p = q``.

Phase form (gravity and/or capillarity): with the phase potentials
Phi_a = p - shift_a (shift_w = p_c + rho_w g.x, shift_o = rho_o g.x) the total
flux is the sum of the phase fluxes, so the equation is::

    [S_w + S_o] p = q + S_w shift_w + S_o shift_o,

S_a the divergence of the face fluxes of the permeability operator, every face's flux
times the phase mobility of its upwind particle (phase-potential upwinding, directions
from the previous pressure). Upwinding,
not a mean, is what lets a sharp water front pass (a harmonic mean of 0 and lambda
would block it) and keeps a phase immobile where it is at residual saturation. Every
phase operator annihilates constants, so a state at rest (each mobile phase at
constant potential: a hydrostatic column, a segregated column, capillary-gravity
equilibrium) solves it to round-off. A pair through which neither phase can flow (the
interface of a fully segregated column) keeps :data:`PAIR_FLOOR` of its mean
mobility, so the pressure stays determined. The phase form needs a scheme in
flux form (the ``conservative`` scheme). Compressibility adds ``phi c_t / dt`` to the
diagonal and ``phi c_t / dt p_n`` to the source; pressure dependence multiplies
every mobility by ``factor(p)`` (the effects' ``mobility_factor``).
Sources are per unit bulk volume [1/s], S in [1/(Pa s)].
"""

import numba
import numpy as np

PAIR_FLOOR = 1e-15
"""Fraction of the mean phase mobility a face keeps when its upwind particle has none."""


class AssembledPressure:
    """S (N, N) without wells and accumulation, its extra source (N,) [1/s], and the pieces
    whose potentials p - shift_a give the fluxes: [(S_a (N, N), shift_a (N,) or None)];
    with a flux form also ``face_pieces`` [(flux data (nnz_F,), face weights (F,) or None,
    shift_a or None)]: the face outflows sum_a w_a (flux matrix)(p - shift_a).

    A flux form keeps its face pieces, not its matrices: S and the S_a are their divergences,
    made when asked for (``scheme`` makes them), except that the S of the assembly is kept
    for the first :meth:`with_diagonal`, which takes its values instead of copying them. A
    pressure update then holds the values of one matrix, S with its well terms, not two
    (four in phase form)."""

    def __init__(self, matrix, source, pieces, face_pieces=None, scheme=None):
        self.source, self.face_pieces = source, face_pieces
        self._matrix, self._pieces, self._scheme = matrix, pieces, scheme

    @property
    def matrix(self):
        """S (N, N); a flux form's is the caller's own (made anew, or copied)."""
        if self.face_pieces is None:
            return self._matrix
        if self._matrix is not None:
            return self._scheme.matrix(self._matrix.data.copy())
        return self._scheme.matrix(face_divergence(self._scheme, self.face_pieces))

    @property
    def pieces(self):
        """[(S_a (N, N), shift_a (N,) or None)]; a flux form's made anew."""
        if self.face_pieces is None:
            return self._pieces
        if len(self.face_pieces) == 1:
            return [(self.matrix, self.face_pieces[0][2])]
        scheme = self._scheme
        return [(scheme.matrix(scheme.divergence(data, weights)), shift)
                for data, weights, shift in self.face_pieces]

    def with_diagonal(self, system, diagonal):
        """S + diag(diagonal) (N, N) for the :class:`resim.pressure.system.PressureSystem` it
        was assembled on, values of its own: a flux form's from the S of the assembly the
        first time (taken), from a new divergence after; any other S's copied."""
        if self.face_pieces is None:
            return system.with_diagonal(self._matrix, diagonal)
        kept, self._matrix = self._matrix, None
        data = face_divergence(self._scheme, self.face_pieces) if kept is None else kept.data
        data[system.scheme.diagonal_position] += diagonal
        return system.scheme.matrix(data)


def face_divergence(scheme, face_pieces):
    """Values (nnz,) of S of a flux form: the sum of the face pieces' divergences."""
    return _summed([scheme.divergence(data, weights) for data, weights, _ in face_pieces])


def _summed(datas):
    return datas[0] if len(datas) == 1 else sum(datas)


class PressureTerms:
    """Operator pieces of one pressure update (see module docstring).

    system: the :class:`resim.pressure.system.PressureSystem`; permeability (N, d, d) [m^2];
    effects: the run's :class:`resim.effects.ActiveEffects`; saturation, lam_w, lam_o: (N,)
    [-], [1/(Pa s)]; old_pressure (N,) [Pa] and dt [s]: the backward-Euler step of a
    time-dependent run (None otherwise); previous_pressure (N,) [Pa]: the last solution,
    whose phase potentials choose the upwind particles of the phase form (None: the
    hydrostatic reference below).

    ``reference`` (N,) [Pa] or None: a pressure close to the solution that the linear
    solve starts from (it solves for p - reference): the mobility-weighted hydrostatic
    shift in phase form, the old pressure of a compressible step. A state at rest then
    has a zero right-hand side and comes out exact to round-off, whatever the condition
    number of the system.
    """

    def __init__(self, system, permeability, effects, saturation, lam_w, lam_o, old_pressure=None,
                 dt=None, previous_pressure=None):
        self.system, self.permeability = system, permeability
        self.total_mobility = lam_w + lam_o
        n = saturation.size
        self.phase_form = effects.phase_form
        if self.phase_form:
            self.mobilities = [lam_w, lam_o]
            shifts = effects.potential_shifts(saturation)
            self.shifts = [np.broadcast_to(np.asarray(s, dtype=float), (n,)) for s in shifts]
            hydrostatic = (lam_w * self.shifts[0] + lam_o * self.shifts[1]) / self.total_mobility
            directions = hydrostatic if previous_pressure is None else previous_pressure
            self.face_mobilities = [
                upwind_face_mobilities(system.scheme.faces, directions - shift, mobility)
                for shift, mobility in zip(self.shifts, self.mobilities)]
        else:
            self.mobilities, self.shifts = [self.total_mobility], [None]
        self.accumulation = None if dt is None else effects.accumulation(saturation, dt)
        self.accumulation_source = np.zeros(n)
        self.reference = None
        if self.accumulation is not None:
            self.accumulation_source = self.accumulation * old_pressure
            self.reference = old_pressure
        if self.phase_form:
            self.reference = hydrostatic
        self.steps_from_old_pressure = self.accumulation is not None and not self.phase_form
        """True when the reference is the old pressure of a compressible step."""

    def total_mobility_at(self, factor):
        """(N,) lambda_t times a pressure update's mobility factor (N,) (None: 1)."""
        return self.total_mobility if factor is None else self.total_mobility * factor

    def same_upwinding(self, pressure):
        """True if the pressure (N,) [Pa] picks the upwind particles this operator used."""
        faces = self.system.scheme.faces
        return all(np.array_equal(used, upwind_face_mobilities(faces, pressure - shift, mobility))
                   for used, shift, mobility in zip(self.face_mobilities, self.shifts,
                                                    self.mobilities))

    @classmethod
    def plain(cls, system, permeability, total_mobility):
        """The plain form for a permeability (N, d, d) [m^2] and a total mobility (N,)."""
        terms = cls.__new__(cls)
        terms.system, terms.permeability = system, permeability
        terms.total_mobility = np.asarray(total_mobility, dtype=float)
        terms.mobilities, terms.shifts = [terms.total_mobility], [None]
        terms.phase_form = False
        terms.accumulation, terms.accumulation_source = None, np.zeros(terms.total_mobility.size)
        terms.reference = None
        terms.steps_from_old_pressure = False
        return terms

    def assemble(self, factor=None):
        """:class:`AssembledPressure` at the mobility factor (N,) (None: 1)."""
        if self.system.conservative:
            return self._assemble_faces(factor)
        data = self.system.fill_data(self.permeability * self._scaled(self.total_mobility, factor))
        matrix = self.system.matrix_from(data)
        return AssembledPressure(matrix, self.accumulation_source.copy(), [(matrix, None)])

    def _assemble_faces(self, factor):
        """The flux form: one face-flux operator, its divergence per phase (or total)."""
        scheme = self.system.scheme
        if self.phase_form:
            permeability = self.permeability if factor is None else \
                self.permeability * factor[:, None, None]
            flux = scheme.flux_data(permeability, material=self.permeability)
            face_pieces = [(flux, weights, shift)
                           for weights, shift in zip(self.face_mobilities, self.shifts)]
        else:
            flux = scheme.flux_data(self.permeability * self._scaled(self.total_mobility, factor),
                                    material=self.permeability)
            face_pieces = [(flux, None, None)]
        datas = [scheme.divergence(data, weights) for data, weights, _ in face_pieces]
        matrix = self.system.matrix_from(_summed(datas))
        source = self.accumulation_source.copy()
        for data, (_, _, shift) in zip(datas, face_pieces):
            if shift is not None:
                source += scheme.matrix(data) @ shift
        return AssembledPressure(matrix, source, None, face_pieces, scheme)

    @staticmethod
    def _scaled(mobility, factor):
        scaled = mobility if factor is None else mobility * factor
        return scaled[:, None, None]


def face_outflows(system, assembled, pressure):
    """(F,) the outflow of every face of a flux form at the pressure (N,) [Pa] [m^d/s]:
    sum over the face pieces of w_a (flux matrix)(p - shift_a)."""
    scheme = system.scheme
    total = np.zeros(scheme.faces.n_faces)
    for data, weights, shift in assembled.face_pieces:
        potential = pressure if shift is None else pressure - shift
        # every face's coefficients sum to zero: take out the mean, or a large pressure level
        # would leave its round-off in the fluxes of a reservoir at rest
        outflow = scheme.flux_matrix(data) @ (potential - potential.mean())
        total += outflow if weights is None else weights * outflow
    return total


def upwind_face_mobilities(faces, potential, mobility):
    """(F,) mobility [1/(Pa s)] of every face: that of the particle with the higher potential
    (N,) [Pa], plus PAIR_FLOOR times the face mean; equal potentials take the mean."""
    out = np.empty(faces.n_faces)
    _upwind_faces(faces.left, faces.right, potential, mobility, PAIR_FLOOR, out)
    return out


@numba.njit(cache=True)
def _upwind_faces(left, right, potential, mobility, floor, out):
    for f in range(left.shape[0]):
        i, j = left[f], right[f]
        mean = 0.5 * (mobility[i] + mobility[j])
        if potential[i] > potential[j]:
            out[f] = mobility[i] + floor * mean
        elif potential[j] > potential[i]:
            out[f] = mobility[j] + floor * mean
        else:
            out[f] = mean
