"""The paper's operator checks: Fig. 1 (linear pressure) and Fig. 2 (quadratic pressure).

The system matrix S of :class:`PressureSystem` approximates -div(M grad .), so the
discrete generalised Laplacian of a pressure field p (N,) is ``-(S @ p)``; it is compared
with the exact div(M grad p) at every particle of the 4.9 m square at spacing 0.245 m, on
the lattice and on a lattice jittered by 0.25 spacing.
"""

from dataclasses import dataclass

import numpy as np

from ..pressure.system import PressureSystem
from .manufactured import FIG1_CONSTANT, FIG1_LINEAR, FIG1_PRESSURE, FIG2_PRESSURE
from .problems import BASE_SPACING, SEED_BASE, box_cloud, distance_to_box_boundary

FIGURE_CLOUDS = {"uniform": 0.0, "jittered 0.25": 0.25}
"""Cloud name -> jitter of the operator checks."""


@dataclass(eq=False)
class OperatorCheck:
    """Discrete vs exact div(M grad p) of one scheme on one cloud.

    exact, numerical (N,) [Pa/s per m**2 of mobility units, i.e. 1/s]; numerical is None
    when the scheme refused the field (``message``). ``scale`` = max_I sum_J |S_IJ p_J|,
    the size of the terms that cancel (the round-off scale).
    """

    field: str
    cloud_name: str
    scheme: str
    cloud: object
    exact: np.ndarray
    numerical: np.ndarray = None
    scale: float = float("nan")
    message: str = ""

    @property
    def error(self):
        """(N,) numerical - exact (None if refused)."""
        return None if self.numerical is None else self.numerical - self.exact


def discrete_operator(cloud, scheme, tensor, pressure):
    """(-(S p) (N,), max_I sum_J |S_IJ p_J|) for mobility ``tensor`` (N, 2, 2), pressure (N,).

    The monotone scheme is nonlinear: its operator is -(sum_J F_IJ) / V_I with the face
    fluxes limited at p as in a solve with the box boundary prescribed (S is its unlimited,
    conservative matrix, which gives the round-off scale)."""
    system = PressureSystem(cloud, scheme)
    matrix = system.full_matrix(tensor)
    terms = abs(matrix) @ np.abs(pressure)
    if not system.scheme.nonlinear:
        return -(matrix @ pressure), float(terms.max())
    flux_data, tau = system.scheme.flux_parts(tensor)
    alpha, _ = system.scheme.limited_weights(flux_data, tau, pressure, cloud.boundary_mask)
    outflow = np.asarray(system.pair_fluxes(tensor, pressure, alpha).sum(axis=1)).ravel()
    return -outflow / system.volumes, float(terms.max())


def operator_check(field_name, field, solution, cloud_name, cloud, scheme):
    """:class:`OperatorCheck` of ``scheme`` for a :class:`LinearTensorField` and a solution."""
    points = cloud.points
    exact = field.operator(solution, points)
    try:
        numerical, scale = discrete_operator(cloud, scheme, field.values(points),
                                             solution.pressure(points))
    except ValueError as error:
        return OperatorCheck(field_name, cloud_name, scheme, cloud, exact, message=str(error))
    return OperatorCheck(field_name, cloud_name, scheme, cloud, exact, numerical, scale)


def figure_clouds(smoothing_ratio, spacing=BASE_SPACING, seed=SEED_BASE):
    """{name: cloud} of the operator checks."""
    return {name: box_cloud(spacing, jitter, seed=seed, smoothing_ratio=smoothing_ratio)
            for name, jitter in FIGURE_CLOUDS.items()}


def linear_operator_checks(schemes, smoothing_ratio, spacing=BASE_SPACING):
    """Fig. 1: p = 11x + 5y + 17 with the mobilities (33a) and (33b); list of OperatorCheck."""
    fields = {"(a) constant": FIG1_CONSTANT, "(b) linear heterogeneous": FIG1_LINEAR}
    clouds = figure_clouds(smoothing_ratio, spacing)
    return [operator_check(field_name, field, FIG1_PRESSURE, cloud_name, cloud, scheme)
            for field_name, field in fields.items()
            for cloud_name, cloud in clouds.items() for scheme in schemes]


def quadratic_operator_checks(schemes, smoothing_ratio, spacing=BASE_SPACING):
    """Fig. 2: p = (11x^2 + 5y^2 + 17)/2 with the mobility (33a); list of OperatorCheck."""
    clouds = figure_clouds(smoothing_ratio, spacing)
    return [operator_check("(a) constant", FIG1_CONSTANT, FIG2_PRESSURE, cloud_name, cloud, scheme)
            for cloud_name, cloud in clouds.items() for scheme in schemes]


def linear_errors(check):
    """{"absolute": max |error|, "relative": absolute / max |exact| (or / the round-off scale
    when the exact operator vanishes), "off boundary": max |error| without the boundary
    particles (their rows are replaced by Dirichlet data in every solve)}; NaN if refused."""
    if check.numerical is None:
        return dict.fromkeys(("absolute", "relative", "off boundary"), float("nan"))
    error = np.abs(check.error)
    absolute = float(error.max())
    reference = float(np.abs(check.exact).max())
    return {"absolute": absolute,
            "relative": absolute / (reference if reference > 0 else check.scale),
            "off boundary": float(error[~check.cloud.boundary_mask].max())}


def particle_zones(cloud):
    """{zone: (N,) mask} by distance to the box boundary: the boundary particles, those
    within 2h (boundary included), the interior beyond 2h, and beyond 4h (out of reach of
    the two-ring stencils' boundary rows)."""
    distance = distance_to_box_boundary(cloud.points)
    support = 2.0 * cloud.smoothing
    return {"on boundary": cloud.boundary_mask, "within 2h": distance < support,
            "beyond 2h": distance >= support, "beyond 4h": distance >= 2.0 * support}


def zone_errors(check):
    """{zone: max |error|} over :func:`particle_zones`; NaN for a refused check."""
    zones = particle_zones(check.cloud)
    if check.numerical is None:
        return {zone: float("nan") for zone in zones}
    error = np.abs(check.error)
    return {zone: float(error[mask].max()) if mask.any() else float("nan")
            for zone, mask in zones.items()}
