"""The kernel pressure schemes (paper and consistent): kernels against dense twins, exactness,
moment properties; the registry. The conservative scheme has its own tests
(test_conservative.py)."""

import numpy as np
import pytest

from resim import inclusion_lattice, lattice, perturbed_lattice
from resim.meshless.schemes import DEFAULT_SCHEME, SCHEMES
from resim.pressure.system import PressureSystem
from resim.pressure.boundary import parse_flux_boundary
from resim.meshless.schemes import scheme_class

import reference
from manufactured import on_face

PAPER_SCHEMES = ("scalar", "split", "tensor")
SMOOTHING_RATIOS = (1.2, 1.5, 2.0)
ALL_SCHEMES = tuple(name for name, cls in SCHEMES.items() if not cls.conservative)
ANISOTROPIC = {1: np.array([[2.5]]),
               2: np.array([[12.0, 5.0], [5.0, 12.0]]),
               3: np.array([[3.0, 1.0, 0.5], [1.0, 4.0, 0.2], [0.5, 0.2, 5.0]])}


def constant_tensor(cloud, scheme):
    d = cloud.dimension
    value = 3.0 * np.eye(d) if scheme == "scalar" else ANISOTROPIC[d]
    return np.ascontiguousarray(np.broadcast_to(value, (cloud.n_particles, d, d)))


def random_spd_field(n, d, seed, isotropic=False):
    rng = np.random.default_rng(seed)
    if isotropic:
        return rng.uniform(0.5, 3.0, n)[:, None, None] * np.eye(d)
    root = rng.normal(size=(n, d, d))
    return np.einsum("nab,ncb->nac", root, root) + 0.5 * np.eye(d)


def operator_scale(matrix, pressure):
    """max_I sum_J |S_IJ| |p_J|: what round-off in S p is measured against."""
    return float(np.max(abs(matrix) @ np.abs(pressure)))


def test_registry():
    assert set(SCHEMES) == {"scalar", "split", "tensor", "consistent", "conservative",
                            "monotone"}
    assert DEFAULT_SCHEME == "conservative"
    assert scheme_class("default") is SCHEMES["conservative"]
    assert [name for name, cls in SCHEMES.items() if cls.conservative] == ["conservative",
                                                                            "monotone"]
    assert [name for name, cls in SCHEMES.items() if cls.nonlinear] == ["monotone"]
    for name, cls in SCHEMES.items():
        assert cls.name == name
    with pytest.raises(ValueError, match=r"unknown scheme 'mpfa'; valid schemes: .*consistent"):
        scheme_class("mpfa")


# ---------------------------------------------------------------- kernels against twins

@pytest.fixture(scope="module")
def twin_cloud():
    return perturbed_lattice([0.0, 0.0], [1.0, 1.0], 0.125, 0.2, seed=8, smoothing_ratio=1.4)


def flux_boundary_on_left_and_top(cloud):
    mask = on_face(cloud, 0, 0) | on_face(cloud, 1, 1)
    normals = cloud.boundary_normals[mask] + 0.1  # not the cloud's own: the twin must follow
    return parse_flux_boundary((mask, normals, np.linspace(-1, 1, mask.sum())), cloud)


@pytest.mark.parametrize("scheme", PAPER_SCHEMES)
@pytest.mark.parametrize("with_flux_rows", [False, True])
def test_paper_scheme_fill_matches_dense_twin(twin_cloud, scheme, with_flux_rows):
    cloud = twin_cloud
    tensor = random_spd_field(cloud.n_particles, 2, seed=1, isotropic=scheme == "scalar")
    flux = flux_boundary_on_left_and_top(cloud) if with_flux_rows else None
    system = PressureSystem(cloud, scheme, flux=flux)
    ours = system.full_matrix(tensor).toarray()
    geometry = reference.dense_geometry(cloud.points, cloud.volumes, cloud.smoothing)
    rows = np.flatnonzero(flux.mask) if with_flux_rows else ()
    twin = reference.paper_matrix(scheme, geometry, tensor, rows,
                                  flux.normals if flux else None,
                                  flux.area_per_volume if flux else None)
    scale = np.abs(twin).max()
    assert np.abs(ours - twin).max() < 1e-11 * scale
    # the sparse pattern holds every non-zero of the twin
    assert np.abs(twin[ours == 0]).max(initial=0.0) < 1e-11 * scale


@pytest.mark.parametrize("with_flux_rows", [False, True])
def test_consistent_fill_matches_dense_twin(twin_cloud, with_flux_rows):
    cloud = twin_cloud
    tensor = random_spd_field(cloud.n_particles, 2, seed=2)
    flux = flux_boundary_on_left_and_top(cloud) if with_flux_rows else None
    system = PressureSystem(cloud, "consistent", flux=flux)
    ours = system.full_matrix(tensor).toarray()
    first_moment = np.zeros((cloud.n_particles, 2))
    if with_flux_rows:
        rows = np.flatnonzero(flux.mask)
        first_moment[rows] = -flux.area_per_volume[rows, None] * np.einsum(
            "kab,kb->ka", tensor[rows], flux.normals[rows])
    twin, _ = reference.consistent_matrix(cloud.points, cloud.volumes, cloud.smoothing, tensor,
                                          first_moment)
    assert np.abs(ours - twin).max() < 1e-10 * np.abs(twin).max()


@pytest.mark.parametrize("scheme", ALL_SCHEMES)
def test_fill_with_interface_particles_matches_dense_twin(scheme):
    # An inclusion cloud: region 1 inside the circle, interface particles on it. Pair means
    # across an interface particle take the other particle's mobility (pair_means.py).
    cloud = inclusion_lattice([0, 0], [1, 1], 0.125, [0.5, 0.5], 0.3, smoothing_ratio=1.4)
    assert cloud.interface.sum() >= 10
    isotropic = scheme == "scalar"
    tensor = random_spd_field(cloud.n_particles, 2, seed=3, isotropic=isotropic)
    tensor[cloud.region == 1] *= 100.0
    ours = PressureSystem(cloud, scheme).full_matrix(tensor).toarray()
    if scheme == "consistent":
        twin, _ = reference.consistent_matrix(cloud.points, cloud.volumes, cloud.smoothing, tensor,
                                              interface=cloud.interface)
    else:
        geometry = reference.dense_geometry(cloud.points, cloud.volumes, cloud.smoothing)
        twin = reference.paper_matrix(scheme, geometry, tensor, interface=cloud.interface)
    assert np.abs(ours - twin).max() < 1e-10 * np.abs(twin).max()


def test_consistent_transmissibilities_satisfy_their_moment_conditions(twin_cloud):
    # Independent of any twin: T_IJ = -S_IJ must have zero first moment (inside), half
    # second moment M, and rows summing to zero, for a constant M on a jittered cloud.
    cloud = twin_cloud
    tensor = constant_tensor(cloud, "consistent")
    flux = flux_boundary_on_left_and_top(cloud)
    matrix = PressureSystem(cloud, "consistent", flux=flux).full_matrix(tensor).toarray()
    T = -matrix.copy()
    np.fill_diagonal(T, 0.0)
    np.testing.assert_allclose(matrix.sum(axis=1), 0.0, atol=1e-12 * np.abs(matrix).max())
    x = cloud.points[None, :, :] - cloud.points[:, None, :]
    first = np.einsum("ij,ija->ia", T, x)
    second = 0.5 * np.einsum("ij,ija,ijb->iab", T, x, x)
    M = ANISOTROPIC[2]
    np.testing.assert_allclose(second, np.broadcast_to(M, second.shape), rtol=0, atol=1e-12 * 12)
    target = np.zeros_like(first)
    target[flux.mask] = -flux.area_per_volume[flux.mask, None] * (flux.normals[flux.mask] @ M)
    np.testing.assert_allclose(first, target, rtol=0, atol=1e-12 * np.abs(target).max())


# ---------------------------------------------------------------- exactness

def exactness_clouds():
    return {
        (1, 0.0): dict(lower=[0.0], upper=[1.0], spacing=1 / 40),
        (1, 0.2): dict(lower=[0.0], upper=[1.0], spacing=1 / 40),
        (2, 0.0): dict(lower=[0.0, 0.0], upper=[1.0, 1.0], spacing=1 / 20),
        (2, 0.2): dict(lower=[0.0, 0.0], upper=[1.0, 1.0], spacing=1 / 20),
        (3, 0.0): dict(lower=[0.0] * 3, upper=[1.0] * 3, spacing=1 / 8),
        (3, 0.2): dict(lower=[0.0] * 3, upper=[1.0] * 3, spacing=1 / 8),
    }


def make_cloud(dimension, jitter, **overrides):
    arguments = dict(exactness_clouds()[(dimension, jitter)])
    arguments.update(overrides)
    if jitter:
        return perturbed_lattice(jitter=jitter, seed=dimension, **arguments)
    return lattice(**arguments)


@pytest.mark.parametrize("smoothing_ratio", SMOOTHING_RATIOS)
@pytest.mark.parametrize("dimension, jitter", list(exactness_clouds()))
@pytest.mark.parametrize("scheme", ALL_SCHEMES)
def test_linear_fields_are_exact(scheme, dimension, jitter, smoothing_ratio):
    cloud = make_cloud(dimension, jitter, smoothing_ratio=smoothing_ratio)
    matrix = PressureSystem(cloud, scheme).full_matrix(constant_tensor(cloud, scheme))
    pressure = 17.0 + cloud.points @ np.array([11.0, 5.0, -3.0])[:dimension]
    residual = matrix @ pressure
    # measured: <= 8.7e-16 of the operator scale
    assert np.abs(residual).max() < 1e-10 * operator_scale(matrix, pressure)
    assert np.abs(matrix @ np.ones(cloud.n_particles)).max() < 1e-12 * abs(matrix).max()


def heterogeneous_linear_mobility(points):
    """M(r) of eq. (33b)."""
    x, y = points[:, 0], points[:, 1]
    tensor = np.empty((points.shape[0], 2, 2))
    tensor[:, 0, 0] = 10 + 10 * x + 6 * y
    tensor[:, 0, 1] = tensor[:, 1, 0] = 2 + 2 * x + 2 * y
    tensor[:, 1, 1] = 4 + 4 * x + y
    return tensor


@pytest.mark.parametrize("smoothing_ratio", SMOOTHING_RATIOS)
@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_tensor_scheme_exact_for_linear_heterogeneous_mobility(jitter, smoothing_ratio):
    # Paper Fig. 1b: p = 11x + 5y + 17 with M of (33b): div(M grad p) = 120 + 27 = 147.
    cloud = make_cloud(2, jitter, smoothing_ratio=smoothing_ratio)
    matrix = PressureSystem(cloud, "tensor").full_matrix(heterogeneous_linear_mobility(cloud.points))
    pressure = 11 * cloud.points[:, 0] + 5 * cloud.points[:, 1] + 17
    # every particle, boundary included; measured max |S p + 147| = 9.5e-11
    assert np.abs(matrix @ pressure + 147.0).max() < 1e-10 * operator_scale(matrix, pressure)
    assert np.abs(matrix @ pressure + 147.0).max() < 1e-9


def test_consistent_scheme_is_exact_for_linear_pressure_in_linear_mobility():
    # Smooth fields take the arithmetic pair tensor, so the first moment of the stencil is
    # div M exactly and (33b) gives S p = -147 at every particle (measured |S p + 147| <=
    # 6e-11, i.e. 4e-13 relative, on the 4.9 m square; neighbour contrasts stay below 2).
    for spacing, jitter in ((0.1, 0.0), (0.05, 0.2), (0.025, 0.2)):
        cloud = perturbed_lattice([0, 0], [1, 1], spacing, jitter, seed=0, smoothing_ratio=1.5)
        matrix = PressureSystem(cloud, "consistent").full_matrix(
            heterogeneous_linear_mobility(cloud.points))
        pressure = 11 * cloud.points[:, 0] + 5 * cloud.points[:, 1] + 17
        assert np.abs(matrix @ pressure + 147.0).max() <= 1e-10 * 147


def quadratic(dimension):
    hessian = {1: np.array([[11.0]]),
               2: np.array([[11.0, 3.0], [3.0, 12.0]]),
               3: np.array([[11.0, 3.0, -1.0], [3.0, 12.0, 2.0], [-1.0, 2.0, 9.0]])}[dimension]
    slope = np.array([1.0, -2.0, 0.5])[:dimension]

    def value(points):
        return 0.5 * np.einsum("na,ab,nb->n", points, hessian, points) + points @ slope + 1.0
    return value, hessian


@pytest.mark.parametrize("smoothing_ratio", SMOOTHING_RATIOS)
@pytest.mark.parametrize("dimension", [1, 2, 3])
@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_consistent_scheme_reproduces_quadratics_at_every_particle(dimension, jitter,
                                                                    smoothing_ratio):
    cloud = make_cloud(dimension, jitter, smoothing_ratio=smoothing_ratio)
    tensor = constant_tensor(cloud, "consistent")
    value, hessian = quadratic(dimension)
    matrix = PressureSystem(cloud, "consistent").full_matrix(tensor)
    exact = -np.sum(ANISOTROPIC[dimension] * hessian)
    # measured: <= 2.0e-13 relative, boundary particles included
    assert np.abs(matrix @ value(cloud.points) - exact).max() < 1e-10 * abs(exact)


@pytest.mark.parametrize("dimension, spacing, smoothing_ratio, reach", [
    (1, 1 / 40, 1.5, 5), (2, 1 / 20, 1.5, 5), (3, 1 / 12, 1.2, 5)])
@pytest.mark.parametrize("scheme", PAPER_SCHEMES)
def test_paper_schemes_reproduce_quadratics_on_the_lattice_interior_only(
        scheme, dimension, spacing, smoothing_ratio, reach):
    cloud = lattice([0.0] * dimension, [1.0] * dimension, spacing, smoothing_ratio=smoothing_ratio)
    tensor = constant_tensor(cloud, scheme)
    value, hessian = quadratic(dimension)
    matrix = PressureSystem(cloud, scheme).full_matrix(tensor)
    exact = -np.sum(tensor[0] * hessian)
    error = np.abs(matrix @ value(cloud.points) - exact) / abs(exact)
    # particles whose two-ring support is entire and symmetric: the one-ring reaches 2 lattice
    # steps, and the half-volume boundary particles must stay out of every neighbour's support
    inner = np.all((cloud.points > reach * spacing - 1e-9)
                   & (cloud.points < 1 - reach * spacing + 1e-9), axis=1)
    assert inner.sum() >= 3
    assert error[inner].max() < 1e-10  # measured <= 2.4e-13
    # near the boundary the paper schemes are not second-order consistent (paper, Fig. 2);
    # measured: >= 0.28 relative
    assert error[cloud.boundary_mask].max() > 0.1
