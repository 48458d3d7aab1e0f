"""The box faces of a case as boundary conditions of the pressure equation.

A "rate" face injects its total rate of water spread by boundary area; a "pressure" face
holds its pressure (the particles on it are Dirichlet particles); every other boundary
particle is no-flow.
"""

import numpy as np

from ..pressure.boundary import Dirichlet, FluxBoundary

FACE_AXES = {"xmin": (0, -1), "xmax": (0, 1), "ymin": (1, -1), "ymax": (1, 1),
             "zmin": (2, -1), "zmax": (2, 1)}
"""Face name -> (axis, side of the outward normal)."""


def face_particles(face, cloud):
    """(N,) True at the boundary particles of a [[boundary]] face."""
    axis, side = FACE_AXES[face.face]
    if axis >= cloud.dimension:
        raise ValueError(f"boundary face {face.face!r} does not exist in a "
                         f"{cloud.dimension}D model")
    outward = side * cloud.boundary_normals[:, axis] * cloud.boundary_areas
    return outward > 1e-12 * cloud.spacing ** (cloud.dimension - 1)


def face_conditions(faces, cloud, thickness):
    """Dirichlet set, flux boundary (no-flow everywhere else) and face inflow (N,) [m^3/s]."""
    n = cloud.n_particles
    area_vector = cloud.boundary_normals * cloud.boundary_areas[:, None]
    fixed = np.zeros(n, bool)
    values = np.zeros(n)
    outward_flux = np.zeros(n)
    inflow = np.zeros(n)
    for face in faces or []:
        axis, side = FACE_AXES[face.face]
        on_face = face_particles(face, cloud)
        if face.type == "pressure":
            fixed |= on_face
            values[on_face] = face.pressure
        else:
            share = np.maximum(side * area_vector[:, axis], 0.0)
            weights = share / share.sum()
            inflow += face.rate * weights
            outward_flux -= np.divide(face.rate * weights, cloud.boundary_areas * thickness,
                                      out=np.zeros(n), where=on_face)
    flux_mask = cloud.boundary_mask & ~fixed
    area_per_volume = np.where(flux_mask, cloud.boundary_areas / cloud.volumes, 0.0)
    normals = np.where(flux_mask[:, None], cloud.boundary_normals, 0.0)
    flux = FluxBoundary(flux_mask, normals, np.where(flux_mask, outward_flux, 0.0), area_per_volume)
    return Dirichlet(fixed, values), flux, inflow
