"""The Buckley-Leverett solution of 1D water flooding, for verifying the two-phase transport.

Water is injected at sw = 1 - sor into a medium at a uniform initial saturation; the solution
is given in the similarity variable xi = x phi / (u_t t) [-] (:func:`welge_tangent`,
:func:`buckley_leverett_profile`).
"""

import numpy as np
from scipy.optimize import brentq

from ..fluids.mobility import N_SAMPLES, fractional_flow, fractional_flow_derivative

_BISECTION_STEPS = 60


def welge_tangent(relperm, mu_w, mu_o, s_initial):
    """Shock (front) water saturation S* [-] for water injected into a medium at ``s_initial``.

    S* maximises the chord slope (f_w(S) - f_w(s_initial)) / (S - s_initial) over
    (s_initial, 1 - sor]; at an interior maximum the chord is tangent to f_w (Welge):
    f_w'(S*) = (f_w(S*) - f_w(s_initial)) / (S* - s_initial). Returns ``s_initial`` when f_w is
    concave there (no shock) and 1 - sor when the chord keeps steepening up to it.
    """
    s_max = _check_initial_saturation(relperm, s_initial)
    grid = np.linspace(s_initial, s_max, N_SAMPLES)
    f_initial = float(fractional_flow(relperm, s_initial, mu_w, mu_o))
    chords = (fractional_flow(relperm, grid[1:], mu_w, mu_o) - f_initial) / (grid[1:] - s_initial)
    best = int(np.argmax(chords)) + 1
    return _refine_tangent(relperm, mu_w, mu_o, s_initial, f_initial, grid, best)


def _refine_tangent(relperm, mu_w, mu_o, s_initial, f_initial, grid, best):
    """Root of the tangency condition near grid point ``best`` (see :func:`welge_tangent`)."""
    def excess(s):  # > 0 while the chord from s_initial still steepens
        f, df = (float(g(relperm, s, mu_w, mu_o))
                 for g in (fractional_flow, fractional_flow_derivative))
        return df * (s - s_initial) - (f - f_initial)

    low = grid[best - 1] if best > 1 else s_initial + 1e-9 * (grid[-1] - s_initial)
    high = grid[min(best + 1, grid.size - 1)]
    low_excess, high_excess = excess(low), excess(high)
    if low_excess > 0 >= high_excess:
        return float(brentq(excess, low, high, xtol=1e-15, rtol=4 * np.finfo(float).eps))
    if high_excess > 0:  # the chord steepens up to the injected saturation
        return float(high)
    return float(s_initial) if best == 1 else float(grid[best])


def buckley_leverett_profile(relperm, mu_w, mu_o, s_initial, x_over_t):
    """Water saturation (K,) [-] of the Buckley-Leverett solution at similarity values (K,).

    ``x_over_t`` is the dimensionless similarity variable xi = x phi / (u_t t) (distance over
    the injected pore volumes per unit length). Water at sw = 1 - sor is injected at x = 0 into
    a medium at ``s_initial``. The entropy solution follows the upper concave envelope of f_w
    on [s_initial, 1 - sor]: S(xi) = argmax_S (f_w(S) - xi S), i.e. xi = f_w'(S) on the
    rarefaction, a shock from S* (:func:`welge_tangent`) to ``s_initial`` at
    xi = (f_w(S*) - f_w(s_initial)) / (S* - s_initial), ``s_initial`` ahead of it, and
    1 - sor for xi <= f_w'(1 - sor). The leading shock and the rarefaction are resolved to
    round-off; any further shocks (curves with several inflections) to 1 / N_SAMPLES.
    """
    s_max = _check_initial_saturation(relperm, s_initial)
    xi = np.asarray(x_over_t, dtype=float)
    grid = np.linspace(s_initial, s_max, N_SAMPLES)
    hull = _upper_hull(grid, fractional_flow(relperm, grid, mu_w, mu_o))
    saturation = _legendre_argmax(grid[hull], fractional_flow(relperm, grid[hull], mu_w, mu_o),
                                  xi.ravel())
    saturation = _polish_rarefaction(relperm, mu_w, mu_o, grid, saturation, xi.ravel())
    saturation = _place_front(relperm, mu_w, mu_o, s_initial, saturation, xi.ravel())
    return saturation.reshape(xi.shape)


def _check_initial_saturation(relperm, s_initial):
    s_max = 1.0 - relperm.sor
    if not (np.isfinite(s_initial) and 0 <= s_initial < s_max):
        raise ValueError(f"s_initial must be in [0, 1 - sor) = [0, {s_max!r}); got {s_initial!r}")
    return s_max


def _upper_hull(s, f):
    """Indices of the vertices of the upper concave hull of points (s, f), s increasing."""
    hull = []
    for i in range(s.size):
        while len(hull) >= 2 and _cross(s, f, hull[-2], hull[-1], i) >= 0:
            hull.pop()
        hull.append(i)
    return np.array(hull)


def _cross(s, f, a, b, c):
    """> 0 when b lies below the chord from a to c."""
    return (s[b] - s[a]) * (f[c] - f[a]) - (f[b] - f[a]) * (s[c] - s[a])


def _legendre_argmax(s_vertices, f_vertices, xi):
    """S (K,) maximising f(S) - xi S over the concave hull vertices, for each xi (K,).

    The hull's segment slopes decrease, so the maximiser is the vertex after the last
    segment steeper than xi.
    """
    slopes = np.diff(f_vertices) / np.diff(s_vertices)
    steeper = np.searchsorted(-slopes, -xi, side="left")
    return s_vertices[steeper]


def _polish_rarefaction(relperm, mu_w, mu_o, grid, saturation, xi):
    """Solve f_w'(S) = xi by bisection where it is bracketed by the grid neighbours of S."""
    step = grid[1] - grid[0]
    low = np.maximum(saturation - step, grid[0])
    high = np.minimum(saturation + step, grid[-1])
    speed = lambda s: fractional_flow_derivative(relperm, s, mu_w, mu_o)  # noqa: E731
    bracketed = (speed(low) >= xi) & (speed(high) <= xi)
    low, high, target = low[bracketed], high[bracketed], xi[bracketed]
    for _ in range(_BISECTION_STEPS):
        middle = 0.5 * (low + high)
        faster = speed(middle) >= target
        low, high = np.where(faster, middle, low), np.where(faster, high, middle)
    polished = saturation.copy()
    polished[bracketed] = 0.5 * (low + high)
    return polished


def _place_front(relperm, mu_w, mu_o, s_initial, saturation, xi):
    """Put the leading shock exactly at the Welge speed, with S >= S* behind it."""
    front = welge_tangent(relperm, mu_w, mu_o, s_initial)
    if front == s_initial:
        return saturation
    f_front, f_initial = fractional_flow(relperm, np.array([front, s_initial]), mu_w, mu_o)
    shock_speed = (f_front - f_initial) / (front - s_initial)
    behind = xi <= shock_speed
    return np.where(behind, np.maximum(saturation, front), s_initial)
