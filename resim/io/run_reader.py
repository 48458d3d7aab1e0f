"""Reading run files lazily: a run's time series as dask arrays over the open file.

:func:`resim.io.netcdf.open_results` reads a whole run file into memory (with h5py, as
xarray would decode it: through h5netcdf every variable's shape looks the unlimited
dimensions' sizes up over all their variables, 1.5 s for a small file). A study opening
dozens of member files at once needs them on demand instead: :func:`read_run` gives the
same Dataset (``xarray.testing.assert_identical`` with ``open_results``, tested) with dask
arrays over the open file, read when computed; ``dataset.close()`` closes the file. Files
of older output versions are opened through xarray, lazily too.
"""

import h5py

from .layout import FORMAT_VERSION
from .record_append import RAW_CHUNK_CACHE, read_dataset


def read_run(path, lazy=True, names=None):
    """The run file at ``path`` as an xarray Dataset: dask arrays over the open file
    (``lazy``), or in memory with the file closed again; ``names``: only these variables
    (and the dimension coordinates), e.g. a study's indicators, which need no map."""
    import xarray as xr

    if not h5py.is_hdf5(path):
        raise ValueError(f"{path}: not a resim run file (not NetCDF-4/HDF5)")
    handle = h5py.File(path, "r", rdcc_nbytes=RAW_CHUNK_CACHE)
    if str(handle.attrs.get("resim_output_version", "")) != FORMAT_VERSION:
        handle.close()
        dataset = xr.open_dataset(path, engine="h5netcdf", chunks={} if lazy else None)
        if names is not None:
            dataset = dataset[[name for name in names if name in dataset.variables]]
        return dataset if lazy else dataset.load()
    try:
        dataset = read_dataset(handle, lazy=lazy, names=names)
    except BaseException:
        handle.close()
        raise
    if lazy:
        dataset.set_close(handle.close)
    else:
        handle.close()
    return dataset


__all__ = ["read_run"]
