"""Scheme ``conservative``: a flux form on the cloud's virtual (Voronoi) faces (resim's own).

Every particle balances the fluxes through the faces of its cell
(:mod:`resim.meshless.faces`) and its boundary pieces; one flux per face, added to one cell
and taken from the other, so ``F_IJ = -F_JI`` and the balances of all particles sum to the
boundary fluxes to round-off by construction. The flux from a to b through a face with area
vector A and centroid x_s is

    F_ab = -A . M_s g_s,   g_s = G_s + [(p_b - p_a) - G_s . r] A / (A . r),   r = x_b - x_a,

that is ``-tau (p_b - p_a) - t_perp . G_s`` with ``t = M_s A``, the two-point coefficient
``tau = A . M_s A / (A . r)`` (positive: A . r > 0 on the cells of any diagonal metric) and
its remainder ``t_perp = t - tau r``. The correction acts along the face normal, not along
r: on a layered cloud (cells 50:1) the segment to a neighbour in the next layer can lie
nearly in the layer while its face is across it. G_s is the mean of the two particles' least-squares
gradients over their face neighbours (:mod:`resim.meshless.reconstruction`), so g_s is exact
for linear fields. M_s is the pair tensor of :mod:`resim.meshless.schemes.pair_means`
(arithmetic for smooth M, harmonic across jumps) moved to the face centroid with the
gradient of M, so that it is M(x_s) for a linear M: the scheme is then exact for linear
pressure in linear M. Across a jump (material-aware reconstruction) a particle's gradient
leaves out the neighbours in the other material, and a face uses only the gradient of the
side(s) whose M is compatible with M_s. The balances are per cell volume (the Voronoi
volumes, which tile the box); the matrix has the rows of the face neighbours of the face
neighbours (13 non-zeros per row on a 2D lattice, about 20 on jittered clouds).
"""

import sys
from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp

from ..faces import virtual_faces
from ..small_linalg import symmetric_inverse_small
from ..reconstruction import (face_stencils, gradient_coefficients, grid_fallback,
                              stencil_mask)
from .base import Scheme
from .face_fill import changed_faces, fill_faces, flux_positions, particle_terms
from .face_patterns import diagonal_positions, flux_pattern, system_pattern
from .pair_means import SMOOTH_CONTRAST, face_pair_mean, normalised_inverses, pair_contrast


@dataclass(frozen=True)
class _Jumps:
    """Where a material field jumps: gradient coefficients (Q, d) without the neighbours
    across a jump, particles (N,) whose surroundings are smooth (their tensor gradient may
    move a face tensor to its centroid), and the weights (F, 2) of the two particles'
    gradients in every face, in halves (uint8: 1 and 1, or 2 and 0)."""

    coefficients: np.ndarray
    smooth: np.ndarray
    side_weights: np.ndarray


@dataclass
class _LastFill:
    """The flux values (nnz_F,) and tau (F,) of the last fill, the tensor field (N, d, d) they
    are for and the :class:`_Jumps` they used: what a refill starts from."""

    jumps: _Jumps
    tensor: np.ndarray
    data: np.ndarray
    tau: np.ndarray


class ConservativeScheme(Scheme):
    """Flux form on the virtual faces (see module docstring)."""

    name = "conservative"
    conservative = True

    @property
    def gradient_coefficients(self):
        """(Q, d) [1/m] the least-squares gradient weights over ``stencil``'s face neighbours
        (:mod:`resim.meshless.reconstruction`)."""
        return self._coefficients

    def __init__(self, cloud):
        self.cloud = cloud
        self.faces = virtual_faces(cloud)
        n = cloud.n_particles
        self.volumes = self.faces.volumes
        self.boundary_areas = np.linalg.norm(self.faces.boundary_area_vectors(), axis=1)
        self.stencil = face_stencils(self.faces, n, cloud.points, cloud.axis_scale)
        offsets, neighbours, weights = self.stencil
        self._regular = stencil_mask(self.faces, n)
        self._least_norm = self.faces.regular is not None    # a grid's faces
        self._fallback = grid_fallback(self.faces, self.stencil, cloud.points, self._regular) \
            if self._least_norm else self._regular
        self._coefficients, deficient = gradient_coefficients(
            cloud.points, offsets, neighbours, weights, self._regular, self._fallback,
            self._least_norm)
        if deficient.any() and not self._least_norm:
            bad = np.flatnonzero(deficient)
            raise ValueError(f"particles {bad[:10].tolist()} have face neighbours in fewer than "
                             f"{cloud.dimension} directions (collinear or coplanar points), so "
                             "no gradient can be reconstructed there. The cells are Voronoi "
                             "cells whatever the support, so no smoothing ratio helps: move or "
                             "add particles so that every cell has neighbours in "
                             f"{cloud.dimension} directions")
        self.flux_indptr, self.flux_indices = flux_pattern(
            self.faces.left, self.faces.right, offsets, neighbours)
        self.indptr, self.indices, self.left_offset, self.right_offset = system_pattern(
            n, self.faces.left, self.faces.right, self.flux_indptr, self.flux_indices)
        self.diagonal_position = diagonal_positions(self.indptr, self.indices)
        self._flux_positions = flux_positions(self.faces.left, self.faces.right, offsets,
                                              neighbours, self.flux_indptr, self.flux_indices)
        for pattern in (self.flux_indptr, self.flux_indices, self.indptr, self.indices):
            pattern.flags.writeable = False     # shared by every matrix built on them
        self.fallback = np.zeros(n, bool)
        self._jump_cache = None
        self._last_fill = None
        self._fractions = np.zeros(0) if self.faces.fractions is None else \
            np.ascontiguousarray(self.faces.fractions, dtype=float)

    @property
    def side_area(self):
        """(N, 2d) the area of each cell's pieces on the box sides [m^(d-1)]."""
        return self.faces.side_area

    def two_point(self, tensor):
        """(F,) the two-point coefficient tau = A . M_s A / (A . r) of every face for the tensor
        field (N, d, d) [m^(d-2) M]: the K-orthogonal part of the face flux."""
        tensor = np.ascontiguousarray(tensor, dtype=float)
        scales, inverses = normalised_inverses(tensor)
        return _two_point(self.cloud.points, self.faces.left, self.faces.right, self.faces.area,
                          tensor, scales, inverses, self.cloud.interface, self._fractions)

    @classmethod
    def required_neighbours(cls, dimension):
        """Neighbours a particle needs among its candidates: enough to close its cell."""
        return dimension

    def flux_data(self, tensor, material=None):
        """Values (nnz_F,) of the face-flux matrix (F, N) for the tensor field (N, d, d): the
        outflow of every face, F = (flux matrix) p [m^d/s per unit of p]. ``material`` (N, d, d)
        (default: the tensor) is the field whose jumps decide which neighbours enter the
        gradients: a run passes its rock permeability, so that a mobility front, which moves
        every step, never switches the stencils (the operator stays a smooth function of the
        saturation)."""
        return self.flux_parts(tensor, material)[0]

    def flux_parts(self, tensor, material=None):
        """(flux data (nnz_F,) of :meth:`flux_data`, tau (F,)): with the two-point coefficient
        of every face, so that F = tau (p_a - p_b) + (the gradient correction).

        The values of the last call are kept: a call with the same material (the same array,
        so the same jumps) refills only the faces whose tensor values changed
        (:mod:`resim.meshless.schemes.face_fill`), with the same result, bit for bit, as a
        full fill. The arrays returned are read-only views of the kept values, which the
        scheme never writes again: a refill writes into them in place only when no view of
        them is alive any more, and into a copy otherwise (one array of nnz_F values, not
        two, while a pressure update holds its flux data)."""
        tensor = np.ascontiguousarray(tensor, dtype=float)
        jumps = self._jumps(tensor if material is None else material)
        offsets, neighbours, _ = self.stencil
        faces = self.faces
        last = self._last_fill
        if last is None or last.jumps is not jumps or last.tensor.shape != tensor.shape:
            last = _LastFill(jumps, tensor.copy(), np.zeros(self.flux_indices.size),
                             np.zeros(faces.n_faces))
            self._last_fill = last
            refill = np.arange(faces.n_faces)
            needed = np.ones(tensor.shape[0], dtype=np.bool_)
        else:
            refill, needed = changed_faces(last.tensor, tensor, offsets, neighbours, faces.left,
                                           faces.right)
            if refill.size:
                last.data, last.tau = _unshared(last.data), _unshared(last.tau)
        try:
            scales, inverses, gradient = particle_terms(tensor, needed, offsets, neighbours,
                                                        self._coefficients)
            fill_faces(refill, self.cloud.points, faces.left, faces.right, faces.area,
                       faces.centroid, tensor, scales, inverses, self.cloud.interface, gradient,
                       jumps.smooth, jumps.side_weights, offsets, neighbours,
                       jumps.coefficients, self.flux_indptr, *self._flux_positions, last.data,
                       last.tau, self._fractions)
            last.tensor[...] = tensor
        except BaseException:
            self._last_fill = None            # half refilled: the next call fills everything
            raise
        return _read_only(last.data), _read_only(last.tau)

    def _jumps(self, material):
        """:class:`_Jumps` of a material field (N, d, d), kept for the last array seen."""
        if self._jump_cache is not None and self._jump_cache[0] is material:
            return self._jump_cache[1]
        field = np.ascontiguousarray(material, dtype=float)
        offsets, neighbours, weights = self.stencil
        scales, inverses = normalised_inverses(field)
        interface = self.cloud.interface
        mask = _compatible(offsets, neighbours, field, scales, inverses, interface) & \
            self._regular
        coefficients = self._coefficients
        if not np.array_equal(mask, self._regular):
            coefficients, _ = gradient_coefficients(self.cloud.points, offsets, neighbours,
                                                    weights, mask, self._fallback,
                                                    self._least_norm)
        jumps = _Jumps(coefficients,
                       _smooth_particles(offsets, neighbours, field, scales, inverses, interface),
                       _side_weight_table(self.faces.left, self.faces.right, field, scales,
                                          inverses, interface, self._fractions))
        self._jump_cache = (material, jumps)
        return jumps

    def flux_matrix(self, flux_data):
        """The face-flux matrix (F, N) CSR of values from :meth:`flux_data`."""
        shape = (self.faces.n_faces, self.cloud.n_particles)
        return sp.csr_matrix((flux_data, self.flux_indices, self.flux_indptr), shape=shape)

    def divergence(self, flux_data, face_weights=None):
        """Values (nnz,) of the system matrix: each particle's outflows over its volume; every
        face's row times ``face_weights`` (F,) if given (phase mobilities)."""
        weights = np.ones(self.faces.n_faces) if face_weights is None else \
            np.ascontiguousarray(face_weights, dtype=float)
        data = np.zeros(self.indices.size)
        _divergence(self.flux_indptr, flux_data, weights, self.faces.left, self.faces.right,
                    self.volumes, self.indptr, self.left_offset, self.right_offset, data)
        return data

    def fill(self, tensor, boundary):
        return self.divergence(self.flux_data(tensor))

    def uses_gradient_boundary_rows(self):
        return False


def _unshared(values):
    """``values`` when nothing else refers to it (no view of it is alive: every numpy view
    refers to the array that owns its memory), else a copy to write into."""
    # references: the caller's attribute, this argument and getrefcount's own
    return values if sys.getrefcount(values) <= 3 else values.copy()


def _read_only(values):
    view = values.view()
    view.flags.writeable = False
    return view


@numba.njit(cache=True)
def _divergence(indptr, values, weights, left, right, volumes, system_indptr, left_offset,
                right_offset, data):
    """Add every face row (times its weight) to its left particle's row over V_left and take
    it from its right particle's over V_right (each entry at its offset in that row)."""
    for f in range(left.shape[0]):
        to_left = weights[f] / volumes[left[f]]
        to_right = weights[f] / volumes[right[f]]
        left_row = system_indptr[left[f]]
        right_row = system_indptr[right[f]]
        for k in range(indptr[f], indptr[f + 1]):
            data[left_row + left_offset[k]] += values[k] * to_left
            data[right_row + right_offset[k]] -= values[k] * to_right


@numba.njit(cache=True)
def _compatible(offsets, neighbours, tensor, scales, inverses, interface):
    """(Q,) True where neighbour K may enter I's gradient: an interface particle, or M_K ~ M_I."""
    mask = np.ones(neighbours.shape[0], dtype=np.bool_)
    for i in range(offsets.shape[0] - 1):
        for slot in range(offsets[i], offsets[i + 1]):
            k = neighbours[slot]
            if not interface[k] and pair_contrast(tensor, scales, inverses, i, k) > SMOOTH_CONTRAST:
                mask[slot] = False
    return mask


@numba.njit(cache=True)
def _smooth_particles(offsets, neighbours, tensor, scales, inverses, interface):
    """(N,) True where M is smooth around the particle (no interface, no contrast above
    SMOOTH_CONTRAST to a face neighbour): its gradient of M may move M_s to the centroid."""
    n = offsets.shape[0] - 1
    smooth = np.ones(n, dtype=np.bool_)
    for i in range(n):
        if interface[i]:
            smooth[i] = False
            continue
        for slot in range(offsets[i], offsets[i + 1]):
            k = neighbours[slot]
            if interface[k] or pair_contrast(tensor, scales, inverses, i, k) > SMOOTH_CONTRAST:
                smooth[i] = False
                break
    return smooth


@numba.njit(cache=True)
def _two_point(points, left, right, area, tensor, scales, inverses, interface, fractions):
    """(F,) tau = A . M_s A / (A . r) of every face (M_s the pair tensor, not moved;
    ``fractions`` as in :func:`resim.meshless.schemes.face_fill.fill_faces`)."""
    d = points.shape[1]
    pair = np.empty((d, d))
    out = np.empty(left.shape[0])
    for f in range(left.shape[0]):
        a, b = left[f], right[f]
        face_pair_mean(tensor, scales, inverses, interface, a, b, fractions, f, pair)
        quadratic = 0.0
        normal_distance = 0.0
        for u in range(d):
            normal_distance += area[f, u] * (points[b, u] - points[a, u])
            value = 0.0
            for v in range(d):
                value += pair[u, v] * area[f, v]
            quadratic += value * area[f, u]
        out[f] = quadratic / normal_distance
    return out


@numba.njit(cache=True)
def _side_weight_table(left, right, tensor, scales, inverses, interface, fractions):
    """(F, 2) weights of the two particles' gradients in every face, in halves: 1/2 each
    (1, 1), or only the one whose M is compatible with the face tensor when the other's is
    not (2, 0)."""
    d = tensor.shape[1]
    out = np.ones((left.shape[0], 2), dtype=np.uint8)
    pair = np.empty((d, d))
    pair_inverse = np.empty((d, d))
    for f in range(left.shape[0]):
        a, b = left[f], right[f]
        face_pair_mean(tensor, scales, inverses, interface, a, b, fractions, f, pair)
        symmetric_inverse_small(pair, pair_inverse)
        ok_a = _face_contrast(tensor, scales, inverses, a, pair, pair_inverse) <= SMOOTH_CONTRAST
        ok_b = _face_contrast(tensor, scales, inverses, b, pair, pair_inverse) <= SMOOTH_CONTRAST
        if ok_a and not ok_b:
            out[f, 0], out[f, 1] = 2, 0
        elif ok_b and not ok_a:
            out[f, 0], out[f, 1] = 0, 2
    return out


@numba.njit(cache=True)
def _face_contrast(tensor, scales, inverses, i, pair, pair_inverse):
    """max(tr(M_i^-1 M_s), tr(M_s^-1 M_i)) / d of particle i's tensor against the face's
    (M_i^-1 = inverses[i] / scales[i], :func:`normalised_inverses`)."""
    d = pair.shape[0]
    forward = 0.0
    backward = 0.0
    for u in range(d):
        for v in range(d):
            forward += inverses[i, u, v] * pair[v, u]
            backward += pair_inverse[u, v] * tensor[i, v, u]
    return max(forward / scales[i], backward) / d
