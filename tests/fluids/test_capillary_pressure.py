import numpy as np
import pytest

from resim.fluids.capillary_pressure import (BrooksCorey, TablePc, VanGenuchten,
                                             capillary_diffusion_table)
from resim.fluids.tables import lookup, table_lookup
from resim.fluids.relperm import CoreyRelPerm

SWC, SOR = 0.2, 0.1
MU_W, MU_O = 1e-3, 5e-3  # Pa s


def brooks_corey():
    return BrooksCorey(entry_pressure=1e4, pore_size_index=2.0, swc=SWC, sor=SOR)


def van_genuchten():
    return VanGenuchten(alpha=1e-4, n=2.0, swc=SWC, sor=SOR)


def table():
    return TablePc(sw=[0.2, 0.4, 0.6, 0.8], pc=[5e4, 2e4, 2e4, 0.0])


def analytic_curves():
    return [brooks_corey(), van_genuchten(), BrooksCorey(2e3, 0.7, 0.1, 0.25, max_pressure=5e4),
            VanGenuchten(2e-5, 3.5, 0.0, 0.0, max_pressure=3e5)]


ANALYTIC_IDS = ["brooks-corey", "van-genuchten", "brooks-corey-low-cap", "van-genuchten-low-cap"]


def saturation_at(curve, se):
    return curve.swc + ((1 - curve.sor) - curve.swc) * np.asarray(se)


def central_difference(function, sw, step=1e-7):
    return (function(sw + step) - function(sw - step)) / (2 * step)


def uncapped_saturations(curve, count=41):
    """Interior saturations strictly between the cap start and 1 - sor."""
    se_cap = curve.cap_normalised_saturation
    se = np.linspace(se_cap + 0.02, 0.98, count)
    return saturation_at(curve, se)


def test_names():
    assert (BrooksCorey.name, VanGenuchten.name, TablePc.name) == (
        "brooks-corey", "van-genuchten", "table")


def test_brooks_corey_value_and_end_point():
    curve = brooks_corey()
    # p_e S_e**(-1/lambda) at S_e = 0.5, lambda = 2: 1e4 / sqrt(0.5)
    assert float(curve.pressure(saturation_at(curve, 0.5))) == pytest.approx(
        14142.135623730950, rel=1e-12)
    assert curve.pressure(1 - SOR) == pytest.approx(1e4, rel=1e-14)
    assert np.all(curve.pressure([0.95, 1.0]) == 1e4)
    assert curve.max_pressure == 1e6  # default 100 p_e


def test_van_genuchten_value_and_end_point():
    curve = van_genuchten()
    # m = 1/2; S_e = 1/4: S_e**(-2) - 1 = 15, p_c = 1e4 sqrt(15)
    assert float(curve.pressure(saturation_at(curve, 0.25))) == pytest.approx(
        38729.833462074170, rel=1e-12)
    assert float(curve.pressure(1 - SOR)) == 0.0
    assert np.all(curve.pressure([0.95, 1.0]) == 0.0)
    assert curve.max_pressure == pytest.approx(1e6, rel=1e-15)  # default 100 / alpha


@pytest.mark.parametrize("curve", analytic_curves(), ids=ANALYTIC_IDS)
def test_derivative_matches_central_difference(curve):
    sw = uncapped_saturations(curve)
    assert np.allclose(curve.derivative(sw), central_difference(curve.pressure, sw),
                       rtol=1e-6, atol=0)
    assert np.all(curve.derivative(sw) < 0)


@pytest.mark.parametrize("curve", analytic_curves(), ids=ANALYTIC_IDS)
def test_derivative_is_zero_where_capped_or_clipped(curve):
    below_cap = np.linspace(0.0, curve.cap_saturation, 7)[:-1]
    above = np.linspace(1 - curve.sor, 1.0, 5)
    assert np.all(curve.derivative(below_cap) == 0)
    assert np.all(curve.derivative(above) == 0)
    assert curve.derivative(curve.cap_saturation + 1e-9) < 0


@pytest.mark.parametrize("curve", analytic_curves(), ids=ANALYTIC_IDS)
def test_saturation_inverts_pressure(curve):
    sw = uncapped_saturations(curve, count=201)
    assert np.allclose(curve.saturation(curve.pressure(sw)), sw, rtol=0, atol=1e-12)


@pytest.mark.parametrize("curve", analytic_curves() + [table()], ids=ANALYTIC_IDS + ["table"])
def test_pressure_is_monotone_finite_and_capped(curve):
    sw = np.linspace(-0.1, 1.1, 2401)
    pressure = curve.pressure(sw)
    assert np.all(np.isfinite(pressure))
    assert np.all(np.diff(pressure) <= 0)
    assert pressure.max() == curve.max_pressure
    assert np.all(curve.derivative(sw) <= 0)


@pytest.mark.parametrize("curve", analytic_curves(), ids=ANALYTIC_IDS)
def test_cap_is_hit_exactly(curve):
    cap_start = curve.cap_saturation
    assert curve.swc < cap_start < 1 - curve.sor
    assert np.all(curve.pressure([0.0, curve.swc, cap_start - 1e-9]) == curve.max_pressure)
    assert float(curve.pressure(cap_start)) == pytest.approx(curve.max_pressure, rel=1e-12)
    assert float(curve.pressure(cap_start + 1e-12)) == pytest.approx(curve.max_pressure, rel=1e-6)
    assert float(curve.saturation(curve.max_pressure)) == cap_start
    assert float(curve.saturation(2 * curve.max_pressure)) == cap_start


def test_cap_start_values():
    # Brooks-Corey: S_e_cap = (p_e / cap)**lambda = 1e-4; van Genuchten: (1 + 100**2)**(-1/2)
    assert brooks_corey().cap_normalised_saturation == pytest.approx(1e-4, rel=1e-14)
    assert van_genuchten().cap_normalised_saturation == pytest.approx(1 / np.sqrt(10001),
                                                                      rel=1e-14)


def test_saturation_below_the_lowest_pressure_is_one_minus_sor():
    assert np.all(brooks_corey().saturation([0.0, 5e3, 1e4]) == 1 - SOR)
    assert np.all(van_genuchten().saturation([-1.0, 0.0]) == 1 - SOR)


def test_scalars_and_shapes():
    for curve in analytic_curves() + [table()]:
        assert curve.pressure(0.5).shape == ()
        assert curve.derivative(np.full(4, 0.5)).shape == (4,)
        assert curve.saturation(np.full((2, 3), 1e4)).shape == (2, 3)
        assert curve.pressure(np.array([1, 0])).dtype == float


def test_table_interpolation_and_extrapolation():
    curve = table()
    assert np.allclose(curve.pressure([0.0, 0.2, 0.3, 0.5, 0.7, 0.8, 1.0]),
                       [5e4, 5e4, 3.5e4, 2e4, 1e4, 0, 0], rtol=1e-14, atol=1e-9)
    # right-continuous slopes: the segment to the right of a node, zero beyond the table
    assert np.allclose(curve.derivative([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 0.9]),
                       [0, -1.5e5, -1.5e5, 0, 0, -1e5, 0, 0], rtol=1e-12, atol=1e-6)
    assert (curve.max_pressure, curve.cap_saturation) == (5e4, 0.2)
    assert (curve.swc, curve.sor) == pytest.approx((0.2, 0.2))


def test_table_inverse():
    curve = table()
    pc = [1e5, 5e4, 3.5e4, 2e4, 1e4, 0.0, -1.0]
    # the flat part at 2e4 returns its smallest saturation, 0.4
    assert np.allclose(curve.saturation(pc), [0.2, 0.2, 0.3, 0.4, 0.7, 0.8, 0.8],
                       rtol=0, atol=1e-15)
    sw = np.linspace(0.2, 0.8, 61)
    sw = sw[(sw <= 0.4) | (sw >= 0.6)]  # off the flat part the inverse is exact
    assert np.allclose(curve.saturation(curve.pressure(sw)), sw, rtol=0, atol=1e-12)


def test_table_with_flat_ends():
    curve = TablePc(sw=[0.1, 0.3, 0.7, 0.9], pc=[3e4, 3e4, 1e3, 1e3])
    assert float(curve.saturation(4e4)) == 0.1
    assert float(curve.saturation(1e3)) == 0.7
    assert float(curve.saturation(2e4)) == pytest.approx(0.3 + 0.4 * (1e4 / 2.9e4), abs=1e-15)


def corey_mobilities():
    relperm = CoreyRelPerm(swc=SWC, sor=SOR, nw=2.0, no=2.0)
    return (lambda s: relperm.water(s) / MU_W), (lambda s: relperm.oil(s) / MU_O)


def test_capillary_diffusion_table_against_direct_evaluation():
    water, oil = corey_mobilities()
    curve = brooks_corey()
    saturations, values = capillary_diffusion_table(curve, water, oil, SWC, 1 - SOR, points=401)
    assert saturations.shape == values.shape == (401,)
    assert saturations[0] == SWC and saturations[-1] == 1 - SOR
    # a mobility vanishes at both ends (CoreyRelPerm's kro(1 - sor) is only zero to round-off)
    assert values[0] == 0 and values[-1] <= 1e-20 * values.max()
    for i in (37, 200, 333):
        se = (saturations[i] - SWC) / (1 - SWC - SOR)
        lam_w, lam_o = se ** 2 / MU_W, (1 - se) ** 2 / MU_O
        slope = 1e4 / 2 * se ** -1.5 / (1 - SWC - SOR)  # |dp_c/dS_w| of Brooks-Corey
        assert values[i] == pytest.approx(lam_w * lam_o / (lam_w + lam_o) * slope, rel=1e-12)


@pytest.mark.parametrize("curve", analytic_curves() + [table()], ids=ANALYTIC_IDS + ["table"])
def test_capillary_diffusion_is_finite_and_non_negative(curve):
    water, oil = corey_mobilities()
    _, values = capillary_diffusion_table(curve, water, oil, 0.0, 1.0)
    assert values.shape == (4097,)
    assert np.all(np.isfinite(values)) and np.all(values >= 0)


def test_capillary_diffusion_of_vanishing_mobilities_is_zero():
    zero = lambda s: np.zeros_like(s)  # noqa: E731
    _, values = capillary_diffusion_table(brooks_corey(), zero, zero, 0.0, 1.0, points=11)
    assert np.all(values == 0)


def test_table_lookup_matches_np_interp():
    water, oil = corey_mobilities()
    table_s, table_v = capillary_diffusion_table(van_genuchten(), water, oil, SWC, 1 - SOR)
    saturations = np.random.default_rng(3).uniform(0.1, 1.0, 500)
    saturations = np.r_[saturations, table_s[[0, 1, 2048, -1]], 0.0, 1.0]
    expected = np.interp(saturations, table_s, table_v)
    kernel = np.array([table_lookup(s, table_s, table_v) for s in saturations])
    assert np.allclose(kernel, expected, rtol=0, atol=1e-14 * table_v.max())
    assert np.array_equal(lookup((table_s, table_v), saturations), expected)


@pytest.mark.parametrize("build, message", [
    (lambda: BrooksCorey(0.0, 2.0, SWC, SOR), "entry_pressure"),
    (lambda: BrooksCorey(-1e4, 2.0, SWC, SOR), "entry_pressure"),
    (lambda: BrooksCorey(float("nan"), 2.0, SWC, SOR), "entry_pressure"),
    (lambda: BrooksCorey(1e4, 0.0, SWC, SOR), "pore_size_index"),
    (lambda: BrooksCorey(1e4, 2.0, SWC, SOR, max_pressure=1e4), "max_pressure"),
    (lambda: BrooksCorey(1e4, 2.0, SWC, SOR, max_pressure=5e3), "max_pressure"),
    (lambda: BrooksCorey(1e4, 2.0, -0.1, SOR), "swc"),
    (lambda: BrooksCorey(1e4, 2.0, SWC, 1.5), "sor"),
    (lambda: BrooksCorey(1e4, 2.0, 0.6, 0.4), "swc \\+ sor"),
    (lambda: VanGenuchten(0.0, 2.0, SWC, SOR), "alpha"),
    (lambda: VanGenuchten(1e-4, 1.0, SWC, SOR), "n \\(van Genuchten"),
    (lambda: VanGenuchten(1e-4, 0.5, SWC, SOR), "n \\(van Genuchten"),
    (lambda: VanGenuchten(1e-4, 2.0, SWC, SOR, max_pressure=0.0), "max_pressure"),
    (lambda: VanGenuchten(1e-4, 2.0, SWC, SOR, max_pressure=np.inf), "max_pressure"),
    (lambda: TablePc([0.5, 0.3, 0.8], [3e4, 2e4, 0]), "sw must be strictly increasing"),
    (lambda: TablePc([0.3, 0.3, 0.8], [3e4, 2e4, 0]), "sw must be strictly increasing"),
    (lambda: TablePc([0.2, 0.5, 0.8], [2e4, 3e4, 0]), "pc must be non-increasing"),
    (lambda: TablePc([0.2, 0.5, 1.2], [3e4, 2e4, 0]), "sw must lie in"),
    (lambda: TablePc([0.2, 0.5, 0.8], [3e4, np.inf, 0]), "pc must be finite"),
    (lambda: TablePc([0.2, 0.5], [3e4, 2e4, 0]), "equal lengths"),
    (lambda: TablePc([0.2], [3e4]), "at least 2"),
])
def test_validation_names_the_parameter(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_diffusion_table_validation():
    water, oil = corey_mobilities()
    with pytest.raises(ValueError, match="lowest and highest"):
        capillary_diffusion_table(brooks_corey(), water, oil, 0.8, 0.2)
    with pytest.raises(ValueError, match="points"):
        capillary_diffusion_table(brooks_corey(), water, oil, 0.2, 0.8, points=1)
    with pytest.raises(ValueError, match="oil_mobility"):
        capillary_diffusion_table(brooks_corey(), water, lambda s: -oil(s), 0.2, 0.8)
