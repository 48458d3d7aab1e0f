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
    if m_i >= m_j:  # m_i m_j / (m_i + m_j) without overflow
        return m_j / (1.0 + m_j / m_i)
    return m_i / (1.0 + m_i / m_j)


@numba.njit(cache=True)
def normalised_inverses(tensor):
    """(scales (N,), inverses (N, d, d)): s_I = tr M_I and (M_I / s_I)^-1, overflow-free."""
    n, d = tensor.shape[0], tensor.shape[1]
    scales = np.empty(n)
    inverses = np.empty((n, d, d))
    work = np.empty((d, d))
    for i in range(n):
        trace = 0.0
        for a in range(d):
            trace += tensor[i, a, a]
        scales[i] = trace
        for a in range(d):
            for b in range(d):
                work[a, b] = tensor[i, a, b] / trace
        symmetric_inverse_small(work, inverses[i])
    return scales, inverses


@numba.njit(cache=True)
def tensor_pair_mean(tensor, scales, inverses, interface, i, j, out):
    """Matrix harmonic mean 2 (M_I^-1 + M_J^-1)^-1 of particles i, j into ``out`` (d, d).

    scales, inverses from :func:`normalised_inverses`: with s = max(s_I, s_J) the mean
    is 2 s (N_I s/s_I + N_J s/s_J)^-1, N = (M/s)^-1, free of overflow. Equals M for
    M_I = M_J. Whole arrays and indices are passed (no views) to keep the pair loop cheap.
    """
    d = tensor.shape[1]
    if interface[i] or interface[j]:
        wi = 0.0 if not interface[j] else (1.0 if not interface[i] else 0.5)
        for a in range(d):
            for b in range(d):
                out[a, b] = wi * tensor[i, a, b] + (1.0 - wi) * tensor[j, a, b]
        return
    scale = max(scales[i], scales[j])
    ri = scale / scales[i]
    rj = scale / scales[j]
    if d == 1:
        out[0, 0] = 2.0 * scale / (inverses[i, 0, 0] * ri + inverses[j, 0, 0] * rj)
        return
    if d == 2:
        s00 = inverses[i, 0, 0] * ri + inverses[j, 0, 0] * rj
        s01 = inverses[i, 0, 1] * ri + inverses[j, 0, 1] * rj
        s11 = inverses[i, 1, 1] * ri + inverses[j, 1, 1] * rj
        factor = 2.0 * scale / (s00 * s11 - s01 * s01)
        out[0, 0] = factor * s11
        out[1, 1] = factor * s00
        out[0, 1] = -factor * s01
        out[1, 0] = -factor * s01
        return
    work = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            work[a, b] = inverses[i, a, b] * ri + inverses[j, a, b] * rj
    symmetric_inverse_small(work, out)
    for a in range(3):
        for b in range(3):
            out[a, b] *= 2.0 * scale
