"""Pair mobilities for discontinuous fields (eqs. (24), (30)), as numba kernels.

A particle tagged ``interface`` sits on a material interface: every segment from
it to a neighbour lies in the neighbour's material, so the pair takes the
neighbour's mobility; two interface particles take the average of theirs.
"""

import numba
import numpy as np

from ..small_linalg import symmetric_inverse_small


@numba.njit(cache=True)
def scalar_pair_mean(m_i, m_j, interface_i, interface_j):
    """m_eff of eq. (24): m_I m_J / (m_I + m_J); equals m/2 for m_I = m_J = m."""
    if interface_i and not interface_j:
        return 0.5 * m_j
    if interface_j and not interface_i:
        return 0.5 * m_i
    if interface_i and interface_j:
        return 0.25 * (m_i + m_j)
    return m_i * m_j / (m_i + m_j)


@numba.njit(cache=True)
def tensor_pair_mean(tensor, inverse, interface, i, j, out):
    """Matrix harmonic mean 2 (M_I^-1 + M_J^-1)^-1 of particles i, j into ``out`` (d, d).

    tensor, inverse (N, d, d) hold M and M^-1; equals M for M_I = M_J. Whole
    arrays and indices are passed (no views) to keep the pair loop cheap.
    """
    d = tensor.shape[1]
    if interface[i] or interface[j]:
        wi = 0.0 if not interface[j] else (1.0 if not interface[i] else 0.5)
        for a in range(d):
            for b in range(d):
                out[a, b] = wi * tensor[i, a, b] + (1.0 - wi) * tensor[j, a, b]
        return
    if d == 1:
        out[0, 0] = 2.0 / (inverse[i, 0, 0] + inverse[j, 0, 0])
        return
    if d == 2:
        s00 = inverse[i, 0, 0] + inverse[j, 0, 0]
        s01 = inverse[i, 0, 1] + inverse[j, 0, 1]
        s11 = inverse[i, 1, 1] + inverse[j, 1, 1]
        scale = 2.0 / (s00 * s11 - s01 * s01)
        out[0, 0] = scale * s11
        out[1, 1] = scale * s00
        out[0, 1] = -scale * s01
        out[1, 0] = -scale * s01
        return
    work = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            work[a, b] = inverse[i, a, b] + inverse[j, a, b]
    symmetric_inverse_small(work, out)
    for a in range(3):
        for b in range(3):
            out[a, b] *= 2.0
