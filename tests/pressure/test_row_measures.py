"""The one-pass row measures of the degenerate-row check against their numpy twin."""

import numpy as np
import scipy.sparse as sp

from resim.pressure.system import _row_measures


def test_row_measures_match_numpy():
    rng = np.random.default_rng(5)
    dense = rng.normal(size=(30, 30)) * (rng.random((30, 30)) < 0.3) + np.diag(rng.random(30))
    matrix = sp.csr_matrix(dense)
    matrix.sort_indices()
    diagonal_position = np.array([matrix.indptr[i] + np.searchsorted(
        matrix.indices[matrix.indptr[i]:matrix.indptr[i + 1]], i) for i in range(30)])
    magnitude, row_scale, coupling = _row_measures(matrix.indptr, matrix.indices, matrix.data,
                                                   diagonal_position)
    absolute = np.abs(dense)
    assert np.allclose(magnitude, np.abs(np.diag(dense)), rtol=1e-15, atol=0)
    assert np.allclose(row_scale, absolute.sum(axis=1), rtol=1e-14, atol=0)
    assert np.allclose(coupling, absolute.sum(axis=0) - np.abs(np.diag(dense)), rtol=1e-13,
                       atol=1e-15)
