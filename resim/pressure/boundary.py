"""Boundary conditions of the pressure equation.

* Dirichlet: ``(mask (N,), values (k,))``, prescribed pressures [Pa] at any particles
  (boundary particles, or interior ones such as a fixed-pressure well);
* prescribed flux ("Neumann"): ``(mask (N,), normals (k, d), flux (k,))``, the outward
  normal flux q = -(M grad p).n [m/s] through the particle's boundary area, zero for
  no-flow.
"""

from dataclasses import dataclass

import numpy as np

from .tensor_field import real_array


@dataclass(frozen=True, eq=False)
class Dirichlet:
    """Prescribed pressures: mask (N,) and full-length values (N,) (ignored off the mask)."""

    mask: np.ndarray
    values: np.ndarray

    @property
    def rows(self):
        return np.flatnonzero(self.mask)


@dataclass(frozen=True, eq=False)
class FluxBoundary:
    """Prescribed outward normal flux at boundary particles (full-length arrays).

    mask (N,); normals (N, d) outward unit normals; flux (N,) [m/s];
    area_per_volume (N,) A_I / V_I [1/m], zero off the mask.
    """

    mask: np.ndarray
    normals: np.ndarray
    flux: np.ndarray
    area_per_volume: np.ndarray

    @property
    def rows(self):
        return np.flatnonzero(self.mask)

    def rhs_terms(self):
        """(N,) boundary contribution (A_I/V_I) q_I to the right-hand side of each row."""
        return self.area_per_volume * self.flux


def parse_dirichlet(dirichlet, n_particles):
    """Validate the ``dirichlet=(mask, values)`` argument; returns :class:`Dirichlet`."""
    mask = np.zeros(n_particles, bool)
    values = np.zeros(n_particles)
    if dirichlet is None:
        return Dirichlet(mask, values)
    mask, given = _pair(dirichlet, "dirichlet", "(mask, values)", n_particles)
    given = real_array(given, "dirichlet values")
    k = int(mask.sum())
    if given.shape == (n_particles,) and k != n_particles:
        given = given[mask]
    if given.shape != (k,):
        raise ValueError(f"dirichlet values must have shape ({k},), one per masked particle; "
                         f"got {given.shape}")
    _finite(given, "dirichlet values")
    values[mask] = given
    return Dirichlet(mask, values)


def parse_flux_boundary(neumann, cloud):
    """Validate ``neumann=(mask, normals, flux)``; returns :class:`FluxBoundary`."""
    n, d = cloud.n_particles, cloud.dimension
    normals = np.zeros((n, d))
    flux = np.zeros(n)
    area_per_volume = np.zeros(n)
    if neumann is None:
        return FluxBoundary(np.zeros(n, bool), normals, flux, area_per_volume)
    if not isinstance(neumann, (tuple, list)) or len(neumann) != 3:
        raise ValueError("neumann must be a tuple (mask, normals, flux)")
    mask = _mask(neumann[0], "neumann mask", n)
    k = int(mask.sum())
    given_normals = real_array(neumann[1], "neumann normals")
    if given_normals.shape != (k, d):
        raise ValueError(f"neumann normals must have shape ({k}, {d}), one outward normal per "
                         f"masked particle; got {given_normals.shape}")
    _finite(given_normals, "neumann normals")
    length = np.linalg.norm(given_normals, axis=1)
    if np.any(length < 1e-12):
        bad = int(np.flatnonzero(mask)[np.argmin(length)])
        raise ValueError(f"neumann normal of particle {bad} is zero; give an outward unit normal")
    given_flux = real_array(neumann[2], "neumann flux")
    given_flux = np.broadcast_to(given_flux, (k,)) if given_flux.ndim == 0 else given_flux
    if given_flux.shape != (k,):
        raise ValueError(f"neumann flux must have shape ({k},), one per masked particle; "
                         f"got {given_flux.shape}")
    _finite(given_flux, "neumann flux")
    normals[mask] = given_normals / length[:, None]
    flux[mask] = given_flux
    areas = np.where(cloud.boundary_areas > 0, cloud.boundary_areas,
                     cloud.spacing ** (d - 1))
    area_per_volume[mask] = areas[mask] / cloud.volumes[mask]
    return FluxBoundary(mask, normals, flux, area_per_volume)


def _pair(argument, name, form, n_particles):
    if not isinstance(argument, (tuple, list)) or len(argument) != 2:
        raise ValueError(f"{name} must be a tuple {form}")
    return _mask(argument[0], f"{name} mask", n_particles), argument[1]


def _mask(value, name, n_particles):
    mask = np.asarray(value)
    if mask.shape != (n_particles,) or mask.dtype != bool:
        raise ValueError(f"{name} must be a boolean array of shape ({n_particles},); "
                         f"got dtype {mask.dtype} and shape {mask.shape}")
    return mask


def _finite(array, name):
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite; found {array[~np.isfinite(array)][:3]}")
