"""Hard cases: strong rotated anisotropy (DMP), high-contrast inclusions, rotating anisotropy,
degenerate neighbourhoods."""

import numpy as np
import pytest

from resim import (cloud_from_points, distorted_lattice, inclusion_lattice, lattice,
                   perturbed_lattice, solve_pressure)

from manufactured import fitted_rate, relative_l2_error, rotation

# ---------------------------------------------------------------- discrete maximum principle

OBLIQUE = rotation(40) @ np.diag([1.0, 1e-3]) @ rotation(40).T


def oblique_flow_cloud(jitter, smoothing_ratio):
    if jitter:
        return perturbed_lattice([0, 0], [1, 1], 1 / 32, jitter, seed=0,
                                 smoothing_ratio=smoothing_ratio)
    return lattice([0, 0], [1, 1], 1 / 32, smoothing_ratio=smoothing_ratio)


def oblique_flow(cloud, scheme):
    """NUMERICS.md item 5: p = 1 near (0,0), 0 near (1,1), 0.5 elsewhere on the boundary."""
    x, y = cloud.points.T
    tol = 1e-12
    boundary = cloud.boundary_mask
    values = np.full(cloud.n_particles, 0.5)
    values[((y <= tol) & (x <= 0.2 + tol)) | ((x <= tol) & (y <= 0.2 + tol))] = 1.0
    values[((y >= 1 - tol) & (x >= 0.8 - tol)) | ((x >= 1 - tol) & (y >= 0.8 - tol))] = 0.0
    # a direct solve isolates the discretisation from the choice of linear solver
    pressure = solve_pressure(cloud, OBLIQUE, dirichlet=(boundary, values[boundary]),
                              scheme=scheme, solver="direct")
    return pressure[~boundary]


@pytest.mark.parametrize("smoothing_ratio", [1.2, 1.5])
@pytest.mark.parametrize("jitter", [0.0, 0.2])
@pytest.mark.parametrize("scheme", ["default", "split"])
def test_monotone_schemes_respect_the_maximum_principle(scheme, jitter, smoothing_ratio):
    # Measured interior range (33 x 33): consistent 0.015..0.985, split 0.013..0.988.
    interior = oblique_flow(oblique_flow_cloud(jitter, smoothing_ratio), scheme)
    assert np.all(np.isfinite(interior))
    assert interior.min() >= 0.0 and interior.max() <= 1.0
    # not trivially constant: the solution really spans the data's range
    assert interior.min() < 0.05 and interior.max() > 0.95


@pytest.mark.parametrize("smoothing_ratio", [1.2, 1.5])
@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_tensor_scheme_violates_the_maximum_principle(jitter, smoothing_ratio):
    # Documented defect of (31)-(32) alone (two-ring stencil, odd-even decoupling).
    # Measured interior min / max: c = 1.5 lattice -32.7 / 33.7, jitter -3.6 / 4.1;
    # c = 1.2 lattice -0.95 / 1.95, jitter -128.8 / 111.0.
    interior = oblique_flow(oblique_flow_cloud(jitter, smoothing_ratio), "tensor")
    assert interior.min() < -0.5 and interior.max() > 1.5


# ---------------------------------------------------------------- high-contrast inclusion

CENTRE, RADIUS = np.array([0.5, 0.5]), 0.25
OUTER_MOBILITY = np.array([[2.0, 0.5], [0.5, 1.0]])


def inclusion_problem(spacing, contrast, smoothing_ratio):
    """p = phi outside, phi/kappa inside, phi = (r^2 - R^2)(1 + 0.05x); M_in = kappa M_out.

    Pressure and normal flux are continuous across r = R, and g = -M_out : Hess(phi) on both
    sides.
    """
    cloud = inclusion_lattice([0, 0], [1, 1], spacing, CENTRE, RADIUS,
                              smoothing_ratio=smoothing_ratio)
    x = cloud.points
    factor = 1.0 + 0.05 * x[:, 0]
    phi = ((x - CENTRE) ** 2).sum(axis=1) - RADIUS**2
    phi *= factor
    inside = cloud.region == 1
    exact = np.where(inside, phi / contrast, phi)
    hessian_xx = 2 * factor + 0.2 * (x[:, 0] - CENTRE[0])
    hessian_yy = 2 * factor
    hessian_xy = 0.1 * (x[:, 1] - CENTRE[1])
    m = OUTER_MOBILITY
    source = -(m[0, 0] * hessian_xx + 2 * m[0, 1] * hessian_xy + m[1, 1] * hessian_yy)
    tensor = np.broadcast_to(m, (cloud.n_particles, 2, 2)).copy()
    tensor[inside] *= contrast
    return cloud, tensor, source, exact


@pytest.mark.parametrize("smoothing_ratio", [1.2, 1.5])
@pytest.mark.parametrize("contrast", [1e4, 1e-4])
def test_inclusion_with_contrast_converges_for_the_default_scheme(contrast, smoothing_ratio):
    # Measured relative L2 errors on dx = 1/16, 1/32, 1/64:
    #   c = 1.5: kappa 1e4 5.2e-3, 2.2e-3, 1.2e-3 (rate 1.07); 1e-4 4.2e-2, 9.1e-3, 3.3e-3 (1.84)
    #   c = 1.2: kappa 1e4 1.7e-3, 5.3e-4, 2.0e-4 (1.52); 1e-4 1.3e-2, 4.1e-3, 1.4e-3 (1.62)
    spacings, errors = [1 / 16, 1 / 32, 1 / 64], []
    for spacing in spacings:
        cloud, tensor, source, exact = inclusion_problem(spacing, contrast, smoothing_ratio)
        boundary = cloud.boundary_mask
        pressure = solve_pressure(cloud, tensor, dirichlet=(boundary, exact[boundary]),
                                  source=source, solver="direct")
        assert np.all(np.isfinite(pressure))
        spread = exact.max() - exact.min()
        assert pressure.min() >= exact.min() - 0.03 * spread  # measured overshoot <= 2.2%
        assert pressure.max() <= exact.max() + 0.03 * spread
        errors.append(relative_l2_error(cloud, pressure, exact))
    assert errors[0] > errors[1] > errors[2]
    assert fitted_rate(spacings, errors) > 0.9
    assert errors[-1] < 5e-3


# ---------------------------------------------------------------- rotating anisotropy

def rotating_anisotropy():
    """M(r) = R(theta) diag(1, 0.1) R(theta)^T, theta = pi/4 (1 + x + y^2); p = sin(2x) e^y."""
    principal = np.diag([1.0, 0.1])

    def rotations(points):
        t = 0.25 * np.pi * (1 + points[:, 0] + points[:, 1] ** 2)
        c, s = np.cos(t), np.sin(t)
        r = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
        dr = np.stack([np.stack([-s, -c], -1), np.stack([c, -s], -1)], -2)
        grad_t = np.column_stack([0.25 * np.pi * np.ones(len(points)), 0.5 * np.pi * points[:, 1]])
        return r, dr, grad_t

    def tensor(points):
        r, _, _ = rotations(points)
        return r @ principal @ np.swapaxes(r, 1, 2)

    def source(points):
        r, dr, grad_t = rotations(points)
        d_theta = dr @ principal @ np.swapaxes(r, 1, 2) + r @ principal @ np.swapaxes(dr, 1, 2)
        divergence = np.einsum("nab,na->nb", d_theta, grad_t)  # (div M)_b = d_a M_ab
        x, y = points.T
        p = np.sin(2 * x) * np.exp(y)
        gradient = np.column_stack([2 * np.cos(2 * x) * np.exp(y), p])
        hessian = np.empty((len(points), 2, 2))
        hessian[:, 0, 0], hessian[:, 1, 1] = -4 * p, p
        hessian[:, 0, 1] = hessian[:, 1, 0] = 2 * np.cos(2 * x) * np.exp(y)
        return -(np.einsum("nb,nb->n", divergence, gradient)
                 + np.einsum("nab,nab->n", tensor(points), hessian)), p

    return tensor, source


@pytest.mark.parametrize("cloud_kind", ["distorted", "jittered"])
def test_consistent_scheme_converges_for_a_smoothly_rotating_anisotropy(cloud_kind):
    # NUMERICS.md item 4 asks for both moments: (div M).grad p as well as M : Hess p.
    # Measured rates on dx = 1/10, 1/20, 1/40 at c = 1.5: distorted 1.78, jittered 1.85.
    tensor, source = rotating_anisotropy()
    spacings, errors = [0.1, 0.05, 0.025], []
    for spacing in spacings:
        if cloud_kind == "distorted":
            cloud = distorted_lattice([0, 0], [1, 1], spacing, 0.1, smoothing_ratio=1.5)
        else:
            cloud = perturbed_lattice([0, 0], [1, 1], spacing, 0.2, seed=1, smoothing_ratio=1.5)
        g, exact = source(cloud.points)
        boundary = cloud.boundary_mask
        pressure = solve_pressure(cloud, tensor(cloud.points), dirichlet=(boundary, exact[boundary]),
                                  source=g, scheme="consistent")
        errors.append(relative_l2_error(cloud, pressure, exact))
    assert fitted_rate(spacings, errors) > 1.6
    assert errors[-1] < 1e-3


# ---------------------------------------------------------------- degenerate neighbourhoods

def lattice_with_tail(n_tail, smoothing_ratio):
    """Unit-square lattice (dx = 0.1) with a line of particles sticking out at y = 0.5.

    The last particles of the line see only points of the line: a collinear neighbourhood.
    """
    base = lattice([0, 0], [1, 1], 0.1, smoothing_ratio=smoothing_ratio)
    tail = np.column_stack([1.0 + 0.1 * np.arange(1, n_tail + 1), np.full(n_tail, 0.5)])
    mask = np.concatenate([base.boundary_mask, np.zeros(n_tail, bool)])
    cloud = cloud_from_points(np.vstack([base.points, tail]), mask, spacing=0.1,
                              volumes=np.concatenate([base.volumes, np.full(n_tail, 0.01)]),
                              boundary_normals=base.boundary_normals[base.boundary_mask],
                              smoothing_ratio=smoothing_ratio)
    return cloud, base.n_particles


def linear_solve(cloud, scheme):
    fixed = cloud.boundary_mask
    exact = 2.0 + 3.0 * cloud.points[:, 0] - cloud.points[:, 1]
    pressure, info = solve_pressure(cloud, np.eye(2), dirichlet=(fixed, exact[fixed]),
                                    scheme=scheme, return_info=True)
    return pressure, info, exact


@pytest.mark.parametrize("scheme", ["scalar", "split", "tensor"])
def test_collinear_neighbourhood_paper_schemes_fall_back_and_stay_finite(scheme):
    cloud, n = lattice_with_tail(4, 1.5)
    assert np.array_equal(cloud.neighbour_counts()[n:], [12, 8, 3, 2])
    pressure, info, exact = linear_solve(cloud, scheme)
    assert np.all(np.isfinite(pressure))
    np.testing.assert_array_equal(info.fallback_particles, [n + 2, n + 3])
    # the pseudo-inverse keeps the line's own (1D) linear exactness: measured error <= 1e-11
    assert np.abs(pressure - exact).max() < 1e-9 * np.abs(exact).max()


def test_collinear_neighbourhood_consistent_scheme_rejects_too_few_neighbours():
    cloud, n = lattice_with_tail(4, 1.5)
    with pytest.raises(ValueError, match=rf"particle {n + 2} at \[1\.3, 0\.5\] has 3 neighbours "
                                         r"within the support .* fewer than the 5 that scheme "
                                         r"'consistent' needs in 2D \(2 such particle"):
        linear_solve(cloud, "consistent")


def test_collinear_neighbourhood_with_enough_neighbours_falls_back_for_the_consistent_scheme():
    # c = 3: the end of an 8-particle line has 5 neighbours, all on the line: the moment
    # matrix is singular (no quadratic in y is seen), so the pseudo-inverse is used.
    cloud, n = lattice_with_tail(8, 3.0)
    pressure, info, exact = linear_solve(cloud, "consistent")
    assert np.all(np.isfinite(pressure))
    assert {n + 5, n + 6, n + 7} <= set(info.fallback_particles.tolist())
    assert set(info.fallback_particles.tolist()) <= set(range(n, n + 8))
    assert np.abs(pressure - exact).max() < 1e-9 * np.abs(exact).max()  # measured 5e-15


def lonely_particle_cloud():
    """A lattice plus one particle beyond the x = 1 face that sees three points of that face."""
    base = lattice([0, 0], [1, 1], 0.1, smoothing_ratio=1.5)
    points = np.vstack([base.points, [[1.25, 0.5]]])
    mask = np.concatenate([base.boundary_mask, [False]])
    cloud = cloud_from_points(points, mask, spacing=0.1, smoothing_ratio=1.5,
                              volumes=np.concatenate([base.volumes, [0.01]]),
                              boundary_normals=base.boundary_normals[base.boundary_mask])
    return cloud, base.n_particles


@pytest.mark.parametrize("scheme", ["scalar", "split", "tensor"])
def test_particle_seeing_only_a_line_of_points(scheme):
    # Its neighbours (1, 0.4), (1, 0.5), (1, 0.6) span the plane (A is regular), but they lie
    # on one line. Acceptable outcomes: a ValueError naming the particle, or a finite
    # solution that is either right (linear field) or lists the particle as a fallback.
    cloud, lonely = lonely_particle_cloud()
    assert cloud.neighbour_counts()[lonely] == 3
    try:
        pressure, info, exact = linear_solve(cloud, scheme)
    except ValueError as error:
        assert f"particle {lonely}" in str(error)
        return
    assert np.all(np.isfinite(pressure))
    error = abs(pressure[lonely] - exact[lonely]) / abs(exact[lonely])
    assert lonely in info.fallback_particles or error < 1e-9, \
        f"silent wrong answer at particle {lonely}: {pressure[lonely]} instead of {exact[lonely]}"


def test_particle_seeing_only_a_line_of_points_is_rejected_by_the_consistent_scheme():
    cloud, lonely = lonely_particle_cloud()
    with pytest.raises(ValueError, match=rf"particle {lonely} .* has 3 neighbours"):
        linear_solve(cloud, "consistent")
