"""The input/output layer: the NetCDF time series of a run and its figures.

Owns the NetCDF layout, the record writer and the readers (``netcdf``) and the PNG
figures of a run's file (``plotting``). Knows nothing of the simulator: a record is a dict
of arrays. May import :mod:`resim.constants` only.
"""
