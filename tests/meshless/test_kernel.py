"""The cubic-spline kernel of eq. (10) and its pair factor -W'(r)/r."""

import math

import numpy as np
import pytest
from scipy import integrate

from resim.meshless.kernel import (NORMALISATION, SUPPORT_RATIO, kernel_value, pair_factor,
                          pair_factor_scale)

import reference


def factor(distance, smoothing, dimension):
    """F = -W'(r)/r through the kernel module's two-step interface."""
    return pair_factor(distance, smoothing, pair_factor_scale(smoothing, dimension))


def test_normalisation_constants_are_the_corrected_ones():
    # NUMERICS.md: 2/3 in 1D (the paper prints 3/2), 10/(7 pi) in 2D, 1/pi in 3D.
    assert NORMALISATION[1] == pytest.approx(2.0 / 3.0, rel=1e-15)
    assert NORMALISATION[2] == pytest.approx(10.0 / (7.0 * math.pi), rel=1e-15)
    assert NORMALISATION[3] == pytest.approx(1.0 / math.pi, rel=1e-15)
    assert SUPPORT_RATIO == 2.0


@pytest.mark.parametrize("dimension", [1, 2, 3])
@pytest.mark.parametrize("smoothing", [0.37, 1.0, 2.5])
def test_kernel_integrates_to_one(dimension, smoothing):
    # Radial quadrature: int W dV = int_0^2h W(r) |S^{d-1}| r^{d-1} dr, split at the knot r = h.
    sphere = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}[dimension]

    def integrand(r):
        return kernel_value(r, smoothing, dimension) * sphere * r ** (dimension - 1)

    total = sum(integrate.quad(integrand, lo * smoothing, hi * smoothing,
                               epsabs=1e-14, epsrel=1e-13)[0] for lo, hi in ((0, 1), (1, 2)))
    assert total == pytest.approx(1.0, abs=1e-11)


def test_kernel_integrates_to_one_on_a_cartesian_grid_in_2d():
    # Independent of the radial formula: a fine midpoint sum over the square [-2h, 2h]^2.
    h, n = 0.8, 801
    step = 4 * h / n
    axis = -2 * h + step * (np.arange(n) + 0.5)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    values = np.vectorize(kernel_value)(np.hypot(x, y), h, 2)
    assert values.sum() * step**2 == pytest.approx(1.0, abs=2e-5)


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_kernel_matches_reference_and_vanishes_beyond_support(dimension):
    h = 0.7
    r = np.linspace(0.0, 2.5 * h, 301)
    ours = np.array([kernel_value(v, h, dimension) for v in r])
    twin = np.where(r < 2 * h, reference.kernel(r, h, dimension), 0.0)
    np.testing.assert_allclose(ours, twin, rtol=1e-14, atol=1e-16)
    assert kernel_value(2.0 * h, h, dimension) == 0.0
    assert kernel_value(3.0 * h, h, dimension) == 0.0
    # value at the origin: Xi / h^d
    assert kernel_value(0.0, h, dimension) == pytest.approx(NORMALISATION[dimension] / h**dimension,
                                                             rel=1e-15)


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_kernel_is_continuous_with_continuous_slope_at_the_knots(dimension):
    h, eps = 1.3, 1e-9
    for knot in (1.0 * h, 2.0 * h):
        left, right = kernel_value(knot - eps, h, dimension), kernel_value(knot + eps, h, dimension)
        assert abs(left - right) < 1e-8
        assert abs(factor(knot - eps, h, dimension) - factor(knot + eps, h, dimension)) < 1e-7


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_pair_factor_is_minus_slope_over_distance_by_finite_differences(dimension):
    h = 0.9
    step = 1e-6 * h
    # avoid the knots at h and 2h where the second derivative jumps
    r = np.concatenate([np.linspace(0.05 * h, 0.97 * h, 40), np.linspace(1.03 * h, 1.97 * h, 40)])
    slope = np.array([(kernel_value(v + step, h, dimension) - kernel_value(v - step, h, dimension))
                      / (2 * step) for v in r])
    pair = np.array([factor(v, h, dimension) for v in r])
    scale = NORMALISATION[dimension] / h ** (dimension + 2)
    np.testing.assert_allclose(pair, -slope / r, rtol=1e-6, atol=1e-8 * scale)
    assert np.all(pair > 0.0)


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_pair_factor_limits(dimension):
    h = 1.1
    assert factor(0.0, h, dimension) == 0.0  # self pair: no contribution
    assert factor(2.0 * h, h, dimension) == 0.0
    assert factor(5.0 * h, h, dimension) == 0.0
    # F -> 3 Xi / h^(d+2) as r -> 0 (f'(z) ~ -3 z)
    limit = 3.0 * NORMALISATION[dimension] / h ** (dimension + 2)
    assert factor(1e-8 * h, h, dimension) == pytest.approx(limit, rel=1e-7)


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_pair_factor_matches_reference_derivative(dimension):
    h = 0.45
    r = np.linspace(0.01 * h, 2.2 * h, 257)
    ours = np.array([factor(v, h, dimension) for v in r])
    twin = np.where(r < 2 * h, -reference.kernel_derivative(r, h, dimension) / r, 0.0)
    np.testing.assert_allclose(ours, twin, rtol=1e-12, atol=1e-14 * twin.max())
