"""Conservative particle-to-particle fluxes from a meshless pressure solution.

The meshless operator is not a flux form: ``V_I S_IJ != V_J S_JI`` in general,
so the pair fluxes it implies are not antisymmetric. Following
``../shared/NUMERICS.md`` (last section) the fluxes are recovered in two steps:

1. the antisymmetric part ``F0_IJ = W_IJ (p_J - p_I)`` with
   ``W = (V S + (V S)^T) / 2`` off the diagonal (V: bulk volumes, S: system matrix);
2. the smallest graph-Laplacian potential phi with weights ``w_IJ = |W_IJ|`` that
   restores the prescribed net outflow ``b_I`` of every particle:
   ``F_IJ = F0_IJ + w_IJ (phi_I - phi_J)``, ``sum_J F_IJ = b_I``.

Particles with a prescribed pressure absorb what is left (phi = 0 there); a closed
domain needs ``sum_I b_I = 0`` and pins phi at one particle. The result is an
antisymmetric CSR matrix of volumetric fluxes F_IJ [m^3/s], positive from I to J.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .linear_solvers import solve_linear

RECOVERY_TOLERANCE = 1e-12
"""Relative tolerance of the correction solve (balance holds to this)."""


@dataclass(frozen=True, eq=False)
class PairFluxes:
    """Antisymmetric fluxes (N, N) CSR [m^3/s] and what the recovery did."""

    flux: sp.csr_matrix
    correction_norm: float
    antisymmetric_norm: float

    def net_outflow(self):
        """(N,) sum_J F_IJ [m^3/s]."""
        return np.asarray(self.flux.sum(axis=1)).ravel()


def recover_fluxes(matrix, pressure, bulk_volumes, net_outflow, fixed_mask, solver="auto"):
    """Antisymmetric pair fluxes that balance ``net_outflow`` (N,) [m^3/s] at every free particle.

    matrix: the scheme's system matrix S (N, N) without source terms [1/(Pa s)];
    pressure (N,) [Pa]; bulk_volumes (N,) [m^3]; fixed_mask (N,) True where the
    pressure is prescribed (those particles absorb the remainder); solver: a name or a
    :class:`resim.linear_solvers.ReusedPreconditioner` (tolerance RECOVERY_TOLERANCE).
    """
    symmetric = _symmetric_part(matrix, bulk_volumes)
    difference = _pair_difference(symmetric, pressure)
    initial = symmetric.multiply(difference).tocsr()
    residual = net_outflow - np.asarray(initial.sum(axis=1)).ravel()
    weights = abs(symmetric)
    potential = _potential(weights, residual, fixed_mask, solver)
    correction = weights.multiply(_pair_difference(weights, -potential)).tocsr()
    flux = (initial + correction).tocsr()
    flux.eliminate_zeros()
    return PairFluxes(flux, float(np.abs(correction.data).max(initial=0.0)),
                      float(np.abs(initial.data).max(initial=0.0)))


def _symmetric_part(matrix, bulk_volumes):
    scaled = sp.diags(bulk_volumes) @ matrix
    symmetric = (0.5 * (scaled + scaled.T)).tocsr()
    symmetric.setdiag(0.0)
    symmetric.eliminate_zeros()
    return symmetric


def _pair_difference(pattern, values):
    """CSR with the pattern of ``pattern`` holding values_J - values_I."""
    rows = np.repeat(np.arange(pattern.shape[0]), np.diff(pattern.indptr))
    data = values[pattern.indices] - values[rows]
    return sp.csr_matrix((data, pattern.indices, pattern.indptr), shape=pattern.shape)


def _potential(weights, residual, fixed_mask, solver):
    """phi solving sum_J w_IJ (phi_I - phi_J) = residual_I on the free particles."""
    n = weights.shape[0]
    laplacian = (sp.diags(np.asarray(weights.sum(axis=1)).ravel()) - weights).tocsr()
    free = ~fixed_mask
    if not fixed_mask.any():
        free = free.copy()
        free[int(np.argmax(np.asarray(weights.sum(axis=1)).ravel()))] = False
    indices = np.flatnonzero(free)
    reduced = laplacian[indices][:, indices]
    phi = np.zeros(n)
    if indices.size:
        if isinstance(solver, str):
            phi[indices], _ = solve_linear(reduced, residual[indices], solver,
                                           rtol=RECOVERY_TOLERANCE)
        else:
            phi[indices], _ = solver.solve(reduced, residual[indices])
    return phi
