"""The conservative scheme: its virtual faces against a half-space twin, its matrix against a
dense twin, exactness for linear fields on every kind of cloud, antisymmetric fluxes that
balance, and convergence on graded (16:1) and layered (25:1) clouds."""

import numpy as np
import pytest

from resim import inclusion_lattice, lattice, perturbed_lattice, solve_pressure
from resim.meshless.faces import virtual_faces
from resim.meshless.generators import cloud_from_points, tensor_lattice
from resim.meshless.refined import refined_lattice
from resim.meshless.schemes.conservative import ConservativeScheme
from resim.verification.manufactured import SmoothSolution, constant_tensor_source
from resim.verification.convergence import TENSORS

import reference
from manufactured import fitted_rate, relative_l2_error

ANISOTROPIC = {1: np.array([[2.5]]),
               2: np.array([[12.0, 5.0], [5.0, 12.0]]),
               3: np.array([[3.0, 1.0, 0.5], [1.0, 4.0, 0.2], [0.5, 0.2, 5.0]])}
SLOPES = {1: np.array([[[0.7]]]),                                  # dM/dx_c, [c, a, b]
          2: np.array([[[10.0, 2.0], [2.0, 4.0]], [[6.0, 2.0], [2.0, 1.0]]]),
          3: np.array([[[1.0, 0.3, 0.1], [0.3, 2.0, 0.2], [0.1, 0.2, 1.5]],
                       [[0.5, 0.0, 0.2], [0.0, 1.0, 0.1], [0.2, 0.1, 0.3]],
                       [[0.2, 0.1, 0.0], [0.1, 0.4, 0.0], [0.0, 0.0, 0.8]]])}


def graded_edges(n, ratio, length=1.0):
    """n cell widths growing geometrically by ``ratio`` overall from 0 to ``length``."""
    widths = ratio ** (np.arange(n) / (n - 1))
    return np.concatenate([[0.0], np.cumsum(widths / widths.sum())]) * length


CLOUDS = {
    "1D lattice": lambda: lattice([0.0], [1.0], 1 / 40),
    "1D jittered": lambda: perturbed_lattice([0.0], [1.0], 1 / 40, 0.3, seed=1),
    "2D lattice": lambda: lattice([0, 0], [1, 1], 1 / 16),
    "2D jittered 0.2": lambda: perturbed_lattice([0, 0], [1, 1], 1 / 16, 0.2, seed=2),
    "2D jittered 0.4": lambda: perturbed_lattice([0, 0], [1, 1], 1 / 16, 0.4, seed=3),
    "2D graded 10:1": lambda: tensor_lattice([graded_edges(20, 10.0), graded_edges(16, 10.0)]),
    "2D layered 25:1": lambda: tensor_lattice([np.linspace(0, 25, 17), np.linspace(0, 1, 17)],
                                              jitter=0.25, seed=4),
    "2D refined 16:1": lambda: refined_lattice([0, 0], [1, 1], 1 / 8, [[0.3, 0.4]], 4, 0.4,
                                               jitter=0.25, seed=5),
    "3D lattice": lambda: lattice([0] * 3, [1] * 3, 1 / 6),
    "3D jittered 0.25": lambda: perturbed_lattice([0] * 3, [1] * 3, 1 / 6, 0.25, seed=6),
    "3D layered 50:1": lambda: tensor_lattice([np.linspace(0, 400, 9), np.linspace(0, 400, 9),
                                               np.linspace(0, 8, 9)], jitter=0.2, seed=7),
}


@pytest.fixture(scope="module", params=sorted(CLOUDS))
def cloud_and_scheme(request):
    cloud = CLOUDS[request.param]()
    return request.param, cloud, ConservativeScheme(cloud)


# ---------------------------------------------------------------- faces

@pytest.mark.parametrize("label, make", [
    ("2D jittered, particles on the box", lambda: perturbed_lattice([0, 0], [1, 1], 0.125, 0.3,
                                                                   seed=8)),
    ("2D refined", lambda: refined_lattice([0, 0], [1, 1], 0.25, [[0.2, 0.7]], 2, 0.3,
                                           jitter=0.2, seed=9)),
    ("2D layered (metric)", lambda: tensor_lattice([np.linspace(0, 25, 9), np.linspace(0, 1, 9)],
                                                   jitter=0.25, seed=10)),
    ("3D jittered", lambda: perturbed_lattice([0] * 3, [1] * 3, 0.25, 0.25, seed=11)),
])
def test_faces_match_a_half_space_twin(label, make):
    """Every cell against the intersection of its bisector half-spaces and the box (scipy),
    computed in the cloud's metric (coordinates over axis_scale) and mapped back."""
    cloud = make()
    faces = virtual_faces(cloud)
    scale = cloud.axis_scale
    twin = reference.voronoi_faces(cloud.points / scale, cloud.lower / scale, cloud.upper / scale)
    factor = float(np.prod(scale))
    ours = {(a, b): k for k, (a, b) in enumerate(zip(faces.left, faces.right))}
    theirs = {(a, b): k for k, (a, b) in enumerate(zip(twin["left"], twin["right"]))}
    assert set(ours) == set(theirs)
    order = [ours[key] for key in sorted(theirs)]
    twin_order = [theirs[key] for key in sorted(theirs)]
    area = factor * twin["area"][twin_order] / scale
    size = np.abs(area).max()
    # measured <= 1.1e-14 of the largest face (areas), 1.4e-15 of the box (centroids), 3.8e-14
    # (volumes)
    assert np.abs(faces.area[order] - area).max() <= 1e-11 * size
    assert np.abs(faces.centroid[order] - twin["centroid"][twin_order] * scale).max() <= \
        1e-11 * np.abs(cloud.upper - cloud.lower).max()
    np.testing.assert_allclose(faces.volumes, factor * twin["volumes"], rtol=1e-11)
    np.testing.assert_allclose(faces.boundary_area_vectors(), factor * twin["boundary"] / scale,
                               rtol=0, atol=1e-11 * size)


def test_cells_tile_the_box_and_meet_the_volume_identity(cloud_and_scheme):
    """Closure sum_J A_IJ + sides = 0 and sum_J A_IJ (x_IJ - x_I)^T + sides = V_I Id: the two
    identities that make a flux form exact for linear fields."""
    label, cloud, scheme = cloud_and_scheme
    faces = scheme.faces
    n, d = cloud.points.shape
    x = cloud.points
    closure = faces.boundary_area_vectors()
    np.add.at(closure, faces.left, faces.area)
    np.add.at(closure, faces.right, -faces.area)
    moment = np.zeros((n, d, d))
    np.add.at(moment, faces.left, np.einsum("fa,fb->fab", faces.area, faces.centroid - x[faces.left]))
    np.add.at(moment, faces.right,
              -np.einsum("fa,fb->fab", faces.area, faces.centroid - x[faces.right]))
    normals = faces.side_normals()
    for side in range(2 * d):
        moment += np.einsum("n,a,nb->nab", faces.side_area[:, side], normals[side],
                            faces.side_centroid[:, side] - x)
    box = float(np.prod(cloud.upper - cloud.lower))
    # measured: closure <= 7.7e-16 of the largest face, identity <= 5.8e-14 of V_I
    assert np.abs(closure).max() <= 1e-13 * np.abs(faces.area).max()
    assert np.abs(moment - faces.volumes[:, None, None] * np.eye(d)).max(axis=(1, 2)).max() <= \
        1e-11 * faces.volumes.min()
    assert faces.volumes.sum() == pytest.approx(box, rel=1e-13)
    assert np.all(faces.volumes > 0)


# ---------------------------------------------------------------- matrix against the twin

def random_spd_field(n, d, seed):
    rng = np.random.default_rng(seed)
    root = rng.normal(size=(n, d, d))
    return np.einsum("nab,ncb->nac", root, root) + 0.5 * np.eye(d)


@pytest.mark.parametrize("label", ["jittered, random tensors", "inclusion x100",
                                   "inclusion /100", "3D jittered, linear M"])
def test_matrix_matches_dense_twin(label):
    """The sparse matrix against a dense one written from the definition (reference.py), on
    the twin's own faces: smooth random fields, material jumps both ways with interface
    particles, and a linear M (faces moved to their centroids)."""
    if label.startswith("3D"):
        cloud = perturbed_lattice([0] * 3, [1] * 3, 0.25, 0.25, seed=12)
        tensor = ANISOTROPIC[3] + np.einsum("nc,cab->nab", cloud.points, SLOPES[3])
    elif label.startswith("jittered"):
        cloud = perturbed_lattice([0, 0], [1, 1], 0.125, 0.3, seed=13)
        tensor = random_spd_field(cloud.n_particles, 2, seed=14)
    else:
        cloud = inclusion_lattice([0, 0], [1, 1], 0.125, [0.5, 0.5], 0.3)
        tensor = random_spd_field(cloud.n_particles, 2, seed=15)
        tensor[cloud.region == 1] *= 100.0 if label.endswith("x100") else 0.01
    ours = ConservativeScheme(cloud)
    matrix = ours.matrix(ours.fill(tensor, None)).toarray()
    twin_faces = reference.voronoi_faces(cloud.points, cloud.lower, cloud.upper)
    twin = reference.conservative_matrix(cloud.points, twin_faces, tensor, cloud.interface)
    # measured <= 7.3e-15 of the largest entry
    assert np.abs(matrix - twin).max() <= 1e-10 * np.abs(twin).max()


# ---------------------------------------------------------------- exactness

def linear_case(cloud, tensor_kind):
    """(M(x) -> (N, d, d), p (N,), g, grad p (d,)) for p = 17 + a.x and a constant or a
    linear M = M_0 + sum_c SLOPES[c] (x_c - lower_c) / L_c (L the box lengths):
    g = -div(M a) = -sum_c SLOPES[c, c, :] . a / L_c."""
    d = cloud.dimension
    a = np.array([11.0, 5.0, -3.0])[:d]
    lengths = cloud.upper - cloud.lower
    slopes = SLOPES[d] / lengths[:, None, None]

    def mobility(x):
        value = np.broadcast_to(ANISOTROPIC[d], (x.shape[0], d, d))
        if tensor_kind == "linear":
            value = value + np.einsum("nc,cab->nab", x - cloud.lower, slopes)
        return np.ascontiguousarray(value)

    source = -float(np.einsum("ccb->b", slopes) @ a) if tensor_kind == "linear" else 0.0
    return mobility, 17.0 + cloud.points @ a, source, a


def side_outflows(faces, mobility, gradient):
    """(N,) -sum_sides A_s n_s . M(x_s) grad p over every cell's box sides."""
    normals = faces.side_normals()
    out = np.zeros(faces.volumes.size)
    for side in range(normals.shape[0]):
        tensor = mobility(faces.side_centroid[:, side])
        out -= faces.side_area[:, side] * np.einsum("a,nab,b->n", normals[side], tensor, gradient)
    return out


@pytest.mark.parametrize("tensor_kind", ["constant", "linear"])
def test_linear_pressure_is_exact_at_every_particle(cloud_and_scheme, tensor_kind):
    """sum of the face outflows + the exact outflow through the box sides = V g, boundary
    particles included, for a constant and a linearly varying M."""
    label, cloud, scheme = cloud_and_scheme
    mobility, pressure, source, gradient = linear_case(cloud, tensor_kind)
    tensor = mobility(cloud.points)
    outflow = scheme.volumes * (scheme.matrix(scheme.fill(tensor, None)) @ pressure)
    residual = outflow + side_outflows(scheme.faces, mobility, gradient) - scheme.volumes * source
    scale = np.abs(scheme.flux_matrix(scheme.flux_data(tensor)) @ pressure).max()
    # measured <= 5e-14 of the largest face flux (2D), 2.0e-12 on the 3D 50:1 layers
    assert np.abs(residual).max() <= 1e-10 * scale


def test_constants_have_no_flux(cloud_and_scheme):
    label, cloud, scheme = cloud_and_scheme
    d = cloud.dimension
    tensor = random_spd_field(cloud.n_particles, d, seed=16)
    flux = scheme.flux_matrix(scheme.flux_data(tensor))
    assert np.abs(flux @ np.ones(cloud.n_particles)).max() <= 1e-13 * abs(flux).max()


# ---------------------------------------------------------------- fluxes and balances

@pytest.mark.parametrize("label", ["2D lattice", "2D jittered 0.4", "3D jittered 0.25",
                                   "2D refined 16:1"])
def test_solve_gives_antisymmetric_fluxes_that_balance(label):
    """info.fluxes is antisymmetric to the bit; every free particle's outflow equals its
    source; the prescribed-pressure particles' rates close the global balance."""
    cloud = CLOUDS[label]()
    d, n = cloud.dimension, cloud.n_particles
    rng = np.random.default_rng(17)
    source = rng.uniform(-1.0, 1.0, n)
    fixed = cloud.boundary_mask & (cloud.points[:, 0] < cloud.lower[0] + 0.3)
    pressure, info = solve_pressure(cloud, ANISOTROPIC[d], dirichlet=(fixed, np.zeros(fixed.sum())),
                                    source=source, rtol=1e-14, return_info=True)
    fluxes = info.fluxes
    assert (fluxes + fluxes.T).count_nonzero() == 0
    volumes = ConservativeScheme(cloud).volumes
    outflow = np.asarray(fluxes.sum(axis=1)).ravel()
    scale = np.abs(volumes * source).max()
    # measured (direct solves): free-particle balances <= 1.1e-14 of the largest V g, global
    # balance <= 4.4e-16
    assert info.balance_error <= 1e-12
    assert np.abs((outflow - volumes * source)[~fixed]).max() <= 1e-12 * scale
    assert abs(info.dirichlet_rates.sum() - (volumes * source).sum()) <= 1e-12 * np.abs(
        volumes * source).sum()
    assert info.dirichlet_rates.shape == (fixed.sum(),)


def test_balances_hold_for_any_pressure():
    """Conservation is algebraic: for a random pressure the outflows of all particles sum to
    zero (no boundary flux), whatever the solve."""
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 16, 0.4, seed=18)
    scheme = ConservativeScheme(cloud)
    tensor = random_spd_field(cloud.n_particles, 2, seed=19)
    pressure = np.random.default_rng(20).normal(size=cloud.n_particles)
    outflow = scheme.volumes * (scheme.matrix(scheme.fill(tensor, None)) @ pressure)
    flux = scheme.flux_matrix(scheme.flux_data(tensor)) @ pressure
    assert abs(outflow.sum()) <= 1e-13 * np.abs(flux).sum()


# ---------------------------------------------------------------- convergence

def convergence(make, levels, solution_map=np.eye(2), isotropic=False):
    """(spacings, errors) of the Table 1 problem (non-diagonal tensor) pulled back through
    x = solution_map xi onto the clouds make(level): p(x) = P(solution_map^-1 x),
    M = solution_map M_T solution_map^T (or the identity if ``isotropic``)."""
    solution = SmoothSolution(1.0)
    inverse = np.linalg.inv(solution_map)
    tensor = np.eye(2) if isotropic else solution_map @ np.asarray(TENSORS["non-diagonal"]) @ \
        solution_map.T
    spacings, errors = [], []
    for level in levels:
        cloud, spacing = make(level)
        xi = cloud.points @ inverse.T
        hessian = np.einsum("ab,nbc,dc->nad", inverse.T, solution.hessian(xi), inverse.T)
        exact = solution.pressure(xi)
        mask = cloud.boundary_mask
        pressure = solve_pressure(cloud, tensor, dirichlet=(mask, exact[mask]),
                                  source=constant_tensor_source(tensor, hessian), rtol=1e-12)
        spacings.append(spacing)
        errors.append(relative_l2_error(cloud, pressure, exact))
    return spacings, errors


LAYERED = np.diag([25.0, 1.0])


@pytest.mark.parametrize("label, make, levels, solution_map, isotropic, rate", [
    # measured alpha 1.80 and 1.57 (errors 8.1e-3 .. 6.7e-4 and 6.6e-3 .. 7.6e-4; the last
    # halving 1.82 and 1.91): the 2:1 transitions between refinement zones are pre-asymptotic
    ("refined 16:1", lambda k: (refined_lattice([0, 0], [1, 1], 1 / 8 / 2 ** k, [[0.3, 0.3]],
                                                4, 0.5), 1 / 8 / 2 ** k), range(3), np.eye(2),
     False, 1.7),
    ("refined 16:1, jittered 0.25",
     lambda k: (refined_lattice([0, 0], [1, 1], 1 / 8 / 2 ** k, [[0.3, 0.3]], 4, 0.5,
                                jitter=0.25, seed=k), 1 / 8 / 2 ** k), range(3), np.eye(2),
     False, 1.5),
    # measured alpha 1.83
    ("graded 10:1 lattice", lambda k: (tensor_lattice([graded_edges(16 * 2 ** k, 10.0)] * 2),
                                       1 / 2 ** k), range(4), np.eye(2), False, 1.8),
    # measured 1.93, 1.91: the tensor in the layers' metric (scaled Table 1)
    ("layered 25:1 lattice", lambda k: (tensor_lattice([np.linspace(0, 25, 16 * 2 ** k + 1),
                                                        np.linspace(0, 1, 16 * 2 ** k + 1)]),
                                        1 / 2 ** k), range(4), LAYERED, False, 1.9),
    ("layered 25:1, jittered 0.25",
     lambda k: (tensor_lattice([np.linspace(0, 25, 16 * 2 ** k + 1),
                                np.linspace(0, 1, 16 * 2 ** k + 1)], jitter=0.25, seed=k),
                1 / 2 ** k), range(4), LAYERED, False, 1.9),
    # isotropic K in 25:1 layers: 1.91 on the lattice; jittered 0.25 only 1.32 (errors 4.3e-3
    # .. 2.8e-4 from 16^2 to 128^2): lateral offsets of 25 % between layers make the flux
    # rest on the least-squares gradients, which are first order there
    ("layered 25:1, isotropic K", lambda k: (tensor_lattice(
        [np.linspace(0, 25, 16 * 2 ** k + 1), np.linspace(0, 1, 16 * 2 ** k + 1)]), 1 / 2 ** k),
     range(4), LAYERED, True, 1.9),
    ("layered 25:1, isotropic K, jittered 0.25", lambda k: (tensor_lattice(
        [np.linspace(0, 25, 16 * 2 ** k + 1), np.linspace(0, 1, 16 * 2 ** k + 1)], jitter=0.25,
        seed=k), 1 / 2 ** k), range(4), LAYERED, True, 1.25),
])
def test_second_order_on_graded_and_layered_clouds(label, make, levels, solution_map, isotropic,
                                                   rate):
    spacings, errors = convergence(make, levels, solution_map, isotropic)
    alpha = fitted_rate(spacings, errors)
    print(f"{label}: errors {['%.2e' % e for e in errors]}, alpha {alpha:.3f}")
    last = float(np.log(errors[-2] / errors[-1]) / np.log(spacings[-2] / spacings[-1]))
    assert alpha >= rate and last >= rate


# ---------------------------------------------------------------- bad input

def test_collinear_points_get_a_clear_error():
    points = np.column_stack([np.linspace(0, 1, 11), np.full(11, 0.5)])
    cloud = cloud_from_points(points, spacing=0.1)
    with pytest.raises(ValueError, match=r"particles \[0, 1, 2, .*fewer than 2 directions.*"
                                         r"no smoothing ratio"):
        ConservativeScheme(cloud)
