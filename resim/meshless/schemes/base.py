"""What every meshless scheme shares: a pattern built once, values refilled.

A scheme turns a coefficient tensor field (N, d, d) into the values of the system
matrix ``S`` on a fixed CSR pattern, where ``S p = rhs`` is the discrete
``-div(M grad p) = g`` (rows of particles with a prescribed flux are the
scheme's boundary rows). The pattern, the positions of pairs and diagonals in
it and all geometry are computed once in ``__init__``; :meth:`fill` only
computes values. ``fallback`` (N,) flags particles whose small per-particle
matrix was singular and had to be pseudo-inverted.

The prescribed-flux rows are described by a ``boundary`` object with ``rows`` (k,) (the
particle indices), ``normals`` (N, d) (outward unit normals, zero elsewhere) and
``area_per_volume`` (N,) (boundary area over particle volume A_I / V_I [1/m]); the
pressure layer's :class:`resim.pressure.boundary.FluxBoundary` is one.
"""

import numpy as np
import scipy.sparse as sp

from ..sparsity import locate_one_ring


class Scheme:
    """Base class: subclasses set ``name``, ``stencil`` and implement :meth:`fill`."""

    name = "abstract"
    stencil = "one-ring"
    isotropic_only = False
    amg_friendly = True
    nonlinear = False
    """True for a scheme whose equations depend on the pressure (the monotone limiter)."""
    """False where AMG-preconditioned GMRES does not converge: ``auto`` then solves by LU."""
    conservative = False
    """True for a flux form: one flux per pair of cells, F_IJ = -F_JI."""

    @classmethod
    def required_neighbours(cls, dimension):
        """Fewest neighbours a particle needs: d, so that A_I can be regular."""
        return dimension

    def __init__(self, cloud, pattern):
        if not cloud.is_uniform:
            raise ValueError(f"scheme {self.name!r} needs a uniform cloud (one spacing on every "
                             "axis); this cloud is graded or layered: use the default scheme")
        self.cloud = cloud
        self.volumes = cloud.volumes
        """(N,) the volumes the rows balance over [m^d]."""
        self.boundary_areas = cloud.boundary_areas
        """(N,) each particle's boundary area [m^(d-1)]."""
        self.indptr, self.indices = pattern
        self.pair_position, self.diagonal_position = locate_one_ring(
            self.indptr, self.indices, cloud.neighbour_offsets, cloud.neighbour_indices)
        self.fallback = np.zeros(cloud.n_particles, bool)

    @property
    def nnz(self):
        return self.indices.shape[0]

    @property
    def side_area(self):
        """(N, 2d) the boundary area of each particle on each box side (lower x, upper x,
        lower y, ...) [m^(d-1)]: the cloud's boundary area vectors split by axis."""
        vectors = self.cloud.boundary_normals * self.cloud.boundary_areas[:, None]
        sides = np.empty((self.cloud.n_particles, 2 * self.cloud.dimension))
        sides[:, 0::2] = np.maximum(-vectors, 0.0)
        sides[:, 1::2] = np.maximum(vectors, 0.0)
        return sides

    def fill(self, tensor, boundary):
        """Values (nnz,) of S for the coefficient tensor (N, d, d) and the boundary rows."""
        raise NotImplementedError

    def matrix(self, data):
        """The CSR matrix S (N, N) with the given values on the scheme's pattern."""
        n = self.cloud.n_particles
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(n, n))

    def uses_gradient_boundary_rows(self):
        """True when prescribed-flux particles get gradient rows (else balance rows)."""
        return True
