"""Relative permeability models, phase mobilities, fractional flow and Buckley-Leverett.

Phases are the named constants :data:`WATER` and :data:`OIL`. Saturation means the water
saturation ``sw`` [-] throughout; oil saturation is ``1 - sw``.

A relative permeability model is a data object with

=========================  ==============================================================
member                     meaning
=========================  ==============================================================
``swc``                    connate water saturation [-]: krw = 0 for sw <= swc
``sor``                    residual oil saturation [-]: kro = 0 for sw >= 1 - sor
``water(sw)``              krw (N,) [-] at water saturations sw (N,)
``oil(sw)``                kro (N,) [-]
``water_derivative(sw)``   d krw / d sw (N,) [-]
``oil_derivative(sw)``     d kro / d sw (N,) [-]
=========================  ==============================================================

Two models ship: :class:`CoreyRelPerm` (power laws) and :class:`TableRelPerm` (piecewise
linear tables). Outside [swc, 1 - sor] the curves are constant (their end-point values) and
their derivatives zero: that is the curve definition, saturations themselves are never
clipped here. Viscosities are in Pa s, so mobilities are in 1 / (Pa s).

The Buckley-Leverett solution (:func:`welge_tangent`, :func:`buckley_leverett_profile`) is for
water injected at sw = 1 - sor into a medium at a uniform initial saturation, in the
similarity variable xi = x phi / (u_t t) [-].
"""

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from scipy.optimize import brentq, minimize_scalar


class Phase(IntEnum):
    """The two fluid phases; usable as array indices."""

    WATER = 0
    OIL = 1


WATER = Phase.WATER
OIL = Phase.OIL
PHASES = (WATER, OIL)

N_SAMPLES = 20001
"""Saturation samples on [swc, 1 - sor] for the searches over fractional flow curves."""

_BISECTION_STEPS = 60


# ----------------------------------------------------------------------------- validation

def check_fraction(name, value, lower_open=False):
    """A float in [0, 1] (or (0, 1] when ``lower_open``); ValueError naming ``name`` otherwise."""
    value = float(value)
    low_ok = value > 0 if lower_open else value >= 0
    if not (np.isfinite(value) and low_ok and value <= 1):
        valid = "(0, 1]" if lower_open else "[0, 1]"
        raise ValueError(f"{name} must be in {valid}; got {value!r}")
    return value


def check_positive(name, value):
    """A finite float > 0; ValueError naming ``name`` otherwise."""
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return value


def _check_end_points(swc, sor):
    if not swc + sor < 1:
        raise ValueError(f"swc + sor must be < 1 (a mobile saturation range must remain); "
                         f"got swc={swc!r}, sor={sor!r}, swc + sor={swc + sor!r}")


def _check_viscosities(mu_w, mu_o):
    return check_positive("mu_w (water viscosity, Pa s)", mu_w), \
        check_positive("mu_o (oil viscosity, Pa s)", mu_o)


def _saturations(sw):
    """``sw`` as a float array (scalars become 0-d arrays)."""
    return np.asarray(sw, dtype=float)


# ----------------------------------------------------------------------------- models

@dataclass(frozen=True)
class CoreyRelPerm:
    """Corey power-law curves.

    Se = (sw - swc) / (1 - swc - sor), clipped to [0, 1] for evaluation;
    krw = krw_max Se**nw and kro = kro_max (1 - Se)**no.

    Parameters: ``swc``, ``sor`` in [0, 1) with swc + sor < 1; exponents ``nw``, ``no`` > 0;
    end points ``krw_max``, ``kro_max`` in (0, 1]. An exponent below 1 makes the derivative
    infinite at the matching end point.
    """

    swc: float
    sor: float
    nw: float
    no: float
    krw_max: float = 1.0
    kro_max: float = 1.0

    def __post_init__(self):
        for name in ("swc", "sor"):
            object.__setattr__(self, name, check_fraction(name, getattr(self, name)))
        for name in ("nw", "no"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("krw_max", "kro_max"):
            object.__setattr__(self, name,
                               check_fraction(name, getattr(self, name), lower_open=True))
        _check_end_points(self.swc, self.sor)

    @property
    def mobile_range(self):
        """1 - swc - sor [-]."""
        return 1.0 - self.swc - self.sor

    def normalised_saturation(self, sw):
        """Se (N,) in [0, 1] at water saturations ``sw`` (N,)."""
        return np.clip(self._unclipped(sw), 0.0, 1.0)

    def water(self, sw):
        """krw (N,) [-] at ``sw`` (N,)."""
        return self.krw_max * self.normalised_saturation(sw) ** self.nw

    def oil(self, sw):
        """kro (N,) [-] at ``sw`` (N,)."""
        return self.kro_max * (1.0 - self.normalised_saturation(sw)) ** self.no

    def water_derivative(self, sw):
        """d krw / d sw (N,) [-]; zero outside [swc, 1 - sor]."""
        se = self._unclipped(sw)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = self.krw_max * self.nw * np.clip(se, 0, 1) ** (self.nw - 1) / self.mobile_range
        return np.where(self._inside(se), slope, 0.0)

    def oil_derivative(self, sw):
        """d kro / d sw (N,) [-]; zero outside [swc, 1 - sor]."""
        se = self._unclipped(sw)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = (-self.kro_max * self.no * (1 - np.clip(se, 0, 1)) ** (self.no - 1)
                     / self.mobile_range)
        return np.where(self._inside(se), slope, 0.0)

    def _unclipped(self, sw):
        return (_saturations(sw) - self.swc) / self.mobile_range

    @staticmethod
    def _inside(se):
        return (se >= 0) & (se <= 1)


@dataclass(frozen=True, eq=False)
class TableRelPerm:
    """Piecewise-linear curves through the table points (sw_i, krw_i, kro_i).

    ``sw`` (M,) strictly increasing in [0, 1], M >= 2; ``krw`` (M,) non-decreasing and ``kro``
    (M,) non-increasing, all values in [0, 1]. Beyond the table ends the curves are constant.
    ``swc`` is the largest table saturation with krw = 0 (``sw[0]`` if there is none) and
    ``1 - sor`` the smallest with kro = 0 (``sw[-1]`` if there is none); swc < 1 - sor is
    required so that the total mobility is positive everywhere. Derivatives are the segment
    slopes: the segment to the right of a table point, the last segment at ``sw[-1]``, and zero
    outside [sw[0], sw[-1]].
    """

    sw: np.ndarray
    krw: np.ndarray
    kro: np.ndarray

    def __post_init__(self):
        sw, krw, kro = (table_column(name, getattr(self, name)) for name in ("sw", "krw", "kro"))
        _check_table(sw, krw, kro)
        for name, column in zip(("sw", "krw", "kro"), (sw, krw, kro)):
            column.setflags(write=False)
            object.__setattr__(self, name, column)
        _check_end_points(self.swc, self.sor)

    @property
    def swc(self):
        """Largest table saturation with krw = 0, else ``sw[0]`` [-]."""
        zero = np.flatnonzero(self.krw == 0)
        return float(self.sw[zero[-1]] if zero.size else self.sw[0])

    @property
    def sor(self):
        """1 - (smallest table saturation with kro = 0, else ``sw[-1]``) [-]."""
        zero = np.flatnonzero(self.kro == 0)
        return float(1.0 - (self.sw[zero[0]] if zero.size else self.sw[-1]))

    def water(self, sw):
        """krw (N,) [-] at ``sw`` (N,)."""
        return np.interp(_saturations(sw), self.sw, self.krw)

    def oil(self, sw):
        """kro (N,) [-] at ``sw`` (N,)."""
        return np.interp(_saturations(sw), self.sw, self.kro)

    def water_derivative(self, sw):
        """d krw / d sw (N,) [-] (segment slopes)."""
        return self._slope(self.krw, sw)

    def oil_derivative(self, sw):
        """d kro / d sw (N,) [-] (segment slopes)."""
        return self._slope(self.kro, sw)

    def _slope(self, values, sw):
        sw = _saturations(sw)
        slopes = np.diff(values) / np.diff(self.sw)
        segment = np.clip(np.searchsorted(self.sw, sw, side="right") - 1, 0, self.sw.size - 2)
        inside = (sw >= self.sw[0]) & (sw <= self.sw[-1])
        return np.where(inside, slopes[segment], 0.0)


def table_column(name, values, unit_interval=True):
    """A finite 1-D float column of >= 2 entries (in [0, 1] if ``unit_interval``)."""
    column = np.array(values, dtype=float)
    if column.ndim != 1 or column.size < 2:
        raise ValueError(f"table column {name} must be 1-D with at least 2 entries; "
                         f"got shape {column.shape}")
    if not np.isfinite(column).all():
        raise ValueError(f"table column {name} must be finite; got {column.tolist()}")
    if unit_interval and (column.min() < 0 or column.max() > 1):
        raise ValueError(f"table column {name} must lie in [0, 1]; got values from "
                         f"{column.min()!r} to {column.max()!r}")
    return column


def _check_table(sw, krw, kro):
    if not sw.size == krw.size == kro.size:
        raise ValueError(f"table columns sw, krw, kro must have equal lengths; got "
                         f"{sw.size}, {krw.size}, {kro.size}")
    check_monotone("sw", sw, np.diff(sw) > 0, "strictly increasing")
    check_monotone("krw", krw, np.diff(krw) >= 0, "non-decreasing")
    check_monotone("kro", kro, np.diff(kro) <= 0, "non-increasing")


def check_monotone(name, column, ok, requirement):
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise ValueError(f"table column {name} must be {requirement}; entries {i} and {i + 1} "
                         f"are {float(column[i])!r} and {float(column[i + 1])!r}")


# ----------------------------------------------------------------------------- mobilities

def relative_permeability(relperm, phase, sw):
    """kr (N,) [-] of ``phase`` (:data:`WATER` or :data:`OIL`) at ``sw`` (N,)."""
    if phase == WATER:
        return relperm.water(sw)
    if phase == OIL:
        return relperm.oil(sw)
    raise ValueError(f"phase must be WATER ({int(WATER)}) or OIL ({int(OIL)}); got {phase!r}")


def phase_mobilities(relperm, sw, mu_w, mu_o):
    """(lambda_w, lambda_o), each (N,) [1 / (Pa s)]: kr / mu at ``sw`` (N,); index by phase."""
    mu_w, mu_o = _check_viscosities(mu_w, mu_o)
    return relperm.water(sw) / mu_w, relperm.oil(sw) / mu_o


def total_mobility(relperm, sw, mu_w, mu_o):
    """lambda_w + lambda_o (N,) [1 / (Pa s)] at ``sw`` (N,)."""
    lam_w, lam_o = phase_mobilities(relperm, sw, mu_w, mu_o)
    return lam_w + lam_o


def fractional_flow(relperm, sw, mu_w, mu_o):
    """f_w = lambda_w / (lambda_w + lambda_o) (N,) [-] at ``sw`` (N,)."""
    lam_w, lam_o = phase_mobilities(relperm, sw, mu_w, mu_o)
    return lam_w / (lam_w + lam_o)


def fractional_flow_derivative(relperm, sw, mu_w, mu_o):
    """d f_w / d sw (N,) [-] from the model's derivatives (exact for Corey and tables).

    d f_w / d sw = (lambda_w' lambda_o - lambda_w lambda_o') / (lambda_w + lambda_o)**2.
    """
    lam_w, lam_o = phase_mobilities(relperm, sw, mu_w, mu_o)
    dlam_w = relperm.water_derivative(sw) / mu_w
    dlam_o = relperm.oil_derivative(sw) / mu_o
    with np.errstate(invalid="ignore"):
        return (dlam_w * lam_o - lam_w * dlam_o) / (lam_w + lam_o) ** 2


def max_fractional_flow_derivative(relperm, mu_w, mu_o, n_samples=N_SAMPLES):
    """max of d f_w / d sw over [swc, 1 - sor] [-] (the fastest saturation wave speed).

    Sampled on ``n_samples`` equally spaced saturations, then refined by a bounded search
    between the neighbours of the best sample; the larger of the two is returned.
    """
    grid = np.linspace(relperm.swc, 1.0 - relperm.sor, int(n_samples))
    speeds = fractional_flow_derivative(relperm, grid, mu_w, mu_o)
    best = int(np.argmax(speeds))
    if not np.isfinite(speeds[best]):
        return float(speeds[best])
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    refined = minimize_scalar(
        lambda s: -float(fractional_flow_derivative(relperm, s, mu_w, mu_o)),
        bounds=(low, high), method="bounded", options={"xatol": 1e-12})
    return float(max(speeds[best], -refined.fun))


# ----------------------------------------------------------------------------- Buckley-Leverett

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
