"""The memory a run will need, estimated before anything is built, and the check against
what it may use (``particles.max_memory``, else a share of the machine's)."""

import os

import numpy as np

MEMORY_BASE = 400 * 2**20
"""Bytes of a run before its first particle (Python, numpy, scipy, numba, h5py)."""

MEMORY_PER_PARTICLE = {1: 2400, 2: 2400, 3: 16000}
"""Peak bytes per particle of a two-phase run by dimension, measured with
``/usr/bin/time -v``: 2D quarter five-spot 459 MB at 40,000 particles and 734 MB at
160,000 (2.3 kB each); 3D box 737 MB at 21,600 particles (15.6 kB each above
:data:`MEMORY_BASE`); 1D is taken as 2D. Rounded up."""

MEMORY_SHARE = 0.8
"""Share of the machine's physical memory a run may plan to use unless
``particles.max_memory`` says otherwise."""


def particle_count(model, particles):
    """(particles per axis (d,), total) of the recipe on the model box (the user's own
    points: (N,), N)."""
    if particles.points is not None:
        count = particles.points.n_points
        return np.array([count]), count
    per_axis = np.rint(model.geometry.lengths / particles.spacing).astype(np.int64)
    if particles.layout == "vertex":
        per_axis = per_axis + 1
    return per_axis, int(np.prod(per_axis))


def machine_memory():
    """Physical memory of this machine [bytes] (None where the OS does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(model, particles, where="particles"):
    """Raise ValueError with the numbers when the cloud would need more memory than the
    run may use (``particles.max_memory``, else :data:`MEMORY_SHARE` of the machine's)."""
    per_axis, count = particle_count(model, particles)
    dimension = model.dimension
    needed = MEMORY_BASE + MEMORY_PER_PARTICLE[dimension] * count
    limit = particles.max_memory
    machine = machine_memory()
    if limit is None:
        if machine is None:
            return
        limit = MEMORY_SHARE * machine
    if needed <= limit:
        return
    fits = (limit - MEMORY_BASE) / MEMORY_PER_PARTICLE[dimension]
    spacing = float(np.prod(model.geometry.lengths) / max(fits, 1.0)) ** (1.0 / dimension)
    limit_text = (f"particles.max_memory = {limit / 2**30:.3g} GiB" if particles.max_memory
                  else f"{MEMORY_SHARE:.0%} of this machine's {machine / 2**30:.3g} GiB")
    raise ValueError(f"{where}.spacing: {particles.spacing:g} m gives {count:.4g} particles "
                     f"({' x '.join(str(n) for n in per_axis)}), which need about "
                     f"{needed / 2**30:.3g} GiB; the run may use {limit_text}. Use a spacing "
                     f"of at least {spacing:.3g} m, or set {where}.max_memory (e.g. "
                     f"\"{needed / 2**30 * 1.2:.0f} GiB\") on a machine that has it")


__all__ = ["MEMORY_BASE", "MEMORY_PER_PARTICLE", "MEMORY_SHARE", "particle_count",
           "machine_memory", "check_memory"]
