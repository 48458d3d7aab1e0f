"""Mobility tensor fields M (N, d, d) [m**2 / (Pa s)]: validation and evaluation.

A mobility is given as a constant (d, d) tensor, a per-particle (N, d, d)
field (piecewise fields with jumps included), or a callable
``mobility(points (N, d), pressure (N,)) -> (N, d, d)`` for a pressure-dependent
mobility M(r, p).
"""

import numpy as np

SYMMETRY_TOLERANCE = 1e-10


def is_pressure_dependent(mobility):
    """True for a callable mobility M(r, p)."""
    return callable(mobility)


def tensor_field(mobility, points, pressure=None):
    """The validated (N, d, d) tensor field of ``mobility`` at ``points`` (and ``pressure``)."""
    n, d = points.shape
    if callable(mobility):
        values = mobility(points, np.zeros(n) if pressure is None else pressure)
        where = "the mobility callable's result"
    else:
        values = mobility
        where = "mobility"
    values = real_array(values, where)
    if values.shape == (d, d):
        values = np.broadcast_to(values, (n, d, d))
    if values.shape != (n, d, d):
        raise ValueError(f"{where} must have shape ({d}, {d}) or ({n}, {d}, {d}); got {values.shape}")
    values = np.ascontiguousarray(values)
    check_spd(values, where)
    return values


def real_array(values, name):
    """``values`` as a float array; ValueError naming ``name`` unless they are real numbers."""
    try:
        array = np.asarray(values)
        if np.iscomplexobj(array):
            raise ValueError(f"{name} must be real numbers; got a complex array (dtype "
                             f"{array.dtype})")
        return np.asarray(array, dtype=float)
    except (TypeError, ValueError) as error:
        if str(error).startswith(name):
            raise
        raise ValueError(f"{name} must be an array of real numbers; got "
                         f"{type(values).__name__} {str(values)[:60]!r} (not of one shape, "
                         "or not numbers)") from None


def check_spd(tensor, where="mobility"):
    """Raise ValueError unless every tensor (N, d, d) is finite, symmetric and positive definite."""
    finite = np.isfinite(tensor).all(axis=(1, 2))
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        raise ValueError(f"{where} of particle {bad} is not finite: {tensor[bad].tolist()}")
    scale = np.abs(tensor).max(axis=(1, 2))
    asymmetry = np.abs(tensor - np.swapaxes(tensor, 1, 2)).max(axis=(1, 2))
    unsymmetric = asymmetry > SYMMETRY_TOLERANCE * np.maximum(scale, 1e-300)
    if unsymmetric.any():
        bad = int(np.flatnonzero(unsymmetric)[0])
        raise ValueError(f"{where} of particle {bad} is not symmetric: {tensor[bad].tolist()}; "
                         "a mobility tensor must equal its transpose")
    indefinite = ~_leading_minors_positive(tensor)
    if indefinite.any():
        bad = int(np.flatnonzero(indefinite)[0])
        smallest = np.linalg.eigvalsh(tensor[bad])[0]
        raise ValueError(f"{where} of particle {bad} is not positive definite (smallest "
                         f"eigenvalue {smallest:.3g}): {tensor[bad].tolist()}")


def _leading_minors_positive(tensor):
    """(N,) Sylvester's criterion for symmetric (N, d, d) tensors, d <= 3 (scale-free)."""
    d = tensor.shape[1]
    scale = np.abs(tensor).max(axis=(1, 2))
    tensor = tensor / np.where(scale > 0, scale, 1.0)[:, None, None]
    ok = tensor[:, 0, 0] > 0
    if d >= 2:
        ok &= tensor[:, 0, 0] * tensor[:, 1, 1] - tensor[:, 0, 1] * tensor[:, 1, 0] > 0
    if d == 3:
        ok &= np.linalg.det(tensor) > 0
    return ok


def check_isotropic(tensor, scheme_name):
    """Raise ValueError unless every tensor is a multiple of the identity."""
    d = tensor.shape[1]
    spherical = np.trace(tensor, axis1=1, axis2=2)[:, None, None] / d * np.eye(d)
    deviation = np.abs(tensor - spherical).max(axis=(1, 2))
    bad = deviation > 1e-12 * np.abs(spherical).max(axis=(1, 2))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"scheme {scheme_name!r} takes an isotropic mobility m*I only; particle {i} "
                         f"has {tensor[i].tolist()}. Use scheme 'split', 'tensor' or 'consistent'.")
