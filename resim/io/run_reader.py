"""Reading a run file fast: h5py straight into an xarray Dataset, optionally lazy.

``xarray.open_dataset(path, engine="h5netcdf")`` gives the same Dataset, but h5netcdf
works out the size of an unlimited dimension by dereferencing every variable attached to
it, at every shape it reports: for a run file (~50 variables on ``time``) that is ~130,000
HDF5 look-ups and 0.5-1.5 s for a file of any size, which a study opening dozens of member
files cannot afford. :func:`read_run` reads each variable's dimension names once from its
``DIMENSION_LIST`` (the netCDF-4 dimension scales), builds the Dataset from the h5py
datasets (NumPy arrays, or dask arrays over the open file with ``lazy=True``) and applies
xarray's own CF decoding, so the result equals ``open_dataset``'s
(``xarray.testing.assert_identical``, tested).
"""

import h5py
import numpy as np

HDF5_ATTRIBUTES = frozenset({"DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME",
                             "_Netcdf4Dimid", "_Netcdf4Coordinates", "_nc3_strict",
                             "_NCProperties"})
"""Attributes of the netCDF-4 / HDF5 machinery, not of the data."""

NOT_A_VARIABLE = "This is a netCDF dimension but not a netCDF variable."


def read_run(path, lazy=False):
    """The run file at ``path`` as an xarray Dataset.

    lazy=False: every array read into memory and the file closed; lazy=True: dask arrays
    over the open file, closed with the Dataset (``dataset.close()``).
    """
    import xarray as xr

    handle = h5py.File(path, "r")
    try:
        variables = {}
        for name, dataset in handle.items():
            if not isinstance(dataset, h5py.Dataset) or _is_bare_dimension(dataset):
                continue
            variables[name] = xr.Variable(_dimensions(handle, name, dataset),
                                          _values(dataset, lazy), _attributes(dataset.attrs))
        attrs = _attributes(handle.attrs)
        result = xr.decode_cf(xr.Dataset(variables, attrs=attrs))
    except BaseException:
        handle.close()
        raise
    if lazy:
        result.set_close(handle.close)
    else:
        handle.close()
    return result


def _is_bare_dimension(dataset):
    name = dataset.attrs.get("NAME")
    if isinstance(name, bytes):
        name = name.decode()
    return isinstance(name, str) and name.startswith(NOT_A_VARIABLE)


def _dimensions(handle, name, dataset):
    """The dimension names of a dataset (a dimension scale is its own dimension)."""
    listed = dataset.attrs.get("DIMENSION_LIST")
    if listed is None:
        return (name,) if dataset.ndim == 1 else tuple(f"dim_{k}" for k in range(dataset.ndim))
    return tuple(handle[references[0]].name.rsplit("/", 1)[-1] for references in listed)


def _values(dataset, lazy):
    if h5py.check_string_dtype(dataset.dtype) is not None:
        return np.asarray(dataset.asstr()[()], dtype=object)
    if not lazy or dataset.ndim == 0:
        return dataset[()]
    import dask.array

    return dask.array.from_array(dataset, chunks=dataset.chunks or dataset.shape,
                                 lock=True)


def _attributes(attrs):
    values = {}
    for key, value in attrs.items():
        if key in HDF5_ATTRIBUTES:
            continue
        if isinstance(value, bytes):
            value = value.decode()
        elif isinstance(value, np.ndarray) and value.dtype.kind in "SO":
            value = [v.decode() if isinstance(v, bytes) else v for v in value.tolist()]
        values[key] = value
    return values


__all__ = ["read_run"]
