"""Conservative particle-to-particle fluxes from a meshless pressure solution.

The meshless operator is not a flux form: ``V_I S_IJ != V_J S_JI`` in general,
so the pair fluxes it implies are not antisymmetric. The fluxes are recovered in
steps (``docs/numerics.md``, "What the transport needs from the pressure operator"):

1. the antisymmetric part ``F0_IJ = W_IJ (p_J - p_I)`` with
   ``W = (V S + (V S)^T) / 2`` off the diagonal (V: bulk volumes, S: system matrix);
2. the smallest graph-Laplacian potential phi with weights ``w_IJ = |W_IJ|`` that
   restores the prescribed net outflow ``b_I`` of every particle:
   ``F_IJ = F0_IJ + w_IJ (phi_I - phi_J)``, ``sum_J F_IJ = b_I``;
3. what the iterative solve leaves over (~ its tolerance) is routed along a
   spanning tree, so the balance holds to round-off.

Particles with a prescribed pressure absorb what is left (phi = 0 there); a closed
domain needs ``sum_I b_I = 0`` and pins phi at one particle. The result is an
antisymmetric CSR matrix of volumetric fluxes F_IJ [m^3/s], positive from I to J.
"""

import weakref
from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp

from ..meshless.sparsity import index_dtype
from ..pressure.linear_solvers import solve_linear
from .pressure_equation import face_outflows

RECOVERY_TOLERANCE = 1e-9
"""Relative tolerance of the correction solve; the spanning-tree routing then makes the
balance exact to round-off, so this only bounds the (tiny) flux routed along the tree."""


@dataclass(frozen=True, eq=False)
class PairFluxes:
    """Antisymmetric fluxes (N, N) CSR [m^3/s]; the largest correction and largest
    antisymmetric-part flux [m^3/s] say how much the recovery changed."""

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
    :class:`resim.pressure.linear_solvers.ReusedPreconditioner` (tolerance RECOVERY_TOLERANCE).
    """
    return recover_phase_fluxes([(matrix, None)], pressure, bulk_volumes, net_outflow,
                                fixed_mask, solver)


def recover_phase_fluxes(pieces, pressure, bulk_volumes, net_outflow, fixed_mask, solver="auto"):
    """As :func:`recover_fluxes` for a sum of operators: pieces [(S_a (N, N), shift_a (N,) or
    None)], the initial flux the sum of the antisymmetric parts of V S_a on the potentials
    p - shift_a (the phase form of :mod:`resim.simulator.pressure_equation`). All S_a share one pattern.
    """
    initial = weights = None
    for matrix, shift in pieces:
        symmetric = _symmetric_part(matrix, bulk_volumes)
        potential = pressure if shift is None else pressure - shift
        part = symmetric.multiply(_pair_difference(symmetric, potential)).tocsr()
        initial = part if initial is None else initial + part
        weights = symmetric if weights is None else weights + symmetric
    initial = initial.tocsr()
    residual = net_outflow - np.asarray(initial.sum(axis=1)).ravel()
    weights = abs(weights).tocsr()
    potential = _potential(weights, residual, fixed_mask, solver)
    correction = weights.multiply(_pair_difference(weights, -potential)).tocsr()
    flux = (initial + correction).tocsr()
    flux = _route_remainder(flux, net_outflow, fixed_mask, weights)
    flux.eliminate_zeros()
    return PairFluxes(flux, float(np.abs(correction.data).max(initial=0.0)),
                      float(np.abs(initial.data).max(initial=0.0)))


def operator_fluxes(setup, assembled, pressure, net_outflow):
    """:class:`PairFluxes` of a flux form: the operator's own face outflows (times the model
    thickness) [m^3/s], with what the iterative solve left over routed along a spanning tree
    so that every particle balances ``net_outflow`` (N,) [m^3/s] to round-off. No recovery
    solve: ``correction_norm`` is the largest routed flux, the solve's conservation error.
    The pair pattern and the tree are the cloud's, built once (:class:`FacePairs`)."""
    system = setup.system
    faces = system.scheme.faces
    pairs = face_pairs(faces, setup.fixed_pressure)
    outflow = face_outflows(system, assembled, pressure) * setup.thickness
    data = np.zeros(pairs.indices.size)
    _scatter_faces(pairs.forward, pairs.backward, outflow, data)
    shape = (pairs.n_particles,) * 2
    row_sums = sp.csr_matrix((data, pairs.indices, pairs.indptr), shape=shape) @ \
        np.ones(pairs.n_particles)
    remainder = net_outflow - row_sums
    sent = _accumulate_up(pairs.order, pairs.parent, remainder, setup.fixed_pressure)
    children = pairs.children
    _scatter_faces(pairs.up[children], pairs.down[children], sent[children], data)
    indices, indptr = pairs.indices, pairs.indptr
    if not data.all():       # a face without flux is left out, as scipy's sums leave it
        indices, indptr = indices.copy(), indptr.copy()
    flux = sp.csr_matrix((data, indices, indptr), shape=shape)
    flux.eliminate_zeros()
    return PairFluxes(flux, float(np.abs(sent).max(initial=0.0)),
                      float(np.abs(outflow).max(initial=0.0)))


@dataclass(frozen=True, eq=False)
class FacePairs:
    """The (N, N) pattern of a cloud's face pairs (both directions, sorted) and where every
    face's outflow goes in it (forward (F,): row left, column right; backward (F,): the
    reverse), and the breadth-first spanning tree of the pairs that routes a remainder to
    the prescribed-pressure particles (or one root): order (N,), parent (N,) (-1 at a root),
    the tree's children, and up / down (N,) the positions of (child, parent) and
    (parent, child)."""

    n_particles: int
    indptr: np.ndarray
    indices: np.ndarray
    forward: np.ndarray
    backward: np.ndarray
    order: np.ndarray
    parent: np.ndarray
    children: np.ndarray
    up: np.ndarray
    down: np.ndarray


_FACE_PAIRS = weakref.WeakKeyDictionary()


def face_pairs(faces, fixed_mask):
    """:class:`FacePairs` of the faces (:class:`resim.meshless.faces.VirtualFaces`) with the
    prescribed-pressure particles ``fixed_mask`` (N,) as roots, built once per faces."""
    key = fixed_mask.tobytes()
    kept = _FACE_PAIRS.get(faces)
    if kept is not None and kept[0] == key:
        return kept[1]
    n = fixed_mask.size
    rows = np.concatenate([faces.left, faces.right])
    columns = np.concatenate([faces.right, faces.left])
    graph = sp.csr_matrix((np.ones(rows.size), (rows, columns)), shape=(n, n))
    graph.sort_indices()
    index_type = index_dtype(rows.size)
    indptr = graph.indptr.astype(index_type, copy=False)
    indices = graph.indices.astype(index_type, copy=False)
    forward = _pair_positions(indptr, indices, faces.left, faces.right)
    backward = _pair_positions(indptr, indices, faces.right, faces.left)
    roots = np.flatnonzero(fixed_mask)
    if roots.size == 0:
        roots = np.array([int(np.argmax(np.diff(indptr)))])
    order, parent = _spanning_tree(indptr, indices, roots.astype(np.int64))
    children = order[parent[order] >= 0]
    up = np.full(n, -1, dtype=index_type)
    down = np.full(n, -1, dtype=index_type)
    up[children] = _pair_positions(indptr, indices, children, parent[children])
    down[children] = _pair_positions(indptr, indices, parent[children], children)
    pairs = FacePairs(n, indptr, indices, forward, backward, order, parent, children, up, down)
    _FACE_PAIRS[faces] = (key, pairs)
    return pairs


@numba.njit(cache=True)
def _pair_positions(indptr, indices, rows, columns):
    """(k,) the positions of the entries (rows[k], columns[k]) in a sorted CSR pattern (of
    the pattern's dtype)."""
    out = np.empty(rows.shape[0], dtype=indptr.dtype)
    for k in range(rows.shape[0]):
        start, stop = indptr[rows[k]], indptr[rows[k] + 1]
        out[k] = start + np.searchsorted(indices[start:stop], columns[k])
    return out


@numba.njit(cache=True)
def _scatter_faces(forward, backward, values, data):
    """data[forward] += values and data[backward] -= values, face by face."""
    for f in range(values.shape[0]):
        data[forward[f]] += values[f]
        data[backward[f]] -= values[f]


def _route_remainder(flux, net_outflow, fixed_mask, graph):
    """Make the balance exact to round-off: route what the iterative solve left over.

    The remainder e_I = b_I - sum_J F_IJ (of the order of the solver tolerance) is
    sent along a breadth-first spanning tree of the pair graph, leaves first, towards
    the prescribed-pressure particles (or one root particle of a closed domain, where
    the remainders add up to round-off). Without this, a remainder of 1e-12 of the
    throughput per step accumulates to 1e-9 in saturation over a run (measured).
    """
    remainder = net_outflow - np.asarray(flux.sum(axis=1)).ravel()
    roots = np.flatnonzero(fixed_mask)
    if roots.size == 0:
        roots = np.array([int(np.argmax(np.diff(graph.indptr)))])
    order, parent = _spanning_tree(graph.indptr, graph.indices, roots.astype(np.int64))
    sent = _accumulate_up(order, parent, remainder, fixed_mask)
    children = order[parent[order] >= 0]
    n = flux.shape[0]
    tree = sp.csr_matrix((sent[children], (children, parent[children])), shape=(n, n))
    return (flux + tree - tree.T).tocsr()


@numba.njit(cache=True)
def _spanning_tree(indptr, indices, roots):
    """Breadth-first order (N,) and parent (N,) (-1 at roots and unreached particles), of the
    pattern's index dtype."""
    n = indptr.shape[0] - 1
    parent = np.full(n, -1, dtype=indices.dtype)
    seen = np.zeros(n, dtype=np.bool_)
    order = np.empty(n, dtype=indices.dtype)
    head = tail = 0
    for r in roots:
        seen[r] = True
        order[tail] = r
        tail += 1
    while head < tail:
        i = order[head]
        head += 1
        for slot in range(indptr[i], indptr[i + 1]):
            j = indices[slot]
            if not seen[j]:
                seen[j] = True
                parent[j] = i
                order[tail] = j
                tail += 1
    return order[:tail], parent


@numba.njit(cache=True)
def _accumulate_up(order, parent, remainder, fixed_mask):
    """Outflow (N,) each tree child sends to its parent so that every free particle balances."""
    excess = remainder.copy()
    sent = np.zeros(remainder.shape[0])
    for k in range(order.shape[0] - 1, -1, -1):
        i = order[k]
        if parent[i] < 0 or fixed_mask[i]:
            continue
        sent[i] = excess[i]
        excess[parent[i]] += excess[i]
    return sent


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
