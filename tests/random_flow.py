"""Circulating, balanced transport fluxes for the upwind transport's tests: the fluxes that
``recover_fluxes`` makes of a *random* pressure field on a jittered cloud (they go every
way), balanced for one injector and one producer."""

import numpy as np

import resim
from resim.pressure.system import PressureSystem, build_scheme
from resim.simulator.faces import face_conditions
from resim.simulator.fluxes import recover_fluxes
from resim.simulator.transport.upwind import transport_operator

THICKNESS, POROSITY = 10.0, 0.2
RATE = 2e-3                                   # [m^3/s]


def random_pressure_flow():
    """(TransportOperator, pressure (N,) [Pa]) on a 21 x 21 jittered cloud of 200 m x 200 m:
    the water injector near (40, 40) m and the producer near (160, 150) m at RATE."""
    cloud = resim.perturbed_lattice([0.0, 0.0], [200.0, 200.0], 10.0, 0.25, seed=5)
    n = cloud.n_particles
    scheme = build_scheme("consistent", cloud)
    dirichlet, flux, _ = face_conditions([], cloud, THICKNESS, scheme)
    system = PressureSystem(cloud, scheme, dirichlet, flux)
    matrix = system.full_matrix(np.broadcast_to(1e-10 * np.eye(2), (n, 2, 2)).copy())
    bulk = cloud.volumes * THICKNESS
    pressure = 1e7 + 2e4 * np.random.default_rng(7).standard_normal(n)
    injector = int(np.argmin(np.linalg.norm(cloud.points - [40.0, 40.0], axis=1)))
    producer = int(np.argmin(np.linalg.norm(cloud.points - [160.0, 150.0], axis=1)))
    net = np.zeros(n)
    net[injector], net[producer] = RATE, -RATE
    fluxes = recover_fluxes(matrix, pressure, bulk, net, np.zeros(n, bool), "direct")
    water = np.zeros(n)
    water[injector] = RATE
    outflow = np.zeros(n)
    outflow[producer] = RATE
    return transport_operator(fluxes.flux, water, water.copy(), outflow, POROSITY * bulk), \
        pressure
