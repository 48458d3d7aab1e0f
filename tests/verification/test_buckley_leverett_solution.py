"""The Buckley-Leverett solution (resim/verification/buckley_leverett.py)."""

import numpy as np
import pytest

from resim.fluids.mobility import fractional_flow, fractional_flow_derivative
from resim.fluids.relperm import CoreyRelPerm
from resim.verification.buckley_leverett import buckley_leverett_profile, welge_tangent

from fluid_cases import MU_O, MU_W, corey, table


def test_welge_tangent_quadratic_corey():
    model = CoreyRelPerm(swc=0, sor=0, nw=2, no=2)
    assert welge_tangent(model, 1e-3, 1e-3, 0.0) == pytest.approx(1 / np.sqrt(2), abs=1e-6)


@pytest.mark.parametrize("s_initial", [0.2, 0.3])
def test_welge_tangent_satisfies_the_tangency_condition(s_initial):
    model = corey()
    front = welge_tangent(model, MU_W, MU_O, s_initial)
    f_front, f_initial = fractional_flow(model, np.array([front, s_initial]), MU_W, MU_O)
    slope = fractional_flow_derivative(model, front, MU_W, MU_O)
    assert s_initial < front < 1 - model.sor
    assert slope == pytest.approx((f_front - f_initial) / (front - s_initial), rel=1e-8)


@pytest.mark.parametrize("model", [corey(), table()], ids=["corey", "table"])
def test_buckley_leverett_profile_shape(model):
    s_initial = model.swc
    xi = np.linspace(0, 4, 4001)
    saturation = buckley_leverett_profile(model, MU_W, MU_O, s_initial, xi)
    assert np.all(np.diff(saturation) <= 1e-12)  # monotone: non-increasing downstream
    assert saturation[0] == pytest.approx(1 - model.sor, abs=1e-9)
    front = welge_tangent(model, MU_W, MU_O, s_initial)
    f_front, f_initial = fractional_flow(model, np.array([front, s_initial]), MU_W, MU_O)
    shock_speed = (f_front - f_initial) / (front - s_initial)
    assert np.all(saturation[xi > shock_speed] == s_initial)
    assert np.all(saturation[xi <= shock_speed] >= front)


def test_buckley_leverett_rarefaction_solves_xi_equals_slope():
    model = CoreyRelPerm(swc=0, sor=0, nw=2, no=2)
    front = 1 / np.sqrt(2)
    speed = lambda s: fractional_flow_derivative(model, s, 1e-3, 1e-3)  # noqa: E731
    xi = np.linspace(1e-3, float(speed(front)) - 1e-6, 500)
    saturation = buckley_leverett_profile(model, 1e-3, 1e-3, 0.0, xi)
    assert np.allclose(speed(saturation), xi, atol=1e-10)
    assert buckley_leverett_profile(model, 1e-3, 1e-3, 0.0, 1e-9) == pytest.approx(1.0, abs=1e-4)
    assert buckley_leverett_profile(model, 1e-3, 1e-3, 0.0, [speed(front) + 1e-6]) == [0.0]


def test_buckley_leverett_rejects_bad_initial_saturation():
    with pytest.raises(ValueError, match="s_initial"):
        buckley_leverett_profile(corey(), MU_W, MU_O, 0.9, [0.5])


@pytest.mark.parametrize("model", [corey(), table()], ids=["corey", "table"])
def test_buckley_leverett_profile_conserves_water(model):
    # integral over xi of (S - S_initial) = f_w(1 - sor) - f_w(S_initial): water injected
    s_initial = model.swc + 0.05
    xi = np.linspace(0, 6, 60001)
    excess = buckley_leverett_profile(model, MU_W, MU_O, s_initial, xi) - s_initial
    injected = 1.0 - fractional_flow(model, s_initial, MU_W, MU_O)
    assert np.trapezoid(excess, xi) == pytest.approx(injected, rel=1e-4)
