"""The pair stencil of the second-order transport: the faces of the conservative operator,
their particles' least-squares gradients and the limited saturations at the pair midpoints.

For pair k = (I, J) of the faces (I < J) and each of its particles, the saturation is
reconstructed at the pair midpoint from that particle's corrected gradient
(:mod:`resim.meshless.reconstruction`, exact for linear fields)::

    S_I,k = S_I + psi_I G_I . (x_J - x_I) / 2,

with the Barth-Jespersen factor psi_I in [0, 1], the largest that keeps every midpoint
value of I within the minimum and maximum of S over I and its face neighbours. A linear
field is reconstructed exactly (psi = 1: its midpoint values lie between the two
particles'), a local extremum falls back to first order (psi = 0).
"""

from dataclasses import dataclass

import numba
import numpy as np

from .phase import csr_values


@dataclass(frozen=True, eq=False)
class PairStencil:
    """Faces and gradients of the transport (built once per run).

    rows, cols (P,) int64: the pairs, rows < cols; half (P, d): (x_col - x_row) / 2 [m];
    offsets (N+1,), neighbours (Q,), coefficients (Q, d): each particle's face neighbours
    and gradient weights [1/m]; slot_half (Q, d): (x_K - x_I) / 2 of each neighbour slot
    [m]; points (N, d) [m].
    """

    rows: np.ndarray
    cols: np.ndarray
    half: np.ndarray
    offsets: np.ndarray
    neighbours: np.ndarray
    coefficients: np.ndarray
    slot_half: np.ndarray
    points: np.ndarray

    @property
    def n_particles(self):
        return self.offsets.size - 1

    def pair_values(self, matrix):
        """(P,) entries matrix[I, J] of a CSR matrix (N, N) with sorted indices."""
        out = np.zeros(self.rows.size)
        csr_values(matrix.indptr, matrix.indices, matrix.data, self.rows, self.cols, out)
        return out

    def limited_gradients(self, saturation):
        """(psi_I G_I (N, d) [1/m]) the limited gradients of the module docstring."""
        out = np.empty(self.points.shape)
        limited_gradients(saturation, self.slot_half, self.offsets, self.neighbours,
                          self.coefficients, out)
        return out

    def midpoint_values(self, saturation):
        """(S_row, S_col) (P,) the limited saturations of the module docstring at the pairs'
        midpoints, from the row's and from the column's particle."""
        gradient = self.limited_gradients(saturation)
        rows, cols = self.rows, self.cols
        return (saturation[rows] + np.einsum("pa,pa->p", gradient[rows], self.half),
                saturation[cols] - np.einsum("pa,pa->p", gradient[cols], self.half))


def pair_stencil(scheme, points):
    """The :class:`PairStencil` of a face-based scheme (``conservative``); ValueError for a
    scheme without faces."""
    faces = getattr(scheme, "faces", None)
    if faces is None:
        raise ValueError(f"numerics.transport_order = 2 reconstructs on the faces of the "
                         f"'conservative' scheme; scheme {scheme.name!r} has none: use "
                         "scheme = 'default' (or 'conservative') or transport_order = 1")
    offsets, neighbours, _ = scheme.stencil
    rows = faces.left.astype(np.int64)
    cols = faces.right.astype(np.int64)
    points = np.ascontiguousarray(points, float)
    neighbours = neighbours.astype(np.int64)
    owners = np.repeat(np.arange(offsets.size - 1), np.diff(offsets))
    return PairStencil(rows, cols, 0.5 * (points[cols] - points[rows]), offsets, neighbours,
                       scheme.gradient_coefficients,
                       0.5 * (points[neighbours] - points[owners]), points)


@numba.njit(cache=True)
def limited_gradients(saturation, half, offsets, neighbours, coefficients, out):
    """out[I] = psi_I G_I (N, d), d <= 3: the least-squares gradient of every particle times
    its Barth-Jespersen factor over its neighbours' midpoints (half (Q, d): the offset
    (x_K - x_I) / 2 of each neighbour slot)."""
    n, d = out.shape
    for i in range(n):
        s = saturation[i]
        low = s
        high = s
        g0 = g1 = g2 = 0.0
        for slot in range(offsets[i], offsets[i + 1]):
            value = saturation[neighbours[slot]]
            difference = value - s
            low = min(low, value)
            high = max(high, value)
            g0 += coefficients[slot, 0] * difference
            if d > 1:
                g1 += coefficients[slot, 1] * difference
            if d > 2:
                g2 += coefficients[slot, 2] * difference
        factor = 1.0
        for slot in range(offsets[i], offsets[i + 1]):
            change = g0 * half[slot, 0]
            if d > 1:
                change += g1 * half[slot, 1]
            if d > 2:
                change += g2 * half[slot, 2]
            if change > 0.0:
                factor = min(factor, (high - s) / change)
            elif change < 0.0:
                factor = min(factor, (low - s) / change)
        out[i, 0] = factor * g0
        if d > 1:
            out[i, 1] = factor * g1
        if d > 2:
            out[i, 2] = factor * g2
