"""Pair mobilities for discontinuous fields (eqs. (24), (30)), as numba kernels.

A particle tagged ``interface`` sits on a material interface: every segment from
it to a neighbour lies in the neighbour's material, so the pair takes the
neighbour's mobility; two interface particles take the average of theirs.
"""

import numba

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
def tensor_pair_mean(m_i, m_j, inverse_i, inverse_j, interface_i, interface_j, work, out):
    """Matrix harmonic mean 2 (M_I^-1 + M_J^-1)^-1 into ``out`` (d, d); equals M for M_I = M_J.

    inverse_i, inverse_j are M_I^-1, M_J^-1; work is a (d, d) scratch array.
    """
    if interface_i and not interface_j:
        out[:, :] = m_j
        return
    if interface_j and not interface_i:
        out[:, :] = m_i
        return
    if interface_i and interface_j:
        out[:, :] = 0.5 * (m_i + m_j)
        return
    d = m_i.shape[0]
    for a in range(d):
        for b in range(d):
            work[a, b] = inverse_i[a, b] + inverse_j[a, b]
    symmetric_inverse_small(work, out)
    for a in range(d):
        for b in range(d):
            out[a, b] *= 2.0
