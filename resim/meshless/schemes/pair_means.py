"""Pair coefficients for discontinuous fields (eqs. (24), (30)), as numba kernels.

A particle tagged ``interface`` sits on a material interface: every segment from
it to a neighbour lies in the neighbour's material, so the pair takes the
neighbour's coefficient; two interface particles take the average of theirs.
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
        normalised_inverse(tensor, i, scales, inverses, work)
    return scales, inverses


@numba.njit(cache=True)
def normalised_inverse(tensor, i, scales, inverses, work):
    """scales[i] and inverses[i] of :func:`normalised_inverses` for particle i (work (d, d))."""
    d = tensor.shape[1]
    trace = 0.0
    for a in range(d):
        trace += tensor[i, a, a]
    scales[i] = trace
    for a in range(d):
        for b in range(d):
            work[a, b] = tensor[i, a, b] / trace
    symmetric_inverse_small(work, inverses[i])


SMOOTH_CONTRAST = 2.0
"""Pair contrast up to which the pair tensor is the arithmetic mean (smooth fields)."""

JUMP_CONTRAST = 4.0
"""Pair contrast from which the pair tensor is the harmonic mean (jumps)."""


@numba.njit(cache=True)
def pair_contrast(tensor, scales, inverses, i, j):
    """max(tr(M_I^-1 M_J), tr(M_J^-1 M_I)) / d >= 1, equal to 1 only for M_I = M_J."""
    d = tensor.shape[1]
    forward = 0.0
    backward = 0.0
    for a in range(d):
        for b in range(d):
            forward += inverses[i, a, b] * tensor[j, b, a]
            backward += inverses[j, a, b] * tensor[i, b, a]
    return max(forward / scales[i], backward / scales[j]) / d


@numba.njit(cache=True)
def tensor_pair_mean(tensor, scales, inverses, interface, i, j, out):
    """Pair tensor of particles i, j into ``out`` (d, d): arithmetic for smooth fields,
    harmonic 2 (M_I^-1 + M_J^-1)^-1 across jumps.

    The arithmetic mean makes the transmissibilities exact for linear fields in a
    linearly varying M; the harmonic mean is what keeps the flux continuous across a
    jump. The pair contrast c (:func:`pair_contrast`) chooses: arithmetic for
    c <= SMOOTH_CONTRAST, harmonic for c >= JUMP_CONTRAST, blended linearly in ln c
    between. scales, inverses from :func:`normalised_inverses`: the harmonic mean is
    2 s (N_I s/s_I + N_J s/s_J)^-1 with s = max(s_I, s_J), free of overflow. Whole
    arrays and indices are passed (no views) to keep the pair loop cheap.
    """
    d = tensor.shape[1]
    if interface[i] or interface[j]:
        wi = 0.0 if not interface[j] else (1.0 if not interface[i] else 0.5)
        for a in range(d):
            for b in range(d):
                out[a, b] = wi * tensor[i, a, b] + (1.0 - wi) * tensor[j, a, b]
        return
    contrast = pair_contrast(tensor, scales, inverses, i, j)
    if contrast <= SMOOTH_CONTRAST:
        for a in range(d):
            for b in range(d):
                out[a, b] = 0.5 * (tensor[i, a, b] + tensor[j, a, b])
        return
    _harmonic_mean(scales, inverses, i, j, out)
    if contrast < JUMP_CONTRAST:
        weight = np.log(contrast / SMOOTH_CONTRAST) / np.log(JUMP_CONTRAST / SMOOTH_CONTRAST)
        for a in range(d):
            for b in range(d):
                out[a, b] = weight * out[a, b] + (1.0 - weight) * 0.5 * (tensor[i, a, b] + tensor[j, a, b])


@numba.njit(cache=True)
def _harmonic_mean(scales, inverses, i, j, out):
    d = inverses.shape[1]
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


@numba.njit(cache=True)
def weighted_pair_mean(tensor, scales, inverses, interface, i, j, t, out):
    """Pair tensor of particles i, j for a face at fraction t (0 < t < 1) of the segment from
    i to j into ``out`` (d, d): :func:`tensor_pair_mean` with the face off the midpoint (a
    grid's faces). Arithmetic ``(1 - t) M_I + t M_J`` (M where the face cuts the segment,
    for a linear M), harmonic ``(t M_I^-1 + (1 - t) M_J^-1)^-1`` (the series of the two
    half-segments, the two-point flux's sum of half-transmissibilities), blended by the pair
    contrast alike; t = 1/2 gives :func:`tensor_pair_mean`'s values."""
    d = tensor.shape[1]
    if interface[i] or interface[j]:
        tensor_pair_mean(tensor, scales, inverses, interface, i, j, out)
        return
    contrast = pair_contrast(tensor, scales, inverses, i, j)
    if contrast <= SMOOTH_CONTRAST:
        for a in range(d):
            for b in range(d):
                out[a, b] = (1.0 - t) * tensor[i, a, b] + t * tensor[j, a, b]
        return
    scale = max(scales[i], scales[j])
    ri = t * scale / scales[i]
    rj = (1.0 - t) * scale / scales[j]
    work = np.empty((d, d))
    for a in range(d):
        for b in range(d):
            work[a, b] = inverses[i, a, b] * ri + inverses[j, a, b] * rj
    symmetric_inverse_small(work, out)
    for a in range(d):
        for b in range(d):
            out[a, b] *= scale
    if contrast < JUMP_CONTRAST:
        weight = np.log(contrast / SMOOTH_CONTRAST) / np.log(JUMP_CONTRAST / SMOOTH_CONTRAST)
        for a in range(d):
            for b in range(d):
                out[a, b] = weight * out[a, b] + (1.0 - weight) * \
                    ((1.0 - t) * tensor[i, a, b] + t * tensor[j, a, b])


@numba.njit(cache=True)
def face_pair_mean(tensor, scales, inverses, interface, i, j, fractions, f, out):
    """The pair tensor of face f between particles i and j: :func:`tensor_pair_mean` when
    ``fractions`` is empty (Voronoi faces, midway), else :func:`weighted_pair_mean` at
    ``fractions[f]``."""
    if fractions.shape[0] == 0:
        tensor_pair_mean(tensor, scales, inverses, interface, i, j, out)
    else:
        weighted_pair_mean(tensor, scales, inverses, interface, i, j, fractions[f], out)
