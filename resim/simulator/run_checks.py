"""The run guard: a run whose volumes or wells are not physical stops with a clear error.

No run may end normally with a water balance it cannot account for, or with a well in a
state no well can be in: the records are checked as they are written (after the record is
written, so the file keeps it for the diagnosis) and the wells after every pressure update.
A violation raises :class:`~resim.simulator.errors.NonPhysicalError`, which stops the run
like any failure: what it wrote is flushed and the file is marked ``failed: ...``.

* The water balance of a record (``water_volume_balance_relative``: injected + released -
  produced - change in place, over the pore volume) must be within
  :data:`BALANCE_TOLERANCE`.
* Every well's bottom-hole pressure must be finite and positive (a producer reporting
  -16 bar, a shut well at a negative pressure), every well rate finite.
"""

import numpy as np

from ..constants import PASCAL_PER_BAR, SECONDS_PER_DAY
from .errors import NonPhysicalError

BALANCE_TOLERANCE = 1e-8
"""Largest |water_volume_balance_relative| a record may have. Measured: the shipped cases
(cases/*.toml, every record of each run) reach at most 1.1e-14 (inclusion_low_perm;
quarter_five_spot 7.6e-15, stress_sensitive 3.2e-15, the others below 1e-14); the tolerance
leaves six decades for larger clouds and longer runs and is far below the errors of a run
gone wrong (20 % of the pore volume in issue 10's 3D runs)."""


def check_record(values, time, well_names):
    """Raise :class:`NonPhysicalError` if the record ``values`` (name -> array, as written)
    at ``time`` [s] has a balance beyond :data:`BALANCE_TOLERANCE` or a non-physical well."""
    balance = float(values["water_volume_balance_relative"])
    if not abs(balance) <= BALANCE_TOLERANCE:
        raise NonPhysicalError(
            f"at t = {time / SECONDS_PER_DAY:.6g} day the water volume balance error is "
            f"{balance:.3g} of the pore volume, beyond the tolerance {BALANCE_TOLERANCE:g} "
            "(resim.simulator.run_checks.BALANCE_TOLERANCE): the run's volumes no longer add "
            "up, its results cannot be trusted")
    water, oil = values["well_water_rate"], values["well_oil_rate"]
    check_well_values(well_names, np.asarray(water) + np.asarray(oil), values["well_bhp"],
                      time)


def check_wells(wells, rates, bhp, time):
    """Raise :class:`NonPhysicalError` for a well (of ``wells``, placed) whose rate (W,)
    [m^3/s] is not finite or whose BHP (W,) [Pa] is not finite and positive at ``time``."""
    check_well_values([well.name for well in wells], rates, bhp, time)


def check_well_values(names, rates, bhp, time):
    """:func:`check_wells` of the wells' names (W,), rates (W,) and BHP (W,)."""
    rates, bhp = np.asarray(rates, dtype=float), np.asarray(bhp, dtype=float)
    for k, name in enumerate(names):
        when = f"at t = {time / SECONDS_PER_DAY:.6g} day well {name!r}"
        if not np.isfinite(rates[k]):
            raise NonPhysicalError(f"{when} has a rate of {float(rates[k])!r} m^3/s: not a number")
        if not (np.isfinite(bhp[k]) and bhp[k] > 0):
            raise NonPhysicalError(
                f"{when} has a bottom-hole pressure of {bhp[k] / PASCAL_PER_BAR:.6g} bar: a "
                "well's BHP is a positive pressure (its targets and limits, or the reservoir "
                "around it, went wrong)")


__all__ = ["BALANCE_TOLERANCE", "check_record", "check_well_values", "check_wells"]
