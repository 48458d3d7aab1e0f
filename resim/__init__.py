"""resim: two-phase reservoir simulation on particle clouds with a meshless multi-point flux
approximation of the pressure equation (Lukyanov & Vuik 2017, and resim's own schemes).

The public API:

=====================  =============================================================
name                   what
=====================  =============================================================
``run``                run a case or scene file; NetCDF time series -> xarray Dataset
``load_case``          read and validate a scene file into a :class:`Case`
``loads_case``         the same from scene text (e.g. a study member's resolved case)
``study``              a sweep or ensemble of a case on dask.distributed (:mod:`resim.study`)
``breakthrough``       when a run's water cut first exceeds a threshold, from its per-step
                       well series (:func:`resim.io.well_series.breakthrough`)
``Case``               the validated case (mutable dataclasses, SI values)
``solve_pressure``     the pressure equation on any cloud (verification mode)
``lattice`` ...        cloud generators: ``lattice``, ``perturbed_lattice``,
                       ``distorted_lattice``, ``inclusion_lattice``, ``cloud_from_points``
``RunSummary``         what a run did (returned by ``run(..., return_summary=True)``)
``SimulationError``    a run that cannot continue (what it reported is kept)
``RunInterrupted``     a run stopped by SIGINT/SIGTERM at a safe point (output flushed)
``RestartError``       ``restart=True`` refused (missing, damaged, or another case's file)
``OutputError``        an output that cannot or may not be written (names file and cause)
=====================  =============================================================

Everything else is reached through the layer packages (``resim.meshless``,
``resim.pressure``, ``resim.fluids``, ``resim.effects``, ``resim.scene``,
``resim.simulator``, ``resim.io``, ``resim.verification``); ``docs/architecture.md`` maps
them. Importing resim loads none of them and changes nothing in the host process: each
name is imported on first use.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("resim")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

_API = {
    "run": "resim.simulator.run",
    "load_case": "resim.scene.reader",
    "loads_case": "resim.scene.reader",
    "study": "resim.study.runner",
    "breakthrough": "resim.io.well_series",
    "Case": "resim.scene.case",
    "solve_pressure": "resim.pressure.solve",
    "lattice": "resim.meshless.generators",
    "perturbed_lattice": "resim.meshless.generators",
    "distorted_lattice": "resim.meshless.generators",
    "inclusion_lattice": "resim.meshless.generators",
    "cloud_from_points": "resim.meshless.generators",
    "RunSummary": "resim.simulator.summary",
    "SimulationError": "resim.simulator.errors",
    "RunInterrupted": "resim.simulator.interrupts",
    "RestartError": "resim.simulator.run",
    "OutputError": "resim.io.guard",
}

__all__ = [*_API, "__version__"]


def __getattr__(name):
    if name not in _API:
        raise AttributeError(f"module 'resim' has no attribute {name!r}; the public API is "
                             f"{', '.join(_API)} (the rest lives in the layer packages)")
    value = getattr(import_module(_API[name]), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
