import numpy as np
import pytest

from resim.fluids.mobility import (PhaseMobility, fractional_flow, max_fractional_flow_derivative,
                                   phase_mobilities, total_mobility)
from resim.fluids.relperm import CoreyRelPerm

from fluid_cases import MU_O, MU_W, corey, table


def test_mobilities_and_fractional_flow():
    model, sw = corey(), np.linspace(0, 1, 11)
    lam_w, lam_o = phase_mobilities(model, sw, MU_W, MU_O)
    assert np.allclose(total_mobility(model, sw, MU_W, MU_O), lam_w + lam_o)
    assert np.allclose(fractional_flow(model, sw, MU_W, MU_O), lam_w / (lam_w + lam_o))
    with pytest.raises(ValueError, match="mu_o"):
        fractional_flow(model, sw, MU_W, 0.0)


def test_max_fractional_flow_derivative_of_linear_curves():
    swc, sor = 0.2, 0.1
    linear = CoreyRelPerm(swc=swc, sor=sor, nw=1, no=1)  # equal viscosities: f = Se
    assert max_fractional_flow_derivative(linear, 1e-3, 1e-3) == pytest.approx(1 / (1 - swc - sor),
                                                                                 rel=1e-12)


def test_max_fractional_flow_derivative_of_quadratic_corey():
    # f = S^2 / (S^2 + (1-S)^2); f' = 2 S (1-S) / (S^2 + (1-S)^2)^2, largest at S = 1/2: 2
    model = CoreyRelPerm(swc=0, sor=0, nw=2, no=2)
    assert max_fractional_flow_derivative(model, 1e-3, 1e-3) == pytest.approx(2.0, rel=1e-10)


def test_phase_mobility_binds_a_model_and_two_viscosities():
    model, sw = corey(), np.linspace(0.0, 1.0, 101)
    mobility = PhaseMobility(model, MU_W, MU_O)
    lam_w, lam_o = mobility.phases(sw)
    assert np.array_equal(lam_w, model.water(sw) / MU_W)
    assert np.array_equal(lam_o, model.oil(sw) / MU_O)
    assert np.array_equal(mobility.total(sw), lam_w + lam_o)
    assert np.array_equal(mobility.fractional_flow(sw), fractional_flow(model, sw, MU_W, MU_O))
    assert mobility.max_fractional_flow_derivative == \
        max_fractional_flow_derivative(model, MU_W, MU_O)
    # the largest mobility slope: krw' = 0.6 * 2.5 Se^1.5 / 0.65 at Se = 1, over mu_w
    assert mobility.max_mobility_slope == pytest.approx(0.6 * 2.5 / 0.65 / MU_W, rel=1e-12)


def test_the_fractional_flow_table_is_monotone_with_exact_end_points():
    saturations, values = PhaseMobility(table(), MU_W, MU_O).fractional_flow_table
    assert saturations[0] == table().swc and saturations[-1] == 1.0 - table().sor
    assert values[0] == 0.0 and values[-1] == 1.0
    assert np.all(np.diff(values) >= 0)
    assert saturations.size == 4097
