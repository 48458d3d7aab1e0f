"""Test-suite set-up: numba's cache keyed by resim's sources, before anything compiles.

The helpers beside this file (``reference``: plain-numpy twins of the kernels,
``manufactured``: exact solutions, ``effect_cases``: small scenes from dicts,
``random_flow``: circulating balanced fluxes for the transport's tests) are on the import
path (``pythonpath`` in pyproject.toml); the test folders mirror ``resim/``.
"""

from resim import numba_cache

numba_cache.configure()
