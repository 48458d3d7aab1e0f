"""Capillary pressure curves of a water-wet rock, and the capillary diffusion table.

p_c(S_w) = p_o - p_w [Pa] as a function of the water saturation S_w [-], through the
normalised saturation

    S_e = (S_w - swc) / (1 - swc - sor), clipped to [0, 1],

with swc, sor [-] the end points of the relative permeability (passed to the constructors).

=======================  ====================================================================
model                    p_c [Pa]
=======================  ====================================================================
:class:`BrooksCorey`     p_e S_e**(-1 / lambda); p_e the entry pressure [Pa], lambda the
                         pore size index [-]; p_c(1 - sor) = p_e
:class:`VanGenuchten`    (1 / alpha) (S_e**(-1 / m) - 1)**(1 / n), m = 1 - 1 / n; alpha
                         [1/Pa], n > 1 [-]; p_c(1 - sor) = 0
:class:`TablePc`         piecewise linear through table points (sw_i, pc_i), constant beyond
=======================  ====================================================================

The cap. Both analytic curves are infinite at S_e = 0 (and so is their slope), yet transport
needs finite values: the explicit step limit for capillary diffusion is set by the largest
D(S) = lambda_w lambda_o / (lambda_w + lambda_o) |dp_c / dS_w| [1/s]
(:func:`capillary_diffusion_table`), which must stay finite. So each analytic curve is
p_c = min(formula, ``max_pressure``): constant at the cap for S_e <= S_e_cap, the normalised
saturation where the formula reaches the cap, and the formula above it. The capped curve is
continuous, non-increasing and finite everywhere.

Every curve has

=========================  ==================================================================
member                     meaning
=========================  ==================================================================
``name``                   "brooks-corey", "van-genuchten" or "table" (class attribute)
``swc``, ``sor``           end points [-]; the curve's saturation range is [swc, 1 - sor]
``max_pressure``           the cap [Pa] (for a table its largest p_c)
``cap_saturation``         the smallest S_w [-] with p_c = ``max_pressure``
``pressure(sw)``           p_c (N,) [Pa] at water saturations sw (N,)
``derivative(sw)``         dp_c / dS_w (N,) [Pa] (<= 0)
``saturation(pc)``         the inverse (N,) [-] at capillary pressures pc (N,) [Pa]
=========================  ==================================================================

Derivatives are right derivatives: zero where the cap or the clipping is active
(S_w < ``cap_saturation``, S_w >= 1 - sor), the curve's slope on
[``cap_saturation``, 1 - sor); for tables the slope of the segment to the right of a node. The
van Genuchten slope grows without bound as S_e -> 1 (like (1 - S_e)**(1/n - 1)); D stays finite
there when the oil mobility vanishes faster, e.g. a Corey oil exponent above m.

The inverse ``saturation(pc)`` is the smallest S_w in [swc, 1 - sor] with p_c(S_w) = pc after
pc is clipped to [p_c(1 - sor), ``max_pressure``]: above the cap it returns
``cap_saturation``, below the lowest value 1 - sor (for tables the start of a flat tail, which
is sw[-1] when the table has none), and on a flat part of a table its smallest saturation.

All methods take scalars or arrays (N,) and return float arrays of the same shape.
"""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..constants import SATURATION_TABLE_POINTS
from .tables import uniform_table
from .validation import check_end_points, check_monotone, check_positive, table_column

DEFAULT_CAP_FACTOR = 100.0
"""Default ``max_pressure``: this times p_e (Brooks-Corey) or times 1 / alpha (van Genuchten)."""

# ----------------------------------------------------------------------------- validation

def _check_end_points(curve):
    """Validate and store ``curve.swc``, ``curve.sor`` (fractions with swc + sor < 1)."""
    swc, sor = check_end_points(curve.swc, curve.sor)
    object.__setattr__(curve, "swc", swc)
    object.__setattr__(curve, "sor", sor)


def _check_cap(curve, default, lowest, lowest_name):
    """Store ``curve.max_pressure`` (``default`` if None); it must be finite and > ``lowest``."""
    cap = default if curve.max_pressure is None else float(curve.max_pressure)
    if not (np.isfinite(cap) and cap > lowest):
        raise ValueError(f"max_pressure must be a finite number > {lowest_name} = {lowest!r} Pa; "
                         f"got {cap!r}")
    object.__setattr__(curve, "max_pressure", cap)


def _as_float(values):
    """``values`` as a float array (scalars become 0-d arrays)."""
    return np.asarray(values, dtype=float)


# ----------------------------------------------------------------------------- normalisation

def _mobile_range(swc, sor):
    """(1 - sor) - swc [-], in this order so that S_e(1 - sor) is exactly 1."""
    return (1.0 - sor) - swc


def _normalised(sw, swc, sor):
    """Unclipped S_e (N,) [-] at water saturations ``sw`` (N,); exactly 0 and 1 at the ends."""
    return (_as_float(sw) - swc) / _mobile_range(swc, sor)


def _denormalised(se, swc, sor):
    """S_w (N,) [-] at normalised saturations ``se`` (N,); exactly swc and 1 - sor at the ends."""
    return (1.0 - se) * swc + se * (1.0 - sor)


def _slope_active(se, se_cap):
    """True (N,) where the right derivative of a capped analytic curve is non-zero."""
    return (se >= se_cap) & (se < 1.0)


# ----------------------------------------------------------------------------- models

class _CappedCurve:
    """What the two analytic curves share: the cap at ``max_pressure`` and its saturation.

    A subclass gives ``_formula(se)`` (uncapped p_c at S_e in (0, 1]) and
    ``_normalised_at(pc)`` (its inverse).
    """

    @property
    def cap_normalised_saturation(self):
        """S_e_cap [-]: the cap holds for S_e <= S_e_cap."""
        return self._normalised_at(self.max_pressure)

    @property
    def cap_saturation(self):
        """Smallest S_w [-] with p_c = ``max_pressure``."""
        return float(_denormalised(self.cap_normalised_saturation, self.swc, self.sor))

    def pressure(self, sw):
        """p_c (N,) [Pa] at water saturations ``sw`` (N,)."""
        se_cap = self.cap_normalised_saturation
        se = np.clip(_normalised(sw, self.swc, self.sor), se_cap, 1.0)
        return np.where(se <= se_cap, self.max_pressure,
                        np.minimum(self._formula(se), self.max_pressure))


@dataclass(frozen=True)
class BrooksCorey(_CappedCurve):
    """p_c = min(p_e S_e**(-1 / lambda), max_pressure) [Pa].

    ``entry_pressure`` p_e [Pa] > 0, ``pore_size_index`` lambda [-] > 0, ``swc``, ``sor`` [-]
    in [0, 1] with swc + sor < 1, ``max_pressure`` [Pa] > p_e (default 100 p_e).
    The cap starts at S_e_cap = (p_e / max_pressure)**lambda.
    """

    entry_pressure: float
    pore_size_index: float
    swc: float
    sor: float
    max_pressure: float | None = None
    name: ClassVar[str] = "brooks-corey"

    def __post_init__(self):
        for name in ("entry_pressure", "pore_size_index"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        _check_end_points(self)
        _check_cap(self, DEFAULT_CAP_FACTOR * self.entry_pressure, self.entry_pressure,
                   "entry_pressure")

    def _formula(self, se):
        """p_e S_e**(-1 / lambda) (N,) [Pa]."""
        return self.entry_pressure * se ** (-1.0 / self.pore_size_index)

    def derivative(self, sw):
        """dp_c / dS_w (N,) [Pa] at ``sw`` (N,); right derivative, zero where capped or clipped."""
        se_cap, index = self.cap_normalised_saturation, self.pore_size_index
        se = _normalised(sw, self.swc, self.sor)
        safe = np.clip(se, se_cap, 1.0)
        slope = -self.entry_pressure / index * safe ** (-1.0 / index - 1.0)
        return np.where(_slope_active(se, se_cap), slope / _mobile_range(self.swc, self.sor), 0.0)

    def saturation(self, pc):
        """S_w (N,) [-] in [``cap_saturation``, 1 - sor] with p_c(S_w) = ``pc`` (N,) [Pa].

        ``pc`` is clipped to [p_e, max_pressure] first (see the module docstring).
        """
        pc = np.clip(_as_float(pc), self.entry_pressure, self.max_pressure)
        return _denormalised(self._normalised_at(pc), self.swc, self.sor)

    def _normalised_at(self, pc):
        """S_e = (p_e / pc)**lambda (N,) [-] at pc (N,) [Pa] in [p_e, max_pressure]."""
        return (self.entry_pressure / pc) ** self.pore_size_index


@dataclass(frozen=True)
class VanGenuchten(_CappedCurve):
    """p_c = min((1 / alpha) (S_e**(-1 / m) - 1)**(1 / n), max_pressure) [Pa], m = 1 - 1 / n.

    ``alpha`` [1/Pa] > 0, ``n`` [-] > 1, ``swc``, ``sor`` [-] in [0, 1] with swc + sor < 1,
    ``max_pressure`` [Pa] > 0 (default 100 / alpha). The cap starts at
    S_e_cap = (1 + (alpha max_pressure)**n)**(-m).
    """

    alpha: float
    n: float
    swc: float
    sor: float
    max_pressure: float | None = None
    name: ClassVar[str] = "van-genuchten"

    def __post_init__(self):
        object.__setattr__(self, "alpha", check_positive("alpha", self.alpha))
        n = float(self.n)
        if not (np.isfinite(n) and n > 1):
            raise ValueError(f"n (van Genuchten exponent) must be a finite number > 1; got {n!r}")
        object.__setattr__(self, "n", n)
        _check_end_points(self)
        _check_cap(self, DEFAULT_CAP_FACTOR / self.alpha, 0.0, "p_c(1 - sor)")

    @property
    def m(self):
        """m = 1 - 1 / n [-]."""
        return 1.0 - 1.0 / self.n

    def _formula(self, se):
        """(1 / alpha) (S_e**(-1/m) - 1)**(1/n) (N,) [Pa]."""
        return self._excess(se) ** (1.0 / self.n) / self.alpha

    def derivative(self, sw):
        """dp_c / dS_w (N,) [Pa] at ``sw`` (N,); right derivative, zero where capped or clipped.

        dp_c / dS_e = -(1 / (alpha n m)) x**(1/n - 1) S_e**(-1/m - 1), x = S_e**(-1/m) - 1.
        """
        se_cap, n, m = self.cap_normalised_saturation, self.n, self.m
        se = _normalised(sw, self.swc, self.sor)
        safe = np.clip(se, se_cap, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):  # x = 0 at S_e = 1 (masked)
            slope = -self._excess(safe) ** (1.0 / n - 1.0) * safe ** (-1.0 / m - 1.0)
        slope = slope / (self.alpha * n * m * _mobile_range(self.swc, self.sor))
        return np.where(_slope_active(se, se_cap), slope, 0.0)

    def saturation(self, pc):
        """S_w (N,) [-] in [``cap_saturation``, 1 - sor] with p_c(S_w) = ``pc`` (N,) [Pa].

        ``pc`` is clipped to [0, max_pressure] first (see the module docstring).
        """
        pc = np.clip(_as_float(pc), 0.0, self.max_pressure)
        return _denormalised(self._normalised_at(pc), self.swc, self.sor)

    def _excess(self, se):
        """x = S_e**(-1/m) - 1 (N,) [-] at S_e (N,) in (0, 1], accurate as S_e -> 1."""
        return np.expm1(-np.log(se) / self.m)

    def _normalised_at(self, pc):
        """S_e = (1 + (alpha pc)**n)**(-m) (N,) [-] at pc (N,) [Pa] in [0, max_pressure]."""
        return np.exp(-self.m * np.log1p((self.alpha * pc) ** self.n))


@dataclass(frozen=True, eq=False)
class TablePc:
    """Piecewise-linear p_c [Pa] through the table points (sw_i, pc_i), constant beyond.

    ``sw`` (M,) [-] strictly increasing in [0, 1], M >= 2; ``pc`` (M,) [Pa] finite and
    non-increasing (water-wet). ``swc`` = sw[0], ``sor`` = 1 - sw[-1], ``max_pressure`` = pc[0].
    """

    sw: np.ndarray
    pc: np.ndarray
    name: ClassVar[str] = "table"

    def __post_init__(self):
        sw, pc = (table_column(name, getattr(self, name), unit_interval=False)
                  for name in ("sw", "pc"))
        _check_table(sw, pc)
        for name, column in (("sw", sw), ("pc", pc)):
            column.setflags(write=False)
            object.__setattr__(self, name, column)

    @property
    def swc(self):
        """sw[0] [-]."""
        return float(self.sw[0])

    @property
    def sor(self):
        """1 - sw[-1] [-]."""
        return float(1.0 - self.sw[-1])

    @property
    def max_pressure(self):
        """Largest table p_c [Pa] (pc[0])."""
        return float(self.pc[0])

    @property
    def cap_saturation(self):
        """Smallest S_w [-] with p_c = ``max_pressure``: sw[0]."""
        return float(self.sw[0])

    def pressure(self, sw):
        """p_c (N,) [Pa] at water saturations ``sw`` (N,)."""
        return np.interp(_as_float(sw), self.sw, self.pc)

    def derivative(self, sw):
        """dp_c / dS_w (N,) [Pa]: slope of the segment right of ``sw`` (N,), zero outside."""
        sw = _as_float(sw)
        slopes = np.diff(self.pc) / np.diff(self.sw)
        segment = np.clip(np.searchsorted(self.sw, sw, side="right") - 1, 0, self.sw.size - 2)
        inside = (sw >= self.sw[0]) & (sw < self.sw[-1])
        return np.where(inside, slopes[segment], 0.0)

    def saturation(self, pc):
        """Smallest S_w (N,) [-] in [sw[0], sw[-1]] with p_c(S_w) = ``pc`` (N,) [Pa].

        ``pc`` is clipped to [pc[-1], pc[0]] first; linear interpolation between the nodes.
        """
        pc = np.clip(_as_float(pc), self.pc[-1], self.pc[0])
        right = np.searchsorted(-self.pc, -pc, side="left")  # first node with pc_i <= pc
        left = np.maximum(right - 1, 0)
        drop = self.pc[left] - self.pc[right]
        with np.errstate(divide="ignore", invalid="ignore"):
            weight = np.where(right > 0, (self.pc[left] - pc) / drop, 1.0)
        return (1.0 - weight) * self.sw[left] + weight * self.sw[right]


def _check_table(sw, pc):
    if sw.size != pc.size:
        raise ValueError(f"table columns sw and pc must have equal lengths; got {sw.size} "
                         f"and {pc.size}")
    if sw.min() < 0 or sw.max() > 1:
        raise ValueError(f"table column sw must lie in [0, 1]; got values from {sw.min()!r} "
                         f"to {sw.max()!r}")
    check_monotone("sw", sw, np.diff(sw) > 0, "strictly increasing")
    check_monotone("pc", pc, np.diff(pc) <= 0, "non-increasing (water-wet)")


# ----------------------------------------------------------------------------- diffusion table

def capillary_diffusion_table(curve, water_mobility, oil_mobility, lowest, highest,
                              points=SATURATION_TABLE_POINTS):
    """(saturations (points,) [-], D (points,) [1/s]) on a uniform grid of [lowest, highest].

    D(S) = lambda_w lambda_o / (lambda_w + lambda_o) |dp_c / dS_w| with the mobilities
    ``water_mobility(sw)``, ``oil_mobility(sw)`` (callables returning (N,) [1/(Pa s)]) and
    ``curve.derivative`` [Pa]; D = 0 where lambda_w lambda_o = 0 (including 0/0).
    """
    saturations, _ = uniform_table(np.zeros_like, lowest, highest, points)
    lam_w = _mobility("water_mobility", water_mobility, saturations)
    lam_o = _mobility("oil_mobility", oil_mobility, saturations)
    product = lam_w * lam_o
    moving = product > 0
    weight = np.where(moving, product / np.where(moving, lam_w + lam_o, 1.0), 0.0)
    slope = np.abs(curve.derivative(saturations))
    return saturations, np.where(moving, weight * slope, 0.0)


def _mobility(name, mobility, saturations):
    values = np.broadcast_to(_as_float(mobility(saturations)), saturations.shape)
    if not (np.isfinite(values).all() and (values >= 0).all()):
        raise ValueError(f"{name} must return finite values >= 0 [1/(Pa s)]; got values from "
                         f"{values.min()!r} to {values.max()!r}")
    return values
