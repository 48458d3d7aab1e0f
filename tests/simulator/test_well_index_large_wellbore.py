"""Wells whose wellbore is larger than one particle (resim.simulator.well_index.well_connection),
the refusals of the single-particle index (radius against spacing, negative skin), and the
warning for wells that share a particle (resim.simulator.wells.place_wells).

Radial check: the connection's group receives the rate q with its weights (the sources
q w_i / V_i of the conservative scheme's cells), the exact steady radial solution of a well of
radius r_w (in the isotropic coordinates of K) is prescribed beyond 0.9 of the box
half-width, and the model's BHP p_G + q mu / J, p_G = sum w_i p_i, must equal the exact
wellbore pressure p_w; the error is given as a fraction of the drawdown between the outer
circle and the wellbore (a rate under BHP control is off by the same fraction).
"""

import logging
import math

import numpy as np
import pytest

import resim
from resim.pressure.system import build_scheme
from resim.scene.case import Well as WellSpec
from resim.simulator.well_index import (
    WellConnection,
    equivalent_wellbore,
    well_connection,
    well_index,
)
from resim.simulator.wells import place_wells

MILLIDARCY = 9.869233e-16
THICKNESS = 10.0                  # [m]
VISCOSITY = 1e-3                  # [Pa s]
WELLBORE_PRESSURE = 2e7           # [Pa]
RATE = 100.0 / 86400.0            # [m^3/s], injected
HALF_WIDTH = 40.0                 # [m], box [-L, L]^2 at spacing 1 m


def rotated(k_max, ratio, angle_degrees):
    """R diag(k_max, k_max / ratio) R^T (2, 2) [m^2]."""
    t = math.radians(angle_degrees)
    rotation = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    return rotation @ np.diag([k_max, k_max / ratio]) @ rotation.T


ISOTROPIC = rotated(100 * MILLIDARCY, 1.0, 0.0)
ANISOTROPIC = rotated(300 * MILLIDARCY, 10.0, 30.0)


@pytest.fixture(scope="module")
def clouds():
    box = ([-HALF_WIDTH] * 2, [HALF_WIDTH] * 2)
    return {"lattice": resim.lattice(*box, 1.0),
            "jittered": resim.perturbed_lattice(*box, 1.0, 0.25, seed=3)}


def radial_bhp_error(cloud, permeability, radius, skin=0.0, position=(0.0, 0.0)):
    """(BHP error / drawdown, connection) of a rate injector at ``position`` (see module doc)."""
    position = np.asarray(position, dtype=float)
    connection = well_connection(cloud, position, permeability, THICKNESS, radius, skin,
                                 "conservative")
    determinant = float(np.linalg.det(permeability))
    scaled = permeability / math.sqrt(determinant)
    offset = cloud.points - position
    rho = np.sqrt(np.einsum("ka,ab,kb->k", offset, np.linalg.inv(scaled), offset))
    wellbore = equivalent_wellbore(permeability, radius)
    slope = RATE * VISCOSITY / (2 * math.pi * math.sqrt(determinant) * THICKNESS)
    exact = WELLBORE_PRESSURE - slope * (np.log(np.maximum(rho, 1e-300) / wellbore) + skin)
    outer = 0.9 * rho[cloud.boundary_mask].min()
    fixed = rho >= outer
    volumes = build_scheme("conservative", cloud).volumes
    source = np.zeros(cloud.n_particles)
    group, weights = connection.particles, connection.weights
    source[group] = RATE / THICKNESS * weights / volumes[group]
    pressure = resim.solve_pressure(cloud, permeability / VISCOSITY,
                                    dirichlet=(fixed, exact[fixed]), source=source,
                                    solver="direct")
    bhp = weights @ pressure[group] + RATE * VISCOSITY / connection.index
    drawdown = slope * (math.log(outer / wellbore) + skin)
    return (bhp - WELLBORE_PRESSURE) / drawdown, connection


@pytest.mark.parametrize("cloud_name", ["lattice", "jittered"])
@pytest.mark.parametrize("ratio", [0.05, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5])
def test_group_connection_matches_the_radial_solution_of_a_finite_wellbore(clouds, cloud_name,
                                                                           ratio):
    # r_e = 0.1985 dx: r_w / dx = 0.05 keeps the single particle, 0.2 and above need a group
    error, connection = radial_bhp_error(clouds[cloud_name], ISOTROPIC, ratio * 1.0)
    print(f"{cloud_name} r_w/dx {ratio}: {connection.particles.size} particle(s), BHP error "
          f"{error:+.2e} of the drawdown")
    # measured |error|: lattice <= 1.3e-6, jittered <= 4.1e-3 (single particle, r_w = 0.05 dx,
    # off the jittered particle) and <= 1.3e-4 for the groups
    assert abs(error) <= (5e-3 if connection.particles.size == 1 and cloud_name == "jittered"
                          else 1e-3)
    assert connection.index > 0
    assert (connection.particles.size > 1) == (ratio >= 0.2)
    assert connection.weights.sum() == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("cloud_name", ["lattice", "jittered"])
@pytest.mark.parametrize("ratio", [0.5, 1.0])
def test_group_connection_in_an_anisotropic_medium(clouds, cloud_name, ratio):
    error, connection = radial_bhp_error(clouds[cloud_name], ANISOTROPIC, ratio)
    print(f"{cloud_name} 10:1 at 30 deg, r_w/dx {ratio}: {connection.particles.size} "
          f"particles, BHP error {error:+.2e}")
    assert connection.particles.size > 1
    assert abs(error) <= 1e-3          # measured <= 7.3e-5


@pytest.mark.parametrize("position", [(0.3, -0.2), (0.5, 0.5)])
def test_group_connection_of_a_well_between_particles(clouds, position):
    error, connection = radial_bhp_error(clouds["jittered"], ISOTROPIC, 0.6, position=position)
    assert connection.particles.size > 1
    assert abs(error) <= 1e-3


def test_group_connection_takes_a_negative_skin_as_a_larger_wellbore(clouds):
    error, connection = radial_bhp_error(clouds["lattice"], ISOTROPIC, 0.3, skin=-1.5)
    assert connection.particles.size > 5
    assert abs(error) <= 1e-3


def test_small_wellbore_keeps_the_single_particle_index(clouds):
    cloud = clouds["jittered"]
    connection = well_connection(cloud, np.array([0.2, 0.1]), ANISOTROPIC, THICKNESS, 0.05, 1.0,
                                 "conservative")
    assert isinstance(connection, WellConnection)
    nearest = int(np.argmin(np.linalg.norm(cloud.points - [0.2, 0.1], axis=1)))
    assert connection.particles.tolist() == [nearest]
    assert connection.index == well_index(ANISOTROPIC, THICKNESS, 0.05, 1.0, cloud.spacing,
                                          cloud.smoothing_ratio, "conservative")


def test_negative_skin_is_named_with_the_smallest_valid_skin():
    # r_e = 0.1985 * 20 m = 3.97 m, r_w = 0.1 m: ln(r_e / r_w) = 3.681, so skin -5 is refused
    with pytest.raises(ValueError) as raised:
        well_index(ISOTROPIC, THICKNESS, 0.1, -5.0, 20.0, 1.2, "conservative")
    message = str(raised.value)
    assert message.startswith("well skin -5 is too negative for this well: ln(r_e / r_w') + "
                              "skin = 3.681 - 5 = -1.319 must be positive")
    assert "the smallest valid skin for it is just above -3.681" in message
    assert not message.startswith("well radius")


def test_a_wellbore_larger_than_the_particle_names_the_spacing_it_needs():
    with pytest.raises(ValueError) as raised:
        well_index(ISOTROPIC, THICKNESS, 0.1, 0.0, 0.25, 1.2, "conservative")
    message = str(raised.value)
    assert message.startswith("well radius 0.1 m (skin 0) is larger than the well particle's "
                              "equivalent radius")
    assert "r_e = 0.04963 m" in message
    assert "use a particle spacing above 0.5038 m, or a radius below 0.04963 m" in message


# ------------------------------------------------------------- wells that share a particle

def placed(specs):
    cloud = resim.lattice([0.0, 0.0], [200.0, 200.0], 20.0)
    tensor = np.broadcast_to(ISOTROPIC, (cloud.n_particles, 2, 2)).copy()
    return place_wells(specs, cloud, tensor, THICKNESS, "conservative")


def test_two_producers_in_one_particle_are_warned_about(caplog):
    specs = [WellSpec("P1", np.array([101.0, 99.0]), "producer", bhp=1e7),
             WellSpec("P2", np.array([95.0, 104.0]), "producer", bhp=1e7),
             WellSpec("P3", np.array([20.0, 20.0]), "producer", bhp=1e7)]
    with caplog.at_level(logging.WARNING, logger="resim"):
        wells = placed(specs)
    assert wells[0].particle == wells[1].particle != wells[2].particle
    assert len(caplog.records) == 1
    message = caplog.records[0].getMessage()
    assert message.startswith(f"wells 'P1' and 'P2' are placed in the same particle "
                              f"{wells[0].particle} at [100.0, 100.0] (they are 7.81 m apart, "
                              "the particle spacing is 20 m)")
    assert "act as one well of their combined rate" in message


def test_an_injector_and_a_producer_in_one_particle_are_a_short_circuit(caplog):
    specs = [WellSpec("I", np.array([100.0, 100.0]), "injector", rate=1e-3),
             WellSpec("P", np.array([100.0, 100.0]), "producer", bhp=1e7)]
    with caplog.at_level(logging.WARNING, logger="resim"):
        placed(specs)
    assert len(caplog.records) == 1
    assert "an injector and a producer in one particle short-circuit" in \
        caplog.records[0].getMessage()


def test_separate_wells_are_not_warned_about(caplog):
    specs = [WellSpec("I", np.array([0.0, 0.0]), "injector", rate=1e-3),
             WellSpec("P", np.array([200.0, 200.0]), "producer", bhp=1e7)]
    with caplog.at_level(logging.WARNING, logger="resim"):
        placed(specs)
    assert caplog.records == []
