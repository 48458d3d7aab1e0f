"""A case: everything a run needs, as plain mutable dataclasses of SI values, with one check.

A scene file is read into a :class:`Case` (:mod:`resim.scene.reader`); a script may change it
before running (``case.schedule.end_pvi = 0.5``, ``case.particles.spacing = 5.0``,
``case.relperm = CoreyRelPerm(...)``). :meth:`Case.validate` checks the whole case and names
the key of every problem (``wells[1].rate: ...``); the reader calls it, and so does
:func:`resim.run` before it builds anything, so an edited case is checked like a read one.

The fluids are the fluids layer's own objects (:mod:`resim.fluids.relperm`,
:class:`resim.fluids.phases.Fluid`); the effects' parameters are the effects' own
dataclasses, by effect name (``case.effects["gravity"].water_density``).

Rates are surface volumes per time [m^3/s], equal to reservoir volumes for the
incompressible phases, given as positive magnitudes (the well type or face sets the
direction); in a 2D model they are totals over the model's thickness.
"""

from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

import numpy as np

from ..constants import SECONDS_PER_DAY
from ..effects import effect_class
from ..fluids.phases import Fluid
from ..fluids.relperm import CoreyRelPerm, TableRelPerm
from ..meshless.schemes import SCHEMES
from ..pressure.linear_solvers import SOLVERS
from .events import STATUSES, wells_in_force
from .model import Particles, ReservoirModel, check_particles
from .schedule import Schedule
from .sources import DEFAULT_WELL_RADIUS, FACES, FaceBoundary, FaceType, Well, WellType
from .toml_values import check_range

DEFAULT_INITIAL_PRESSURE = 1e7
"""[Pa] (100 bar)"""
DEFAULT_MIN_STEP = 1e-6 * SECONDS_PER_DAY
"""[s]"""
RATE_BALANCE_TOLERANCE = 1e-9
"""Relative mismatch of injection and production allowed when no pressure is fixed."""


class Mode(StrEnum):
    """``mode``: a two-phase IMPES run (default), or pressure solves only (no transport)."""

    TWO_PHASE = "two-phase"
    PRESSURE = "pressure"


TRANSPORTS = ("local-implicit", "explicit")
ORDERS = (1, 2)
"""Transport orders: 1 upwind, 2 limited second order."""


@dataclass
class Numerics:
    """Solver settings.

    scheme: a linear scheme of resim.meshless.schemes.SCHEMES or "default"; cfl: transport
    step fraction of the stable step; saturation_change: largest |dSw| between pressure
    updates at any particle; mobility_change: largest relative change of the total mobility
    between them, in the pore-volume weighted mean or as a well's rate feels it (None: no
    limit; see resim.simulator.update_rules.mobility_change); pressure_interval [s]: longest
    time between them (None = no limit);
    linear_solver: a name in resim.pressure.linear_solvers.SOLVERS; min_step, max_step [s];
    transport: "local-implicit" (default: the few particles that limit the explicit step,
    next to wells, are updated implicitly) or "explicit" (all under the global CFL limit);
    transport_order: 2 (limited pair reconstruction, one MUSCL-Hancock step per first-order
    step, :mod:`resim.simulator.transport.second_order`; needs the conservative scheme's
    faces) or 1 (upwind); None (default): 2 on the conservative scheme, 1 on a kernel
    scheme (:attr:`order`).
    """

    scheme: str = "default"
    cfl: float = 0.9
    saturation_change: float = 0.5
    pressure_interval: float | None = None
    linear_solver: str = "auto"
    min_step: float = DEFAULT_MIN_STEP
    max_step: float | None = None
    transport: str = "local-implicit"
    transport_order: int | None = None
    mobility_change: float | None = 0.02

    @property
    def order(self):
        """The transport order that runs: ``transport_order``, else 2 on the conservative
        scheme's faces and 1 on a kernel scheme."""
        if self.transport_order is not None:
            return self.transport_order
        return 2 if self.scheme in ("default", "conservative") else 1

    def validate(self, effects, mode, where="numerics"):
        """Ranges and names, then the rules of every effect in ``effects`` (names)."""
        _check_choice(self.scheme, ("default", *SCHEMES), f"{where}.scheme")
        if self.scheme != "default" and SCHEMES[self.scheme].nonlinear:
            raise ValueError(f"{where}.scheme: {self.scheme!r} is a nonlinear scheme for "
                             "resim.solve_pressure and resim verify; a run takes a linear "
                             "one: 'conservative' (the default) is the flux form it limits")
        _check_choice(self.linear_solver, SOLVERS, f"{where}.linear_solver")
        _check_choice(self.transport, TRANSPORTS, f"{where}.transport")
        if self.transport_order is not None and (isinstance(self.transport_order, bool) or
                                                 self.transport_order not in ORDERS):
            raise ValueError(f"{where}.transport_order: {self.transport_order!r} is not valid; "
                             "valid values: 1 (upwind), 2 (limited second order)")
        if self.transport_order == 2 and self.scheme not in ("default", "conservative"):
            raise ValueError(f"{where}.transport_order = 2 reconstructs on the faces of the "
                             f"'conservative' scheme; scheme {self.scheme!r} has none: use "
                             "scheme = 'default' or transport_order = 1")
        for name in effects:
            effect_class(name).check_numerics(self, mode, where)
        check_range(self.cfl, f"{where}.cfl", 0.0, 1.0, lower_open=True)
        check_range(self.saturation_change, f"{where}.saturation_change", 0.0, 1.0,
                    lower_open=True)
        if self.mobility_change is not None:
            check_range(self.mobility_change, f"{where}.mobility_change", 0.0, lower_open=True)
        if self.pressure_interval is not None:
            check_range(self.pressure_interval, f"{where}.pressure_interval", 0.0,
                        lower_open=True)
        check_range(self.min_step, f"{where}.min_step", 0.0, lower_open=True)
        if self.max_step is not None:
            check_range(self.max_step, f"{where}.max_step", self.min_step)


@dataclass
class InitialZone:
    """A box lower (d,) .. upper (d,) [m] whose particles start at water_saturation [1]."""

    lower: np.ndarray
    upper: np.ndarray
    water_saturation: float

    def validate(self, relperm, dimension, where):
        for key in ("lower", "upper"):
            if np.asarray(getattr(self, key)).shape != (dimension,):
                raise ValueError(f"{where}.{key}: expected {dimension} values, got "
                                 f"{np.asarray(getattr(self, key)).tolist()}")
        if np.any(np.asarray(self.upper) < np.asarray(self.lower)):
            raise ValueError(f"{where}: upper {np.asarray(self.upper).tolist()} m lies below lower "
                             f"{np.asarray(self.lower).tolist()} m in some coordinate; give "
                             "lower <= upper")
        check_range(self.water_saturation, f"{where}.water_saturation", relperm.swc,
                    1.0 - relperm.sor)


@dataclass
class Initial:
    """Initial water saturation [1] (uniform, then overridden by ``zones`` in order; None:
    the connate saturation S_wc) and initial pressure [Pa]."""

    water_saturation: float | None = None
    pressure: float = DEFAULT_INITIAL_PRESSURE
    zones: list = field(default_factory=list)

    def uniform_saturation(self, relperm):
        """The uniform initial water saturation [1] (S_wc when none is given)."""
        return relperm.swc if self.water_saturation is None else float(self.water_saturation)

    def saturation_at(self, points, relperm):
        """(N,) initial water saturation at particle points (N, d) [m]."""
        saturation = np.full(points.shape[0], self.uniform_saturation(relperm))
        for zone in self.zones:
            inside = np.all((points >= zone.lower) & (points <= zone.upper), axis=1)
            saturation[inside] = zone.water_saturation
        return saturation

    def validate(self, relperm, dimension, where="initial"):
        check_range(self.uniform_saturation(relperm), f"{where}.water_saturation", relperm.swc,
                    1.0 - relperm.sor)
        check_range(self.pressure, f"{where}.pressure", 0.0, lower_open=True)
        for k, zone in enumerate(self.zones):
            zone.validate(relperm, dimension, f"{where}.zones[{k}]")


@dataclass
class Case:
    """A validated scene: the model and everything the simulator needs, SI values.

    ``text`` is the raw scene file (for output metadata), ``path`` its location;
    ``effects`` maps effect names (in the scene's order) to their parameters.
    """

    name: str
    path: Path | None
    text: str = field(repr=False)
    description: str
    model: ReservoirModel
    relperm: object
    fluid: object
    wells: list
    boundary: list
    schedule: Schedule
    particles: Particles
    numerics: Numerics
    initial: Initial
    effects: dict = field(default_factory=dict)
    mode: Mode = Mode.TWO_PHASE

    def validate(self):
        """Raise ValueError naming the key of the first problem anywhere in the case
        (TypeError for a section that is not of its type, e.g. set to None in Python)."""
        self._validate_types()
        self.model.geometry.validate()
        _check_choice(self.mode, tuple(Mode), "mode")
        for name, parameters in self.effects.items():
            section = effect_class(name).section()
            parameters.validate(section)
        self.fluid.validate()
        dimension = self.model.dimension
        names = []
        for index, well in enumerate(self.wells):
            well.validate(self.model, f"wells[{index}]")
            if well.status not in STATUSES:
                raise ValueError(f"wells[{index}].status: {well.status!r} is not valid; valid "
                                 f"values: {', '.join(map(repr, STATUSES))}")
            if well.name in names:
                raise ValueError(f"wells[{index}].name: {well.name!r} is already the name of "
                                 f"wells[{names.index(well.name)}]; well names must be unique")
            names.append(well.name)
        faces = []
        for index, face in enumerate(self.boundary):
            face.validate(dimension, f"boundary[{index}]")
            if face.face in faces:
                raise ValueError(f"boundary[{index}].face: face {face.face!r} already has a "
                                 "condition")
            faces.append(face.face)
        self._validate_drive(self.wells)
        self._validate_schedule()
        check_particles(self.model, self.particles)
        self.numerics.validate(list(self.effects), self.mode)
        self.initial.validate(self.relperm, dimension)
        return self

    def _validate_types(self):
        expected = {"model": ReservoirModel, "relperm": (CoreyRelPerm, TableRelPerm),
                    "fluid": Fluid, "wells": list, "boundary": list, "schedule": Schedule,
                    "particles": Particles, "numerics": Numerics, "initial": Initial,
                    "effects": dict}
        for key, kind in expected.items():
            value = getattr(self, key)
            if not isinstance(value, kind):
                names = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple)
                                                          else (kind,)))
                raise TypeError(f"case.{key}: expected a {names}, got "
                                f"{type(value).__name__} {value!r:.60}")
        for key, kind in (("wells", Well), ("boundary", FaceBoundary)):
            for index, item in enumerate(getattr(self, key)):
                if not isinstance(item, kind):
                    raise TypeError(f"case.{key}[{index}]: expected a {kind.__name__}, got "
                                    f"{type(item).__name__}")
        for name, parameters in self.effects.items():
            if not hasattr(parameters, "validate"):
                raise TypeError(f"case.effects[{name!r}]: expected the effect's parameters "
                                f"(from its scene section), got {type(parameters).__name__}")

    @property
    def drives_itself(self):
        """True if an effect moves fluid in a closed reservoir (gravity, capillarity)."""
        return any(effect_class(name).drives_flow for name in self.effects)

    @property
    def stores_fluid(self):
        """True if an effect lets the reservoir take up or give fluid (compressibility)."""
        return any(effect_class(name).stores_fluid for name in self.effects)

    @property
    def time_dependent(self):
        """True if the pressure is integrated in time (a compressible case)."""
        return any(effect_class(name).time_dependent for name in self.effects)

    def _validate_drive(self, wells, where="wells"):
        """Something drives the flow and, with no pressure fixed, rates balance (the wells in
        force, shut ones aside; ``where`` names them in errors)."""
        boundary = self.boundary
        if self.stores_fluid or (self.drives_itself and not wells and not boundary):
            return
        if not wells and not boundary:
            raise ValueError("wells: the scene has no [[wells]] and no [[boundary]] entries, so "
                             "nothing drives the flow")
        shut = [w.name for w in wells if w.status == "shut"]
        wells = [w for w in wells if w.status != "shut"]
        if shut and not wells and not boundary and not self.stores_fluid:
            raise ValueError(f"{where}: every well is shut ({', '.join(map(repr, shut))}) and "
                             "no boundary face is open: an incompressible reservoir then has "
                             "no pressure level; keep a well open, or make the reservoir "
                             "compressible (effects)")
        fixes_pressure = any(w.bhp is not None or w.bhp_limit is not None for w in wells) or \
            any(face.type == FaceType.PRESSURE for face in boundary)
        if fixes_pressure:
            return
        injected = sum(w.rate for w in wells if w.is_injector) + sum(f.rate for f in boundary)
        produced = sum(w.rate for w in wells if not w.is_injector)
        if abs(injected - produced) > RATE_BALANCE_TOLERANCE * max(injected, produced, 0.0):
            raise ValueError(f"{where}: no well or face fixes a pressure, so the "
                             f"incompressible flow needs injection = production; got "
                             f"{injected:g} m^3/s in and {produced:g} m^3/s out. Give a well "
                             "'bhp' or a [[boundary]] of type 'pressure'")

    def _validate_schedule(self):
        schedule = self.schedule
        if self.mode == Mode.PRESSURE and not self.time_dependent:
            if schedule.events:
                raise ValueError("schedule.events: a pressure-only scene is one solve; well "
                                 "events need a run in time")
            return     # one solve: the schedule is not used
        schedule.validate()
        if self.mode == Mode.PRESSURE and (schedule.end is None or schedule.report_every is None
                                           or schedule.events):
            raise ValueError("schedule: a pressure-only scene has no injected pore volumes; "
                             "give end and report_every as fixed times (no calendar reports, "
                             "report dates or well events)")
        injects = any(w.is_injector for w in self.wells) or \
            any(face.type == FaceType.RATE for face in self.boundary)
        if schedule.in_pvi and not injects:
            raise ValueError("schedule.end_pvi: the scene injects no water (no injector, no rate "
                             "face), so pore volumes injected never grow; give end and "
                             "report_every as times")
        for time, fired, wells in wells_in_force(self.wells, schedule.events, self.model):
            self._validate_drive(wells, f"schedule.events[{fired[-1]}] (at {time:g} s)")


def _check_choice(value, choices, key):
    if value not in choices:
        raise ValueError(f"{key}: {value!r} is not valid; valid values: "
                         f"{', '.join(repr(str(c)) for c in choices)}")


__all__ = ["DEFAULT_WELL_RADIUS", "FACES", "Case", "FaceBoundary", "FaceType", "Initial",
           "InitialZone", "Mode", "Numerics", "Schedule", "Well", "WellType"]
