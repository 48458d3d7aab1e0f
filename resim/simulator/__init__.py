"""The simulator layer: the IMPES stepper over one state, its records and ``run``.

Owns the immutable run set-up (``setup``), the one run-time state (``state``), the
schedule arithmetic (``schedule``), the wells (``wells``: placement, controls' codes,
rates and phase split; ``well_index``: the calibrated index; ``well_controls``: the
switching rules), the faces as boundary conditions (``faces``), the pressure update
(``pressure_equation`` -> ``pressure_solve`` -> ``pressure_update``), the pair fluxes
(``fluxes``), the interval (``interval``), the transport behind one interface
(``transport/``), the stepper (``stepper``: loop and retries only), the pressure-only
mode (``pressure_mode``), records both ways (``records``), the summary (``summary``) and
:func:`resim.run` (``run``).

May import every layer below it: :mod:`resim.meshless`, :mod:`resim.pressure`,
:mod:`resim.fluids`, :mod:`resim.effects`, :mod:`resim.scene`, :mod:`resim.io` (the NetCDF
writer) and :mod:`resim.constants`.
"""
