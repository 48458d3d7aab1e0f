"""The pair stencil of the second-order transport: the faces of the conservative operator and
their particles' least-squares gradient weights (:mod:`resim.meshless.reconstruction`,
exact for linear fields), from which :mod:`~resim.simulator.transport.second_order`
reconstructs the limited saturations at the pair midpoints.
"""

from dataclasses import dataclass

import numpy as np

from .phase import csr_values


@dataclass(frozen=True, eq=False)
class PairStencil:
    """Faces and gradients of the transport (built once per run).

    rows, cols (P,) int64: the pairs, rows < cols; half (P, d): (x_col - x_row) / 2 [m];
    offsets (N+1,), neighbours (Q,), coefficients (Q, d): each particle's face neighbours
    and gradient weights [1/m]; points (N, d) [m].
    """

    rows: np.ndarray
    cols: np.ndarray
    half: np.ndarray
    offsets: np.ndarray
    neighbours: np.ndarray
    coefficients: np.ndarray
    points: np.ndarray

    @property
    def n_particles(self):
        return self.offsets.size - 1

    def pair_values(self, matrix):
        """(P,) entries matrix[I, J] of a CSR matrix (N, N) with sorted indices."""
        out = np.zeros(self.rows.size)
        csr_values(matrix.indptr, matrix.indices, matrix.data, self.rows, self.cols, out)
        return out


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
    return PairStencil(rows, cols, 0.5 * (points[cols] - points[rows]), offsets,
                       neighbours.astype(np.int64), scheme.gradient_coefficients, points)
