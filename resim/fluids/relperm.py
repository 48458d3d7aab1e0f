"""Relative permeability models: Corey power laws and tables.

Saturation means the water saturation ``sw`` [-] throughout; oil saturation is ``1 - sw``.
A relative permeability model is a frozen data object with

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
clipped here. Mobilities and fractional flow are in :mod:`resim.fluids.mobility`.
"""

from dataclasses import dataclass

import numpy as np

from .validation import (check_end_points, check_fraction, check_monotone, check_positive,
                         table_column)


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
        check_end_points(self.swc, self.sor)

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
        check_end_points(self.swc, self.sor)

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

    @property
    def krw_max(self):
        """Largest krw of the table [-]."""
        return float(self.krw.max())

    @property
    def kro_max(self):
        """Largest kro of the table [-]."""
        return float(self.kro.max())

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


def _check_table(sw, krw, kro):
    if not sw.size == krw.size == kro.size:
        raise ValueError(f"table columns sw, krw, kro must have equal lengths; got "
                         f"{sw.size}, {krw.size}, {kro.size}")
    check_monotone("sw", sw, np.diff(sw) > 0, "strictly increasing")
    check_monotone("krw", krw, np.diff(krw) >= 0, "non-decreasing")
    check_monotone("kro", kro, np.diff(kro) <= 0, "non-increasing")
