"""Prescribed-flux rows built on the corrected gradient (schemes scalar, split, tensor).

Row I becomes ``-(A_I/V_I) n_I^T M_I <grad p>_I = (A_I/V_I) q_I``: the outward
normal flux -(M grad p).n of the corrected gradient, exact for every linear
field, scaled by the particle's boundary area per volume so that the
row has the magnitude of the balance rows around it.
"""

import numba


@numba.njit(cache=True)
def set_gradient_rows(rows, normals, scale, offsets, indices, gradient, gradient_sum, tensor,
                      indptr, pair_position, diagonal_position, data):
    """Overwrite the rows listed in ``rows`` with the flux rows above."""
    d = normals.shape[1]
    for r in range(rows.shape[0]):
        i = rows[r]
        for position in range(indptr[i], indptr[i + 1]):
            data[position] = 0.0
        diagonal = 0.0
        for slot in range(offsets[i], offsets[i + 1]):
            value = 0.0
            for a in range(d):
                for b in range(d):
                    value += normals[i, a] * tensor[i, a, b] * gradient[slot, b]
            data[pair_position[slot]] = -scale[i] * value
            diagonal += scale[i] * value
        data[diagonal_position[i]] = diagonal
