"""Second-order transport (numerics.transport_order = 2): convergence on a smooth advected
profile, bounds and exact conservation on lattices and jittered clouds, and the simulator
with it and every transport effect on."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.special import erf

import resim
from resim.fluids.mobility import PhaseMobility
from resim.fluids.relperm import CoreyRelPerm
from resim.meshless.schemes.conservative import ConservativeScheme
from resim.simulator.transport.second_order import (
    SecondOrderTransport,
    compression_weights,
)
from resim.simulator.transport.stencil import pair_stencil
from resim.simulator.transport.upwind import UpwindTransport

SWC = SOR = 0.1
LINEAR = CoreyRelPerm(SWC, SOR, 1.0, 1.0)   # f_w = (S - swc) / (1 - swc - sor) at equal mu
MU = 1e-3
VELOCITY = 1.0            # [m/s] along x, unit porosity
WIDTH, START, END_TIME = 0.08, 0.3, 0.3


def profile(x, time):
    """The advected smooth front: S from 1 - sor (behind) to swc (ahead), centre moving at
    u / (1 - swc - sor)."""
    centre = START + VELOCITY * time / (1.0 - SWC - SOR)
    return SWC + 0.5 * (1.0 - SWC - SOR) * (1.0 - erf((x - centre) / WIDTH))


def channel(spacing, jitter=0.0):
    """(cloud, scheme) of the unit x 0.1 channel."""
    lower, upper = [0.0, 0.0], [1.0, 0.1]
    if jitter:
        cloud = resim.perturbed_lattice(lower, upper, spacing, jitter, seed=3, layout="cell")
    else:
        cloud = resim.lattice(lower, upper, spacing, layout="cell")
    return cloud, ConservativeScheme(cloud)


def uniform_flow(scheme, n):
    """(pair fluxes (N, N) CSR, inflow (N,), outflow (N,)) [m^3/s] of u = (VELOCITY, 0)."""
    faces = scheme.faces
    flux = VELOCITY * faces.area[:, 0]
    matrix = sp.csr_matrix((np.concatenate([flux, -flux]),
                            (np.concatenate([faces.left, faces.right]),
                             np.concatenate([faces.right, faces.left]))), shape=(n, n))
    inflow = VELOCITY * faces.side_area[:, 0]
    outflow = VELOCITY * faces.side_area[:, 1]
    # the flux form's faces close every cell: the cells' balances are exact to round-off
    net = np.asarray(matrix.sum(axis=1)).ravel() - inflow + outflow
    assert np.abs(net).max() < 1e-12 * VELOCITY * 0.1
    return matrix.sorted_indices(), inflow, outflow


def advect(spacing, order, jitter=0.0, cfl=0.9, end_time=END_TIME, compression=True):
    """(points, saturation, pore volume, water in the domain over time) after advecting the
    profile to ``end_time`` with the transport of ``order`` (``compression`` False: the
    reconstruction's superbee weight set to zero, van Leer's limiter alone)."""
    cloud, scheme = channel(spacing, jitter)
    n = cloud.n_particles
    flux, inflow, outflow = uniform_flow(scheme, n)
    mobility = PhaseMobility(LINEAR, MU, MU)
    pore = scheme.volumes.copy()
    transport = UpwindTransport(flux, inflow * 1.0, inflow, outflow, pore, None,
                                mobility.max_fractional_flow_derivative, np.zeros(n), None,
                                False)
    if order == 2:
        transport = SecondOrderTransport(transport, pair_stencil(scheme, cloud.points), flux,
                                         mobility)
        if not compression:
            transport.weights[:] = 0.0
    x = cloud.points[:, 0]
    saturation = profile(x, 0.0)
    rate = transport.advection_rates.max()
    steps = int(np.ceil(end_time * rate / (cfl * transport.cfl_factor)))
    dt = end_time / steps
    water = [pore @ saturation]
    injected = produced = 0.0
    for _ in range(steps):
        lam_w, lam_o = mobility.phases(saturation)
        step = transport.advance(saturation, (lam_w, lam_o), lam_w / (lam_w + lam_o), dt)
        injected += dt * inflow.sum()
        produced += dt * outflow @ step.fraction
        saturation = step.saturation
        water.append(pore @ saturation - injected + produced)
    return cloud.points, saturation, pore, np.array(water)


def l1_error(points, saturation, pore):
    exact = profile(points[:, 0], END_TIME)
    return float(pore @ np.abs(saturation - exact) / pore.sum())


def fitted_rate(spacings, errors):
    return np.polyfit(np.log(spacings), np.log(errors), 1)[0]


SPACINGS = (1 / 50, 1 / 100, 1 / 200)


def test_order_two_takes_the_first_order_step():
    # one MUSCL-Hancock stage per step at the first-order CFL limit
    cloud, scheme = channel(1 / 20)
    flux, inflow, outflow = uniform_flow(scheme, cloud.n_particles)
    mobility = PhaseMobility(LINEAR, MU, MU)
    base = UpwindTransport(flux, inflow, inflow, outflow, scheme.volumes.copy(), None,
                           mobility.max_fractional_flow_derivative, np.zeros(cloud.n_particles),
                           None, False)
    transport = SecondOrderTransport(base, pair_stencil(scheme, cloud.points), flux, mobility)
    assert transport.cfl_factor == base.cfl_factor == 1.0
    np.testing.assert_array_equal(transport.advection_rates, base.advection_rates)


def test_compression_weight_is_one_for_a_linear_fractional_flow_only():
    linear = compression_weights(PhaseMobility(LINEAR, MU, MU).fractional_flow_table)
    assert linear.min() > 1.0 - 1e-6        # round-off of the table's differences: 1.5e-9
    corey = compression_weights(PhaseMobility(CoreyRelPerm(SWC, SOR, 2.0, 2.0), 1e-3, 5e-3)
                                .fractional_flow_table)
    # zero but in a narrow band about the inflection point (measured: 5.0 % of the points)
    assert np.mean(corey > 0.0) < 0.06 and corey[0] == corey[-1] == 0.0


@pytest.mark.parametrize("compression", [True, False])
def test_order_two_converges_at_rate_above_1_7_on_a_smooth_profile(compression):
    # measured at cfl 0.9: f_w linear, so superbee (compression): rate 2.00, L1 9.7e-4,
    # 2.4e-4, 6.1e-5; van Leer alone: rate 2.01, L1 2.6e-4, 6.4e-5, 1.6e-5; order 1: rate
    # 0.96, L1 4.3e-3, 2.2e-3, 1.1e-3
    errors = {order: [l1_error(*advect(h, order, compression=compression)[:3])
                      for h in SPACINGS] for order in (1, 2)}
    assert fitted_rate(SPACINGS, errors[2]) >= 1.7
    assert 0.9 < fitted_rate(SPACINGS, errors[1]) < 1.1  # upwinding: first order
    assert errors[2][-1] < 0.1 * errors[1][-1]          # measured 0.055 and 0.014


@pytest.mark.parametrize("compression", [True, False])
@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_order_two_stays_in_bounds_and_conserves_water_to_round_off(jitter, compression):
    # a sharp front (the limiters' work) on a lattice and on a jittered cloud
    _, saturation, _, water = advect(1 / 80, 2, jitter, end_time=0.25,
                                     compression=compression)
    assert saturation.min() >= SWC - 1e-14 and saturation.max() <= 1 - SOR + 1e-14
    assert np.abs(water - water[0]).max() <= 1e-13 * water[0]



CASES = {   # coarse and short: the bounds and balances, not the answers
    "quarter_five_spot": {"particles.spacing": 30.0, "particles.jitter": 0.3,
                          "schedule.end_pvi": 0.5},
    "cross_section_waterflood": {"particles.spacing": 6.0, "schedule.end_pvi": 0.3},
    "gravity_segregation": {"particles.spacing": 2.0, "schedule.end": 400 * 86400.0},
    "compressible_depletion": {"particles.spacing": 30.0},
    "stress_sensitive": {"particles.spacing": 30.0, "schedule.end_pvi": 0.3},
}


def shipped(name, settings):
    from pathlib import Path

    case = resim.load_case(Path(__file__).resolve().parents[2] / "cases" / f"{name}.toml")
    case.numerics.transport_order = 2
    for key, value in settings.items():
        section, field = key.split(".")
        setattr(getattr(case, section), field, value)
    return case


@pytest.mark.parametrize("name", list(CASES))
def test_shipped_cases_with_order_two_keep_bounds_and_water_balance(name):
    case = shipped(name, CASES[name])
    dataset = resim.run(case)
    saturation = dataset["water_saturation"].values
    low, high = case.relperm.swc, 1.0 - case.relperm.sor
    assert saturation.min() >= low - 1e-10 and saturation.max() <= high + 1e-10
    assert np.abs(dataset["water_volume_balance_relative"].values).max() <= 1e-12


def buckley_leverett_l1(order, spacing=2.0, report_pvi=0.25):
    """L1 error (pore-volume weighted) of the shipped Buckley-Leverett channel at 0.25 PVI."""
    from pathlib import Path

    from resim.verification.buckley_leverett import buckley_leverett_profile

    case = resim.load_case(Path(__file__).resolve().parents[2] / "cases" / "buckley_leverett.toml")
    case.particles.spacing = spacing
    case.numerics.transport_order = order
    case.schedule.end_pvi = case.schedule.report_every_pvi = report_pvi
    dataset = resim.run(case)
    saturation = dataset["water_saturation"].values[-1]
    pore = dataset["pore_volume"].values
    length = float(case.model.geometry.upper[0] - case.model.geometry.lower[0])
    exact = buckley_leverett_profile(case.relperm, case.fluid.water.viscosity,
                                     case.fluid.oil.viscosity, case.initial.water_saturation,
                                     dataset["x"].values / length / float(dataset["pvi"][-1]))
    return float(pore @ np.abs(saturation - exact) / pore.sum())


def test_order_two_halves_the_buckley_leverett_error_at_the_shipped_spacing():
    first, second = buckley_leverett_l1(1), buckley_leverett_l1(2)
    # measured at 2 m: 3.64e-3 and 1.49e-3 (ratio 2.45; 4.94e-3 and 1.63e-3 with the step
    # of max f_w', before the local CFL sharpened the first-order front)
    assert second < 0.45 * first
    assert second < 2e-3
