"""``solve_pressure``: the pressure equation on a cloud, the verification mode's public contract."""

import time
from dataclasses import dataclass, field

import numpy as np

from ..meshless.cloud import Cloud
from ..meshless.generators import DEFAULT_SMOOTHING_RATIO, cloud_from_points
from .boundary import parse_dirichlet, parse_flux_boundary
from .limited import solve_limited
from .linear_solvers import SMALLEST_RTOL, check_rtol, check_solver_name, solve_linear
from .nonlinear import check_method, newton, picard
from .system import PressureSystem
from .tensor_field import is_pressure_dependent, real_array, tensor_field
from .threads import limited_blas


@dataclass
class PressureSolveInfo:
    """What a pressure solve did: timings [s], solver reports, fallbacks."""

    scheme: str
    n_particles: int
    nnz: int
    setup_seconds: float = 0.0
    assembly_seconds: float = 0.0
    solve_seconds: float = 0.0
    linear: object = None
    nonlinear: object = None
    fallback_particles: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    datum_multiplier: float = 0.0
    fluxes: object = None
    """(N, N) CSR of a conservative scheme: F[I, J] the outflow from I to J = -F[J, I]
    [m^d/s: m^2/s per unit thickness in 2D, m^3/s in 3D]; None for the other schemes."""
    dirichlet_rates: np.ndarray | None = None
    """(k,) of a conservative scheme, in the order of the Dirichlet mask: the rate leaving the
    domain at each prescribed-pressure particle, V g - sum_J F_IJ [m^d/s], so that
    sum V g = (outflow through prescribed-flux boundaries) + sum dirichlet_rates."""
    balance_error: float = 0.0
    """Largest |sum_J F_IJ + boundary outflow - V g| over the free particles, over the largest
    |V g| or flux: the operator's conservation error at the solution (conservative schemes)."""


class FrozenMobilityProblem:
    """Adapter for :mod:`resim.pressure.nonlinear`: the linear system with M frozen at x."""

    def __init__(self, system, mobility, source):
        self.system, self.mobility, self.source = system, mobility, source

    def linear_system(self, unknowns):
        pressure = self.system.expand(unknowns)
        tensor = tensor_field(self.mobility, self.system.cloud.points, pressure)
        return self.system.reduced(tensor, self.source)


MONOTONE_TOLERANCE = 1e-8
"""Smallest relative change per Picard step at which the monotone scheme stops (its
iteration converges linearly; every iterate obeys the maximum principle)."""


def solve_pressure(points, mobility, *, dirichlet=None, neumann=None, source=None,
                   scheme="default", smoothing=None, volumes=None, solver="auto",
                   nonlinear="newton", rtol=1e-10, initial=None, return_info=False):
    """Solve -div(M grad p) = g on a particle cloud; returns the pressures (N,).

    points: (N, d) positions [m] (or a :class:`resim.Cloud`); mobility: (d, d), (N, d, d)
    or ``mobility(points, p) -> (N, d, d)`` [m**2/(Pa s)]; dirichlet: (mask (N,), values (k,))
    [Pa]; neumann: (mask (N,), outward normals (k, d), outward flux -(M grad p).n (k,)) [m/s];
    source: g per unit volume (N,) [1/s]; scheme: "scalar", "split", "tensor", "consistent"
    or "default"; smoothing: the ratio c = h/spacing; volumes: (N,) [m**d].
    Extras: solver (see :mod:`resim.pressure.linear_solvers`), nonlinear "newton" or "picard",
    rtol, initial pressure guess (N,), return_info -> (pressure, PressureSolveInfo).
    Without any Dirichlet particle the solution has zero volume-weighted mean.
    """
    check_solver_name(solver)
    check_method(nonlinear)
    check_rtol(rtol, SMALLEST_RTOL)
    with limited_blas():
        pressure, info = _solve(points, mobility, dirichlet, neumann, source, scheme, smoothing,
                                volumes, solver, nonlinear, rtol, initial)
    return (pressure, info) if return_info else pressure


def _solve(points, mobility, dirichlet, neumann, source, scheme, smoothing, volumes, solver,
           nonlinear, rtol, initial):
    start = time.perf_counter()
    cloud = _cloud(points, smoothing, volumes, neumann)
    n = cloud.n_particles
    source = _source(source, n)
    system = PressureSystem(cloud, scheme, parse_dirichlet(dirichlet, n),
                            parse_flux_boundary(neumann, cloud))
    system.check_balance(source)
    info = PressureSolveInfo(system.scheme.name, n, system.scheme.nnz,
                             setup_seconds=time.perf_counter() - start,
                             fallback_particles=np.flatnonzero(system.scheme.fallback))
    alpha = None
    if is_pressure_dependent(mobility):
        if system.scheme.nonlinear:
            raise ValueError("scheme 'monotone' takes a mobility that does not depend on the "
                             "pressure; use scheme 'conservative' for M(p)")
        pressure = _solve_nonlinear(system, mobility, source, nonlinear, solver, rtol, initial, info)
    elif system.scheme.nonlinear:
        pressure, alpha = _solve_limited(system, tensor_field(mobility, cloud.points), source,
                                         solver, rtol, info)
    else:
        tensor = tensor_field(mobility, cloud.points)
        pressure = _solve_linear(system, tensor, source, solver, rtol, info)
    if system.conservative:
        _balances(system, tensor_field(mobility, cloud.points, pressure), source, pressure, info,
                  alpha)
    return pressure, info


def _balances(system, tensor, source, pressure, info, alpha=None):
    """The pair fluxes, the Dirichlet particles' rates and the conservation error of info
    (alpha (F,): the monotone scheme's limiter at the solution)."""
    info.fluxes = system.pair_fluxes(tensor, pressure, alpha)
    volumes = system.volumes
    outflow = np.asarray(info.fluxes.sum(axis=1)).ravel()
    boundary = system.flux.area_per_volume * volumes * system.flux.flux
    produced = volumes * source
    mask = system.dirichlet.mask
    info.dirichlet_rates = (produced - outflow - boundary)[mask]
    scale = max(np.abs(produced).max(), np.abs(info.fluxes.data).max(initial=0.0), 1e-300)
    imbalance = (outflow + boundary - produced)[~mask]
    info.balance_error = float(np.abs(imbalance).max(initial=0.0) / scale)


def _solve_linear(system, tensor, source, solver, rtol, info):
    start = time.perf_counter()
    matrix, rhs = system.reduced(tensor, source)
    info.assembly_seconds = time.perf_counter() - start
    if solver == "auto" and not system.scheme.amg_friendly:
        solver = "direct"  # AMG-preconditioned GMRES does not converge on it (tensor)
    unknowns, info.linear = solve_linear(matrix, rhs, solver, rtol=rtol)
    info.solve_seconds = info.linear.setup_seconds + info.linear.solve_seconds
    if not system.has_datum:
        info.datum_multiplier = float(unknowns[-1])
    return system.expand(unknowns)


def _solve_limited(system, tensor, source, solver, rtol, info):
    """(pressure (N,), alpha (F,)) of the monotone scheme (:mod:`resim.pressure.limited`)."""
    start = time.perf_counter()
    flux_data, tau = system.scheme.flux_parts(tensor)
    info.assembly_seconds = time.perf_counter() - start
    pressure, alpha, info.nonlinear = solve_limited(
        system.scheme, flux_data, tau, system, None, system.full_rhs(source), solver,
        max(rtol, MONOTONE_TOLERANCE))
    info.solve_seconds = time.perf_counter() - start - info.assembly_seconds
    return pressure, alpha


def _solve_nonlinear(system, mobility, source, method, solver, rtol, initial, info):
    problem = FrozenMobilityProblem(system, mobility, source)
    start = time.perf_counter()
    guess = system.reduce(np.zeros(system.n_particles) if initial is None
                          else _particle_values(initial, system.n_particles, "initial"))
    iterate = newton if method == "newton" else picard
    unknowns, info.nonlinear = iterate(problem, guess, rtol=rtol, linear_solver=solver)
    info.solve_seconds = time.perf_counter() - start
    return system.expand(unknowns)


def _cloud(points, smoothing, volumes, neumann):
    if isinstance(points, Cloud):
        cloud = points
        if smoothing is not None and smoothing != cloud.smoothing_ratio:
            cloud = cloud.with_smoothing_ratio(smoothing)
        return cloud if volumes is None else cloud.with_volumes(volumes)
    points = checked_points(points)
    mask, normals = None, None
    if neumann is not None and isinstance(neumann, (tuple, list)) and len(neumann) == 3:
        mask = np.asarray(neumann[0])
        normals = neumann[1] if mask.dtype == bool and mask.shape == (points.shape[0],) else None
        mask = mask if normals is not None else None
    return cloud_from_points(points, mask, volumes=volumes, boundary_normals=normals,
                             smoothing_ratio=DEFAULT_SMOOTHING_RATIO if smoothing is None else smoothing)


def checked_points(points):
    """The (N, d) float array of ``points``; ValueError unless it is a finite cloud of at
    least d + 1 points that spans its d dimensions (d = 1, 2 or 3)."""
    points = real_array(points, "points")
    if points.ndim != 2 or points.shape[1] not in (1, 2, 3):
        raise ValueError(f"points must have shape (N, d) with N >= 2 and d in 1, 2, 3 (d "
                         f"coordinates per point, N >= d + 1 points); got shape {points.shape}")
    n, d = points.shape
    if n < d + 1:
        raise ValueError(f"points has {n} point(s) in {d}D; solve_pressure needs at least "
                         f"d + 1 = {d + 1} points that span the {_span_name(d)}, and a few "
                         "neighbours around each (a cloud of a lattice's density)")
    finite = np.isfinite(points).all(axis=1)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        raise ValueError(f"points[{bad}] is not finite: {points[bad].tolist()}; every "
                         "coordinate must be a finite length [m]")
    rank = _spanned_dimensions(points)
    if rank < d:
        what = {0: "all coincide", 1: "are collinear (on one line)",
                2: "are coplanar (on one plane)"}[rank]
        raise ValueError(f"the {n} points {what}: they span {rank} of their {d} dimensions, so "
                         f"no {d}D pressure equation can be discretised on them; give points that "
                         f"span the {_span_name(d)}" +
                         (f", or give them {rank} coordinate(s) each" if rank else ""))
    return points


def _span_name(d):
    return {1: "line", 2: "plane", 3: "volume"}[d]


def _spanned_dimensions(points):
    """Number of dimensions the points (N, d) span (rank of the centred cloud)."""
    centred = points - points.mean(axis=0)
    size = float(np.abs(centred).max())
    if size == 0.0:
        return 0
    singular = np.linalg.svd(centred / size, compute_uv=False)
    return int(np.sum(singular > 1e-9 * singular[0]))


def _source(source, n):
    return np.zeros(n) if source is None else _particle_values(source, n, "source")


def _particle_values(values, n, name):
    values = real_array(values, name)
    if values.ndim == 0:
        values = np.full(n, float(values))
    if values.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), one value per particle; got {values.shape}")
    if not np.all(np.isfinite(values)):
        bad = int(np.flatnonzero(~np.isfinite(values))[0])
        raise ValueError(f"{name} must be finite; {name}[{bad}] = {values[bad]}")
    return values
