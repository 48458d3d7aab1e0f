"""Scheme ``consistent``: moment-corrected meshless transmissibilities (resim's own).

The operator keeps the transmissibility form ``L p_I = sum_J T_IJ (p_J - p_I)``
(so constants are in its kernel and linear fields are exact) and chooses the
pair weights of each particle as the Brookshaw weights times a polynomial in
the scaled pair vector xi = x_IJ / h::

    T_IJ = omega_IJ * (beta_I . xi + xi^T C_I[IJ] xi)      (beta, C: d + d(d+1)/2 numbers)

(a polynomial in xi rather than in the unit direction keeps the moment matrix
well conditioned on one-sided supports: condition ~1e2 instead of ~1e7 at a
jittered corner, which is what makes linear fields exact to round-off there)

with the coefficients fixed, per particle, by the moment conditions

    sum_J T_IJ x_IJ = b_I                 (first moment)
    1/2 sum_J T_IJ x_IJ x_IJ^T = M_IJ     (second moment, per pair tensor)

solved with one small matrix Q_I (5 x 5 in 2D, 9 x 9 in 3D) that depends on the
geometry only and is inverted once. The second-moment target of a pair is the
harmonic pair tensor M_IJ = 2 (M_I^-1 + M_J^-1)^-1 (eq. (24) generalised), so a
jump in the coefficient is seen pair by pair, as in a two-point flux; for smooth M the
pair tensors differ from M_I at first order and that difference produces the
first-order term (div M) . grad p. The first-moment target is zero inside, and
``b_I = -(A_I/V_I) M_I n_I`` at a prescribed-flux boundary particle, whose row
then balances the boundary flux ``(A_I/V_I) q_I`` (a no-flow wall is exact for
every linear field). Quadratic fields are reproduced to round-off for a
constant M on any cloud whose moment matrices are regular; particles whose
matrix is singular fall back to its pseudo-inverse (``fallback``).

Why: docs/numerics.md (disordered clouds); published ideas of Fatehi & Manzari (2011) and Seibold (2006).
"""

import numba
import numpy as np

from ..kernel import pair_factor, pair_factor_scale
from ..small_linalg import robust_inverse
from ..sparsity import one_ring_pattern
from .base import Scheme
from .pair_means import normalised_inverses, tensor_pair_mean


def moment_count(dimension):
    """Number of moment conditions, d + d(d+1)/2."""
    return dimension + dimension * (dimension + 1) // 2


class ConsistentScheme(Scheme):
    """Moment-corrected transmissibility scheme (see module docstring)."""

    name = "consistent"
    stencil = "one-ring"

    def __init__(self, cloud):
        super().__init__(cloud, one_ring_pattern(cloud))
        self.moment_inverse, self.fallback = moment_inverses(
            cloud.points, cloud.volumes, cloud.neighbour_offsets, cloud.neighbour_indices,
            cloud.smoothing)

    @classmethod
    def required_neighbours(cls, dimension):
        """As many neighbours as moment conditions."""
        return moment_count(dimension)

    def fill(self, tensor, boundary):
        data = np.zeros(self.nnz)
        first_moment = first_moment_targets(tensor, boundary)
        c = self.cloud
        fill_consistent(c.points, c.volumes, c.neighbour_offsets, c.neighbour_indices,
                        c.smoothing, self.moment_inverse, tensor, c.interface, first_moment,
                        self.pair_position, self.diagonal_position, data)
        return data

    def uses_gradient_boundary_rows(self):
        return False


def first_moment_targets(tensor, boundary):
    """(N, d) first-moment targets b_I = -(A_I/V_I) M_I n_I of the prescribed-flux rows (zero
    elsewhere); ``boundary`` has rows (k,), normals (N, d) and area_per_volume (N,)."""
    targets = np.zeros(boundary.normals.shape)
    rows = boundary.rows
    targets[rows] = -boundary.area_per_volume[rows, None] * np.einsum(
        "kab,kb->ka", tensor[rows], boundary.normals[rows])
    return targets


@numba.njit(cache=True)
def _basis(xi, out):
    """b(xi) = [xi_a ; xi_a xi_b (a <= b)], xi = x / h."""
    d = xi.shape[0]
    for a in range(d):
        out[a] = xi[a]
    k = d
    for a in range(d):
        for b in range(a, d):
            out[k] = xi[a] * xi[b]
            k += 1


@numba.njit(cache=True)
def _constraints(xi, out):
    """C(xi) = [xi_a ; xi_a xi_b / 2 (a <= b)]."""
    d = xi.shape[0]
    for a in range(d):
        out[a] = xi[a]
    k = d
    for a in range(d):
        for b in range(a, d):
            out[k] = 0.5 * xi[a] * xi[b]
            k += 1


@numba.njit(cache=True)
def moment_inverses(points, volumes, offsets, indices, smoothing):
    """Q_I^-1 (N, K, K) of every particle and the pseudo-inverse fallback flags (N,)."""
    n, d = points.shape
    k_count = d + d * (d + 1) // 2
    inverse = np.zeros((n, k_count, k_count))
    fallback = np.zeros(n, dtype=np.bool_)
    q = np.empty((k_count, k_count))
    basis = np.empty(k_count)
    constraint = np.empty(k_count)
    x = np.empty(d)
    xi = np.empty(d)
    h2 = smoothing * smoothing
    scale = pair_factor_scale(smoothing, d)
    for i in range(n):
        q[:, :] = 0.0
        for slot in range(offsets[i], offsets[i + 1]):
            j = indices[slot]
            r2 = 0.0
            for a in range(d):
                x[a] = points[j, a] - points[i, a]
                r2 += x[a] * x[a]
            r = np.sqrt(r2)
            weight = volumes[j] * pair_factor(r, smoothing, scale) * h2
            for a in range(d):
                xi[a] = x[a] / smoothing
            _basis(xi, basis)
            _constraints(xi, constraint)
            for e in range(k_count):
                for k in range(k_count):
                    q[e, k] += weight * constraint[e] * basis[k]
        fallback[i] = robust_inverse(q, inverse[i])
    return inverse, fallback


@numba.njit(cache=True)
def fill_consistent(points, volumes, offsets, indices, smoothing, moment_inverse, tensor,
                    interface, first_moment, pair_position, diagonal_position, data):
    """Write -L (off-diagonal -T_IJ, diagonal sum_J T_IJ) into data (nnz,)."""
    n, d = points.shape
    k_count = d + d * (d + 1) // 2
    scales, inverses = normalised_inverses(tensor)
    basis = np.empty(k_count)
    eta = np.empty(k_count)
    x = np.empty(d)
    xi = np.empty(d)
    pair = np.empty((d, d))
    scale = pair_factor_scale(smoothing, d)
    for i in range(n):
        diagonal = 0.0
        for slot in range(offsets[i], offsets[i + 1]):
            j = indices[slot]
            r2 = 0.0
            for a in range(d):
                x[a] = points[j, a] - points[i, a]
                r2 += x[a] * x[a]
            r = np.sqrt(r2)
            for a in range(d):
                xi[a] = x[a] / smoothing
            weight = volumes[j] * pair_factor(r, smoothing, scale)
            _basis(xi, basis)
            for e in range(k_count):
                value = 0.0
                for k in range(k_count):
                    value += moment_inverse[i, k, e] * basis[k]
                eta[e] = value
            tensor_pair_mean(tensor, scales, inverses, interface, i, j, pair)
            total = 0.0
            for a in range(d):
                total += eta[a] * smoothing * first_moment[i, a]
            e = d
            for a in range(d):
                for b in range(a, d):
                    total += eta[e] * pair[a, b]
                    e += 1
            transmissibility = weight * total
            data[pair_position[slot]] = -transmissibility
            diagonal += transmissibility
        data[diagonal_position[i]] = diagonal
