"""Records: the state as an output record at a report time, and a record back as a state.

One record is a dict of the arrays :data:`resim.io.netcdf.RECORD_VARIABLES` names, written at
every report time; :func:`state_from_record` rebuilds the :class:`State` a restart continues
from. Rates in records are positive for production.
"""

from dataclasses import replace

import numpy as np

from .. import __version__
from ..scene.dates import cf_time_units
from ..scene.writer import case_to_toml
from ..effects import STEP_LIMIT_CODES
from ..io.well_series import STEP_TIME, empty_rows
from .schedule import pvi
from .state import initial_state
from .pressure_update import well_heads
from .well_phases import connection_rates, external_terms, phase_rates
from .wells import connection_flows, well_rates

CONSERVATION = {
    True: "flux form: every particle's balance is a sum of face fluxes F_IJ = -F_JI, the well "
          "rates are the operator's; conservation_error is the linear solve's round-off in the "
          "global balance, taken by the BHP wells",
    False: "not a flux form: pair fluxes are recovered after each pressure solve; "
           "conservation_error is the operator's rate imbalance absorbed by the BHP wells (or "
           "the pressure-level shift of a closed compressible reservoir)",
}
"""The ``conservation`` global attribute, by whether the scheme is a flux form."""


def water_balance(setup, state):
    """Injected + released by expansion - produced - change in place [m^3]."""
    in_place = setup.pore_volume @ (state.saturation - setup.initial_saturation)
    return state.water_injected + state.water_released - state.water_produced - in_place


def oil_in_place(setup):
    """Initial oil volume [m^3]."""
    return float(setup.pore_volume @ (1.0 - setup.initial_saturation))


def record(setup, state, interval):
    """The output record (dict of arrays) of the state at a report time.

    interval: the :class:`resim.simulator.interval.Interval` the stepper just built (or a
    pressure-only report, whose ``transport`` is None); its ``wells`` are those in force
    (after the well events before it).
    """
    wells = getattr(interval, "wells", None)
    if wells and wells is not setup.wells:
        setup = replace(setup, wells=wells)
    fraction = setup.fractional_flow(state.saturation)
    rates, bhp, flows = interval.well_rates, interval.well_bhp, interval.well_flows
    if setup.effects.time_dependent and interval.transport is not None:
        rates, bhp, flows = wells_at_record_time(setup, state)
    water_rate, oil_rate = phase_rates(setup.wells, rates, fraction, flows)
    connection_total, connection_water = connection_rates(setup.wells, rates, fraction, flows)
    liquid = water_rate + oil_rate
    cut = np.divide(water_rate, liquid, out=np.zeros_like(liquid),
                    where=(liquid > 0) & (water_rate >= 0))
    outflow = interval.transport.external_outflow if interval.transport is not None else \
        external_terms(setup.wells, interval.well_rates, fraction, setup.cloud.n_particles,
                       interval.well_flows)[2]
    field_water = float(outflow @ fraction)
    field_oil = float(outflow @ (1.0 - fraction)) - interval.oil_injection_rate
    balance = water_balance(setup, state)
    return {
        "pressure": state.pressure + setup.pressure_level,
        "water_saturation": state.saturation,
        "well_water_rate": water_rate,
        "well_oil_rate": oil_rate,
        "well_bhp": bhp,
        "connection_rate": connection_total,
        "connection_water_rate": connection_water,
        "well_water_cut": cut,
        "well_cumulative_water": state.well_cumulative_water,
        "well_cumulative_oil": state.well_cumulative_oil,
        "well_control": np.asarray(state.controls, dtype=np.int32),
        "pvi": pvi(setup, state),
        "water_volume_balance": balance,
        "water_volume_balance_relative": balance / setup.total_pore_volume,
        "field_oil_rate": field_oil,
        "field_water_rate": field_water,
        "field_water_cut": field_water / (field_water + field_oil)
        if field_water + field_oil > 0 and field_oil >= 0 else 0.0,
        "cumulative_oil": state.oil_produced,
        "recovery_factor": state.oil_produced / oil_in_place(setup),
        "cumulative_water_injected": state.water_injected,
        "pressure_solves": state.pressure_solves,
        "conservation_error": state.conservation_error,
        "time_steps": state.steps,
        "nonlinear_iterations": state.nonlinear_iterations,
        "step_nonlinear_iterations": state.step_nonlinear_iterations,
        "water_released": state.water_released,
        "limiting_effect": STEP_LIMIT_CODES.get(interval.limiting_effect, 0),
        **interval_record(getattr(interval, "start_state", None) or state, setup),
    }


class WellSteps:
    """The per-step well series of a run kept until the next report writes it
    (:mod:`resim.io.well_series`): one row per transport step of the run itself (not the
    side steps to reports) with the rates the stepper integrated over it, and each well's
    water cut at the step's end (the fractional flow of its particles then, as the report
    variable ``well_water_cut``; a 3D well's weighted by its producing connections' flows).

    Rows are accepted in increasing time only: after a retry sends the run back
    (:meth:`discard_after`), the retraced steps up to the rows already taken are not added
    again.
    """

    def __init__(self, setup, start_time=0.0):
        wells = setup.wells
        self.n_wells, self.total_pore_volume = len(wells), setup.total_pore_volume
        self.fractional_flow = setup.fractional_flow
        self.particles = np.concatenate([w.particles for w in wells] or [np.zeros(0, int)])
        self.weights = np.concatenate([w.weights for w in wells] or [np.zeros(0)])
        self.offsets = np.cumsum([0] + [w.particles.size for w in wells])[:-1]
        self.by_drawdown = [k for k, w in enumerate(wells) if w.by_drawdown]
        self.rows = []
        self.taken = start_time     # [s] end of the last row taken (written)

    def add(self, time, water, oil, bhp, controls, water_injected, saturation, flows=None):
        """One step ending at ``time`` [s]: water and oil rates (W,) [m^3/s, + produced],
        BHP (W,) [Pa], controls (W,), water injected by its end [m^3], the saturation (N,)
        at its end, the interval's connection flows (resim.simulator.wells.connection_flows;
        None: the connections' own weights)."""
        if time <= (self.rows[-1][0] if self.rows else self.taken):
            return
        share = np.zeros(self.n_wells)
        if self.n_wells:
            weights = self.weights
            if flows is not None and self.by_drawdown:
                weights = weights.copy()
                for k in self.by_drawdown:
                    producing = np.maximum(-flows[k], 0.0)
                    if producing.sum() > 0:
                        start = self.offsets[k]
                        weights[start:start + producing.size] = producing / producing.sum()
            share = np.add.reduceat(weights * self.fractional_flow(
                saturation[self.particles]), self.offsets)
        cut = np.where((water + oil > 0) & (water >= 0), share, 0.0)
        self.rows.append((time, water, oil, bhp, np.array(controls, dtype=np.int32), cut,
                          water_injected))

    def discard_after(self, time):
        """Forget the rows of steps ending after ``time`` [s] (a retried interval)."""
        while self.rows and self.rows[-1][0] > time:
            self.rows.pop()

    def take(self):
        """The rows kept so far as arrays of :data:`resim.io.well_series.STEP_VARIABLES`
        (removed from here)."""
        rows, self.rows = self.rows, []
        if not rows:
            return empty_rows(self.n_wells)
        self.taken = rows[-1][0]
        time, water, oil, bhp, controls, cut, injected = (np.array(column)
                                                          for column in zip(*rows))
        shape = (len(rows), self.n_wells)
        return {STEP_TIME: time, "step_pvi": injected / self.total_pore_volume,
                "well_step_water_rate": water.reshape(shape),
                "well_step_oil_rate": oil.reshape(shape), "well_step_bhp": bhp.reshape(shape),
                "well_step_control": controls.reshape(shape),
                "well_step_water_cut": cut.reshape(shape)}


def interval_record(start, setup):
    """The ``interval_*`` record variables of the state ``start`` an interval began at."""
    upwind = {} if start.pressure is None or not setup.effects.phase_form else \
        {"interval_upwind_pressure": start.pressure + setup.pressure_level}
    return {
        **upwind,
        "interval_start_time": start.time,
        "interval_water_saturation": start.saturation,
        "interval_well_cumulative_water": start.well_cumulative_water,
        "interval_well_cumulative_oil": start.well_cumulative_oil,
        "interval_well_control": np.asarray(start.controls, dtype=np.int32),
        "interval_water_injected": start.water_injected,
        "interval_water_produced": start.water_produced,
        "interval_water_released": start.water_released,
        "interval_cumulative_oil": start.oil_produced,
        "interval_time_steps": start.steps,
        "interval_pressure_solves": start.pressure_solves,
        "interval_nonlinear_iterations": start.nonlinear_iterations,
    }


def interval_state_from_record(setup, values, count):
    """The :class:`State` at the start of the last record's pressure interval (a restart of a
    run whose pressure is not a state retraces the interval from it); the pressure, for the
    phase form's upwind directions, is the one the interval's update took them from (None at
    the first interval: its update iterates them)."""
    state = initial_state(setup)
    state.time = float(values["interval_start_time"])
    state.saturation = np.asarray(values["interval_water_saturation"], dtype=float).copy()
    state.well_cumulative_water = np.asarray(values["interval_well_cumulative_water"],
                                             dtype=float).copy()
    state.well_cumulative_oil = np.asarray(values["interval_well_cumulative_oil"],
                                           dtype=float).copy()
    state.controls = np.asarray(values["interval_well_control"], dtype=np.int64).ravel().copy()
    state.water_injected = float(values["interval_water_injected"])
    state.water_produced = float(values["interval_water_produced"])
    state.water_released = float(values["interval_water_released"])
    state.oil_produced = float(values["interval_cumulative_oil"])
    state.steps = int(values["interval_time_steps"])
    state.pressure_solves = int(values["interval_pressure_solves"])
    state.nonlinear_iterations = int(values["interval_nonlinear_iterations"])
    state.conservation_error = _finite_or_zero(values.get("conservation_error"))
    upwind = np.asarray(values.get("interval_upwind_pressure", np.nan), dtype=float)
    if setup.effects.phase_form and np.all(np.isfinite(upwind)):
        state.pressure = upwind - setup.pressure_level
    state.reports = count
    return state


def wells_at_record_time(setup, state):
    """(rates (W,), BHP (W,), connection flows) at the state's pressure: a time-dependent
    interval's own values belong to the end of its backward-Euler step, one step after the
    report."""
    lam_w, lam_o = setup.mobility.phases(state.saturation)
    mobility = lam_w + lam_o
    factor = setup.effects.mobility_factor(state.pressure)
    if factor is not None:
        mobility = mobility * factor
    heads = well_heads(setup, lam_w, lam_o)
    rates, bhp = well_rates(setup.wells, state.controls, state.pressure, mobility, factor, heads)
    return rates, bhp, connection_flows(setup.wells, state.controls, rates, bhp, state.pressure,
                                        mobility, factor, heads)


def state_from_record(setup, time, values, count):
    """The :class:`State` of a record (time [s], {name: array}, number of records) to restart
    from; the water produced is rebuilt from the balance."""
    state = initial_state(setup)
    state.time = float(time)
    state.saturation = np.asarray(values["water_saturation"], dtype=float).copy()
    state.well_cumulative_water = np.asarray(values["well_cumulative_water"], dtype=float).copy()
    state.well_cumulative_oil = np.asarray(values["well_cumulative_oil"], dtype=float).copy()
    state.water_injected = float(values["cumulative_water_injected"])
    state.oil_produced = float(values["cumulative_oil"])
    in_place = setup.pore_volume @ (state.saturation - setup.initial_saturation)
    state.water_produced = state.water_injected - in_place - float(values["water_volume_balance"])
    state.steps = int(values["time_steps"])
    state.pressure_solves = int(values["pressure_solves"])
    state.nonlinear_iterations = int(values["nonlinear_iterations"])
    state.water_released = _finite_or_zero(values.get("water_released"))
    state.conservation_error = _finite_or_zero(values.get("conservation_error"))
    state.water_produced += state.water_released
    if setup.effects.time_dependent or setup.effects.phase_form:
        # the old pressure of a time-dependent step; the upwind directions of the phase form
        state.pressure = np.asarray(values["pressure"], dtype=float) - setup.pressure_level
    state.reports = count
    state.controls = np.asarray(values["well_control"], dtype=np.int64).ravel().copy()
    return state


def _finite_or_zero(value):
    value = np.nan if value is None else float(np.asarray(value))
    return value if np.isfinite(value) else 0.0


def static_arrays(setup):
    """Per-particle arrays stored once in the output: volumes [m^3], porosity, permeability
    [m^2] (tr K / d), region, initial saturation."""
    d = setup.cloud.dimension
    return {"volume": setup.bulk_volume, "pore_volume": setup.pore_volume,
            "porosity": setup.pore_volume / setup.bulk_volume,
            "permeability": np.trace(setup.permeability, axis1=1, axis2=2) / d,
            "region": setup.cloud.region.astype(np.int32),
            "initial_water_saturation": setup.initial_saturation}


def writer_tables(setup):
    """The output's static tables and attributes, as arguments of
    :class:`resim.io.netcdf.TimeSeriesWriter`: per particle, per well and per connection, the
    variables' flag attributes and the time units."""
    wells, connections = well_tables(setup)
    return {"particle_attrs": static_arrays(setup), "variable_attrs": variable_attributes(),
            "time_units": time_units(setup.case), "well_statics": wells,
            "connections": connections}


def well_tables(setup):
    """(per-well, per-connection) static arrays of the output: the wells' positions (the top
    of a 3D completion) and every well's connections (their well, particle, index [m^3] and
    completed length [m])."""
    points = [_well_point(setup, well) for well in setup.wells]
    wells = {f"well_{axis}": np.array([p[k] for p in points], dtype=float)
             for k, axis in enumerate("xyz"[:setup.cloud.dimension])}
    connections = {
        "connection_well": np.concatenate([np.full(w.particles.size, k, dtype=np.int32)
                                           for k, w in enumerate(setup.wells)] or
                                          [np.zeros(0, np.int32)]),
        "connection_particle": np.concatenate([w.particles for w in setup.wells] or
                                              [np.zeros(0, np.int64)]),
        "connection_index": np.concatenate([w.connection_indices if w.by_drawdown else
                                            w.index * w.weights for w in setup.wells] or
                                           [np.zeros(0)]),
        "connection_length": np.concatenate([w.connection_lengths if w.by_drawdown else
                                             np.full(w.particles.size, setup.thickness)
                                             for w in setup.wells] or [np.zeros(0)])}
    return wells, connections


def _well_point(setup, well):
    if setup.cloud.dimension == 3:
        return well.spec.completion(setup.case.model)[0]
    return np.asarray(well.spec.position, dtype=float)


def variable_attributes():
    """CF flag attributes of the coded record variables (``limiting_effect``)."""
    meanings = {}
    for name, code in STEP_LIMIT_CODES.items():
        meanings.setdefault(code, []).append(name.replace(" ", "_"))
    codes = sorted(meanings)
    return {"limiting_effect": {"flag_values": np.array(codes, dtype=np.int32),
                                "flag_meanings": " ".join("_or_".join(meanings[c]) for c in codes)}}


def resolved_scene(case):
    """The ``scene`` attribute: the resolved case (:func:`resim.scene.writer.case_to_toml`:
    what ran, SI with units named, even when the case was changed in Python); a case that
    has no scene form (particles given as arrays) gets its original text after a note."""
    try:
        return case_to_toml(case)
    except TypeError as error:
        return f"# not the resolved case: {error}\n# the scene file as read:\n{case.text}"


def global_attributes(case, setup):
    """The run's global NetCDF attributes: the scene, the version, what was built."""
    return {
        "title": str(getattr(case, "title", "") or ""),
        "scene": resolved_scene(case),
        "scene_path": str(case.path),
        "resim_version": __version__,
        "scheme": setup.system.scheme.name,
        "conservation": CONSERVATION[setup.system.conservative],
        "mode": str(case.mode),
        "smoothing_ratio": float(setup.cloud.smoothing_ratio),
        "effects": ",".join(setup.effects.names),
        "terms": ",".join(setup.effects.terms),
        "n_particles": int(setup.cloud.n_particles),
        "Conventions": "CF-1.8",
        **({} if case.schedule.start_date is None else {"start_date": start_date_text(case)}),
    }


def start_date_text(case):
    """The ``start_date`` attribute of the case's run file (ISO text), or None."""
    start = case.schedule.start_date
    return None if start is None else start.isoformat(sep=" ")


def time_units(case):
    """The CF units of the output's ``time`` and ``step_time`` (seconds since the schedule's
    start date, decoded to datetimes by xarray), or None: seconds since the start ("s")."""
    start = case.schedule.start_date
    return None if start is None else cf_time_units(start)
