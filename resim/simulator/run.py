"""``resim.run``: a two-phase IMPES run (or a pressure-only one) from a case, written as a
NetCDF time series.

Output (see :mod:`resim.io.netcdf` for units and names) is appended at every report time;
a run that fails keeps what it wrote. ``restart=True`` continues from the last record of an
existing output file and reproduces the continuous run (the pressure is always updated
at report times). The BLAS thread limit of :mod:`resim.pressure.threads` holds for the
run and is lifted after it.
"""

import os
import tempfile
import time as clock
from pathlib import Path

from ..constants import SECONDS_PER_DAY
from ..io.netcdf import TimeSeriesWriter, open_results, read_last_state
from ..pressure.threads import limited_blas
from ..scene.reader import load_case
from . import stepper
from .pressure_mode import run_pressure_only
from .records import (global_attributes, record, state_from_record, static_arrays,
                      variable_attributes)
from .schedule import pvi
from .setup import build_setup
from .state import initial_state
from .summary import RunSummary


def run(case_or_path, output=None, *, restart=False, progress=False, return_summary=False):
    """Run a case (a :class:`resim.Case` or a scene path); returns the xarray Dataset.

    output: NetCDF path (None: a temporary file, loaded into memory and removed);
    restart: continue from the last record of ``output``; progress: show a tqdm bar and
    print the summary; return_summary: return (Dataset, :class:`RunSummary`).
    """
    case = load_case(case_or_path) if isinstance(case_or_path, (str, os.PathLike)) else case_or_path
    temporary = output is None
    if temporary:
        handle, output = tempfile.mkstemp(suffix=".nc")
        os.close(handle)
        os.remove(output)
    try:
        with limited_blas():
            summary = _run_to_file(case, Path(output), restart, progress)
        dataset = open_results(output)
        if temporary:
            dataset = dataset.load()
            dataset.close()
    finally:
        if temporary and os.path.exists(output):
            os.remove(output)
    return (dataset, summary) if return_summary else dataset


def _run_to_file(case, path, restart, progress):
    started = clock.perf_counter()
    if restart and case.mode == "pressure":
        raise ValueError("restart: a pressure-only scene has no time series to continue; run it "
                         "again instead")
    setup = build_setup(case)
    timers = stepper.Timers()
    if restart:
        state = state_from_record(setup, *read_last_state(path))
        writer = TimeSeriesWriter.reopen(path)
    else:
        state = initial_state(setup)
        writer = TimeSeriesWriter(path, setup.cloud.points, [w.name for w in setup.wells],
                                  global_attributes(case, setup), static_arrays(setup),
                                  overwrite=True, variable_attrs=variable_attributes())
    recorder = _Recorder(setup, writer, timers)
    if case.mode == "pressure":
        start = clock.perf_counter()
        state = run_pressure_only(setup, state, recorder)
        timers.pressure = clock.perf_counter() - start - timers.output
    else:
        bar = _progress_bar(setup, state) if progress else None
        try:
            state = stepper.run_intervals(setup, state, recorder, timers,
                                          progress=None if bar is None else bar.update_to)
        finally:
            if bar is not None:
                bar.close()
    summary = RunSummary(state.steps, state.pressure_solves, state.reports, timers.pressure,
                         timers.transport, timers.output, clock.perf_counter() - started,
                         recorder.max_balance, len(timers.failures), state.conservation_error,
                         setup.system.conservative,
                         tuple(setup.effects.names), tuple(setup.effects.terms),
                         dict(state.limit_counts), state.nonlinear_iterations)
    if progress:
        print(summary.text())
    return summary


class _Recorder:
    """Writes one record per report time (the ``on_report`` callback of the stepper)."""

    def __init__(self, setup, writer, timers):
        self.setup, self.writer, self.timers = setup, writer, timers
        self.max_balance = 0.0

    def __call__(self, state, interval):
        start = clock.perf_counter()
        values = record(self.setup, state, interval)
        self.max_balance = max(self.max_balance, abs(values["water_volume_balance_relative"]))
        self.writer.append(state.time, values)
        self.timers.output += clock.perf_counter() - start


def _progress_bar(setup, state):
    from tqdm import tqdm

    schedule = setup.case.schedule
    by_pvi = bool(schedule.end_pvi)
    total = schedule.end_pvi if by_pvi else schedule.end / SECONDS_PER_DAY
    bar = tqdm(total=total, unit="PVI" if by_pvi else "day", dynamic_ncols=True,
               bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} {unit} [{elapsed}<{remaining}{postfix}]")

    def update_to(current_state, interval):
        value = pvi(setup, current_state) if by_pvi else current_state.time / SECONDS_PER_DAY
        bar.n = min(value, total)
        bar.set_postfix_str(f"t={current_state.time / SECONDS_PER_DAY:.1f} d, "
                            f"PVI={pvi(setup, current_state):.3f}, "
                            f"dt={interval.stable_step / SECONDS_PER_DAY:.3g} d", refresh=False)
        bar.refresh()

    bar.update_to = update_to
    return bar
