import numpy as np
import pytest

from resim.fluids.mobility import fractional_flow, fractional_flow_derivative, phase_mobilities
from resim.fluids.phases import OIL, WATER
from resim.fluids.relperm import CoreyRelPerm, TableRelPerm

from fluid_cases import MU_O, MU_W, central_difference, corey, table


def test_phase_constants_are_indices():
    assert (int(WATER), int(OIL)) == (0, 1)
    sw = np.array([0.5])
    assert np.array_equal(phase_mobilities(corey(), sw, MU_W, MU_O)[OIL], corey().oil(sw) / MU_O)
    assert np.array_equal(phase_mobilities(corey(), sw, MU_W, MU_O)[WATER], corey().water(sw) / MU_W)


def test_corey_values_and_end_points():
    model = corey()
    se = np.array([0.0, 0.25, 0.5, 1.0])
    sw = model.swc + se * (1 - model.swc - model.sor)
    assert np.allclose(model.water(sw), 0.6 * se ** 2.5)
    assert np.allclose(model.oil(sw), 0.9 * (1 - se) ** 1.8)
    assert np.allclose(model.water([0.0, 0.1, 0.95, 1.0]), [0, 0, 0.6, 0.6])
    assert np.allclose(model.oil([0.0, 0.1, 0.95, 1.0]), [0.9, 0.9, 0, 0])


@pytest.mark.parametrize("model", [corey(), table()], ids=["corey", "table"])
def test_derivatives_match_finite_differences(model):
    sw = np.linspace(0.02, 0.98, 97)
    sw = sw[np.min(np.abs(sw[:, None] - np.r_[model.swc, 1 - model.sor,
                                               getattr(model, "sw", [])][None, :]), axis=1) > 1e-3]
    assert np.allclose(model.water_derivative(sw), central_difference(model.water, sw), atol=1e-7)
    assert np.allclose(model.oil_derivative(sw), central_difference(model.oil, sw), atol=1e-7)
    flow = lambda s: fractional_flow(model, s, MU_W, MU_O)  # noqa: E731
    assert np.allclose(fractional_flow_derivative(model, sw, MU_W, MU_O),
                       central_difference(flow, sw), atol=1e-6)


def test_corey_validation_names_the_parameter():
    for kwargs, name in [(dict(swc=-0.1), "swc"), (dict(sor=1.2), "sor"), (dict(nw=0), "nw"),
                         (dict(no=-1), "no"), (dict(krw_max=0), "krw_max"),
                         (dict(kro_max=1.5), "kro_max"), (dict(swc=0.6, sor=0.4), "swc \\+ sor")]:
        parameters = dict(swc=0.1, sor=0.1, nw=2, no=2, krw_max=1, kro_max=1) | kwargs
        with pytest.raises(ValueError, match=name):
            CoreyRelPerm(**parameters)


def test_table_interpolates_linearly_and_extends_constantly():
    model = table()
    assert np.allclose(model.water([0.0, 0.2, 0.4, 0.65, 1.0]), [0, 0.025, 0.125, 0.4, 0.6])
    assert np.allclose(model.oil([0.0, 0.2, 0.4, 0.65, 1.0]), [1, 0.75, 0.35, 0.1, 0])
    assert np.allclose(model.water_derivative([0.05, 0.2, 0.3, 0.95]), [0, 0.25, 0.75, 0])
    assert (model.swc, model.sor) == pytest.approx((0.1, 0.2))


@pytest.mark.parametrize("columns, message", [
    (([0.1, 0.1, 0.9], [0, 0.5, 1], [1, 0.5, 0]), "sw must be strictly increasing"),
    (([0.1, 0.5, 0.9], [0, 0.6, 0.5], [1, 0.5, 0]), "krw must be non-decreasing"),
    (([0.1, 0.5, 0.9], [0, 0.5, 1], [1, 0.5, 0.6]), "kro must be non-increasing"),
    (([0.1, 0.5, 0.9], [0, 0.5, 1.2], [1, 0.5, 0]), "krw must lie in"),
    (([0.1, 0.5], [0, 0.5, 1], [1, 0.5, 0]), "equal lengths"),
    (([0.1, 0.5, 0.9], [0, 0, 0], [1, 0, 0]), "swc \\+ sor"),
])
def test_table_validation(columns, message):
    with pytest.raises(ValueError, match=message):
        TableRelPerm(*columns)
