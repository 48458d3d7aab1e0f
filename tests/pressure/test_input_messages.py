"""solve_pressure's refusals name the real cause and a remedy valid for the call (fault and
bad-input campaign): high mobility contrasts are not degenerate stencils, degenerate rows
name remedies valid for the scheme in use, too few or collinear points, empty points, the
linear tolerance, non-real values."""

import time

import numpy as np
import pytest

from resim import cloud_from_points, lattice, solve_pressure
from resim.pressure.linear_solvers import solve_linear
from resim.pressure.system import PressureSystem


def inclusion_field(cloud, contrast):
    """(N, 2, 2) isotropic: 1000 in the unit square, 1000 / contrast inside |r - c| < 0.2."""
    inside = np.linalg.norm(cloud.points - 0.5, axis=1) < 0.2
    return np.where(inside, 1000.0 / contrast, 1000.0)[:, None, None] * np.eye(2), inside


@pytest.fixture(scope="module")
def square():
    return lattice([0, 0], [1, 1], 0.05)


@pytest.mark.parametrize("scheme", ["conservative", "consistent"])
def test_a_contrast_of_1e8_is_solved_and_converges_to_the_impermeable_inclusion(square, scheme):
    # The old check compared each diagonal with the median one and refused the 1e-5 mD
    # particles of a 1000 mD field as a "degenerate stencil"; rows are now judged on their own
    # scale. p = x on the walls; the far side of the inclusion converges like 1/contrast.
    mask = square.boundary_mask
    solutions = {}
    for contrast in (1e4, 1e8, 1e12):
        tensor, inside = inclusion_field(square, contrast)
        solutions[contrast] = solve_pressure(
            square, tensor, dirichlet=(mask, square.points[mask, 0]), scheme=scheme)
        assert np.all(np.isfinite(solutions[contrast]))
    outside = ~inside
    near = np.abs(solutions[1e8] - solutions[1e4])[outside].max()
    far = np.abs(solutions[1e12] - solutions[1e8])[outside].max()
    # measured: 3.5e-5 and 3.5e-9 (conservative), 3.6e-5 and 3.6e-9 (consistent)
    assert 1e-5 < near < 1e-4
    assert far < 1e-8
    assert far / near == pytest.approx(1e-4, rel=0.01)


@pytest.mark.parametrize("scheme, suggests_conservative", [("conservative", False),
                                                          ("monotone", False),
                                                          ("consistent", True),
                                                          ("tensor", True)])
def test_an_empty_row_is_refused_with_remedies_valid_for_the_scheme(square, scheme,
                                                                    suggests_conservative):
    system = PressureSystem(square, scheme)
    data = system.fill_data(np.ascontiguousarray(np.broadcast_to(np.eye(2), (square.n_particles, 2, 2))))
    row = 200
    data[system.scheme.indptr[row]:system.scheme.indptr[row + 1]] = 0.0
    with pytest.raises(ValueError) as raised:
        system.matrix_from(data)
    message = str(raised.value)
    assert f"the {scheme!r} stencil of particle {row} at [0.45, 0.55] degenerates: its row is " \
           "empty" in message
    assert f"use scheme {scheme!r}" not in message
    assert ("use scheme 'conservative'" in message) == suggests_conservative
    assert ("smoothing ratio" in message) == suggests_conservative   # flux forms ignore c


def test_a_vanishing_diagonal_against_its_own_row_is_refused(square):
    system = PressureSystem(square, "conservative")
    data = system.fill_data(np.ascontiguousarray(np.broadcast_to(np.eye(2), (square.n_particles, 2, 2))))
    data[system.scheme.diagonal_position[100]] = 1e-12 * abs(data[system.scheme.diagonal_position[100]])
    with pytest.raises(ValueError, match=r"particle 100 at \[0\.2, 0\.8\] degenerates: its "
                                         r"diagonal \|[0-9.e-]+\| is [0-9.e-]+ of the sum of its "
                                         r"row's \|entries\|"):
        system.matrix_from(data)


def test_a_row_that_cancelled_to_round_off_is_refused_with_its_numbers():
    # A particle beyond the x = 1 face that sees only three points of that face: its 'scalar'
    # row cancels to round-off (1.9e-14 against couplings of 8.7 to it). The old median test
    # caught it; the row-relative test must too, without blaming the mobility.
    base = lattice([0, 0], [1, 1], 0.1, smoothing_ratio=1.5)
    points = np.vstack([base.points, [[1.25, 0.5]]])
    mask = np.concatenate([base.boundary_mask, [False]])
    cloud = cloud_from_points(points, mask, spacing=0.1, smoothing_ratio=1.5,
                              volumes=np.concatenate([base.volumes, [0.01]]),
                              boundary_normals=base.boundary_normals[base.boundary_mask])
    fixed = cloud.boundary_mask
    with pytest.raises(ValueError) as raised:
        solve_pressure(cloud, np.eye(2), dirichlet=(fixed, np.zeros(fixed.sum())), scheme="scalar")
    message = str(raised.value)
    assert message.startswith("the 'scalar' stencil of particle 121 at [1.25, 0.5] degenerates: "
                              "its row's |entries| sum to ")
    assert "round-off against its neighbours' couplings to it" in message
    assert "increase the smoothing ratio c = h/spacing (now 1.5)" in message
    assert "use scheme 'conservative'" in message and "use scheme 'scalar'" not in message


@pytest.mark.parametrize("points, match", [
    (np.zeros((0, 2)), (r"points has 0 point\(s\) in 2D; solve_pressure needs at least d \+ 1 = 3 "
                        r"points that span the plane")),
    (np.zeros((1, 2)), r"points has 1 point\(s\) in 2D; .* at least d \+ 1 = 3"),
    ([[0.0, 0.0], [1.0, 1.0]], r"points has 2 point\(s\) in 2D; .* at least d \+ 1 = 3"),
    ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]],
     r"the 4 points are collinear \(on one line\): they span 1 of their 2 dimensions"),
    (np.column_stack([np.linspace(0, 1, 30)] * 2),
     r"the 30 points are collinear \(on one line\): they span 1 of their 2 dimensions"),
    (np.column_stack([np.linspace(0, 1, 30), np.linspace(0, 2, 30) % 1, np.zeros(30)]),
     r"the 30 points are coplanar \(on one plane\): they span 2 of their 3 dimensions"),
    (np.zeros((0, 3)), (r"points has 0 point\(s\) in 3D; .* at least d \+ 1 = 4 points that "
                        r"span the volume")),
    (np.ones((5, 2)), r"the 5 points all coincide"),
    (np.zeros((4, 4)), (r"points must have shape \(N, d\) with N >= 2 and d in 1, 2, 3 \(d "
                        r"coordinates per point, N >= d \+ 1 points\); got shape \(4, 4\)")),
    ([["a", "b"]], r"points must be an array of real numbers; got list"),
])
def test_too_few_or_degenerate_points_are_named(points, match):
    d = np.shape(points)[1]
    with pytest.raises(ValueError, match=match) as raised:
        solve_pressure(points, np.eye(d))
    assert "spacing=" not in str(raised.value)    # solve_pressure has no such argument


@pytest.mark.parametrize("rtol", [0, 0.0, -1e-8, float("nan"), float("inf"), 1.0, 2.0, "tight", None])
def test_a_tolerance_outside_0_1_is_refused_up_front(square, rtol):
    mask = square.boundary_mask
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"rtol must (lie in|be a number in) \(0, 1\), the relative "
                                         r"residual the solve stops at"):
        solve_pressure(square, np.eye(2), dirichlet=(mask, np.zeros(mask.sum())), source=1.0,
                       solver="gmres-amg", rtol=rtol)
    assert time.perf_counter() - start < 0.5      # rtol = 0 used to run 500 GMRES iterations


def test_solve_linear_refuses_a_zero_tolerance_too():
    with pytest.raises(ValueError, match=r"rtol must lie in \(0, 1\).* got 0"):
        solve_linear(np.eye(3), np.ones(3), "gmres-ilu", rtol=0)


@pytest.mark.parametrize("argument, match", [
    ("complex mobility", r"mobility must be real numbers; got a complex array"),
    ("string mobility", r"mobility must be an array of real numbers; got str 'isotropic'"),
    ("string source", r"source must be an array of real numbers; got str"),
    ("string dirichlet values", r"dirichlet values must be an array of real numbers"),
    ("nan source", r"source must be finite; source\[7\] = nan"),
    ("nan volumes", r"volumes must be positive and finite; volumes\[3\] = nan"),
    ("nan point", r"points\[4\] is not finite: \[nan, 0\.0\]; every coordinate must be a finite"),
])
def test_values_that_are_not_real_finite_numbers_are_named(square, argument, match):
    n, mask = square.n_particles, square.boundary_mask
    args = {"points": square, "mobility": np.eye(2), "dirichlet": (mask, np.zeros(mask.sum()))}
    if argument == "complex mobility":
        args["mobility"] = np.eye(2) * (1 + 1j)
    elif argument == "string mobility":
        args["mobility"] = "isotropic"
    elif argument == "string source":
        args["source"] = "none"
    elif argument == "string dirichlet values":
        args["dirichlet"] = (mask, "zero")
    elif argument == "nan source":
        source = np.ones(n)
        source[7] = np.nan
        args["source"] = source
    elif argument == "nan volumes":
        volumes = np.full(n, 0.0025)
        volumes[3] = np.nan
        args.update(points=square.points, volumes=volumes)
    elif argument == "nan point":
        points = square.points.copy()
        points[4] = [np.nan, 0.0]
        args["points"] = points
    with pytest.raises(ValueError, match=match):
        solve_pressure(**args)


# ---------------------------------------------------------------------------- campaign finds

def test_a_lattice_too_large_to_build_is_refused_at_once():
    # before: MemoryError after a 6.7 GiB allocation
    with pytest.raises(ValueError, match=r"spacing 0.02 m gives about 9e\+08 points"):
        lattice([0, 0], [600, 600], 0.02)
    with pytest.raises(TypeError, match="spacing must be a number"):
        lattice([0, 0], [1, 1], "0.1")


@pytest.mark.parametrize("points", [[[0.0, 0.0], [1.0]], [["a", "b"], ["c", "d"]]])
def test_ragged_or_non_numeric_points_are_named(points):
    with pytest.raises(ValueError, match="points must be an array of numbers"):
        cloud_from_points(points)


def test_a_zero_boundary_normal_is_refused():
    # before: NaN normals
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, 0.5]])
    mask = np.array([True, True, False, False, False])
    with pytest.raises(ValueError, match=r"boundary_normals\[1\] = \[0.0, 0.0\]"):
        cloud_from_points(points, mask, boundary_normals=[[0.0, -1.0], [0.0, 0.0]])


def test_a_tolerance_float64_cannot_reach_is_refused():
    cloud = lattice([0, 0], [1, 1], 0.25)
    with pytest.raises(ValueError, match=r"rtol 1e-300 is below 1e-15"):
        solve_pressure(cloud, np.eye(2), rtol=1e-300)
