"""The reduction to the free unknowns: a system without prescribed pressures is its own
matrix (no copy), as the selection of every particle gives it bit for bit, and a selection
on an int32 pattern is the selection on the int64 one."""

import numpy as np
import scipy.sparse as sp

from resim import perturbed_lattice
from resim.meshless import sparsity
from resim.pressure.boundary import Dirichlet
from resim.pressure.system import PressureSystem, _select_free

TENSOR = np.array([[3.0, 0.5], [0.5, 2.0]])


def cloud():
    return perturbed_lattice([0, 0], [1, 1], 1 / 12, 0.3, seed=4)


def test_a_system_without_fixed_particles_reduces_to_its_matrix_itself():
    system = PressureSystem(cloud(), "conservative")
    n = system.n_particles
    sink = np.zeros(n)
    sink[7] = 2.0                   # an implicit sink fixes the level: no bordering
    matrix = system.full_matrix(np.broadcast_to(TENSOR, (n, 2, 2)), sink)
    source = np.random.default_rng(2).normal(size=n)
    reduced, rhs = system.reduced_from(matrix, source, has_sink=True)
    assert np.shares_memory(reduced.data, matrix.data)
    indptr, indices, positions = _select_free(system.scheme.indptr, system.scheme.indices,
                                              np.zeros(n, dtype=bool))
    selected = sp.csr_matrix((matrix.data[positions], indices, indptr), shape=(n, n))
    assert np.array_equal(reduced.data, selected.data)
    assert np.array_equal(reduced.indices, selected.indices)
    assert np.array_equal(reduced.indptr, selected.indptr)
    assert np.array_equal(rhs, system.full_rhs(source) - matrix @ system.dirichlet.values)


def test_the_selection_on_an_int32_pattern_is_the_int64_one(monkeypatch):
    points = cloud()
    fixed = points.boundary_mask
    dirichlet = Dirichlet(fixed, np.where(fixed, 1.0, 0.0))
    narrow = PressureSystem(points, "conservative", dirichlet)
    with monkeypatch.context() as patch:
        patch.setattr(sparsity, "INT32_LIMIT", -1)
        wide_points = cloud()
        wide = PressureSystem(wide_points, "conservative",
                              Dirichlet(fixed, np.where(fixed, 1.0, 0.0)))
    assert narrow.scheme.indices.dtype == np.int32 and wide.scheme.indices.dtype == np.int64
    for mine, theirs in zip(narrow._selection, wide._selection):
        assert mine.dtype == np.int32 and theirs.dtype == np.int64
        assert np.array_equal(mine, theirs)
    n = points.n_particles
    tensor = np.broadcast_to(TENSOR, (n, 2, 2))
    source = np.ones(n)
    narrow_matrix, narrow_rhs = narrow.reduced(tensor, source)
    wide_matrix, wide_rhs = wide.reduced(tensor, source)
    assert np.array_equal(narrow_rhs, wide_rhs)
    assert np.array_equal(narrow_matrix.data, wide_matrix.data)
    assert np.array_equal(narrow_matrix.indices, wide_matrix.indices)

