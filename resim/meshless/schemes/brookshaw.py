"""The corrected Brookshaw operator of eq. (25) (and its spherical use, eq. (29)).

For a scalar coefficient m (N,) it adds to ``data`` the values of ``-L`` with::

    L p_I = 4 tau_I sum_J omega_IJ m_eff,IJ (p_J - p_I)
            - 2 tau_I m_I (sum_J g_IJ (p_J - p_I)) . N_I

tau_I = tr(A_I^-1)/n, omega_IJ = V_J F_IJ, g_IJ the corrected gradient weights and
N_I = sum_J V_J grad W_IJ (see :mod:`resim.meshless.pair_geometry`).
"""

import numba

from .pair_means import scalar_pair_mean


@numba.njit(cache=True)
def add_brookshaw(offsets, indices, brookshaw, gradient, kernel_sum, trace_factor,
                  coefficient, interface, pair_position, diagonal_position, data):
    """Add -L of eq. (25) to data (nnz,) for the scalar coefficient (N,)."""
    n, d = kernel_sum.shape
    for i in range(n):
        diagonal = 0.0
        for slot in range(offsets[i], offsets[i + 1]):
            j = indices[slot]
            mean = scalar_pair_mean(coefficient[i], coefficient[j], interface[i], interface[j])
            projection = 0.0
            for a in range(d):
                projection += gradient[slot, a] * kernel_sum[i, a]
            weight = trace_factor[i] * (4.0 * brookshaw[slot] * mean - 2.0 * coefficient[i] * projection)
            data[pair_position[slot]] -= weight
            diagonal += weight
        data[diagonal_position[i]] += diagonal
