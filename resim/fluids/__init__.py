"""The fluids layer: phases, relative permeability, capillary pressure, mobilities and tables.

Owns the phase names and fluid properties (``phases``), relative permeability models
(``relperm``), capillary pressure curves (``capillary_pressure``), phase mobilities and
fractional flow (``mobility``), uniform saturation tables and their numba lookup
(``tables``) and the checks they share (``validation``).

May import :mod:`resim.constants` only.
"""
