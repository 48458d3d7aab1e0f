"""``resim.run``: a two-phase IMPES run from a scene, written as a NetCDF time series.

Output (see :mod:`resim.output` for units and names) is appended at every
report time; a run that fails keeps what it wrote. ``restart=True`` continues
from the last record of an existing output file and reproduces the
continuous run (the pressure is always updated at report times).
"""

import os
import tempfile
import time as clock
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from . import stepper as impes
from ..io.netcdf import STEP_LIMITS, TimeSeriesWriter, open_results, read_last_state
from .pressure_mode import run_pressure_only
from ..scene.reader import load_case
from .pressure_step import well_rates
from .setup import build_setup
from .wells import INJECTOR

SECONDS_PER_DAY = 86400.0


@dataclass
class RunSummary:
    """What a run did: counts, wall times [s] and the worst water balance."""

    steps: int
    pressure_solves: int
    reports: int
    pressure_seconds: float
    transport_seconds: float
    output_seconds: float
    total_seconds: float
    max_balance_relative: float
    failures: int
    max_rate_imbalance: float = 0.0
    effects: tuple = ()
    terms: tuple = ()
    limit_counts: dict = None
    nonlinear_iterations: int = 0

    def text(self):
        limits = ", ".join(f"{name} {count}" for name, count in
                           sorted((self.limit_counts or {}).items(), key=lambda kv: -kv[1]))
        return (f"effects: {', '.join(self.effects) or 'none'}; terms built: "
                f"{', '.join(self.terms)}\n"
                f"steps limited by: {limits or 'none'}; nonlinear iterations "
                f"{self.nonlinear_iterations}\n"
                f"{self.steps} transport steps, {self.pressure_solves} pressure solves, "
                f"{self.reports} reports; wall {self.total_seconds:.2f} s = pressure "
                f"{self.pressure_seconds:.2f} + transport {self.transport_seconds:.2f} + output "
                f"{self.output_seconds:.2f} s; max |water balance| = "
                f"{self.max_balance_relative:.2e} of the pore volume; {self.failures} retried steps; "
                f"largest volume correction (the meshless operator's rate imbalance absorbed by "
                f"the BHP wells, or the pressure-level shift of a closed compressible reservoir) "
                f"{self.max_rate_imbalance:.2e}")


def run(case_or_path, output=None, *, restart=False, progress=False, return_summary=False):
    """Run a case (a :class:`resim.scene.Case` or a scene path); returns the xarray Dataset.

    output: NetCDF path (None: a temporary file, loaded into memory and removed);
    restart: continue from the last record of ``output``; progress: show a tqdm bar.
    """
    case = load_case(case_or_path) if isinstance(case_or_path, (str, os.PathLike)) else case_or_path
    temporary = output is None
    if temporary:
        handle, output = tempfile.mkstemp(suffix=".nc")
        os.close(handle)
        os.remove(output)
    try:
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
    setup = build_setup(case)
    timers = impes.Timers()
    if restart and case.mode == "pressure":
        raise ValueError("restart: a pressure-only scene has no time series to continue; run it "
                         "again instead")
    if restart:
        state, writer = _resume(setup, path)
    else:
        state = impes.initial_state(setup)
        writer = TimeSeriesWriter(path, setup.cloud.points, [w.name for w in setup.wells],
                                  _global_attributes(case, setup), _static_arrays(setup),
                                  overwrite=True)
    recorder = _Recorder(setup, writer, timers)
    if case.mode == "pressure":
        start = clock.perf_counter()
        state = run_pressure_only(setup, state, recorder)
        timers.pressure = clock.perf_counter() - start - timers.output
    else:
        bar = _progress_bar(setup, state) if progress else None
        try:
            state = impes.run_intervals(setup, state, recorder, timers,
                                        progress=None if bar is None else bar.update_to)
        finally:
            if bar is not None:
                bar.close()
    summary = RunSummary(state.steps, state.pressure_solves, state.reports, timers.pressure,
                         timers.transport, timers.output, clock.perf_counter() - started,
                         recorder.max_balance, len(timers.failures), recorder.max_imbalance,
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
        self.max_imbalance = 0.0
        self.oil_in_place = float(setup.pore_volume @ (1.0 - setup.initial_saturation))

    def __call__(self, state, interval):
        start = clock.perf_counter()
        state.reports += 1
        record = report_record(self.setup, state, interval, self.oil_in_place)
        self.max_balance = max(self.max_balance, abs(record["water_volume_balance_relative"]))
        self.max_imbalance = max(self.max_imbalance, interval.balance_correction)
        self.writer.append(state.time, record)
        self.timers.output += clock.perf_counter() - start


def report_record(setup, state, interval, oil_in_place):
    """The output record (dict of arrays) at a report time."""
    fraction = setup.fractional_flow(state.saturation)
    rates, bhp = interval.well_rates, interval.well_bhp
    if setup.effects.compressibility is not None and interval.operator is not None:
        rates, bhp = _wells_at_record_time(setup, state)
    water_rate, oil_rate, cut = _well_phase_rates(setup, rates, fraction)
    outflow = interval.operator.external_outflow if interval.operator is not None else \
        _well_outflow(setup, interval.well_rates)
    field_water = float(outflow @ fraction)
    field_oil = float(outflow @ (1.0 - fraction))
    balance = impes.water_balance(setup, state)
    return {
        "pressure": state.pressure,
        "water_saturation": state.saturation,
        "well_water_rate": water_rate,
        "well_oil_rate": oil_rate,
        "well_bhp": bhp,
        "well_water_cut": cut,
        "well_cumulative_water": state.well_cumulative_water,
        "well_cumulative_oil": state.well_cumulative_oil,
        "well_control": np.array([w.control for w in setup.wells], dtype=np.int32),
        "pvi": impes.pvi(setup, state),
        "water_volume_balance": balance,
        "water_volume_balance_relative": balance / setup.total_pore_volume,
        "field_oil_rate": field_oil,
        "field_water_rate": field_water,
        "field_water_cut": field_water / (field_water + field_oil) if field_water + field_oil > 0 else 0.0,
        "cumulative_oil": state.oil_produced,
        "recovery_factor": state.oil_produced / oil_in_place,
        "cumulative_water_injected": state.water_injected,
        "pressure_solves": state.pressure_solves,
        "time_steps": state.steps,
        "nonlinear_iterations": state.nonlinear_iterations,
        "step_nonlinear_iterations": state.step_nonlinear_iterations,
        "water_released": state.water_released,
        "limiting_effect": STEP_LIMITS.get(interval.limiting_effect, 0),
    }


def _wells_at_record_time(setup, state):
    """(rates (W,), BHP (W,)) at the state's pressure: a compressible interval's own values
    belong to the end of its backward-Euler step, one step after the report."""
    mobility = sum(setup.mobilities(state.saturation))
    if setup.effects.pressure_dependence is not None:
        mobility = mobility * setup.effects.pressure_dependence.factor(state.pressure)
    return well_rates(setup.wells, state.pressure, mobility)


def _well_outflow(setup, rates):
    """(N,) total leaving through the producing wells [m^3/s] (pressure-only mode)."""
    outflow = np.zeros(setup.cloud.n_particles)
    for well, rate in zip(setup.wells, rates):
        if rate < 0:
            outflow[well.particle] -= rate
    return outflow


def _well_phase_rates(setup, rates, fraction):
    """Per-well (water, oil, water cut) (W,); rates positive for production [m^3/s]."""
    water = np.zeros(len(setup.wells))
    oil = np.zeros(len(setup.wells))
    for k, (well, rate) in enumerate(zip(setup.wells, rates)):
        if rate < 0:
            water[k] = -rate * fraction[well.particle]
            oil[k] = -rate * (1.0 - fraction[well.particle])
        elif well.kind == INJECTOR:
            water[k] = -rate
    total = water + oil
    cut = np.divide(water, total, out=np.zeros_like(total), where=(total > 0) & (water >= 0))
    return water, oil, cut


def _static_arrays(setup):
    d = setup.cloud.dimension
    return {"volume": setup.bulk_volume, "pore_volume": setup.pore_volume,
            "porosity": setup.pore_volume / setup.bulk_volume,
            "permeability": np.trace(setup.permeability, axis1=1, axis2=2) / d,
            "region": setup.cloud.region.astype(np.int32),
            "initial_water_saturation": setup.initial_saturation}


def _global_attributes(case, setup):
    return {
        "title": str(getattr(case, "title", "") or ""),
        "scene": case.text,
        "scene_path": str(case.path),
        "resim_version": __version__,
        "scheme": setup.system.scheme.name,
        "mode": case.mode,
        "smoothing_ratio": float(setup.cloud.smoothing_ratio),
        "effects": ",".join(setup.effects.names),
        "terms": ",".join(setup.effects.terms),
        "n_particles": int(setup.cloud.n_particles),
        "Conventions": "CF-1.8",
    }


def _resume(setup, path):
    time, record, count = read_last_state(path)
    state = impes.initial_state(setup)
    state.time = float(time)
    state.saturation = np.asarray(record["water_saturation"], dtype=float).copy()
    state.well_cumulative_water = np.asarray(record["well_cumulative_water"], dtype=float).copy()
    state.well_cumulative_oil = np.asarray(record["well_cumulative_oil"], dtype=float).copy()
    state.water_injected = float(record["cumulative_water_injected"])
    state.oil_produced = float(record["cumulative_oil"])
    in_place = setup.pore_volume @ (state.saturation - setup.initial_saturation)
    state.water_produced = state.water_injected - in_place - float(record["water_volume_balance"])
    state.steps = int(record["time_steps"])
    state.pressure_solves = int(record["pressure_solves"])
    state.nonlinear_iterations = int(record["nonlinear_iterations"])
    state.water_released = _finite_or_zero(record.get("water_released"))
    state.water_produced += state.water_released
    if setup.effects.compressibility is not None or setup.effects.phase_form:
        # the old pressure of a compressible step; the upwind directions of the phase form
        state.pressure = np.asarray(record["pressure"], dtype=float).copy()
    state.reports = count
    for well, control in zip(setup.wells, np.asarray(record["well_control"]).ravel()):
        well.control = int(control)
    return state, TimeSeriesWriter.reopen(path)


def _finite_or_zero(value):
    value = np.nan if value is None else float(np.asarray(value))
    return value if np.isfinite(value) else 0.0


def _progress_bar(setup, state):
    from tqdm import tqdm

    schedule = setup.case.schedule
    by_pvi = bool(schedule.end_pvi)
    total = schedule.end_pvi if by_pvi else schedule.end / SECONDS_PER_DAY
    bar = tqdm(total=total, unit="PVI" if by_pvi else "day", dynamic_ncols=True,
               bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} {unit} [{elapsed}<{remaining}{postfix}]")

    def update_to(current_state, interval):
        value = impes.pvi(setup, current_state) if by_pvi else current_state.time / SECONDS_PER_DAY
        bar.n = min(value, total)
        bar.set_postfix_str(f"t={current_state.time / SECONDS_PER_DAY:.1f} d, "
                            f"PVI={impes.pvi(setup, current_state):.3f}, "
                            f"dt={interval.stable_step / SECONDS_PER_DAY:.3g} d", refresh=False)
        bar.refresh()

    bar.update_to = update_to
    return bar
