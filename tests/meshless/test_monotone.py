"""The monotone scheme: inside the prescribed extremes on hard anisotropic cases where the
linear schemes are not, the conservative solution wherever nothing needs limiting, positive
sources only raising the pressure, antisymmetric fluxes, and clear refusals."""

import numpy as np
import pytest

from resim import lattice, perturbed_lattice, solve_pressure
from resim.meshless.schemes.monotone import MonotoneScheme
from resim.scene.case import Numerics
from resim.verification.manufactured import rotated_tensor

STRONG = {angle: rotated_tensor(angle, (1.0, 1e-3)) for angle in (30.0, 67.5)}


def two_fixed_particles(cloud):
    """No-flow box, the pressure fixed to 0 and 1 at the particles nearest (0.3, 0.5), (0.7, 0.5)."""
    near = [int(np.argmin(np.linalg.norm(cloud.points - x, axis=1))) for x in ([0.3, 0.5],
                                                                               [0.7, 0.5])]
    mask = np.zeros(cloud.n_particles, bool)
    mask[near] = True
    values = np.zeros(cloud.n_particles)
    values[near[1]] = 1.0
    return mask, values[mask]


CLOUDS = {"lattice 45^2": lambda: lattice([0, 0], [1, 1], 1 / 44),
          "jittered 0.25, 45^2": lambda: perturbed_lattice([0, 0], [1, 1], 1 / 44, 0.25, seed=1)}


@pytest.fixture(scope="module", params=sorted(CLOUDS))
def hard_case(request):
    cloud = CLOUDS[request.param]()
    return request.param, cloud, two_fixed_particles(cloud)


@pytest.mark.parametrize("angle", sorted(STRONG))
def test_the_monotone_scheme_stays_between_the_fixed_values(hard_case, angle):
    label, cloud, dirichlet = hard_case
    linear = solve_pressure(cloud, STRONG[angle], dirichlet=dirichlet, scheme="conservative")
    pressure, info = solve_pressure(cloud, STRONG[angle], dirichlet=dirichlet, scheme="monotone",
                                    return_info=True)
    print(f"{label}, {angle} deg: conservative [{linear.min():.3f}, {linear.max():.3f}], "
          f"monotone [{pressure.min():.3e}, {1 - pressure.max():.3e} below 1], "
          f"{info.nonlinear.iterations} iterations, last change {info.nonlinear.history[-1]:.1e}, "
          f"{info.nonlinear.limited_faces} limited faces, balance {info.balance_error:.1e}")
    # measured: the linear conservative scheme leaves [0, 1] by 0.4 to 0.8 on these
    assert linear.min() < -0.1 and linear.max() > 1.1
    # every iterate solves an M-matrix system: inside [0, 1] whether converged or not
    assert pressure.min() >= -1e-12 and pressure.max() <= 1 + 1e-12
    assert info.nonlinear.limited_faces > 0
    # measured: the largest change per Picard step falls to 1.6e-5 .. 2.7e-4 of the range in
    # the 400 steps (not converged: balance errors 4e-3 .. 9e-2, reported in info)
    assert info.nonlinear.history[-1] < 1e-3
    assert info.nonlinear.history[-1] < 1e-2 * info.nonlinear.history[0]
    assert info.balance_error < 0.2


def test_fluxes_of_the_monotone_scheme_are_antisymmetric_and_balance_when_converged():
    """A milder case (anisotropy 10 at 30 degrees, a uniform positive source) where the
    Picard iteration converges: the limited face fluxes balance every free particle."""
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 24, 0.25, seed=2)
    mobility = rotated_tensor(30.0, (1.0, 0.1))
    boundary = cloud.boundary_mask
    values = np.where(cloud.points[:, 0] < 0.5, 0.0, 1.0)[boundary]
    pressure, info = solve_pressure(cloud, mobility, dirichlet=(boundary, values),
                                    source=np.full(cloud.n_particles, 5.0), scheme="monotone",
                                    return_info=True)
    assert info.nonlinear.converged and info.nonlinear.limited_faces > 0
    assert (info.fluxes + info.fluxes.T).count_nonzero() == 0
    # measured: 25 iterations, 4 limited faces, balance 1.1e-8 at the 1e-8 stopping change
    assert info.balance_error <= 1e-7
    assert pressure.min() >= -1e-12        # the source may lift it above 1, never below 0


def test_nothing_limited_gives_the_conservative_solution():
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 16, 0.25, seed=3)
    boundary = cloud.boundary_mask
    exact = 1.0 + cloud.points @ np.array([0.3, 0.7])
    options = dict(dirichlet=(boundary, exact[boundary]), return_info=True)
    mobility = np.array([[2.0, 0.5], [0.5, 1.0]])
    linear, _ = solve_pressure(cloud, mobility, scheme="conservative", **options)
    monotone, info = solve_pressure(cloud, mobility, scheme="monotone", **options)
    assert info.nonlinear.iterations == 0 and info.nonlinear.limited_faces == 0
    np.testing.assert_allclose(monotone, linear, rtol=0, atol=1e-13)   # same equations
    np.testing.assert_allclose(monotone, exact, rtol=0, atol=1e-12)   # linear exactness kept


def test_a_positive_source_only_raises_the_pressure(hard_case):
    label, cloud, dirichlet = hard_case
    source = np.zeros(cloud.n_particles)
    source[int(np.argmin(np.linalg.norm(cloud.points - [0.5, 0.2], axis=1)))] = 1e3
    pressure = solve_pressure(cloud, STRONG[30.0], dirichlet=dirichlet, source=source,
                              scheme="monotone")
    assert pressure.min() >= -1e-12          # the lower bound holds; the source lifts the top


def test_the_limiter_keeps_every_face_weight_in_the_unit_interval():
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 12, 0.3, seed=4)
    scheme = MonotoneScheme(cloud)
    tensor = np.broadcast_to(STRONG[30.0], (cloud.n_particles, 2, 2)).copy()
    flux_data, tau = scheme.flux_parts(tensor)
    assert np.all(tau > 0)                   # the two-point part is an M-matrix
    pressure = np.random.default_rng(5).uniform(0, 1, cloud.n_particles)
    alpha, correction = scheme.limited_weights(flux_data, tau, pressure,
                                               np.zeros(cloud.n_particles, bool))
    assert np.all((alpha >= 0) & (alpha <= 1)) and 0 < np.count_nonzero(alpha < 1) < alpha.size


def test_refusals_name_what_would_work():
    cloud = lattice([0, 0], [1, 1], 0.125)
    with pytest.raises(ValueError, match="needs a prescribed pressure"):
        solve_pressure(cloud, np.eye(2), scheme="monotone")
    with pytest.raises(ValueError, match="does not depend on the pressure.*'conservative'"):
        solve_pressure(cloud, lambda points, p: np.broadcast_to(np.eye(2), (len(p), 2, 2)),
                       dirichlet=(cloud.boundary_mask, np.zeros(cloud.boundary_mask.sum())),
                       scheme="monotone")
    with pytest.raises(ValueError, match=r"numerics.scheme: 'monotone' is a nonlinear scheme.*"
                                         r"'conservative'"):
        Numerics(scheme="monotone").validate((), "two-phase")
