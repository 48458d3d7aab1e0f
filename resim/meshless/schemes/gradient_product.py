"""The divergence of a tensor times the corrected gradient, eqs. (31)-(32).

``L p_I = sum_K c_IK . (M_K <grad p>_K)`` with c_IK = g_IK for neighbours K of I and
c_II = -s_I = -sum_J g_IJ, and ``<grad p>_K = sum_L g_KL (p_L - p_K)``: a product
of two gradient operators, so row I reaches the neighbours of its neighbours.
"""

import numba
import numpy as np


@numba.njit(cache=True)
def add_gradient_product(offsets, indices, gradient, gradient_sum, tensor,
                         indptr, columns, data):
    """Add -L (the product above, for tensor (N, d, d)) to data (nnz,) of a two-ring pattern."""
    n, d = gradient_sum.shape
    slot_of = np.full(n, -1, dtype=np.int64)
    w = np.empty(d)
    c = np.empty(d)
    for i in range(n):
        for position in range(indptr[i], indptr[i + 1]):
            slot_of[columns[position]] = position
        for step in range(offsets[i], offsets[i + 1] + 1):
            if step == offsets[i + 1]:
                k = i
                for a in range(d):
                    c[a] = -gradient_sum[i, a]
            else:
                k = indices[step]
                for a in range(d):
                    c[a] = gradient[step, a]
            for a in range(d):
                value = 0.0
                for b in range(d):
                    value += tensor[k, a, b] * c[b]
                w[a] = value
            total = 0.0
            for slot in range(offsets[k], offsets[k + 1]):
                value = 0.0
                for a in range(d):
                    value += w[a] * gradient[slot, a]
                data[slot_of[indices[slot]]] -= value
                total += value
            data[slot_of[k]] += total
        for position in range(indptr[i], indptr[i + 1]):
            slot_of[columns[position]] = -1
