"""Picard and Newton for a pressure-dependent mobility M(r, p)."""

import numpy as np
import pytest
import scipy.sparse as sp

from resim import lattice, perturbed_lattice, solve_pressure
from resim.pressure.nonlinear import NonlinearSolverError, check_method, newton, picard

from manufactured import on_face

C = 1.5
"""Smoothing ratio of the measured figures below."""


class CubicProblem:
    """A(x) = diag(1 + x^2 / 5), b = (2, 1, 0.5): x = b / (1 + x^2/5) is a contraction."""

    def __init__(self):
        self.b = np.array([2.0, 1.0, 0.5])

    def linear_system(self, x):
        return sp.diags(1.0 + 0.2 * x**2, format="csr"), self.b.copy()


def cubic_root(b):
    """The real root of x^3 / 5 + x - b."""
    return np.real([r for r in np.roots([0.2, 0, 1, -b]) if abs(r.imag) < 1e-12][0])


@pytest.mark.parametrize("method", [picard, newton])
def test_iterations_on_an_algebraic_problem(method):
    problem = CubicProblem()
    x, info = method(problem, np.zeros(3), rtol=1e-12)
    assert info.converged and info.method == method.__name__
    np.testing.assert_allclose(x, [cubic_root(b) for b in problem.b], rtol=1e-10)
    assert info.residual_history[-1] <= 1e-12
    assert len(info.residual_history) == info.iterations + 1


def test_newton_converges_quadratically_near_the_root():
    problem = CubicProblem()
    _, info = newton(problem, np.array([1.6, 0.9, 0.5]), rtol=1e-14)
    history = np.array(info.residual_history)
    assert info.iterations <= 5  # measured 4
    # r_{k+1} <= K r_k^2 on the last steps: the contraction improves every step
    ratios = history[1:] / history[:-1]
    assert np.all(np.diff(ratios[:-1]) < 0)
    assert ratios[-2] < 1e-2


def test_non_convergence_raises_with_the_history():
    with pytest.raises(NonlinearSolverError, match=r"picard did not converge in 2 iterations") \
            as caught:
        picard(CubicProblem(), np.zeros(3), rtol=1e-14, max_iterations=2)
    assert caught.value.info.iterations == 2
    assert len(caught.value.info.residual_history) == 3
    assert not caught.value.info.converged


def test_unknown_method():
    with pytest.raises(ValueError,
                       match=r"unknown nonlinear method 'anderson'; valid: picard, newton"):
        check_method("anderson")
    with pytest.raises(ValueError, match=r"unknown nonlinear method"):
        solve_pressure(lattice([0, 0], [1, 1], 0.25), lambda x, p: np.eye(2), nonlinear="anderson")


def exponential_mobility(k, dimension):
    def mobility(points, pressure):
        return np.exp(k * pressure)[:, None, None] * np.eye(dimension)
    return mobility


def one_dimensional_profile(k, x):
    """Solution of (exp(kp) p')' = 0, p(0) = 0, p(1) = 1: exp(kp) = 1 + (e^k - 1) x."""
    return np.log1p(np.expm1(k) * x) / k


def test_picard_and_newton_agree_on_a_mild_case():
    # M = exp(p) I on a jittered 17 x 17 cloud, Dirichlet data of the 1D profile everywhere.
    # Measured: Picard 10 iterations, Newton 5; difference 7.7e-11; error vs profile 2.4e-4.
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 16, 0.2, seed=1, smoothing_ratio=C)
    boundary = cloud.boundary_mask
    exact = one_dimensional_profile(1.0, cloud.points[:, 0])
    results = {}
    for method in ("picard", "newton"):
        pressure, info = solve_pressure(cloud, exponential_mobility(1.0, 2),
                                        dirichlet=(boundary, exact[boundary]), nonlinear=method,
                                        rtol=1e-10, return_info=True)
        history = info.nonlinear.residual_history
        assert info.nonlinear.converged and history[-1] <= 1e-10
        assert np.all(np.diff(history) < 0)
        assert np.abs(pressure - exact).max() < 1e-3
        results[method] = pressure, info.nonlinear
    assert np.abs(results["picard"][0] - results["newton"][0]).max() < 1e-8
    assert results["newton"][1].iterations < results["picard"][1].iterations
    assert results["newton"][1].fallbacks == 0


def hard_case(name):
    """Clouds and data for M = exp(k p) I, Dirichlet 0 at x = 0 and 1 at x = 1."""
    if name == "1d-k8":
        cloud, k, walls = lattice([0.0], [1.0], 1 / 40, smoothing_ratio=C), 8.0, False
    elif name == "2d-k4":
        cloud, k, walls = lattice([0, 0], [1, 1], 1 / 10, smoothing_ratio=C), 4.0, False
    else:  # "2d-no-flow-k8": Dirichlet on the x faces only, no-flow on the y faces
        cloud, k, walls = lattice([0, 0], [1, 1], 1 / 12, smoothing_ratio=C), 8.0, True
    x = cloud.points[:, 0]
    if walls:
        ends = on_face(cloud, 0, 0) | on_face(cloud, 0, 1)
        values = np.where(x > 0.5, 1.0, 0.0)[ends]
        no_flow = cloud.boundary_mask & ~ends
        neumann = (no_flow, cloud.boundary_normals[no_flow], np.zeros(no_flow.sum()))
    else:
        ends = cloud.boundary_mask
        values = one_dimensional_profile(k, x)[ends]
        neumann = None
    return cloud, exponential_mobility(k, cloud.dimension), (ends, values), neumann


@pytest.mark.parametrize("name", ["1d-k8", "2d-k4", "2d-no-flow-k8"])
def test_newton_needs_damping_on_a_hard_case_yet_converges_to_the_solution(name):
    # Picard converges on all three (10, 15, 27 iterations). The solution stays in [0, 1] in
    # 1d-k8 and 2d-k4; in 2d-no-flow-k8 the 13^2 lattice resolves the e^8 mobility layer at
    # x = 0 with one spacing and the one-sided stencil of the no-flow wall particle at
    # (1/6, 0) overshoots to 1.146 (measured; 1.09 with purely harmonic pair tensors).
    # Measured with Newton: 2d-k4 needs 2 Picard fallbacks and matches Picard to 2.3e-10.
    cloud, mobility, dirichlet, neumann = hard_case(name)
    reference, picard_info = solve_pressure(cloud, mobility, dirichlet=dirichlet, neumann=neumann,
                                            nonlinear="picard", return_info=True)
    assert picard_info.nonlinear.converged
    assert reference.min() >= -1e-9 and reference.max() <= 1 + 0.15
    pressure, info = solve_pressure(cloud, mobility, dirichlet=dirichlet, neumann=neumann,
                                    nonlinear="newton", return_info=True)
    newton_info = info.nonlinear
    assert newton_info.converged
    assert min(newton_info.step_lengths) < 1.0 or newton_info.fallbacks > 0
    assert newton_info.residual_history[-1] <= 1e-10
    assert np.all(np.isfinite(pressure))
    # the point of converging: the same discrete solution, inside the data's range
    assert pressure.min() >= -1e-8
    assert np.abs(pressure - reference).max() < 1e-8
