"""The input/output layer: the NetCDF time series of a run and its figures.

Owns the NetCDF layout (``layout``), the record writer and the readers (``netcdf``), the
safety of an output file (``guard``: which paths may be written, the run's lock, room on
disk, a file deleted or replaced; ``file_errors``: HDF5 failures as clear errors), the
per-step well series (``well_series``), the fast lazy reader of run files
(``run_reader``), what a file says of its wells and end points (``run_info``), the PNG
figures of a run's file (``plotting``, ``plot_maps``) and its export for ParaView
(``export``, ``xdmf``). Knows nothing of the simulator: a record is a dict of arrays. May
import :mod:`resim.constants` only.
"""
