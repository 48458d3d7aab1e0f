"""Coefficient-independent pair geometry of a cloud, eqs. (4)-(9), computed once.

For particle I and neighbour J (x_IJ = r_J - r_I, pair factor F_IJ = -W'/r):

* ``brookshaw`` (P,): omega_IJ = V_J F_IJ, the Brookshaw pair weight
  (x . grad W / |x|**2 = F), eqs. (2), (25);
* ``correction`` (N, d, d): A_I = sum_J V_J x_IJ (grad W)^T = Gamma_I, eqs. (6), (7), (9);
* ``correction_inverse`` (N, d, d): A_I^{-1} (pseudo-inverse where A_I is singular);
* ``kernel_sum`` (N, d): N_I = sum_J V_J grad W_IJ, eq. (4);
* ``gradient`` (P, d): g_IJ = V_J A_I^{-1} grad W_IJ, the corrected gradient weights of
  eqs. (5)-(6): <grad p>_I = sum_J g_IJ (p_J - p_I), exact for linear p;
* ``gradient_sum`` (N, d): s_I = sum_J g_IJ;
* ``trace_factor`` (N,): Gamma^{-1}_bb / n = tr(A_I^{-1}) / n, eqs. (3), (25);
* ``singular`` (N,): True where A_I had to be pseudo-inverted.
"""

from dataclasses import dataclass

import numba
import numpy as np

from .kernel import pair_factor, pair_factor_scale
from .small_linalg import robust_inverse


@dataclass(frozen=True, eq=False)
class PairGeometry:
    """Per-pair and per-particle geometric factors of a cloud (see module docstring)."""

    brookshaw: np.ndarray
    correction: np.ndarray
    correction_inverse: np.ndarray
    kernel_sum: np.ndarray
    gradient: np.ndarray
    gradient_sum: np.ndarray
    trace_factor: np.ndarray
    singular: np.ndarray


def pair_geometry(cloud):
    """Compute the :class:`PairGeometry` of a cloud."""
    arrays = geometry_kernel(cloud.points, cloud.volumes, cloud.neighbour_offsets,
                             cloud.neighbour_indices, cloud.smoothing)
    return PairGeometry(*arrays)


@numba.njit(cache=True)
def geometry_kernel(points, volumes, offsets, indices, smoothing):
    """Arrays of :class:`PairGeometry`, in field order."""
    n_particles, d = points.shape
    n_pairs = indices.shape[0]
    brookshaw = np.empty(n_pairs)
    correction = np.zeros((n_particles, d, d))
    inverse = np.zeros((n_particles, d, d))
    kernel_sum = np.zeros((n_particles, d))
    gradient = np.empty((n_pairs, d))
    gradient_sum = np.zeros((n_particles, d))
    trace_factor = np.empty(n_particles)
    singular = np.zeros(n_particles, dtype=np.bool_)
    x = np.empty(d)
    scale = pair_factor_scale(smoothing, d)
    for i in range(n_particles):
        for slot in range(offsets[i], offsets[i + 1]):
            j = indices[slot]
            r2 = 0.0
            for a in range(d):
                x[a] = points[j, a] - points[i, a]
                r2 += x[a] * x[a]
            weight = volumes[j] * pair_factor(np.sqrt(r2), smoothing, scale)
            brookshaw[slot] = weight
            for a in range(d):
                kernel_sum[i, a] += weight * x[a]
                for b in range(d):
                    correction[i, a, b] += weight * x[a] * x[b]
        singular[i] = robust_inverse(correction[i], inverse[i])
        trace = 0.0
        for a in range(d):
            trace += inverse[i, a, a]
        trace_factor[i] = trace / d
        for slot in range(offsets[i], offsets[i + 1]):
            j = indices[slot]
            for a in range(d):
                value = 0.0
                for b in range(d):
                    value += inverse[i, a, b] * (points[j, b] - points[i, b])
                gradient[slot, a] = brookshaw[slot] * value
                gradient_sum[i, a] += gradient[slot, a]
    return (brookshaw, correction, inverse, kernel_sum, gradient, gradient_sum,
            trace_factor, singular)
