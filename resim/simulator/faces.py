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


def face_conditions(faces, cloud, thickness, scheme):
    """Dirichlet set, flux boundary (no-flow everywhere else) and face inflow (N,) [m^3/s].

    A rate face's water enters through the particles' pieces on that box side, shared by
    their areas (``scheme.side_area``, the scheme's own boundary geometry); the outward flux
    density of a particle is then what passes its whole boundary area
    (``scheme.boundary_areas``), so the rows balance the face's rate exactly.
    """
    n = cloud.n_particles
    side_area = scheme.side_area
    fixed = np.zeros(n, bool)
    values = np.zeros(n)
    outward_flux = np.zeros(n)
    inflow = np.zeros(n)
    for face in faces or []:
        share = side_area[:, _side(face, cloud)]
        on_face = share > 1e-12 * cloud.spacing ** (cloud.dimension - 1)
        if face.type == "pressure":
            fixed |= on_face
            values[on_face] = face.pressure
        else:
            entering = face.rate * (share / share.sum())
            inflow += entering
            outward_flux -= np.divide(entering, scheme.boundary_areas * thickness,
                                      out=np.zeros(n), where=on_face)
    flux_mask = (scheme.boundary_areas > 0) & ~fixed
    area_per_volume = np.where(flux_mask, scheme.boundary_areas / scheme.volumes, 0.0)
    normals = np.where(flux_mask[:, None], cloud.boundary_normals, 0.0)
    flux = FluxBoundary(flux_mask, normals, np.where(flux_mask, outward_flux, 0.0), area_per_volume)
    return Dirichlet(fixed, values), flux, inflow


def face_particles(face, cloud, scheme):
    """(N,) True at the particles with a piece on the box side of a [[boundary]] face."""
    return scheme.side_area[:, _side(face, cloud)] > 1e-12 * cloud.spacing ** (cloud.dimension - 1)


def _side(face, cloud):
    """The index (0 .. 2d - 1) of a face's box side: lower x, upper x, lower y, ..."""
    axis, side = FACE_AXES[face.face]
    if axis >= cloud.dimension:
        raise ValueError(f"boundary face {face.face!r} does not exist in a "
                         f"{cloud.dimension}D model")
    return 2 * axis + (1 if side > 0 else 0)
