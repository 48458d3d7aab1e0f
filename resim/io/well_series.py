"""The per-step well series of a run file, and breakthrough read from it.

Beside the report-time records (dimension ``time``), a run file holds one row per transport
step of the run on its own unlimited dimension ``well_step``: the step's end ``step_time``
[s], the pore volumes injected then (``step_pvi``) and, per well, the water and oil rates
(positive for production, m3/s, like the report variables), the BHP, the control code and
the water cut: the rates are those *over the step*, what the stepper integrates into the
cumulative volumes (constant over a step); the BHP and control are those in force over it;
the water cut is the well's *at the step's end* (the fractional flow of its particles then,
as the report variable ``well_water_cut``), so that it samples the same function of time as
the reports, at every step. The rows of the steps up to a report are written with
that report; a restart cuts the rows after the state it continues from and writes them
again, so the series has neither gaps nor duplicates.

:func:`breakthrough` reads the first time a well's (or the producers') water cut exceeds a
threshold from the series, linear between steps: far finer than the reports.
"""

from typing import NamedTuple

import h5py
import numpy as np

from . import time_axis
from .layout import RATE_SIGN, VariableSpec

STEP_DIMENSION = "well_step"
STEP_TIME = "step_time"


def _per_well(units, long_name, dtype="f8"):
    return VariableSpec((STEP_DIMENSION, "well"), units, long_name, dtype)


STEP_VARIABLES = {
    STEP_TIME: VariableSpec((STEP_DIMENSION,), "s", "end of the transport step (the well_step "
                            "rates are those over the step ending here)"),
    "step_pvi": VariableSpec((STEP_DIMENSION,), "1", "pore volumes of water injected at the end "
                             "of the transport step"),
    "well_step_water_rate": _per_well("m3/s", f"well surface water rate over the step "
                                              f"({RATE_SIGN})"),
    "well_step_oil_rate": _per_well("m3/s", f"well surface oil rate over the step ({RATE_SIGN})"),
    "well_step_bhp": _per_well("Pa", "well bottom-hole pressure over the step"),
    "well_step_control": _per_well("1", "well control over the step (0 rate, 1 bottom-hole "
                                        "pressure, 2 shut)", "i4"),
    "well_step_water_cut": _per_well("1", "well water cut at the end of the step (fractional "
                                          "flow of its particles; 0 when not producing)"),
}
"""The variables of the per-step series, by name (``step_time`` is written last of a row)."""


def empty_rows(n_wells):
    """Rows of no step: every :data:`STEP_VARIABLES` entry with zero rows."""
    return {name: np.zeros((0, n_wells) if len(spec.dimensions) > 1 else (0,), spec.dtype)
            for name, spec in STEP_VARIABLES.items()}


def check_rows(rows, n_wells):
    """The rows (name -> (S,) or (S, W) arrays, every :data:`STEP_VARIABLES` entry) as
    stored; ValueError naming the variable otherwise."""
    missing = sorted(set(STEP_VARIABLES) - set(rows))
    unknown = sorted(set(rows) - set(STEP_VARIABLES))
    if missing or unknown:
        raise ValueError(f"well step rows: missing {missing}, unknown {unknown}")
    n_rows = np.shape(rows[STEP_TIME])[0] if np.ndim(rows[STEP_TIME]) else -1
    checked = {}
    for name, spec in STEP_VARIABLES.items():
        shape = (n_rows, n_wells) if len(spec.dimensions) > 1 else (n_rows,)
        array = np.asarray(rows[name])
        if array.shape != shape:
            raise ValueError(f"well step rows: {name} must have shape {shape}; got "
                             f"{array.shape}")
        checked[name] = array.astype(spec.dtype)
    times = checked[STEP_TIME]
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise ValueError(f"well step rows: {STEP_TIME} must be finite and increasing; got "
                         f"{times.tolist()[:8]}")
    return checked


def rows_after(times, time):
    """The number of stored steps (``times``: the file's ``step_time``, NaN where a row was
    interrupted) that end at or before ``time`` [s]: the rows a restart from ``time`` keeps."""
    times = np.asarray(times, dtype=float)
    finite = np.flatnonzero(np.isfinite(times))
    complete = int(finite[-1]) + 1 if finite.size else 0
    return int(np.searchsorted(times[:complete], time, side="right"))


def read_rows(path, until=np.inf):
    """The stored rows (name -> arrays) of the steps that end at or before ``until`` [s]."""
    with h5py.File(path, "r") as f:
        if STEP_TIME not in f:
            return empty_rows(f["well"].shape[0])
        count = rows_after(f[STEP_TIME][:], until)
        return {name: f[name][:count] for name in STEP_VARIABLES}


class Breakthrough(NamedTuple):
    """When a water cut first exceeded the threshold: time [s] and pore volumes injected."""

    time: float
    pvi: float


def step_water_cut(dataset, well=None):
    """(time (S + 1,) [s], PVI (S + 1,), water cut (S + 1,)) at the start and at every
    step's end of a run's per-step series: a well's cut, or with ``well=None`` the
    producers' together (their cuts weighted by their liquid rates); 0 before the first
    step. What :func:`breakthrough` reads and the study's water-cut bands draw."""
    if STEP_TIME not in dataset.variables:
        raise ValueError("breakthrough: the dataset has no per-step well series "
                         f"({STEP_TIME!r}); it was written before resim output version 4")
    names = [str(name) for name in np.asarray(dataset["well"].values)]
    cuts = np.asarray(dataset["well_step_water_cut"].values, dtype=float)
    if well is None:
        liquid = np.asarray(dataset["well_step_water_rate"].values, dtype=float) + \
            np.asarray(dataset["well_step_oil_rate"].values, dtype=float)
        liquid = np.where(liquid > 0, liquid, 0.0)
        produced = liquid.sum(axis=1)
        cuts = np.divide((cuts * liquid).sum(axis=1), produced, out=np.zeros_like(produced),
                         where=produced > 0)
    elif str(well) in names:
        cuts = cuts[:, names.index(str(well))]
    else:
        raise ValueError(f"breakthrough: no well {well!r}; the wells are {names}")
    times = time_axis.seconds(dataset, STEP_TIME)
    kept = np.isfinite(times)
    return (np.concatenate(([0.0], times[kept])),
            np.concatenate(([0.0], np.asarray(dataset["step_pvi"].values, dtype=float)[kept])),
            np.concatenate(([0.0], cuts[kept])))


def breakthrough(dataset, well=None, cut=0.01):
    """The :class:`Breakthrough` (time [s], PVI) at which the water cut first exceeds ``cut``,
    from the per-step series of a run's dataset (``resim.run``'s result or
    ``open_results(path)``); None when it never does.

    well: a well's name, or None for the producers together (their cuts weighted by their
    liquid rates; outlet faces are not wells). The cuts are those at the steps' ends
    (``step_time``, ``step_pvi``) and the crossing is linear between them; before the first
    step the cut is taken as 0.
    """
    if not 0.0 <= cut < 1.0:
        raise ValueError(f"breakthrough: cut must be in [0, 1); got {cut!r}")
    times, pvi, cuts = step_water_cut(dataset, well)
    above = np.flatnonzero(cuts > cut)
    if above.size == 0:
        return None
    k = int(above[0])
    share = (cut - cuts[k - 1]) / (cuts[k] - cuts[k - 1])
    return Breakthrough(float(times[k - 1] + share * (times[k] - times[k - 1])),
                        float(pvi[k - 1] + share * (pvi[k] - pvi[k - 1])))
