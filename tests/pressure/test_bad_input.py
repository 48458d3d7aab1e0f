"""Bad input to solve_pressure: a ValueError whose message names the problem, never a NaN."""

import numpy as np
import pytest

from resim import lattice, solve_pressure
from resim.meshless.schemes import SCHEMES


@pytest.fixture(scope="module")
def cloud():
    return lattice([0, 0], [1, 1], 0.1, smoothing_ratio=1.5)


def dirichlet_of(cloud, value=0.0):
    mask = cloud.boundary_mask
    return mask, np.full(mask.sum(), value)


def test_a_valid_call_for_reference(cloud):
    pressure = solve_pressure(cloud, np.eye(2), dirichlet=dirichlet_of(cloud), source=1.0)
    assert np.all(np.isfinite(pressure)) and pressure.max() > 0.05


@pytest.mark.parametrize("case, match", [
    ("mobility for other points",
     r"mobility must have shape \(2, 2\) or \(121, 2, 2\); got \(120, 2, 2\)"),
    ("mobility of another dimension",
     r"mobility must have shape \(2, 2\) or \(121, 2, 2\); got \(3, 3\)"),
    ("source length", r"source must have shape \(121,\), one value per particle; got \(120,\)"),
    ("dirichlet values length", r"dirichlet values must have shape \(40,\), one per masked particle"),
    ("dirichlet mask not boolean", r"dirichlet mask must be a boolean array of shape \(121,\)"),
    ("dirichlet mask length", r"dirichlet mask must be a boolean array of shape \(121,\)"),
    ("neumann normals shape", r"neumann normals must have shape \(40, 2\)"),
    ("neumann flux length", r"neumann flux must have shape \(40,\)"),
    ("non-symmetric mobility", r"mobility of particle 0 is not symmetric"),
    ("indefinite mobility", r"mobility of particle 0 is not positive definite"),
    ("negative mobility", r"mobility of particle 7 is not positive definite"),
    ("nan in mobility", r"mobility of particle 3 is not finite"),
    ("nan in source", r"source must be finite"),
    ("inf in dirichlet values", r"dirichlet values must be finite"),
    ("unknown scheme", r"unknown scheme 'mmpfa'; valid schemes: scalar, split, tensor, consistent"),
    ("anisotropic mobility for scalar", r"scheme 'scalar' takes an isotropic mobility m\*I only"),
    ("unknown solver", r"unknown linear solver 'lu'"),
    ("callable of the wrong shape", r"the mobility callable's result must have shape"),
    ("callable giving nan", r"the mobility callable's result of particle 0 is not finite"),
    ("negative volumes", r"volumes must be positive and finite; volumes\[5\]"),
    ("unbalanced all-neumann", r"no particle has a prescribed pressure, so the sources must "
                               r"balance the boundary outflow"),
    ("no boundary condition and a source", r"sources must balance"),
])
def test_bad_input_to_solve_pressure(cloud, case, match):
    n = cloud.n_particles
    mask, values = dirichlet_of(cloud)
    args = dict(points=cloud, mobility=np.eye(2), dirichlet=(mask, values), source=np.ones(n))
    walls = cloud.boundary_mask
    if case == "mobility for other points":
        args["mobility"] = np.broadcast_to(np.eye(2), (n - 1, 2, 2))
    elif case == "mobility of another dimension":
        args["mobility"] = np.eye(3)
    elif case == "source length":
        args["source"] = np.ones(n - 1)
    elif case == "dirichlet values length":
        args["dirichlet"] = (mask, values[:-1])
    elif case == "dirichlet mask not boolean":
        args["dirichlet"] = (mask.astype(int), values)
    elif case == "dirichlet mask length":
        args["dirichlet"] = (mask[:-1], values)
    elif case in ("neumann normals shape", "neumann flux length"):
        args["dirichlet"] = None
        normals = cloud.boundary_normals[walls]
        flux = np.zeros(walls.sum())
        if case == "neumann normals shape":
            normals = normals[:, :1]
        else:
            flux = flux[:-1]
        args.update(neumann=(walls, normals, flux), source=np.zeros(n))
    elif case == "non-symmetric mobility":
        args["mobility"] = np.array([[1.0, 0.2], [0.1, 1.0]])
    elif case == "indefinite mobility":
        args["mobility"] = np.array([[1.0, 2.0], [2.0, 1.0]])
    elif case == "negative mobility":
        field = np.broadcast_to(np.eye(2), (n, 2, 2)).copy()
        field[7] *= -1
        args["mobility"] = field
    elif case == "nan in mobility":
        field = np.broadcast_to(np.eye(2), (n, 2, 2)).copy()
        field[3, 1, 1] = np.nan
        args["mobility"] = field
    elif case == "nan in source":
        args["source"] = np.where(np.arange(n) == 9, np.nan, 1.0)
    elif case == "inf in dirichlet values":
        args["dirichlet"] = (mask, np.where(np.arange(values.size) == 2, np.inf, 0.0))
    elif case == "unknown scheme":
        args["scheme"] = "mmpfa"
    elif case == "anisotropic mobility for scalar":
        args.update(scheme="scalar", mobility=np.diag([1.0, 2.0]))
    elif case == "unknown solver":
        args["solver"] = "lu"
    elif case == "callable of the wrong shape":
        args["mobility"] = lambda points, pressure: np.ones((n, 3))
    elif case == "callable giving nan":
        args["mobility"] = lambda points, pressure: np.full((n, 2, 2), np.nan)
    elif case == "negative volumes":
        args["volumes"] = np.where(np.arange(n) == 5, -1.0, 0.01)
    elif case == "unbalanced all-neumann":
        args.update(dirichlet=None, neumann=(walls, cloud.boundary_normals[walls],
                                             np.zeros(walls.sum())))
    elif case == "no boundary condition and a source":
        args["dirichlet"] = None
    points = args.pop("points")
    with pytest.raises(ValueError, match=match):
        solve_pressure(points, **args)


def test_raw_points_with_mismatched_normals(cloud):
    walls = cloud.boundary_mask
    with pytest.raises(ValueError, match=r"normals must have shape \(40, 2\)"):
        solve_pressure(cloud.points, np.eye(2),
                       neumann=(walls, cloud.boundary_normals[walls][:-1], np.zeros(walls.sum())))


@pytest.mark.parametrize("points, match", [
    (np.arange(10.0), r"points must have shape \(N, d\)"),
    (np.random.default_rng(0).uniform(size=(10, 4)),
     r"points must have shape \(N, d\) with N >= 2 and d in 1, 2, 3"),
])
def test_points_of_a_bad_shape(points, match):
    with pytest.raises(ValueError, match=match):
        solve_pressure(points, np.eye(2))


def test_nan_in_points(cloud):
    points = cloud.points.copy()
    points[17, 1] = np.nan
    with pytest.raises(ValueError, match=r"points\[17\] is not finite"):
        solve_pressure(points, np.eye(2), dirichlet=(cloud.boundary_mask, np.zeros(40)))


def test_duplicate_points(cloud):
    points = np.vstack([cloud.points, cloud.points[[60]]])
    mask = np.concatenate([cloud.boundary_mask, [False]])
    with pytest.raises(ValueError, match=r"duplicate points: particles 60 and 121 coincide"):
        solve_pressure(points, np.eye(2), dirichlet=(mask, np.zeros(40)))


@pytest.mark.parametrize("scheme, smoothing, count, needed", [
    ("consistent", 0.6, 2, 5),  # a corner sees its two edge neighbours only
    ("scalar", 0.4, 0, 2),     # support 0.8 dx: nobody at all
    ("split", 0.4, 0, 2),
    ("tensor", 0.4, 0, 2),
])
def test_smoothing_leaving_too_few_neighbours(cloud, scheme, smoothing, count, needed):
    with pytest.raises(ValueError, match=rf"particle 0 at \[0\.0, 0\.0\] has {count} neighbours "
                                         rf"within the support .* fewer than the {needed} .* "
                                         r"increase the smoothing ratio"):
        solve_pressure(cloud, np.eye(2), dirichlet=dirichlet_of(cloud), scheme=scheme,
                       smoothing=smoothing)


def test_initial_guess_of_the_wrong_length_is_named(cloud):
    mobility = lambda points, pressure: (1 + pressure**2)[:, None, None] * np.eye(2)  # noqa: E731
    with pytest.raises(ValueError, match=r"initial"):
        solve_pressure(cloud, mobility, dirichlet=dirichlet_of(cloud, 1.0),
                       initial=np.zeros(cloud.n_particles - 1))


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_valid_extreme_but_legal_inputs_never_give_nan(cloud, scheme):
    # tiny and large (but representable) mobilities, a point source, one Dirichlet particle
    n = cloud.n_particles
    fixed = np.zeros(n, bool)
    fixed[0] = True
    walls = cloud.boundary_mask & ~fixed
    source = np.zeros(n)
    source[60] = 1.0 / cloud.volumes[60]
    for scale in (1e-14, 1.0, 1e8):
        no_flow = (walls, cloud.boundary_normals[walls], np.zeros(walls.sum()))
        pressure = solve_pressure(cloud, scale * np.eye(2), dirichlet=(fixed, [0.0]),
                                  neumann=no_flow, source=source, scheme=scheme, solver="direct")
        assert np.all(np.isfinite(pressure))
        # the injected fluid leaves through particle 0 only: pressure rises towards the source
        assert pressure[60] > 0
