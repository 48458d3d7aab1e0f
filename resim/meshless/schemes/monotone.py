"""Scheme ``monotone``: the conservative face fluxes with a limited gradient correction
(algebraic flux correction, after Kuzmin, Shashkov & Svyatskiy 2009), resim's own.

Each face flux of :mod:`resim.meshless.schemes.conservative` splits into its two-point part
and a correction, ``F_f = tau_f (p_a - p_b) + c_f``, with ``tau_f > 0`` on every face: the
two-point part alone is an M-matrix (monotone, but inconsistent for anisotropic M on a
non-orthogonal cloud), the correction is what makes the flux exact for linear fields. The
monotone scheme uses ``tau_f (p_a - p_b) + alpha_f c_f`` with ``alpha_f`` in [0, 1] from a
Zalesak limiter at the two particles: the corrections entering particle I may not exceed
``q_I (max_J p_J - p_I)`` nor fall below ``q_I (min_J p_J - p_I)`` (J its face neighbours,
``q_I = LIMITER_GAIN sum_f tau_f``). Then every particle's equation reads
``sum_J (tau_IJ + beta_IJ)(p_I - p_J) = V_I g_I`` with ``beta_IJ >= 0``: no particle
without a source is above or below all its neighbours, so the pressure stays within the
extremes of the prescribed values (Dirichlet particles, BHP wells), and positive sources
only raise it (the discrete maximum principle), for any anisotropy and any cloud. The
fluxes stay antisymmetric (one alpha per face): the scheme is conservative. Where no
correction had to be cut (``alpha = 1``) it is the conservative scheme; at a limited face it
is first order. The equations are nonlinear (alpha depends on p): see
:mod:`resim.pressure.limited`.
"""

import numba
import numpy as np

from .conservative import ConservativeScheme

LIMITER_GAIN = 4.0
"""q_I / sum_f tau_f: how far the corrections may move a particle towards its neighbours'
extremes; any positive value keeps the maximum principle, larger ones limit fewer faces."""


class MonotoneScheme(ConservativeScheme):
    """The limited conservative scheme (see the module docstring)."""

    name = "monotone"
    nonlinear = True

    def limited_weights(self, flux_data, tau, pressure, fixed):
        """(alpha (F,), correction (F,)): the limiter of every face at the pressure (N,) [Pa]
        for the flux data of :meth:`flux_parts`; ``fixed`` (N,) marks the particles with a
        prescribed pressure (not limited)."""
        faces = self.faces
        level = pressure - np.median(pressure)
        correction = self.flux_matrix(flux_data) @ level - tau * (level[faces.left] -
                                                                 level[faces.right])
        alpha = np.empty(faces.n_faces)
        _zalesak(faces.left, faces.right, tau, correction, level, fixed, LIMITER_GAIN, alpha)
        return alpha, correction


@numba.njit(cache=True)
def _zalesak(left, right, tau, correction, pressure, fixed, gain, alpha):
    """alpha (F,) of the module docstring; the inflow of a face's correction into its left
    particle is -c_f, into its right particle +c_f."""
    n = pressure.shape[0]
    highest = pressure.copy()
    lowest = pressure.copy()
    weight = np.zeros(n)
    gains = np.zeros(n)
    losses = np.zeros(n)
    for f in range(left.shape[0]):
        a, b = left[f], right[f]
        highest[a] = max(highest[a], pressure[b])
        highest[b] = max(highest[b], pressure[a])
        lowest[a] = min(lowest[a], pressure[b])
        lowest[b] = min(lowest[b], pressure[a])
        weight[a] += tau[f]
        weight[b] += tau[f]
        inflow = -correction[f]
        if inflow > 0.0:
            gains[a] += inflow
            losses[b] -= inflow
        else:
            losses[a] += inflow
            gains[b] -= inflow
    up = np.ones(n)
    down = np.ones(n)
    for i in range(n):
        if fixed[i]:
            continue
        if gains[i] > 0.0:
            up[i] = min(1.0, gain * weight[i] * (highest[i] - pressure[i]) / gains[i])
        if losses[i] < 0.0:
            down[i] = min(1.0, gain * weight[i] * (lowest[i] - pressure[i]) / losses[i])
    for f in range(left.shape[0]):
        a, b = left[f], right[f]
        if -correction[f] > 0.0:
            alpha[f] = min(up[a], down[b])
        else:
            alpha[f] = min(down[a], up[b])
