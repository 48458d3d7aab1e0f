"""The AMG V-cycle and the Krylov method of the reused pressure solves.

:class:`AMGHierarchy` keeps a classical (Ruge-Stueben) structure built by pyamg and refreshes
its Galerkin operators for every new matrix of the same pattern with a compiled product on
the patterns found at the build; :func:`right_gmres` is right-preconditioned GMRES, whose
residual estimate is the true residual, so that a budget of iterations is a budget and the
tolerance is met as asked. Used by :mod:`resim.pressure.linear_solvers`.
"""

import math

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

ROUND_OFF_ENTRY = 1e-13
"""Entries below this fraction of their row's |diagonal| at a build are round-off (cancelled
stencil terms): the AMG structure leaves them out (the Krylov method does not)."""


class AMGHierarchy:
    """A classical (Ruge-Stueben) AMG V-cycle whose operators can be refreshed.

    The structure (C/F splittings, interpolations P and restrictions R = P^T, kept as the
    transposed view of P) is pyamg's,
    built once for a matrix; :meth:`refresh` recomputes only the Galerkin operators
    R A P of a new matrix on the same pattern and the coarsest LU (a fifth of a build),
    which on a time loop's slowly changing mobility converges as fast as a new build.
    One cycle: a symmetric Gauss-Seidel sweep before and after the coarse correction on
    every level, a direct solve on the coarsest (as pyamg's V-cycle).
    """

    def __init__(self, matrix):
        import pyamg

        matrix = sp.csr_matrix(matrix)
        self.pattern = (_unchangeable(matrix.indptr), _unchangeable(matrix.indices))
        index_type = matrix.indices.dtype          # scipy's: int32 unless it needs more
        rows = np.repeat(np.arange(matrix.shape[0], dtype=index_type), np.diff(matrix.indptr))
        nonzero = np.abs(matrix.data) > ROUND_OFF_ENTRY * np.abs(matrix.diagonal())[rows]
        del rows
        self._kept = np.flatnonzero(nonzero).astype(index_type)
        counts = np.add.reduceat(nonzero, matrix.indptr[:-1]) if matrix.shape[0] else []
        self._kept_indptr = np.concatenate([[0], np.cumsum(counts)]).astype(index_type)
        self._shape = matrix.shape
        fine = self.compress(matrix)
        built = pyamg.ruge_stuben_solver(fine, max_coarse=1000, coarse_solver="splu")
        # R = P^T (pyamg's classical R): its CSC view of P's arrays, no values of its own
        self.transfers = [(level.P.tocsr(), level.P.tocsr().T) for level in built.levels[:-1]]
        coarse = _ones(fine)
        del built, fine          # pyamg's coarse operators: the refresh below computes its own
        self._patterns = []      # (A P, R A P) of every level, structural
        for interpolation, restriction in self.transfers:
            left = _structural_product(coarse, _ones(interpolation))
            product = _structural_product(_ones(restriction.tocsr()), _ones_of(left))
            self._patterns.append((left, product))
            coarse = _ones_of(product)
        del coarse
        self.refresh(matrix)

    @property
    def shape(self):
        return self._shape

    def fits(self, matrix):
        """True if ``matrix`` (CSR) has the shape and pattern of the build."""
        indptr, indices = self.pattern
        return matrix.shape == self.shape and np.array_equal(matrix.indptr, indptr) and \
            np.array_equal(matrix.indices, indices)

    def compress(self, matrix):
        """``matrix`` (CSR, :meth:`fits`) on the entries that were not round-off at the build
        (a lattice's conservative stencil has 5 of its 13 entries; its others are 1e-17 of
        the diagonal): what the coarse grids and smoothers see."""
        indices = self.pattern[1][self._kept]
        return sp.csr_matrix((matrix.data[self._kept], indices, self._kept_indptr),
                             shape=matrix.shape)

    def refresh(self, matrix):
        """Galerkin operators R A P of ``matrix`` (:meth:`fits`) on the kept coarse grids,
        values only (a compiled kernel on the patterns found at the build), and the
        coarsest LU. The operators of the last matrix are let go first (a refresh that fails
        leaves none: the next :meth:`refresh` makes them)."""
        self.operators = self._coarse = None
        operators = [self.compress(matrix)]
        for (interpolation, restriction), (left, product) in zip(self.transfers,
                                                                 self._patterns):
            operators.append(_transposed_product(
                interpolation, _product(operators[-1], interpolation, left), product))
        self.operators = operators
        self._coarse = spla.splu(operators[-1].tocsc())

    def cycle(self, rhs):
        """One V-cycle from zero for ``rhs`` (n,): the preconditioner's application."""
        return self._cycle(0, np.asarray(rhs, dtype=float).ravel())

    def _cycle(self, level, rhs):
        if level == len(self.transfers):
            return self._coarse.solve(rhs)
        matrix = self.operators[level]
        interpolation, restriction = self.transfers[level]
        x = np.zeros_like(rhs)
        _gauss_seidel(matrix, x, rhs)
        x += interpolation @ self._cycle(level + 1, restriction @ (rhs - matrix @ x))
        _gauss_seidel(matrix, x, rhs)
        return x

    def preconditioner(self):
        """The V-cycle as a LinearOperator."""
        return spla.LinearOperator(self.shape, self.cycle)


def _unchangeable(array):
    """``array`` itself when it cannot change (neither it nor the array whose memory it
    views is writeable: a scheme's pattern, which all its matrices share), else a copy."""
    owner = array
    while isinstance(owner.base, np.ndarray):
        owner = owner.base
    return array if not (array.flags.writeable or owner.flags.writeable) else array.copy()


def _gauss_seidel(matrix, x, rhs):
    """A forward then a backward Gauss-Seidel sweep on x (n,) in place."""
    from pyamg import amg_core

    n = x.size
    amg_core.gauss_seidel(matrix.indptr, matrix.indices, matrix.data, x, rhs, 0, n, 1)
    amg_core.gauss_seidel(matrix.indptr, matrix.indices, matrix.data, x, rhs, n - 1, -1, -1)


def _ones(matrix):
    """The matrix's pattern with every value 1 (a structural product cannot cancel)."""
    return sp.csr_matrix((np.ones(matrix.indices.size), matrix.indices, matrix.indptr),
                         shape=matrix.shape)


def _ones_of(pattern):
    """The matrix of ones on a pattern (indptr, indices, shape)."""
    indptr, indices, shape = pattern
    return sp.csr_matrix((np.ones(indices.size), indices, indptr), shape=shape)


def _structural_product(left, right):
    """The pattern of left @ right for two matrices of ones, every structural entry, sorted
    (the values count paths, so nothing cancels): (indptr, indices, shape), no values kept."""
    product = (left @ right).tocsr()
    product.sort_indices()
    return product.indptr, product.indices, product.shape


def _product(left, right, pattern):
    """left @ right (CSR) on a pattern of :func:`_structural_product`."""
    indptr, indices, shape = pattern
    data = np.zeros(indices.size)
    _product_values(left.indptr, left.indices, left.data, right.indptr, right.indices,
                    right.data, indptr, indices, data)
    return sp.csr_matrix((data, indices, indptr), shape=shape)


def _transposed_product(left, right, pattern):
    """left^T @ right (CSR, left and right CSR with as many rows) on a pattern of
    :func:`_structural_product`: R A P with R = P^T from P itself, each value summed in the
    order of ``_product(left^T as CSR, right)``, bit for bit."""
    indptr, indices, shape = pattern
    data = np.zeros(indices.size)
    _transposed_product_values(left.indptr, left.indices, left.data, right.indptr,
                               right.indices, right.data, indptr, indices, data)
    return sp.csr_matrix((data, indices, indptr), shape=shape)


@numba.njit(cache=True)
def _transposed_product_values(a_indptr, a_indices, a_data, b_indptr, b_indices, b_data,
                               c_indptr, c_indices, c_data):
    """Values of C = A^T B into C's pattern (sorted rows holding every structural entry):
    row by row of A and B (ascending, as the rows of A^T hold them), each entry's position
    in C's row found by bisection."""
    for i in range(a_indptr.shape[0] - 1):
        for p in range(a_indptr[i], a_indptr[i + 1]):
            row, value = a_indices[p], a_data[p]
            start, stop = c_indptr[row], c_indptr[row + 1]
            for q in range(b_indptr[i], b_indptr[i + 1]):
                k = start + np.searchsorted(c_indices[start:stop], b_indices[q])
                c_data[k] += value * b_data[q]


@numba.njit(cache=True)
def _product_values(a_indptr, a_indices, a_data, b_indptr, b_indices, b_data, c_indptr,
                    c_indices, c_data):
    """Values of C = A B into C's pattern (which holds every structural entry)."""
    width = 0
    for k in range(c_indices.shape[0]):
        width = max(width, c_indices[k] + 1)
    for k in range(b_indices.shape[0]):
        width = max(width, b_indices[k] + 1)
    slot = np.full(width, -1, dtype=np.int64)
    for i in range(c_indptr.shape[0] - 1):
        for k in range(c_indptr[i], c_indptr[i + 1]):
            slot[c_indices[k]] = k
        for p in range(a_indptr[i], a_indptr[i + 1]):
            row, value = a_indices[p], a_data[p]
            for q in range(b_indptr[row], b_indptr[row + 1]):
                c_data[slot[b_indices[q]]] += value * b_data[q]
        for k in range(c_indptr[i], c_indptr[i + 1]):
            slot[c_indices[k]] = -1


def right_gmres(matrix, rhs, preconditioner, x0, tolerance, max_iterations, restart=50):
    """(x, iterations): GMRES with right preconditioning, x = x0 + M (V y), so its residual
    estimate is the true residual |rhs - A x| and it stops at ``tolerance`` (absolute) or
    after ``max_iterations``. The Krylov basis grows one vector per iteration (nothing is
    allocated for iterations not taken); ``preconditioner(v)`` applies M."""
    x = np.zeros_like(rhs) if x0 is None else np.array(x0, dtype=float, copy=True)
    residual = rhs - matrix @ x if x0 is not None else rhs.copy()
    beta = float(np.linalg.norm(residual))
    iterations = 0
    while beta > tolerance and iterations < max_iterations:
        size = min(restart, max_iterations - iterations)
        basis = [residual / beta]
        hessenberg = np.zeros((size + 1, size))
        rotations = np.zeros((size, 2))
        g = np.zeros(size + 1)
        g[0] = beta
        for j in range(size):
            w = matrix @ preconditioner(basis[j])
            for k, vector in enumerate(basis):       # modified Gram-Schmidt
                hessenberg[k, j] = vector @ w
                w -= hessenberg[k, j] * vector
            hessenberg[j + 1, j] = np.linalg.norm(w)
            for k in range(j):
                c, s = rotations[k]
                upper, lower = hessenberg[k, j], hessenberg[k + 1, j]
                hessenberg[k, j], hessenberg[k + 1, j] = c * upper + s * lower, c * lower - s * upper
            radius = math.hypot(hessenberg[j, j], hessenberg[j + 1, j])
            c, s = (1.0, 0.0) if radius == 0 else \
                (hessenberg[j, j] / radius, hessenberg[j + 1, j] / radius)
            rotations[j] = c, s
            hessenberg[j, j], hessenberg[j + 1, j] = radius, 0.0
            g[j], g[j + 1] = c * g[j], -s * g[j]
            iterations += 1
            if abs(g[j + 1]) <= tolerance or hessenberg[j, j] == 0 or j == size - 1:
                break
            basis.append(w / np.linalg.norm(w))
        k = j + 1
        y = _upper_solve(hessenberg[:k, :k], g[:k])
        combination = np.zeros_like(rhs)
        for weight, vector in zip(y, basis):
            combination += weight * vector
        x += preconditioner(combination)
        residual = rhs - matrix @ x
        beta = float(np.linalg.norm(residual))
        if hessenberg[j, j] == 0:
            break
    return x, iterations


def _upper_solve(upper, values):
    """y (k,) with upper (k, k) y = values (k,), a zero pivot taking a zero."""
    y = np.zeros(values.size)
    for i in range(values.size - 1, -1, -1):
        if upper[i, i] != 0:
            y[i] = (values[i] - upper[i, i + 1:] @ y[i + 1:]) / upper[i, i]
    return y
