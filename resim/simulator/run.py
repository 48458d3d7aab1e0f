"""``resim.run``: a two-phase IMPES run (or a pressure-only one) from a case, written as a
NetCDF time series.

Output (see :mod:`resim.io.netcdf` for units and names) is a record at every report time and
a row of the per-step well series at every transport step, written together every
:data:`~resim.io.netcdf.WRITE_EVERY` s of wall time and at the end; a run that fails keeps
what it wrote. ``restart=True`` continues from the last record of an existing output file
and reproduces the continuous run, well series included (to the pressure solve's
tolerance). The summary names the wells that hit a limit or were shut, for how long and what
they injected or produced instead (:class:`~resim.simulator.summary.WellLimit`). The BLAS
thread limit of :mod:`resim.pressure.threads` holds for the
run and is lifted after it.

What may be written (:mod:`resim.io.guard`): never an input of the run, a directory or a
device; an existing file only if it is a finished run of the same case, or with
``overwrite=True``; one run per output at a time (a lock held for the run's life). The file
carries the run's fingerprint (:mod:`resim.simulator.fingerprint`) and its status
(``running`` until it ends ``complete``, ``stopped`` by a signal or ``failed``), which
``restart`` checks. SIGINT and SIGTERM stop the run at the next safe point with every record
computed so far written (the work since the last report is not: a restart from the last
record retraces its interval and reproduces the continuous run, to the pressure solve's
tolerance), and :class:`RunInterrupted` says where it stopped.
"""

import json
import logging
import os
import tempfile
import time as clock
from pathlib import Path

import numpy as np

from ..constants import SECONDS_PER_DAY
from ..io.guard import OutputError, OutputLock, check_output_path
from ..io.netcdf import (FORMAT_VERSION, STATUS_COMPLETE, WRITE_EVERY, TimeSeriesWriter,
                         describe, open_results, read_last_state, set_attributes)
from ..io.time_axis import file_start_date
from ..io.well_series import read_rows
from ..pressure.threads import limited_blas
from ..scene.case import Case
from ..scene.reader import load_case
from . import stepper
from .events import EventTimeline
from .fingerprint import differences, encode, run_fingerprint
from .interrupts import RunInterrupted, stop_requests
from .pressure_mode import run_pressure_only
from .pressure_update import check_pressure_datum
from .records import (WellSteps, global_attributes, interval_state_from_record, record,
                      start_date_text, state_from_record, writer_tables)
from .run_checks import check_record
from .schedule import pvi
from .setup import build_setup
from .state import initial_state
from .summary import ControlLog, RunSummary

log = logging.getLogger("resim")


class RestartError(ValueError):
    """``restart`` refused: the file is missing, damaged, or not this case's run."""


def run(case_or_path, output=None, *, restart=False, overwrite=False, progress=False,
        return_summary=False):
    """Run a case (a :class:`resim.Case` or a scene path); returns the xarray Dataset.

    output: NetCDF path (None: a temporary file, loaded into memory and removed);
    restart: continue from the last record of ``output`` (a finished run with the same
    schedule is left as it is); overwrite: replace an existing ``output`` that is not a
    finished run of this case; progress: show a tqdm bar and print the summary;
    return_summary: return (Dataset, :class:`RunSummary`).
    """
    case = load_case(case_or_path) if isinstance(case_or_path, (str, os.PathLike)) else case_or_path
    if not isinstance(case, Case):
        raise TypeError(f"run: expected a resim.Case or a scene path, got "
                        f"{type(case_or_path).__name__} {case_or_path!r:.60}")
    temporary = output is None
    if not temporary:
        check_output_path(output)
    if temporary:
        directory = tempfile.mkdtemp(prefix="resim-")
        output = os.path.join(directory, "run.nc")
    try:
        with limited_blas():
            summary = _run_to_file(case, Path(output), restart, overwrite, progress)
        dataset = open_results(output)
    finally:
        if temporary:
            for leftover in (output, output + ".lock"):
                if os.path.exists(leftover):
                    os.remove(leftover)
            os.rmdir(directory)
    return (dataset, summary) if return_summary else dataset


def run_to_file(case, output, *, restart=False, overwrite=False, progress=False):
    """Run a validated case to the NetCDF file ``output`` and return its
    :class:`RunSummary`, without reading the results back (for callers that only need the
    file: the CLI, a study's members); the options are :func:`run`'s."""
    check_output_path(output)
    with limited_blas():
        return _run_to_file(case, Path(output), restart, overwrite, progress)


def _run_to_file(case, path, restart, overwrite, progress):
    started = clock.perf_counter()
    if restart and case.mode == "pressure":
        raise ValueError("restart: a pressure-only scene has no time series to continue; run it "
                         "again instead")
    check_output_path(path, input_files(case))
    setup = build_setup(case)
    timeline = EventTimeline(setup)
    timeline.check_datum()
    fingerprint = run_fingerprint(case, setup)
    with OutputLock(path, case.name):
        written, controls = None, ControlLog(setup.wells, timeline)
        if restart:
            state, writer, written = _restart(setup, path, fingerprint)
            state.events_fired = timeline.count_at(state.time)   # those before are in force
            if writer is None:
                return _finished_summary(setup, state, started)
            controls.add(read_rows(path, until=state.time))
            creating = 0.0
        else:
            check_pressure_datum(setup, initial_state(setup).controls, 0.0)
            _check_replace(path, fingerprint, overwrite)
            state = initial_state(setup)
            creating = clock.perf_counter()
            attrs = {**global_attributes(case, setup), "run_fingerprint": encode(fingerprint)}
            writer = TimeSeriesWriter(path, setup.cloud.points, [w.name for w in setup.wells],
                                      attrs, overwrite=True, write_every=WRITE_EVERY,
                                      **writer_tables(setup))
            creating = clock.perf_counter() - creating
        timers = stepper.Timers(well_steps=WellSteps(setup, start_time=state.time))
        recorder = _Recorder(setup, writer, timers, controls, timeline)
        state = _advance(setup, state, recorder, timers, progress, path, written)
        closing = clock.perf_counter()
        writer.close()
        set_attributes(path, run_status=STATUS_COMPLETE, **recorder.events_attribute(state))
        # the output's share: every record and row, the file's creation and its last write
        timers.output += creating + clock.perf_counter() - closing
    summary = RunSummary(state.steps, state.pressure_solves, state.reports, timers.pressure,
                         timers.transport, timers.output, clock.perf_counter() - started,
                         recorder.max_balance, len(timers.failures), state.conservation_error,
                         setup.system.conservative,
                         tuple(setup.effects.names), tuple(setup.effects.terms),
                         dict(state.limit_counts), state.nonlinear_iterations,
                         well_limits=controls.limits(state.time),
                         events=tuple(event.text(case.schedule.start_date) for event in
                                      timeline.fired_before(state.events_fired)))
    if progress:
        print(summary.text())
    return summary


def _advance(setup, state, recorder, timers, progress, path, written=None):
    """Run from ``state`` to the end under the stop requests (a restart: from the start of
    the interval of its last record, written at ``written`` [s]); the file's status says how
    it ended when it does not end complete."""
    writer = recorder.writer
    try:
        with stop_requests() as stops:
            if setup.case.mode == "pressure":
                start = clock.perf_counter()
                state = run_pressure_only(setup, state, recorder, stops)
                timers.pressure = clock.perf_counter() - start - timers.output
                return state
            bar = _progress_bar(setup, state) if progress else None
            try:
                return stepper.run_intervals(setup, state, recorder, timers, stops=stops,
                                             progress=None if bar is None else bar.update_to,
                                             written=written, timeline=recorder.timeline)
            finally:
                if bar is not None:
                    bar.close()
    except RunInterrupted as stop:
        writer.close()
        stop.time, stop.records, stop.path = stop.state.time, writer.written, path
        stop.last_record_time = writer.last_time
        stop.pvi = pvi(setup, stop.state)
        set_attributes(path, run_status=f"stopped by {stop.signal_name} at t = "
                                        f"{stop.state.time:.9g} s",
                       **recorder.events_attribute(stop.state))
        raise
    except BaseException as error:
        reason = f"{type(error).__name__}: {error}".splitlines()[0][:500]
        try:
            writer.close(wait=5.0)
        except OutputError:
            pass
        try:
            set_attributes(path, delays=(0.1,), run_status=f"failed: {reason}",
                           **recorder.events_attribute())
        except (OutputError, OSError, ValueError):
            pass            # the file is gone or cannot take it: the error says why
        raise


def _check_replace(path, fingerprint, overwrite):
    """An existing output may be replaced only if it is a finished run of this case, or
    with ``overwrite``; otherwise OutputError says what it is and what to do."""
    if overwrite or not path.exists():
        return
    try:
        info = describe(path)
    except (OutputError, ValueError, OSError):
        raise OutputError(f"output {path} exists and is not a resim run file; it is not "
                          "overwritten: choose another output or pass --overwrite "
                          "(overwrite=True)") from None
    fixed, _ = differences(info.fingerprint, fingerprint)
    if info.fingerprint is None or fixed:
        what = "a run of another case" if info.fingerprint else "a run file without a fingerprint"
        detail = f" (differs in: {', '.join(fixed)})" if info.fingerprint else ""
        raise OutputError(f"output {path} exists and holds {what}{detail}; it is not "
                          "overwritten: choose another output or pass --overwrite "
                          "(overwrite=True)")
    if info.status != STATUS_COMPLETE:
        end = "" if info.last_time is None else \
            f", records to t = {info.last_time / SECONDS_PER_DAY:.6g} day"
        raise OutputError(f"output {path} holds an unfinished run of this case (status "
                          f"{info.status!r}, {info.n_records} records{end}); continue it with "
                          "--restart (restart=True), or pass --overwrite (overwrite=True) to "
                          "start again")
    log.info("replacing the finished run of this case in %s", path)


def _restart(setup, path, fingerprint):
    """(state, writer, time of the last record [s] or None) to continue the run in ``path``:
    the state of its last record, or (a run whose pressure is not a state) the state its
    interval started at; writer None if it is finished and the schedule is unchanged.
    RestartError with the reason when it cannot continue."""
    try:
        info = describe(path)
    except FileNotFoundError:
        raise RestartError(f"restart: no output file {path} to continue; run without --restart "
                           "to start") from None
    except (OutputError, ValueError, OSError) as error:
        raise RestartError(f"restart: {error}") from None
    if info.version != FORMAT_VERSION:
        raise RestartError(f"restart: {path} was written in resim output version "
                           f"{info.version}; this resim continues version {FORMAT_VERSION} "
                           "files only (their records carry the state their pressure interval "
                           "started at); run again without --restart")
    if info.fingerprint is None:
        raise RestartError(f"restart: {path} has no run fingerprint (written by resim before "
                           "output version 2, or not by resim run), so it cannot be checked "
                           "against the case; run again without --restart")
    n = setup.cloud.n_particles
    if info.n_particles != n or info.n_wells != len(setup.wells):
        raise RestartError(f"restart: {path} holds {info.n_particles} particles and "
                           f"{info.n_wells} wells, the case has {n} particles and "
                           f"{len(setup.wells)} wells: it is another case's run")
    fixed, free = differences(info.fingerprint, fingerprint)
    if fixed:
        raise RestartError(f"restart: {path} is a run of another case: it differs from this "
                           f"case in its {', '.join(fixed)}; restart only continues the same "
                           "case")
    if file_start_date(path) != start_date_text(setup.case):
        raise RestartError(f"restart: {path} counts its time from start_date "
                           f"{file_start_date(path)}, the case from {start_date_text(setup.case)}")
    if free:
        log.info("restart: %s changed since %s was written; continuing with the new values",
                 " and ".join(free), path)
    time, values, count = _last_state(path)
    written = None
    if count == 0:
        state = initial_state(setup)
    else:
        state = state_from_record(setup, time, values, count)
        _check_record_state(setup, state, path, count)
        if _at_end(setup, state):
            # finished: complete, or killed between its last record and its status
            if info.status != STATUS_COMPLETE:
                set_attributes(path, run_status=STATUS_COMPLETE)
            return state, None, None
        if not setup.effects.time_dependent:
            state, written = interval_state_from_record(setup, values, count), time
            _check_record_state(setup, state, path, count)
    set_attributes(path, run_status="running", run_fingerprint=encode(fingerprint))
    return state, TimeSeriesWriter.reopen(path, steps_after=state.time,
                                          write_every=WRITE_EVERY), written


def _at_end(setup, state):
    """True if the state is at the end of the case's schedule."""
    schedule, tolerance = setup.case.schedule, 1e-9
    if schedule.end is not None:
        return state.time >= schedule.end * (1 - tolerance)
    return pvi(setup, state) >= schedule.end_pvi * (1 - tolerance)


def _last_state(path):
    try:
        return read_last_state(path)
    except OutputError as error:
        raise RestartError(f"restart: {error}; it cannot be continued: run again without "
                           "--restart (with --overwrite)") from None


def _check_record_state(setup, state, path, count):
    """The last record must be a physical state (in the saturation bounds, finite)."""
    low, high = setup.saturation_bounds()
    s = state.saturation
    if not np.all(np.isfinite(s)) or s.min() < low or s.max() > high or \
            not np.isfinite(state.time):
        raise RestartError(f"restart: the last record ({count - 1}) of {path} holds saturations "
                           f"from {np.nanmin(s):.6g} to {np.nanmax(s):.6g}, outside the "
                           f"accepted [{low:.6g}, {high:.6g}]: the file is damaged; it cannot "
                           "be continued")


def _finished_summary(setup, state, started):
    log.info("restart: the run is finished; nothing to continue")
    return RunSummary(state.steps, state.pressure_solves, state.reports, 0.0, 0.0, 0.0,
                      clock.perf_counter() - started, 0.0, 0, state.conservation_error,
                      setup.system.conservative, tuple(setup.effects.names),
                      tuple(setup.effects.terms), {}, state.nonlinear_iterations,
                      finished_already=True)


def input_files(case):
    """Every file path a case was read from (scene, model, property files)."""
    found = []
    _collect_paths(case, found, set())
    return found


def _collect_paths(value, found, seen):
    if id(value) in seen:
        return
    seen.add(id(value))
    if isinstance(value, Path):
        found.append(value)
    elif isinstance(value, dict):
        for item in value.values():
            _collect_paths(item, found, seen)
    elif isinstance(value, (list, tuple)):
        for item in value:
            _collect_paths(item, found, seen)
    elif hasattr(value, "__dict__") and not isinstance(value, type):
        for item in vars(value).values():
            _collect_paths(item, found, seen)


class _Recorder:
    """Writes one record per report time with the well series rows of the steps before it
    (the ``on_report`` callback of the stepper) and checks it
    (:func:`~resim.simulator.run_checks.check_record`, after it is written); the rows go to
    the :class:`ControlLog` ``controls`` too. ``timeline``: the run's well events."""

    def __init__(self, setup, writer, timers, controls, timeline):
        self.setup, self.writer, self.timers, self.controls = setup, writer, timers, controls
        self.timeline, self.events_fired = timeline, 0
        self.max_balance = 0.0

    def __call__(self, state, interval):
        start = clock.perf_counter()
        values = record(self.setup, state, interval)
        self.max_balance = max(self.max_balance, abs(values["water_volume_balance_relative"]))
        steps = self.timers.well_steps.take()
        self.controls.add(steps)
        self.writer.append(state.time, values, steps)
        self.events_fired = state.events_fired
        self.timers.output += clock.perf_counter() - start
        check_record(values, state.time, [w.name for w in self.setup.wells])

    def events_attribute(self, state=None):
        """{"events": JSON list of the events fired by ``state`` (default: by the last
        record)} for the file's attributes; {} when the schedule has none."""
        if not len(self.timeline):
            return {}
        count = self.events_fired if state is None else state.events_fired
        start = self.setup.case.schedule.start_date
        return {"events": json.dumps([event.record(start) for event in
                                      self.timeline.fired_before(count)])}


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
