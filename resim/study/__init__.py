"""Field studies: sweeps and ensembles of a base case, run on dask.distributed.

``resim study STUDY.toml`` and :func:`resim.study` (:mod:`resim.study.runner`) build the
members of a design (:mod:`~resim.study.design`) of parameters given by key path with
units (:mod:`~resim.study.parameters`), check every member as a scene before any runs
(:mod:`~resim.study.members`), run them one process per core on dask.distributed with
retries and resume (:mod:`~resim.study.engine`, :mod:`~resim.study.status`), and give the
results as one xarray dataset with a ``member`` dimension and a table of indicators
(:mod:`~resim.study.results`) with ensemble plots (:mod:`~resim.study.plots`). The study
file is read by :mod:`~resim.study.reader`.

This layer owns the study: its designs, members, engine and results. It sits on top of
the simulator and may import the scene, simulator and io layers (and numba_cache, to key
its workers' kernel cache); nothing below it imports it, only the CLI.
"""

from importlib import import_module

_API = {"study": "resim.study.runner", "prepare": "resim.study.runner",
        "Study": "resim.study.runner", "Levels": "resim.study.parameters",
        "Range": "resim.study.parameters", "load_study_file": "resim.study.reader"}

__all__ = list(_API)


def __getattr__(name):
    """The public names, imported on first use (``resim study --help`` and the other
    commands do not load scipy.stats or dask)."""
    if name not in _API:
        raise AttributeError(f"module 'resim.study' has no attribute {name!r}; it offers "
                             f"{', '.join(_API)}")
    return getattr(import_module(_API[name]), name)
