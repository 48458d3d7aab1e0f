"""Flux recovery (resim.simulator.fluxes): antisymmetric pair fluxes that balance the sources.

The meshless operator is not a flux form (docs/numerics.md): the raw pair fluxes
V_I S_IJ (p_J - p_I) of the consistent scheme are not antisymmetric on a jittered cloud.
recover_fluxes must return fluxes that are exactly antisymmetric and whose net outflow is the
prescribed one at every particle.
"""

import math

import numpy as np
import pytest
import scipy.sparse as sp

import resim
from resim.pressure.linear_solvers import solve_linear
from resim.pressure.system import PressureSystem, build_scheme
from resim.scene.case import FaceBoundary
from resim.simulator.faces import face_conditions
from resim.simulator.fluxes import recover_fluxes

THICKNESS = 10.0                      # [m]
VISCOSITY = 1e-3                      # [Pa s]
PERMEABILITY = 1e-13 * np.array([[2.0, 0.5], [0.5, 1.0]])   # [m^2], anisotropic, full tensor
INJECTION = 1e-3                      # [m^3/s]
PRODUCER_BHP = 1e7                    # [Pa]
OUTLET_PRESSURE = 1.2e7               # [Pa]


def jittered_problem(outlet):
    """A 21 x 21 vertex lattice (10 m), jitter 0.25, with a rate injector and a BHP producer.

    outlet: False for a closed (no-flow) box, True for a pressure face at xmax as well.
    Returns (system matrix S without well terms, pressure, bulk volumes, prescribed net
    outflow b, fixed mask, injector, producer).
    """
    cloud = resim.perturbed_lattice([0.0, 0.0], [200.0, 200.0], 10.0, 0.25, seed=3)
    n = cloud.n_particles
    faces = [FaceBoundary("xmax", "pressure", pressure=OUTLET_PRESSURE)] if outlet else []
    scheme = build_scheme("consistent", cloud)
    dirichlet, flux, _ = face_conditions(faces, cloud, THICKNESS, scheme)
    system = PressureSystem(cloud, scheme, dirichlet, flux)
    bulk = cloud.volumes * THICKNESS
    injector = int(np.argmin(np.linalg.norm(cloud.points - [50.0, 60.0], axis=1)))
    producer = int(np.argmin(np.linalg.norm(cloud.points - [120.0, 140.0], axis=1)))
    # BHP producer: implicit sink WI lambda (p_bhp - p_I) / V_I, WI = 2 pi k H / ln 2
    coefficient = 2 * math.pi * 1e-13 * THICKNESS / math.log(2.0) / VISCOSITY / bulk[producer]
    source = np.zeros(n)
    diagonal = np.zeros(n)
    source[injector] = INJECTION / bulk[injector]
    source[producer] = coefficient * PRODUCER_BHP
    diagonal[producer] = coefficient
    matrix = system.full_matrix(np.broadcast_to(PERMEABILITY / VISCOSITY, (n, 2, 2)).copy())
    reduced, rhs = system.reduced_from(system.with_diagonal(matrix, diagonal), source,
                                       has_sink=True)
    unknowns, _ = solve_linear(reduced, rhs, "direct")
    pressure = system.expand(unknowns)
    produced = coefficient * bulk[producer] * (PRODUCER_BHP - pressure[producer])  # < 0
    net = np.zeros(n)
    net[injector] = INJECTION
    # closed box: the producer takes exactly what is injected (as impes._balanced_rates
    # does); with an outlet it takes its well-model rate and the outlet absorbs the rest
    net[producer] = produced if outlet else -INJECTION
    return matrix, pressure, bulk, net, dirichlet.mask, injector, producer


def raw_pair_fluxes(matrix, pressure, bulk):
    """V_I S_IJ (p_J - p_I) (off-diagonal CSR) [m^3/s]: the operator's own pair fluxes."""
    scaled = (sp.diags(bulk) @ matrix).tocsr()
    scaled.setdiag(0.0)
    scaled.eliminate_zeros()
    rows = np.repeat(np.arange(scaled.shape[0]), np.diff(scaled.indptr))
    data = scaled.data * (pressure[scaled.indices] - pressure[rows])
    return sp.csr_matrix((data, scaled.indices, scaled.indptr), shape=scaled.shape)


@pytest.fixture(scope="module", params=[False, True], ids=["closed", "outlet"])
def problem(request):
    matrix, pressure, bulk, net, fixed, injector, producer = jittered_problem(request.param)
    fluxes = recover_fluxes(matrix, pressure, bulk, net, fixed, "direct")
    return matrix, pressure, bulk, net, fixed, fluxes


def test_recovered_fluxes_are_exactly_antisymmetric(problem):
    *_, fluxes = problem
    flux = fluxes.flux
    scale = abs(flux).max()
    assert scale > 0
    # measured: |F + F^T| max = 0.0 exactly (W symmetric by construction, times p_J - p_I)
    assert abs(flux + flux.T).max() <= 1e-15 * scale
    assert np.all(flux.diagonal() == 0.0)


def test_recovered_fluxes_balance_the_prescribed_outflow_at_every_particle(problem):
    matrix, pressure, bulk, net, fixed, fluxes = problem
    outflow = fluxes.net_outflow()
    free = ~fixed
    print(f"max balance error / q = {np.abs(outflow[free] - net[free]).max() / INJECTION:.2e}")
    # measured: max |sum_J F_IJ - b_I| / q = 2.3e-16 (closed), 2.7e-16 (outlet)
    assert np.abs(outflow[free] - net[free]).max() <= 1e-12 * INJECTION
    # every particle with no source really passes on exactly what it receives
    quiet = free & (net == 0.0)
    assert quiet.sum() > 400
    assert np.abs(outflow[quiet]).max() <= 1e-12 * INJECTION
    # the fixed-pressure particles absorb the remainder: globally nothing is lost
    assert abs(outflow.sum()) <= 1e-12 * INJECTION
    if fixed.any():
        # here the outlet (120 bar) feeds the producer (100 bar): measured +1.91e-3 m^3/s
        assert outflow[fixed].sum() == pytest.approx(-net[free].sum(), rel=1e-10)
        assert abs(outflow[fixed].sum()) > 0.1 * INJECTION


def test_raw_meshless_pair_fluxes_are_not_antisymmetric(problem):
    matrix, pressure, bulk, net, fixed, fluxes = problem
    raw = raw_pair_fluxes(matrix, pressure, bulk)
    asymmetry = abs(raw + raw.T).max() / abs(raw).max()
    print(f"raw pair-flux asymmetry |F + F^T|max / |F|max = {asymmetry:.3f}")
    # measured: 0.25 (closed) and 0.55 (outlet) on this jittered cloud: the scheme's own pair
    # fluxes cannot drive an upwind transport that conserves water
    assert asymmetry > 0.1


def test_recovered_fluxes_stay_close_to_the_symmetrised_operator(problem):
    """The correction is a small fraction of the flux (it fixes the balance, not the field)."""
    *_, fluxes = problem
    ratio = fluxes.correction_norm / fluxes.antisymmetric_norm
    print(f"largest correction / largest symmetrised flux = {ratio:.3f}")
    # measured: 0.038 (closed), 0.122 (outlet)
    assert 0.0 < ratio < 0.25


def test_closed_domain_meshless_operator_is_not_conservative():
    """Why the recovery is needed: sum_I V_I (S p)_I != 0 on a jittered closed box."""
    matrix, pressure, bulk, net, fixed, injector, producer = jittered_problem(False)
    # the operator's sources: V (S p) = injection at the injector, the BHP rate at the producer
    discrete = bulk * (matrix @ pressure)
    imbalance = abs(discrete.sum()) / INJECTION
    print(f"closed-box imbalance of the meshless operator: {imbalance:.3e} of the injection")
    # measured: 5.1e-2 (the producer's well-model rate is 94.9% of the injection)
    assert 1e-3 < imbalance < 0.2
    raw = raw_pair_fluxes(matrix, pressure, bulk)
    assert np.allclose(np.asarray(raw.sum(axis=1)).ravel(), discrete,
                       atol=1e-9 * INJECTION)


def test_iterative_recovery_balances_to_round_off_of_each_throughput():
    """gmres-amg (tolerance RECOVERY_TOLERANCE) on 3721 particles: the balance must still hold to
    round-off of every particle's own throughput, or the transport drifts (test_impes)."""
    cloud = resim.perturbed_lattice([0.0, 0.0], [600.0, 600.0], 10.0, 0.25, seed=8)
    n = cloud.n_particles
    scheme = build_scheme("consistent", cloud)
    dirichlet, flux, _ = face_conditions([], cloud, THICKNESS, scheme)
    system = PressureSystem(cloud, scheme, dirichlet, flux)
    matrix = system.full_matrix(np.broadcast_to(PERMEABILITY / VISCOSITY, (n, 2, 2)).copy())
    bulk = cloud.volumes * THICKNESS
    x, y = cloud.points.T
    pressure = 1e7 + 1e5 * np.log(np.hypot(x - 600.0, y - 600.0) + 10.0)  # smooth, radial-ish
    net = np.zeros(n)
    net[int(np.argmin(np.hypot(x, y)))] = INJECTION
    net[int(np.argmin(np.hypot(x - 600.0, y - 600.0)))] = -INJECTION
    fluxes = recover_fluxes(matrix, pressure, bulk, net, np.zeros(n, bool), "gmres-amg")
    positive = fluxes.flux.maximum(0.0)
    throughput = np.asarray(positive.sum(axis=1)).ravel() + np.maximum(-net, 0.0)
    error = np.abs(fluxes.net_outflow() - net) / throughput
    print(f"largest balance error / own throughput: {error.max():.2e}")
    # measured 8.0e-16 (commit 73bf27c: remainder routed along a spanning tree); the recovery
    # of commit 9f6442e left 2.1e-11 of the throughput (the gmres remainder)
    assert error.max() <= 1e-13
    assert abs(fluxes.flux + fluxes.flux.T).max() <= 1e-15 * abs(fluxes.flux).max()
