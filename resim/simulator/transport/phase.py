"""Phase-potential upwind water transport on fixed total fluxes (gravity, capillarity).

Between two pressure updates the total pair fluxes F_IJ (antisymmetric, balanced,
:mod:`resim.simulator.fluxes`) are fixed. Each phase flows on its own potential
(Phi_w = p - p_c - rho_w g.x, Phi_o = p - rho_o g.x) with its mobility taken from
its own upwind particle:

    F_a,IJ = lambda_a(upwind_a) T_IJ (Phi_a,I - Phi_a,J),   F_w + F_o = F_IJ,

so with psi = Phi_o - Phi_w = p_c + (rho_w - rho_o) g.x and a = T_IJ (psi_I - psi_J)

    F_w,IJ = lambda_w^u / (lambda_w^u + lambda_o^u) (F_IJ - lambda_o^u a).

Water flows I -> J when F - lambda_o^u a > 0, oil when F + lambda_w^u a > 0; for two
phases exactly one choice of the two upwind particles is consistent with those
signs, found in closed form per pair (:func:`water_pair_fluxes`). When the total
flux dominates both phases flow with it; when buoyancy or capillarity dominates
they flow against each other (counter-current). Water volume is conserved to
round-off (every pair flux leaves one particle and enters the other).

T_IJ are the two-point transmissibilities of the permeability on the faces of the
conservative operator, negative values dropped (they would make the buoyancy flux
anti-diffusive; on Voronoi faces with a diagonal K there are none).
"""

from dataclasses import dataclass

import numba
import numpy as np

from .base import Transport, TransportStep


@dataclass(frozen=True, eq=False)
class PairList:
    """Particle pairs I < J: rows, cols (P,) int64 and transmissibility T_IJ (P,) >= 0 [m^3]."""

    rows: np.ndarray
    cols: np.ndarray
    transmissibility: np.ndarray
    n_particles: int

    def per_particle_sum(self, values):
        """(N,) sum over the pairs of each particle of values (P,) (both ends)."""
        n = self.n_particles
        return np.bincount(self.rows, values, n) + np.bincount(self.cols, values, n)

    def net_outflow(self, flux):
        """(N,) sum_J F_IJ of pair fluxes (P,) positive from rows to cols."""
        n = self.n_particles
        return np.bincount(self.rows, flux, n) - np.bincount(self.cols, flux, n)

    def scaled(self, factor):
        """The pairs with T_IJ times sqrt(f_I f_J) of a mobility factor (N,) (k(p), mu(p))."""
        return PairList(self.rows, self.cols,
                        self.transmissibility * np.sqrt(factor[self.rows] * factor[self.cols]),
                        self.n_particles)

    def values_of(self, matrix):
        """(P,) entries matrix[I, J] of a CSR matrix (N, N) (zero where not stored)."""
        matrix = matrix.tocsr()
        if not matrix.has_sorted_indices:
            matrix = matrix.sorted_indices()
        out = np.zeros(self.rows.size)
        csr_values(matrix.indptr, matrix.indices, matrix.data, self.rows, self.cols, out)
        return out


def pair_list(system, permeability, thickness):
    """:class:`PairList` of the faces of a conservative pressure system, with the two-point
    transmissibilities T = max(tau(K), 0) * thickness [m^3] of the permeability (N, d, d)
    [m^2] (the K-orthogonal part of the face flux; a negative one would make the buoyancy
    flux anti-diffusive); thickness [m] (1 in 3D)."""
    scheme = system.scheme
    faces = scheme.faces
    transmissibility = np.maximum(scheme.two_point(permeability), 0.0) * thickness
    return PairList(faces.left.astype(np.int64), faces.right.astype(np.int64), transmissibility,
                    system.n_particles)


class PhaseTransport(Transport):
    """The transport of one interval in the phase form (gravity, capillarity).

    pairs: the interval's :class:`PairList`; flux (N, N) CSR total pair fluxes [m^3/s];
    external terms (N,) [m^3/s]; expansion (N,) or None; psi (N,) [Pa] = Phi_o - Phi_w when
    it does not depend on the saturation, else None (then ``effects`` gives it per step).
    """

    implicit = np.zeros(0, dtype=np.int64)

    def __init__(self, pairs, flux, water_source, total_source, external_outflow, pore_volume,
                 expansion, max_fractional_flow_derivative, effects, psi):
        self.pairs = pairs
        self.operator = phase_operator(pairs, flux, water_source, total_source,
                                       external_outflow, pore_volume, expansion)
        self.effects, self.psi = effects, psi
        through = self.operator.total_inflow()
        if expansion is not None:          # an expanding particle sends out more
            through = np.maximum(through, self.operator.total_outflow())
        self.advection_rates = through * max_fractional_flow_derivative / pore_volume
        """(N,) CFL rate of the advection [1/s]."""

    def psi_at(self, saturation):
        """(N,) [Pa] Phi_o - Phi_w at ``saturation`` (N,)."""
        psi = self.psi
        if psi is None:
            shift_w, shift_o = self.effects.potential_shifts(saturation)
            psi = shift_w - shift_o
        return np.broadcast_to(psi, saturation.shape).astype(float)

    def advance(self, saturation, mobilities, fraction, dt):
        """:class:`TransportStep` of one explicit step dt [s] with (lambda_w, lambda_o) and
        f_w (N,) at ``saturation``."""
        water = phase_pair_water(self.operator, saturation, mobilities[0], mobilities[1],
                                 self.psi_at(saturation))
        new = phase_update(self.operator, saturation, fraction, water, dt)
        return TransportStep(new, fraction, saturation, water)


@dataclass(frozen=True, eq=False)
class PhaseOperator:
    """Fixed-flux data of one pressure interval (arrays (N,) unless noted).

    total_flux (P,) [m^3/s] on the pair list; water_source, total_source: entering from
    outside [m^3/s]; external_outflow: total leaving to outside [m^3/s]; expansion:
    PV (c_r + c_w) dp/dt [m^3/s] or None (incompressible).
    """

    pairs: PairList
    total_flux: np.ndarray
    water_source: np.ndarray
    total_source: np.ndarray
    external_outflow: np.ndarray
    pore_volume: np.ndarray
    expansion: np.ndarray | None = None

    def total_inflow(self):
        """(N,) everything entering each particle [m^3/s]."""
        pairs, flux = self.pairs, self.total_flux
        n = pairs.n_particles
        return np.bincount(pairs.cols, np.maximum(flux, 0.0), n) + \
            np.bincount(pairs.rows, np.maximum(-flux, 0.0), n) + self.total_source

    def total_outflow(self):
        """(N,) everything leaving each particle [m^3/s]."""
        pairs, flux = self.pairs, self.total_flux
        n = pairs.n_particles
        return np.bincount(pairs.rows, np.maximum(flux, 0.0), n) + \
            np.bincount(pairs.cols, np.maximum(-flux, 0.0), n) + self.external_outflow


def phase_operator(pairs, flux, water_source, total_source, external_outflow, pore_volume,
                   expansion=None):
    """:class:`PhaseOperator` from the recovered pair fluxes (N, N) CSR and external terms."""
    return PhaseOperator(pairs, pairs.values_of(flux), water_source, total_source,
                         external_outflow, pore_volume, expansion)


def advance_phases(operator, saturation, lam_w, lam_o, psi, fraction, dt):
    """Saturation (N,) after one explicit step dt [s].

    lam_w, lam_o (N,) [1/(Pa s)] and fraction f_w (N,) at ``saturation``; psi (N,) [Pa]
    = Phi_o - Phi_w (see module docstring).
    """
    water = phase_pair_water(operator, saturation, lam_w, lam_o, psi)
    return phase_update(operator, saturation, fraction, water, dt)


def phase_pair_water(operator, saturation, lam_w, lam_o, psi):
    """(P,) phase-potential upwinded water fluxes [m^3/s] of the pairs (rows to cols)."""
    pairs = operator.pairs
    water = np.empty(pairs.rows.size)
    water_pair_fluxes(pairs.rows, pairs.cols, operator.total_flux, pairs.transmissibility,
                      np.broadcast_to(psi, saturation.shape).astype(float), lam_w, lam_o, water)
    return water


def phase_update(operator, saturation, fraction, water, dt):
    """Saturation (N,) after a step dt [s] with the pair water fluxes (P,) and f_w (N,)."""
    change = operator.water_source - operator.external_outflow * fraction - \
        operator.pairs.net_outflow(water)
    if operator.expansion is not None:
        change = change - operator.expansion * saturation
    return saturation + dt * change / operator.pore_volume


@numba.njit(cache=True)
def water_pair_fluxes(rows, cols, total_flux, transmissibility, psi, lam_w, lam_o, out):
    """Water flux (P,) [m^3/s] from rows to cols of every pair, phase-potential upwinded."""
    for k in range(rows.shape[0]):
        i, j = rows[k], cols[k]
        out[k] = pair_water(total_flux[k], transmissibility[k] * (psi[i] - psi[j]),
                            lam_w[i], lam_o[i], lam_w[j], lam_o[j])


@numba.njit(cache=True)
def water_pair_fluxes_sided(rows, cols, total_flux, transmissibility, psi, lw_row, lo_row,
                            lw_col, lo_col, out):
    """As :func:`water_pair_fluxes` with each pair's mobilities (P,) on its row's and its
    column's side (the second-order transport's midpoint values)."""
    for k in range(rows.shape[0]):
        out[k] = pair_water(total_flux[k], transmissibility[k] * (psi[rows[k]] - psi[cols[k]]),
                            lw_row[k], lo_row[k], lw_col[k], lo_col[k])


@numba.njit(cache=True)
def pair_water(flux, a, lw_i, lo_i, lw_j, lo_j):
    """Water flux [m^3/s] i -> j of a pair with total flux ``flux`` and buoyancy term a =
    T (psi_i - psi_j), each phase's mobility from its upwind side (see module docstring)."""
    if a >= 0.0:
        if flux >= 0.0:        # oil flows i -> j whatever water does
            lo = lo_i
            lw = lw_i if flux - lo * a > 0.0 else lw_j
        else:                  # water flows j -> i whatever oil does
            lw = lw_j
            lo = lo_i if flux + lw * a > 0.0 else lo_j
    else:
        if flux > 0.0:         # water flows i -> j whatever oil does
            lw = lw_i
            lo = lo_i if flux + lw * a > 0.0 else lo_j
        else:                  # oil flows j -> i whatever water does
            lo = lo_j
            lw = lw_i if flux - lo * a > 0.0 else lw_j
    total = lw + lo
    return lw / total * (flux - lo * a) if total > 0.0 else 0.0


@numba.njit(cache=True)
def csr_values(indptr, indices, data, rows, cols, out):
    """out[k] = A[rows[k], cols[k]] of a CSR matrix with sorted indices (0 if not stored)."""
    for k in range(rows.shape[0]):
        low, high = indptr[rows[k]], indptr[rows[k] + 1]
        target = cols[k]
        while low < high:
            middle = (low + high) // 2
            if indices[middle] < target:
                low = middle + 1
            else:
                high = middle
        if low < indptr[rows[k] + 1] and indices[low] == target:
            out[k] = data[low]
