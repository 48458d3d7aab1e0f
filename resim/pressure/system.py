"""The discrete pressure equation -div(M grad p) = g on a cloud, with its boundary conditions.

A :class:`PressureSystem` is built once per cloud, scheme and boundary set: it
holds the scheme (pattern and geometry), the selection of the free unknowns
(Dirichlet particles are eliminated) and, when no particle has a prescribed
pressure, the zero-mean datum. :meth:`PressureSystem.reduced` refills the values
for a mobility field and returns the linear system in the free unknowns.
"""

import numba
import numpy as np
import scipy.sparse as sp

from ..meshless.schemes import scheme_class
from ..meshless.schemes.base import Scheme
from .boundary import Dirichlet, FluxBoundary
from .tensor_field import check_isotropic

DEGENERATE_ROW = 1e-8
"""A row whose |diagonal| is below this fraction of the sum of its own |entries| has
degenerated (a property of the stencil's geometry, independent of the mobility's scale: a
1e-5 mD particle in a 1000 mD field has small but regular rows)."""

ROUND_OFF_ROW = 1e-12
"""A row whose |entries| sum to less than this fraction of its neighbours' couplings to it
(the off-diagonal |entries| of its column) is round-off: its stencil cancelled (e.g. a
particle that sees only a line of neighbours). Mobility contrasts leave the two comparable
(pair mobilities are shared by both rows)."""

FLUX_FORMS = ("conservative", "monotone")
"""Schemes on Voronoi cells: the smoothing ratio does not enter their stencil."""

BALANCE_TOLERANCE = 1e-2
"""Largest relative imbalance of sources and boundary fluxes accepted without a datum."""


class PressureSystem:
    """Pressure equation on ``cloud`` with ``scheme`` (a name or a built scheme), Dirichlet
    set and flux boundary."""

    def __init__(self, cloud, scheme="default", dirichlet=None, flux=None):
        n, d = cloud.n_particles, cloud.dimension
        self.cloud = cloud
        self.dirichlet = dirichlet or Dirichlet(np.zeros(n, bool), np.zeros(n))
        self.flux = flux or FluxBoundary(np.zeros(n, bool), np.zeros((n, d)), np.zeros(n), np.zeros(n))
        overlap = self.dirichlet.mask & self.flux.mask
        if overlap.any():
            raise ValueError(f"particle {int(np.flatnonzero(overlap)[0])} has both a prescribed "
                             "pressure and a prescribed flux; give it one condition")
        self.scheme = scheme if isinstance(scheme, Scheme) else build_scheme(scheme, cloud)
        self.flux = _on_scheme_geometry(self.flux, self.scheme)
        self.free = np.flatnonzero(~self.dirichlet.mask)
        self.has_datum = bool(self.dirichlet.mask.any())
        self._selection = _free_selection(self.scheme, self.dirichlet.mask)

    @property
    def n_particles(self):
        return self.cloud.n_particles

    @property
    def volumes(self):
        """(N,) the volumes the balances are taken over [m^d] (the scheme's cells)."""
        return self.scheme.volumes

    @property
    def conservative(self):
        """True when the scheme is a flux form (one flux per pair, F_IJ = -F_JI)."""
        return self.scheme.conservative

    def full_matrix(self, tensor, diagonal=None):
        """S (N, N): the scheme's system matrix for the mobility tensor (N, d, d).

        diagonal (N,), optional: an implicit source coefficient added to the diagonal
        [1/s per Pa], e.g. WI * lambda / V of a pressure-controlled well.
        """
        return self.matrix_from(self.fill_data(tensor), diagonal)

    def fill_data(self, tensor):
        """Values (nnz,) of S for the tensor (N, d, d), unchecked: a phase operator may have
        rows that vanish where its phase is immobile (their sum is checked)."""
        if self.scheme.isotropic_only:
            check_isotropic(tensor, self.scheme.name)
        return self.scheme.fill(tensor, self.flux)

    def matrix_from(self, data, diagonal=None):
        """S (N, N) from values (nnz,) (a fill, or a sum of fills), rows checked."""
        self._check_rows(data)
        if diagonal is not None:
            data = data.copy()
            data[self.scheme.diagonal_position] += diagonal
        return self.scheme.matrix(data)

    def pair_fluxes(self, tensor, pressure, alpha=None):
        """Fluxes (N, N) CSR of a conservative scheme at a pressure (N,) [Pa] for the tensor
        (N, d, d): F[I, J] = the outflow from I to J through their face = -F[J, I] [m^d/s];
        None for a scheme that is not a flux form. alpha (F,): the monotone scheme's limiter
        (its corrections scaled by alpha)."""
        if not self.conservative:
            return None
        scheme = self.scheme
        faces = scheme.faces
        level = pressure - np.median(pressure)    # constants carry no flux: no round-off
        if alpha is None:
            outflow = scheme.flux_matrix(scheme.flux_data(tensor)) @ level
        else:
            flux_data, tau = scheme.flux_parts(tensor)
            two_point = tau * (level[faces.left] - level[faces.right])
            outflow = two_point + alpha * (scheme.flux_matrix(flux_data) @ level - two_point)
        n = self.n_particles
        rows = np.concatenate([faces.left, faces.right])
        columns = np.concatenate([faces.right, faces.left])
        return sp.csr_matrix((np.concatenate([outflow, -outflow]), (rows, columns)), shape=(n, n))

    def _check_rows(self, data):
        """Raise ValueError where a free particle's row degenerated (scale-free tests, so any
        mobility contrast passes): its diagonal vanishes against the row's own entries, or the
        whole row is round-off against the couplings of its neighbours to it."""
        scheme = self.scheme
        free = ~self.dirichlet.mask
        magnitude, row_scale, coupling = _row_measures(scheme.indptr, scheme.indices, data,
                                                       scheme.diagonal_position)
        vanished = free & ~((magnitude > DEGENERATE_ROW * row_scale) &
                            (row_scale > ROUND_OFF_ROW * coupling))
        if vanished.any():
            i = int(np.flatnonzero(vanished)[0])
            raise ValueError(_degenerate_message(self.scheme, self.cloud, i, magnitude[i],
                                                 row_scale[i], coupling[i], int(vanished.sum())))

    def full_rhs(self, source):
        """(N,) right-hand side of every row before Dirichlet elimination."""
        rhs = np.array(source, dtype=float, copy=True)
        rows = self.flux.rows
        if self.scheme.uses_gradient_boundary_rows():
            rhs[rows] = self.flux.rhs_terms()[rows]
        else:
            rhs[rows] -= self.flux.rhs_terms()[rows]
        return rhs

    def reduced(self, tensor, source, diagonal=None):
        """(A, b) of the system in the free unknowns (bordered by the datum if needed)."""
        return self.reduced_from(self.full_matrix(tensor, diagonal), source,
                                 has_sink=diagonal is not None and bool(np.any(diagonal > 0)))

    def with_diagonal(self, matrix, diagonal):
        """A copy of S (N, N) with ``diagonal`` (N,) added (same pattern)."""
        data = matrix.data.copy()
        data[self.scheme.diagonal_position] += diagonal
        return self.scheme.matrix(data)

    def reduced_from(self, matrix, source, has_sink=False, block=None):
        """(A, b) in the free unknowns from an assembled S (N, N); has_sink: an implicit
        source term on the diagonal fixes the pressure level (no datum needed); block: an
        (N, N) sparse matrix of terms outside S's pattern (a group well's couplings), or
        None."""
        has_datum = self.has_datum or has_sink
        rhs = self.full_rhs(source) - matrix @ self.dirichlet.values
        if block is not None:
            rhs = rhs - block @ self.dirichlet.values
        reduced = matrix                # every particle free: S itself (no copy)
        if self._selection is not None:
            rhs = rhs[self.free]
            indptr, indices, positions = self._selection
            n_free = self.free.size
            reduced = sp.csr_matrix((matrix.data[positions], indices, indptr),
                                    shape=(n_free, n_free))
        if block is not None:
            reduced = (reduced + block[self.free][:, self.free]).tocsr()
        if has_datum:
            return reduced, rhs
        return self._bordered(reduced, rhs)

    def expand(self, unknowns):
        """Full (N,) pressure from the reduced unknowns."""
        pressure = self.dirichlet.values.copy()
        pressure[self.free] = unknowns[: self.free.size]
        return pressure

    def reduce(self, pressure):
        """Reduced unknowns from a full (N,) pressure (datum multiplier zero)."""
        unknowns = pressure[self.free]
        return unknowns if self.has_datum else np.append(unknowns, 0.0)

    def check_balance(self, source):
        """Without a datum, raise ValueError unless sources and boundary fluxes balance."""
        if self.has_datum:
            return
        volumes, areas = self.volumes, self.flux.area_per_volume * self.volumes
        injected = volumes @ source
        outflow = areas @ self.flux.flux
        scale = max(volumes @ np.abs(source), areas @ np.abs(self.flux.flux), 1e-300)
        if abs(injected - outflow) > BALANCE_TOLERANCE * scale:
            raise ValueError(
                "no particle has a prescribed pressure, so the sources must balance the boundary "
                f"outflow: sum V g = {injected:.6g} but the outward boundary flux is {outflow:.6g} "
                f"(relative imbalance {abs(injected - outflow) / scale:.3g} > {BALANCE_TOLERANCE:g}). "
                "Balance them, or fix the pressure somewhere with dirichlet=(mask, values).")

    def _bordered(self, matrix, rhs):
        """[[S, c], [r^T, 0]]: zero volume-weighted mean pressure; c absorbs the discrete imbalance."""
        volumes = self.volumes
        scale = float(np.abs(matrix.diagonal()).mean())
        column = sp.csr_matrix(scale * volumes[:, None] / volumes.mean())
        row = sp.csr_matrix(scale * volumes[None, :] / volumes.mean())
        bordered = sp.bmat([[matrix, column], [row, None]], format="csr")
        return bordered, np.append(rhs, 0.0)


@numba.njit(cache=True)
def _row_measures(indptr, indices, data, diagonal_position):
    """(N,) of a CSR matrix: |diagonal|, the sum of the row's |entries| and the sum of the
    |off-diagonal entries| of the column (its neighbours' couplings to it), in one pass."""
    n = indptr.shape[0] - 1
    magnitude = np.empty(n)
    row_scale = np.zeros(n)
    coupling = np.zeros(n)
    for i in range(n):
        total = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            value = abs(data[k])
            total += value
            coupling[indices[k]] += value
        row_scale[i] = total
        magnitude[i] = abs(data[diagonal_position[i]])
    for i in range(n):
        coupling[i] -= magnitude[i]
    return magnitude, row_scale, coupling


def _degenerate_message(scheme, cloud, i, diagonal, row_scale, coupling, count):
    """The refusal of a degenerate row: its numbers, the cause and remedies valid for the
    scheme in use."""
    where = f"the {scheme.name!r} stencil of particle {i} at {cloud.points[i].tolist()}"
    if row_scale == 0:
        cause = "its row is empty (no neighbour couples to it)"
    elif not diagonal > DEGENERATE_ROW * row_scale:
        cause = (f"its diagonal |{diagonal:.3g}| is {diagonal / row_scale:.3g} of the sum of its "
                 f"row's |entries| {row_scale:.3g} (below {DEGENERATE_ROW:g})")
    else:
        cause = (f"its row's |entries| sum to {row_scale:.3g}, round-off against its "
                 f"neighbours' couplings to it ({coupling:.3g}; ratio below {ROUND_OFF_ROW:g})")
    return (f"{where} degenerates: {cause}; {count} such free particle(s). The particle's "
            "neighbours are (nearly) collinear or coplanar, or too few; the mobility's values "
            "do not cause this (the tests are relative to the row's own scale). Remedies: "
            + "; ".join(_degenerate_remedies(scheme.name, cloud.smoothing_ratio)) + ".")


def _degenerate_remedies(name, smoothing_ratio):
    """Remedies for a degenerate stencil that are valid for scheme ``name``."""
    remedies = [("add particles around it so its neighbours span every direction, or move or "
                 "remove it")]
    if name not in FLUX_FORMS:
        remedies.append(f"increase the smoothing ratio c = h/spacing (now {smoothing_ratio:.3g})")
        remedies.append("use scheme 'conservative' (fluxes through Voronoi faces, which stay "
                        "regular on collinear neighbourhoods)")
    return remedies


def _on_scheme_geometry(flux, scheme):
    """The flux boundary with the boundary area per volume of the scheme's own cells."""
    if scheme.volumes is scheme.cloud.volumes and scheme.boundary_areas is scheme.cloud.boundary_areas:
        return flux
    area_per_volume = np.where(flux.mask, scheme.boundary_areas / scheme.volumes, 0.0)
    return FluxBoundary(flux.mask, flux.normals, flux.flux, area_per_volume)


def build_scheme(name, cloud):
    """The scheme ``name`` ("default" allowed) built on a cloud, its neighbour count checked."""
    return _build_scheme(scheme_class(name), cloud)


def _build_scheme(cls, cloud):
    counts = cloud.neighbour_counts()
    minimum = cls.required_neighbours(cloud.dimension)
    few = np.flatnonzero(counts < minimum)
    if few.size:
        i = int(few[0])
        raise ValueError(
            f"particle {i} at {cloud.points[i].tolist()} has {int(counts[i])} neighbours within the "
            f"support 2h = {2 * cloud.smoothing:.4g} m, fewer than the {minimum} that scheme "
            f"{cls.name!r} needs in {cloud.dimension}D ({few.size} such particle(s)); increase the "
            f"smoothing ratio c = h/spacing (now {cloud.smoothing_ratio:.3g})")
    return cls(cloud)


def _free_selection(scheme, fixed):
    """CSR (indptr, indices) of S restricted to free rows and columns, and data positions
    (of the dtype of S's pattern); None when no particle is fixed (S is its own selection)."""
    if not fixed.any():
        return None
    return _select_free(scheme.indptr, scheme.indices, fixed)


@numba.njit(cache=True)
def _select_free(indptr, indices, fixed):
    n = fixed.shape[0]
    renumber = np.empty(n, dtype=np.int64)
    count = 0
    for i in range(n):
        renumber[i] = count
        if not fixed[i]:
            count += 1
    kept = 0
    for i in range(n):
        if not fixed[i]:
            for position in range(indptr[i], indptr[i + 1]):
                if not fixed[indices[position]]:
                    kept += 1
    new_indptr = np.zeros(count + 1, dtype=indptr.dtype)
    new_indices = np.empty(kept, dtype=indptr.dtype)
    positions = np.empty(kept, dtype=indptr.dtype)
    k = 0
    for i in range(n):
        if fixed[i]:
            continue
        for position in range(indptr[i], indptr[i + 1]):
            j = indices[position]
            if not fixed[j]:
                new_indices[k] = renumber[j]
                positions[k] = position
                k += 1
        new_indptr[renumber[i] + 1] = k
    return new_indptr, new_indices, positions
