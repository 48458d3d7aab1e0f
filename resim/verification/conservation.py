"""Conservation of a solve: the flux forms' particle balances and every scheme's rate balance.

Two numbers per solve (:class:`Conservation`):

* particle balance (flux forms only): the largest ``|sum_J F_IJ + B_I - V_I g_I|`` over the
  free particles, over ``max(max_I |V_I g_I|, max |F_IJ|)``, from ``info.fluxes`` (recomputed
  here, not read from ``info.balance_error``); B_I the outflow through the particle's
  prescribed-flux boundary area, V_I its cell volume. A scheme that is not a flux form has no
  pair fluxes: NaN ("n/a").
* rate imbalance (every scheme): ``|sum_I V_I g_I - sum_D R_D - sum_I B_I|`` over the
  throughput ``(sum |V g| + sum |R_D| + sum |B|) / 2``, with R_D the rate leaving the domain at
  each prescribed-pressure particle. For a flux form R_D is ``info.dirichlet_rates``
  (``V_D g_D - sum_J F_DJ``); the sum of all sources then equals the sum of all outflows to
  round-off (or to the balance of an unconverged monotone iterate). A scheme that is not a
  flux form gives the rates its own rows give, ``R_D = V_D g_D - V_D (S p)_D``, with S assembled
  with balance rows (a zero-flux boundary at the prescribed-pressure particles on the box
  boundary, so that R_D is what passes through their boundary pieces; the paper schemes have
  gradient rows at flux boundaries, so theirs are their ordinary rows). Since its free rows
  hold, the imbalance is ``sum_I V_I (S p)_I - sum_I B_I`` over all particles: the rate its
  operator creates, because ``V_I S_IJ != -V_J S_JI``.
"""

from dataclasses import dataclass

import numpy as np

from ..meshless.schemes import scheme_class
from ..meshless.schemes.conservative import ConservativeScheme
from ..pressure.boundary import parse_flux_boundary
from ..pressure.system import PressureSystem, build_scheme

NAN = float("nan")

_CELLS = {}
"""{"cloud": the last cloud, "scheme": its ConservativeScheme}: the flux forms' cells (volumes,
boundary areas) are one geometry, built once per cloud for every flux-form solve on it."""


@dataclass(frozen=True)
class Conservation:
    """particle: the flux forms' largest particle imbalance (relative; NaN if not a flux form
    or not solved); imbalance: the global rate imbalance over the throughput; throughput [m^d/s]."""

    particle: float = NAN
    imbalance: float = NAN
    throughput: float = NAN

    @property
    def flux_form(self):
        return bool(np.isfinite(self.particle))


NOT_SOLVED = Conservation()


def balance_boundary(cloud, dirichlet, neumann):
    """``neumann`` argument of the balance rows: the problem's prescribed-flux particles
    (mask, normals, flux) or None, plus a zero flux at the prescribed-pressure particles on the
    box boundary."""
    mask = np.zeros(cloud.n_particles, bool) if neumann is None else np.asarray(neumann[0])
    flux = np.zeros(cloud.n_particles)
    if neumann is not None:
        flux[mask] = neumann[2]
    mask = mask | (dirichlet & cloud.boundary_mask)
    return mask, cloud.boundary_normals[mask], flux[mask]


def conservation(cloud, scheme, tensor, source, dirichlet, neumann, pressure, info):
    """:class:`Conservation` of a solve: ``scheme`` its name, tensor (N, d, d) the mobility at
    the solution [m^2/(Pa s)], source (N,) [1/s], dirichlet (N,) the prescribed-pressure mask,
    neumann the problem's ``(mask, normals, flux)`` or None, pressure (N,) [Pa], info its
    :class:`resim.PressureSolveInfo`."""
    if info.fluxes is not None:
        return _flux_form(cloud, scheme, source, dirichlet, neumann, info)
    return _rows(cloud, scheme, tensor, source, dirichlet, neumann, pressure)


def _cells(cloud, scheme):
    """The built scheme whose cells the balances of ``scheme`` (a name) are taken over."""
    if not issubclass(scheme_class(scheme), ConservativeScheme):
        return build_scheme(scheme, cloud)
    if _CELLS.get("cloud") is not cloud:
        _CELLS.update(cloud=cloud, scheme=build_scheme("conservative", cloud))
    return _CELLS["scheme"]


def _flux_form(cloud, scheme, source, dirichlet, neumann, info):
    system = PressureSystem(cloud, _cells(cloud, scheme), flux=parse_flux_boundary(neumann, cloud))
    volumes = system.volumes
    produced = volumes * source
    boundary = system.flux.area_per_volume * volumes * system.flux.flux
    outflow = np.asarray(info.fluxes.sum(axis=1)).ravel()
    scale = max(np.abs(produced).max(), np.abs(info.fluxes.data).max(initial=0.0), 1e-300)
    particle = float(np.abs(outflow + boundary - produced)[~dirichlet].max(initial=0.0) / scale)
    return _global(produced, info.dirichlet_rates, boundary, particle)


def _rows(cloud, scheme, tensor, source, dirichlet, neumann, pressure):
    produced, rates, boundary = row_rates(cloud, scheme, tensor, source, dirichlet, neumann,
                                          pressure)
    return _global(produced, rates, boundary, NAN)


def row_rates(cloud, scheme, tensor, source, dirichlet, neumann, pressure):
    """(V g (N,), R_D (k,), B (N,)) [m^d/s] of a scheme that is not a flux form, from its rows
    (see the module docstring): the sources, the rates leaving the domain at the
    prescribed-pressure particles (mask order) and the prescribed boundary outflows."""
    probe = PressureSystem(cloud, scheme)
    rows = None if probe.scheme.uses_gradient_boundary_rows() else balance_boundary(
        cloud, dirichlet, neumann)
    system = PressureSystem(cloud, probe.scheme, flux=parse_flux_boundary(rows, cloud))
    volumes = system.volumes
    produced = volumes * source
    boundary = system.flux.area_per_volume * volumes * system.flux.flux
    outflow = volumes * (system.full_matrix(tensor) @ (pressure - np.median(pressure)))
    return produced, (produced - outflow - boundary)[dirichlet], boundary


def _global(produced, rates, boundary, particle):
    throughput = 0.5 * (np.abs(produced).sum() + np.abs(rates).sum() + np.abs(boundary).sum())
    imbalance = abs(produced.sum() - rates.sum() - boundary.sum()) / max(throughput, 1e-300)
    return Conservation(particle, float(imbalance), float(throughput))


def outcome_conservation(problem, outcome):
    """:class:`Conservation` of a :class:`resim.verification.solving.SolveOutcome` of a
    :class:`resim.verification.problems.Problem` (NOT_SOLVED if it was refused)."""
    if not outcome.ok:
        return NOT_SOLVED
    return conservation(problem.cloud, outcome.scheme, problem.mobility, problem.source,
                        problem.dirichlet, problem.neumann, outcome.pressure, outcome.info)
