"""Scene files: a case TOML in cases/ read into a validated :class:`Case` (SI values).

A scene names its reservoir model file (``model = "../models/x.toml"``, relative
to the scene file) and gives the fluids, relative permeabilities, wells, face
boundaries, schedule, particle recipe, numerics and initial state. Values are SI
numbers or strings with units (:mod:`resim.units`). Reading is strict: an unknown
key is an error suggesting the nearest valid key, a missing required key or a
value of the wrong type or range is an error naming the key.

The :class:`Case` is a tree of plain mutable dataclasses, so a script may change
it before running (``case.schedule.end_pvi = 0.5``, ``case.particles.spacing = 5.0``);
the checks of this module ran on the values as read (the cloud recipe is checked
again when the cloud is built).

Rates are surface volumes per time [m**3/s], equal to reservoir volumes for the
incompressible phases, given as positive magnitudes (the well type or face sets
the direction); in a 2D model they are totals over the model's thickness.
"""

import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..pressure.linear_solvers import SOLVERS
from .model import LAYOUTS, Particles, ReservoirModel, check_particles, load_model
from .effect_sections import (CAPILLARITY, COMPRESSIBILITY, GRAVITY, SECTIONS, EffectSpecs,
                            read_effects)
from ..meshless.schemes import SCHEMES
from .units import (check_keys, check_range, key_name, read_choice, read_flag, read_integer,
                    read_quantities, read_quantity, read_table, read_tables, read_text, to_si)

WATER, OIL = "water", "oil"
PHASES = (WATER, OIL)
INJECTOR, PRODUCER = "injector", "producer"
WELL_TYPES = (INJECTOR, PRODUCER)
FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
FACE_TYPES = ("rate", "pressure")
RELPERM_MODELS = ("corey", "table")
TWO_PHASE, PRESSURE_MODE = "two-phase", "pressure"
MODES = (TWO_PHASE, PRESSURE_MODE)
"""``mode``: a two-phase IMPES run (default), or pressure solves only (no transport)."""

DEFAULT_WELL_RADIUS = 0.1
"""[m]"""
DEFAULT_INITIAL_PRESSURE = to_si("100 bar", "pressure", "initial.pressure")
"""[Pa]"""
DEFAULT_MIN_STEP = to_si("1e-6 day", "time", "numerics.min_step")
"""[s]"""
RATE_BALANCE_TOLERANCE = 1e-9
"""Relative mismatch of injection and production allowed when no pressure is fixed."""


@dataclass
class CoreyRelPerm:
    """Corey curves krw = krw_max S**nw, kro = kro_max (1 - S)**no, S = (Sw - swc)/(1 - swc - sor)."""

    swc: float
    sor: float
    nw: float
    no: float
    krw_max: float = 1.0
    kro_max: float = 1.0
    model: str = "corey"


@dataclass(eq=False)
class TableRelPerm:
    """Tabulated curves: sw (n,) increasing, krw (n,) and kro (n,) at those saturations.

    swc is the largest tabulated sw with krw = 0, 1 - sor the smallest with kro = 0.
    """

    sw: np.ndarray
    krw: np.ndarray
    kro: np.ndarray
    model: str = "table"

    @property
    def swc(self):
        return float(self.sw[np.flatnonzero(self.krw == 0.0)[-1]])

    @property
    def sor(self):
        return float(1.0 - self.sw[np.flatnonzero(self.kro == 0.0)[0]])

    @property
    def krw_max(self):
        return float(self.krw.max())

    @property
    def kro_max(self):
        return float(self.kro.max())


@dataclass
class Phase:
    """One fluid phase: viscosity [Pa s] (densities belong to the [gravity] effect)."""

    viscosity: float


@dataclass
class Fluid:
    """The two incompressible phases."""

    water: Phase
    oil: Phase


@dataclass(eq=False)
class Well:
    """A well at ``position`` (d,) [m], anywhere in the box (not necessarily on a particle).

    type "injector" (water) or "producer"; controlled by ``rate`` (magnitude
    [m**3/s]) or ``bhp`` [Pa], one of them None; ``bhp_limit`` [Pa] caps the BHP
    of a rate injector (maximum) or a rate producer (minimum); radius [m];
    skin [1]; allow_crossflow lets a BHP well flow the other way.
    """

    name: str
    position: np.ndarray
    type: str
    rate: float | None = None
    bhp: float | None = None
    bhp_limit: float | None = None
    radius: float = DEFAULT_WELL_RADIUS
    skin: float = 0.0
    allow_crossflow: bool = False

    @property
    def is_injector(self):
        return self.type == INJECTOR

    @property
    def control(self):
        """"rate" or "bhp"."""
        return "rate" if self.rate is not None else "bhp"


@dataclass
class FaceBoundary:
    """A condition on one box face ("xmin" ... "zmax"); faces without one are no-flow.

    type "rate": water injected through the face at ``rate`` [m**3/s] in all;
    type "pressure": the face is held at ``pressure`` [Pa] and fluid leaves there.
    """

    face: str
    type: str
    rate: float | None = None
    pressure: float | None = None

    @property
    def axis(self):
        """0, 1 or 2: the axis normal to the face."""
        return "xyz".index(self.face[0])

    @property
    def side(self):
        """-1 for a min face, +1 for a max face (the outward normal's sign)."""
        return -1 if self.face.endswith("min") else 1


@dataclass
class Schedule:
    """End and report cadence, each as a time [s] or in pore volumes injected (the other None)."""

    end: float | None = None
    end_pvi: float | None = None
    report_every: float | None = None
    report_every_pvi: float | None = None


@dataclass
class Numerics:
    """Solver settings.

    scheme: a name in resim.SCHEMES or "default"; cfl: transport step fraction
    of the stable step; saturation_change: largest |dSw| between pressure
    updates; pressure_interval [s]: longest time between them (None = no limit);
    linear_solver: a name in resim.linear_solvers.SOLVERS; min_step, max_step [s];
    transport: "local-implicit" (default: the few particles that limit the explicit
    step, next to wells, are updated implicitly) or "explicit" (every particle
    explicit, under the global CFL limit).
    """

    scheme: str = "default"
    cfl: float = 0.9
    saturation_change: float = 0.2
    pressure_interval: float | None = None
    linear_solver: str = "auto"
    min_step: float = DEFAULT_MIN_STEP
    max_step: float | None = None
    transport: str = "local-implicit"


@dataclass
class InitialZone:
    """A box lower (d,) .. upper (d,) [m] whose particles start at water_saturation [1]."""

    lower: np.ndarray
    upper: np.ndarray
    water_saturation: float


@dataclass
class Initial:
    """Initial water saturation [1] (uniform, then overridden by ``zones`` in order) and
    initial pressure [Pa]."""

    water_saturation: float
    pressure: float = DEFAULT_INITIAL_PRESSURE
    zones: list = field(default_factory=list)

    def saturation_at(self, points):
        """(N,) initial water saturation at particle points (N, d) [m]."""
        saturation = np.full(points.shape[0], float(self.water_saturation))
        for zone in self.zones:
            inside = np.all((points >= zone.lower) & (points <= zone.upper), axis=1)
            saturation[inside] = zone.water_saturation
        return saturation


@dataclass
class Case:
    """A validated scene: the model and everything the simulator needs, SI values.

    ``text`` is the raw scene file (for output metadata), ``path`` its location.
    """

    name: str
    path: Path | None
    text: str = field(repr=False)
    description: str
    model: ReservoirModel
    relperm: CoreyRelPerm | TableRelPerm
    fluid: Fluid
    wells: list[Well]
    boundary: list[FaceBoundary]
    schedule: Schedule
    particles: Particles
    numerics: Numerics
    initial: Initial
    effects: EffectSpecs = field(default_factory=lambda: EffectSpecs([]))
    mode: str = TWO_PHASE

    @property
    def pressure_dependence(self):
        """The [pressure_dependence] parameters, or None without that effect."""
        return self.effects.pressure_dependence

    def build(self):
        """(cloud, rock) of the model for the case's particle recipe."""
        cloud = self.model.build_cloud(self.particles)
        return cloud, self.model.rock(cloud)


TOP_LEVEL_KEYS = {"model", "description", "mode", "effects", "relperm", "fluid", "wells",
                  "boundary",
                  "schedule", "particles", "numerics", "initial", *SECTIONS}
REQUIRED_TOP_LEVEL_KEYS = ("model", "relperm", "fluid", "particles")


def load_case(path):
    """The validated :class:`Case` of a scene TOML file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: scene file not found")
    text = path.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML: {error}") from None
    try:
        check_keys(data, "", TOP_LEVEL_KEYS, required=REQUIRED_TOP_LEVEL_KEYS)
        model_path = _model_path(data, path)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    model = load_model(model_path)
    try:
        return read_case(data, model, path, text)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def read_case(data, model, path=None, text=""):
    """The :class:`Case` of a parsed scene (dict) on a loaded :class:`ReservoirModel`."""
    check_keys(data, "", TOP_LEVEL_KEYS, required=REQUIRED_TOP_LEVEL_KEYS)
    effects = read_effects(data)
    mode = read_choice(data, "mode", MODES, "", default=TWO_PHASE)
    relperm = read_relperm(read_table(data, "relperm", ""))
    wells = read_wells(read_tables(data, "wells", ""), model)
    boundary = read_boundary(read_tables(data, "boundary", ""), model)
    check_drive(wells, boundary, compressible=COMPRESSIBILITY in effects,
                self_driven=GRAVITY in effects or CAPILLARITY in effects)
    schedule = read_mode_schedule(data, mode, effects)
    _check_pvi_schedule(schedule, wells, boundary)
    numerics_table = read_table(data, "numerics", "", default={})
    particles = read_particles(read_table(data, "particles", ""))
    check_particles(model, particles)
    return Case(
        name=Path(path).stem if path is not None else "case",
        path=None if path is None else Path(path),
        text=text,
        description=read_text(data, "description", "", default=""),
        model=model,
        relperm=relperm,
        fluid=read_fluid(read_table(data, "fluid", "")),
        wells=wells,
        boundary=boundary,
        schedule=schedule,
        particles=particles,
        numerics=read_numerics(numerics_table, effects=effects, mode=mode),
        initial=read_initial(read_table(data, "initial", "", default={}), relperm, model),
        effects=effects,
        mode=mode,
    )


def read_relperm(table, where="relperm"):
    """:class:`CoreyRelPerm` or :class:`TableRelPerm` of the [relperm] table."""
    kind = read_choice(table, "model", RELPERM_MODELS, where)
    if kind == "table":
        return _read_relperm_table(table, where)
    check_keys(table, where, {"model", "swc", "sor", "nw", "no", "krw_max", "kro_max"},
               required=("swc", "sor", "nw", "no"))
    relperm = CoreyRelPerm(*(read_quantity(table, key, "dimensionless", where)
                             for key in ("swc", "sor", "nw", "no")),
                           *(read_quantity(table, key, "dimensionless", where, default=1.0)
                             for key in ("krw_max", "kro_max")))
    _check_end_points(relperm.swc, relperm.sor, where)
    for key in ("nw", "no"):
        check_range(getattr(relperm, key), key_name(where, key), 0.0, lower_open=True)
    for key in ("krw_max", "kro_max"):
        check_range(getattr(relperm, key), key_name(where, key), 0.0, 1.0, lower_open=True)
    return relperm


def _read_relperm_table(table, where):
    check_keys(table, where, {"model", "sw", "krw", "kro"}, required=("sw", "krw", "kro"))
    sw, krw, kro = (read_quantities(table, key, "dimensionless", where) for key in ("sw", "krw", "kro"))
    if not sw.size >= 2 or krw.size != sw.size or kro.size != sw.size:
        raise ValueError(f"{where}: sw, krw and kro must have the same length >= 2; got "
                         f"{sw.size}, {krw.size}, {kro.size}")
    for key, values in (("sw", sw), ("krw", krw), ("kro", kro)):
        if not np.all((values >= 0) & (values <= 1)):
            raise ValueError(f"{key_name(where, key)}: values must lie in [0, 1], got {values.tolist()}")
    if not np.all(np.diff(sw) > 0):
        raise ValueError(f"{where}.sw: saturations must increase strictly, got {sw.tolist()}")
    if not (np.all(np.diff(krw) >= 0) and krw[0] == 0):
        raise ValueError(f"{where}.krw: must start at 0 and not decrease, got {krw.tolist()}")
    if not (np.all(np.diff(kro) <= 0) and kro[-1] == 0):
        raise ValueError(f"{where}.kro: must end at 0 and not increase, got {kro.tolist()}")
    relperm = TableRelPerm(sw, krw, kro)
    _check_end_points(relperm.swc, relperm.sor, where)
    return relperm


def _check_end_points(swc, sor, where):
    check_range(swc, f"{where}.swc", 0.0, 1.0, upper_open=True)
    check_range(sor, f"{where}.sor", 0.0, 1.0, upper_open=True)
    if not swc + sor < 1.0:
        raise ValueError(f"{where}: swc + sor must be below 1 (no mobile saturation range "
                         f"otherwise), got swc = {swc:g}, sor = {sor:g}")


def read_fluid(table, where="fluid"):
    """:class:`Fluid` of the [fluid.water] and [fluid.oil] tables."""
    check_keys(table, where, set(PHASES), required=PHASES)
    return Fluid(*(read_phase(read_table(table, name, where), key_name(where, name))
                   for name in PHASES))


def read_phase(table, where):
    """:class:`Phase` of a [fluid.<phase>] table."""
    if "density" in table:
        phase = where.rsplit(".", 1)[-1]
        raise ValueError(f"{where}.density: densities are parameters of the gravity effect; add "
                         f"\"gravity\" to effects = [...] and give {phase}_density in [gravity]")
    check_keys(table, where, {"viscosity"}, required=("viscosity",))
    phase = Phase(read_quantity(table, "viscosity", "viscosity", where))
    check_range(phase.viscosity, f"{where}.viscosity", 0.0, lower_open=True)
    return phase


WELL_KEYS = {"name", "position", "type", "rate", "bhp", "bhp_limit", "radius", "skin",
             "allow_crossflow"}


def read_wells(tables, model, where="wells"):
    """[:class:`Well`] of the [[wells]] entries, names unique, positions in the box."""
    wells = [read_well(table, model, f"{where}[{index}]") for index, table in enumerate(tables)]
    names = [well.name for well in wells]
    for index, name in enumerate(names):
        if name in names[:index]:
            raise ValueError(f"{where}[{index}].name: {name!r} is already the name of "
                             f"{where}[{names.index(name)}]; well names must be unique")
    return wells


def read_well(table, model, where):
    """:class:`Well` of one [[wells]] entry."""
    check_keys(table, where, WELL_KEYS, required=("name", "position", "type"))
    well = Well(
        name=read_text(table, "name", where),
        position=read_quantities(table, "position", "length", where, lengths=(model.dimension,)),
        type=read_choice(table, "type", WELL_TYPES, where),
        rate=read_quantity(table, "rate", "rate", where, default=None),
        bhp=read_quantity(table, "bhp", "pressure", where, default=None),
        bhp_limit=read_quantity(table, "bhp_limit", "pressure", where, default=None),
        radius=read_quantity(table, "radius", "length", where, default=DEFAULT_WELL_RADIUS),
        skin=read_quantity(table, "skin", "dimensionless", where, default=0.0),
        allow_crossflow=read_flag(table, "allow_crossflow", where, default=False),
    )
    _check_well(well, model, where)
    return well


def _check_well(well, model, where):
    if (well.rate is None) == (well.bhp is None):
        raise ValueError(f"{where}: give exactly one of 'rate' (a {well.type} at fixed rate) or "
                         f"'bhp' (at fixed bottom-hole pressure)")
    if well.rate is not None and not well.rate > 0:
        raise ValueError(f"{where}.rate: give the rate as a positive magnitude (the type "
                         f"{well.type!r} sets the direction), got {well.rate:g} m^3/s")
    if well.bhp is not None:
        check_range(well.bhp, f"{where}.bhp", 0.0, lower_open=True)
        if well.bhp_limit is not None:
            raise ValueError(f"{where}.bhp_limit: only a rate-controlled well has a BHP limit; "
                             "this well is controlled by 'bhp'")
    if well.bhp_limit is not None:
        check_range(well.bhp_limit, f"{where}.bhp_limit", 0.0, lower_open=True)
    check_range(well.radius, f"{where}.radius", 0.0, lower_open=True)
    if not model.geometry.contains(well.position):
        raise ValueError(f"{where}.position: {well.position.tolist()} m is outside the model box "
                         f"{model.geometry.lower.tolist()} - {model.geometry.upper.tolist()} m")


def read_boundary(tables, model, where="boundary"):
    """[:class:`FaceBoundary`] of the [[boundary]] entries, one per face at most."""
    faces = FACES[:2 * model.dimension]
    conditions = []
    for index, table in enumerate(tables):
        entry = f"{where}[{index}]"
        check_keys(table, entry, {"face", "type", "rate", "pressure"}, required=("face", "type"))
        condition = FaceBoundary(read_choice(table, "face", faces, entry),
                                 read_choice(table, "type", FACE_TYPES, entry))
        value_key = condition.type
        other_key = "pressure" if value_key == "rate" else "rate"
        if other_key in table:
            raise ValueError(f"{entry}.{other_key}: a face of type {value_key!r} takes "
                             f"'{value_key}', not '{other_key}'")
        dimension = "rate" if value_key == "rate" else "pressure"
        value = check_range(read_quantity(table, value_key, dimension, entry),
                            f"{entry}.{value_key}", 0.0, lower_open=True)
        setattr(condition, value_key, value)
        if condition.face in [earlier.face for earlier in conditions]:
            raise ValueError(f"{entry}.face: face {condition.face!r} already has a condition")
        conditions.append(condition)
    return conditions


def check_drive(wells, boundary, compressible=False, self_driven=False):
    """Raise ValueError unless something drives the flow and, with no pressure fixed, rates
    balance (a compressible reservoir may be produced or filled without balance; gravity or
    capillarity drive a closed reservoir on their own)."""
    if compressible:
        return
    if self_driven and not wells and not boundary:
        return
    if not wells and not boundary:
        raise ValueError("wells: the scene has no [[wells]] and no [[boundary]] entries, so "
                         "nothing drives the flow")
    fixes_pressure = any(well.bhp is not None or well.bhp_limit is not None for well in wells) or \
        any(condition.type == "pressure" for condition in boundary)
    if fixes_pressure:
        return
    injected = sum(w.rate for w in wells if w.is_injector) + sum(c.rate for c in boundary)
    produced = sum(w.rate for w in wells if not w.is_injector)
    if abs(injected - produced) > RATE_BALANCE_TOLERANCE * max(injected, produced):
        raise ValueError(f"wells: no well or face fixes a pressure, so the incompressible flow needs "
                         f"injection = production; got {injected:g} m^3/s in and {produced:g} m^3/s "
                         "out. Give a well 'bhp' or a [[boundary]] of type 'pressure'")


def _check_pvi_schedule(schedule, wells, boundary):
    """A schedule in pore volumes injected needs water injection."""
    in_pvi = schedule.end_pvi is not None or schedule.report_every_pvi is not None
    injects = any(w.is_injector for w in wells) or any(c.type == "rate" for c in boundary)
    if in_pvi and not injects:
        raise ValueError("schedule.end_pvi: the scene injects no water (no injector, no rate "
                         "face), so pore volumes injected never grow; give end and report_every "
                         "as times")


def read_mode_schedule(data, mode, effects):
    """The [schedule] of the mode: required for two-phase runs; a pressure-only scene has
    none (one solve) unless it is compressible (then in time: end and report_every)."""
    if mode == TWO_PHASE or "schedule" in data or COMPRESSIBILITY in effects:
        if mode == TWO_PHASE and "schedule" not in data:
            raise ValueError("schedule: a two-phase scene needs a [schedule] (end or end_pvi, "
                             "report_every or report_every_pvi)")
        if "schedule" not in data:
            raise ValueError("schedule: a compressible pressure-only scene needs a [schedule] "
                             "with end and report_every (times)")
        schedule = read_schedule(read_table(data, "schedule", ""))
        if mode == PRESSURE_MODE and (schedule.end is None or schedule.report_every is None):
            raise ValueError("schedule: a pressure-only scene has no injected pore volumes; "
                             "give end and report_every as times")
        return schedule
    return Schedule()


def read_schedule(table, where="schedule"):
    """:class:`Schedule` of the [schedule] table."""
    check_keys(table, where, {"end", "end_pvi", "report_every", "report_every_pvi"})
    schedule = Schedule(
        end=read_quantity(table, "end", "time", where, default=None),
        end_pvi=read_quantity(table, "end_pvi", "dimensionless", where, default=None),
        report_every=read_quantity(table, "report_every", "time", where, default=None),
        report_every_pvi=read_quantity(table, "report_every_pvi", "dimensionless", where,
                                       default=None),
    )
    for time_key, pvi_key in (("end", "end_pvi"), ("report_every", "report_every_pvi")):
        given = [key for key in (time_key, pvi_key) if getattr(schedule, key) is not None]
        if len(given) != 1:
            raise ValueError(f"{where}.{time_key}: give exactly one of '{time_key}' (a time) or "
                             f"'{pvi_key}' (pore volumes injected), got {given or 'neither'}")
        check_range(getattr(schedule, given[0]), f"{where}.{given[0]}", 0.0, lower_open=True)
    _check_report_within_end(schedule, where)
    return schedule


def _check_report_within_end(schedule, where):
    for end_key, report_key in (("end", "report_every"), ("end_pvi", "report_every_pvi")):
        end, report = getattr(schedule, end_key), getattr(schedule, report_key)
        if end is not None and report is not None and report > end:
            raise ValueError(f"{where}.{report_key}: {report:g} is longer than {end_key} = {end:g}")


def read_particles(table, where="particles"):
    """:class:`Particles` of the [particles] table (checked against the model separately)."""
    check_keys(table, where, {"spacing", "jitter", "smoothing", "layout", "seed"},
               required=("spacing",))
    defaults = Particles(spacing=1.0)
    return Particles(
        spacing=read_quantity(table, "spacing", "length", where),
        jitter=read_quantity(table, "jitter", "dimensionless", where, default=defaults.jitter),
        smoothing=read_quantity(table, "smoothing", "dimensionless", where,
                                default=defaults.smoothing),
        layout=read_choice(table, "layout", LAYOUTS, where, default=defaults.layout),
        seed=read_integer(table, "seed", where, default=defaults.seed, minimum=0),
    )


def read_numerics(table, where="numerics", effects=None, mode=TWO_PHASE):
    """:class:`Numerics` of the [numerics] table (all keys optional).

    With gravity or capillarity the transport defaults to explicit (phase-potential
    upwinding has no local implicit step); see :func:`check_effect_numerics`.
    """
    phase_effects = effects is not None and (GRAVITY in effects or CAPILLARITY in effects)
    defaults = Numerics(transport="explicit") if phase_effects else Numerics()
    check_keys(table, where, set(vars(defaults)))
    numerics = Numerics(
        scheme=read_choice(table, "scheme", ("default", *SCHEMES), where, default=defaults.scheme),
        cfl=read_quantity(table, "cfl", "dimensionless", where, default=defaults.cfl),
        saturation_change=read_quantity(table, "saturation_change", "dimensionless", where,
                                        default=defaults.saturation_change),
        pressure_interval=read_quantity(table, "pressure_interval", "time", where, default=None),
        linear_solver=read_choice(table, "linear_solver", SOLVERS, where,
                                  default=defaults.linear_solver),
        min_step=read_quantity(table, "min_step", "time", where, default=defaults.min_step),
        max_step=read_quantity(table, "max_step", "time", where, default=None),
        transport=read_choice(table, "transport", ("local-implicit", "explicit"), where,
                              default=defaults.transport),
    )
    if effects is not None:
        check_effect_numerics(numerics, effects, mode, where)
    check_range(numerics.cfl, f"{where}.cfl", 0.0, 1.0, lower_open=True)
    check_range(numerics.saturation_change, f"{where}.saturation_change", 0.0, 1.0, lower_open=True)
    if numerics.pressure_interval is not None:
        check_range(numerics.pressure_interval, f"{where}.pressure_interval", 0.0, lower_open=True)
    check_range(numerics.min_step, f"{where}.min_step", 0.0, lower_open=True)
    if numerics.max_step is not None:
        check_range(numerics.max_step, f"{where}.max_step", numerics.min_step)
    return numerics


def check_effect_numerics(numerics, effects, mode=TWO_PHASE, where="numerics"):
    """Raise ValueError unless the numerics suit the effects (names, :class:`EffectSpecs`).

    Called when a scene is read and again when a (possibly edited) case is built:
    compressibility needs ``pressure_interval``; gravity and capillarity need a scheme in
    transmissibility form (``consistent``) and, in a two-phase run, explicit transport.
    """
    if COMPRESSIBILITY in effects and not numerics.pressure_interval:
        raise ValueError(f"{where}.pressure_interval: the compressibility effect needs the time "
                         "step of its pressure equation; give pressure_interval, e.g. '1 day'")
    if GRAVITY not in effects and CAPILLARITY not in effects:
        return
    if numerics.scheme not in ("default", "consistent"):
        raise ValueError(f"{where}.scheme: gravity and capillarity need a scheme in "
                         f"transmissibility form for their phase operators; "
                         f"{numerics.scheme!r} has gradient boundary rows. Use 'consistent' "
                         "(the default)")
    if mode == TWO_PHASE and numerics.transport != "explicit":
        raise ValueError(f"{where}.transport: 'local-implicit' is not available with gravity or "
                         "capillarity (their phase-potential upwind transport is explicit); use "
                         "'explicit' or leave the key out")


def read_initial(table, relperm, model=None, where="initial"):
    """:class:`Initial` of the [initial] table; water saturation defaults to swc.

    ``[[initial.zones]]`` (lower, upper, water_saturation) set boxes of the model to
    another saturation, e.g. water above oil for a gravity overturn.
    """
    check_keys(table, where, {"water_saturation", "pressure", "zones"})
    initial = Initial(
        water_saturation=read_quantity(table, "water_saturation", "dimensionless", where,
                                       default=relperm.swc),
        pressure=read_quantity(table, "pressure", "pressure", where,
                               default=DEFAULT_INITIAL_PRESSURE),
        zones=[read_zone(zone, relperm, model, f"{where}.zones[{k}]")
               for k, zone in enumerate(read_tables(table, "zones", where))],
    )
    check_range(initial.water_saturation, f"{where}.water_saturation", relperm.swc,
                1.0 - relperm.sor)
    check_range(initial.pressure, f"{where}.pressure", 0.0, lower_open=True)
    return initial


def read_zone(table, relperm, model, where):
    """:class:`InitialZone` of one [[initial.zones]] table."""
    check_keys(table, where, {"lower", "upper", "water_saturation"},
               required=("lower", "upper", "water_saturation"))
    dimension = None if model is None else model.geometry.dimension
    lengths = None if dimension is None else (dimension,)
    zone = InitialZone(read_quantities(table, "lower", "length", where, lengths=lengths),
                       read_quantities(table, "upper", "length", where, lengths=lengths),
                       read_quantity(table, "water_saturation", "dimensionless", where))
    if np.any(zone.upper < zone.lower):
        raise ValueError(f"{where}: upper {zone.upper.tolist()} m lies below lower "
                         f"{zone.lower.tolist()} m in some coordinate; give lower <= upper")
    check_range(zone.water_saturation, f"{where}.water_saturation", relperm.swc,
                1.0 - relperm.sor)
    return zone


def _model_path(data, path):
    """Path of the scene's model file, relative to the scene file."""
    relative = read_text(data, "model", "")
    model_path = Path(os.path.normpath(path.parent / relative))
    if not model_path.is_file():
        raise ValueError(f"model: file {relative!r} not found (looked for {model_path})")
    return model_path


__all__ = ["Case", "CoreyRelPerm", "TableRelPerm", "Phase", "Fluid", "Well", "FaceBoundary",
           "Schedule", "Particles", "Numerics", "Initial", "load_case", "read_case",
           "WATER", "OIL", "PHASES", "INJECTOR", "PRODUCER", "FACES"]
