"""The wells and boundary faces of a case: where fluid enters and leaves (SI values).

:class:`Well` (a vertical well at a position, rate or BHP control) and :class:`FaceBoundary`
(a rate or pressure condition on a box face), each with a ``validate`` naming the key of
every problem; :mod:`resim.scene.case` holds them in a :class:`~resim.scene.case.Case`.
"""

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from .toml_values import check_range

DEFAULT_WELL_RADIUS = 0.1
"""[m]"""


class WellType(StrEnum):
    INJECTOR = "injector"
    PRODUCER = "producer"


class FaceType(StrEnum):
    RATE = "rate"
    PRESSURE = "pressure"


FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")

MAX_WELL_RADIUS = 1.0
"""Largest wellbore radius [m] accepted (typical 0.05-0.15 m; a larger value is a units
mistake, and a stimulated well's larger effective radius is a negative skin)."""

MAX_SKIN = 1e3
"""Largest skin accepted: beyond it the well hardly flows (shut it instead)."""


@dataclass(eq=False)
class Well:
    """A well at ``position`` [m], anywhere in the box (not necessarily on a particle).

    2D: position (2,), a vertical well through the model's thickness. 3D: a trajectory,
    completed over its whole length and connected to every particle it passes
    (:meth:`completion`): ``position`` (x, y) with ``top`` and ``bottom`` (z [m] of the
    completed interval, default the box's top and bottom), a vertical well; position
    (x, y, z), a vertical completion through the particle there only; or ``trajectory``
    (P, 3), a deviated or horizontal well along the polyline through those points (then no
    position). In a corner-point grid model, by cell indices (1-based, as COMPDAT):
    ``column`` (i, j) with ``layers`` (k1, k2), or ``cells`` a list of (i, j, k)
    (:func:`resim.scene.grid_deck.well_cells`). ``datum`` [m]: the elevation z its BHP is referred to (3D; default the
    completion's shallowest point), the wellbore's hydrostatic head taken along it when
    gravity is on.

    type "injector" (water) or "producer"; controlled by ``rate`` (magnitude
    [m^3/s]) or ``bhp`` [Pa], one of them None; ``bhp_limit`` [Pa] caps the BHP
    of a rate injector (maximum) or a rate producer (minimum); radius [m];
    skin [1]; allow_crossflow lets a BHP well flow the other way.
    """

    name: str
    position: np.ndarray
    type: WellType
    rate: float | None = None
    bhp: float | None = None
    bhp_limit: float | None = None
    radius: float = DEFAULT_WELL_RADIUS
    skin: float = 0.0
    allow_crossflow: bool = False
    top: float | None = None
    bottom: float | None = None
    trajectory: np.ndarray | None = None
    datum: float | None = None
    column: tuple | None = None       # (i, j) of a grid model, with layers (k1, k2)
    layers: tuple | None = None
    cells: tuple | None = None        # ((i, j, k), ...) of a grid model
    status: str = "open"         # "shut": no flow until a schedule event opens it

    @property
    def is_injector(self):
        return self.type == WellType.INJECTOR

    @property
    def sign(self):
        """+1 for an injector, -1 for a producer."""
        return 1.0 if self.is_injector else -1.0

    @property
    def control(self):
        """The control the case gives the well: "rate" or "bhp" (the run may switch it)."""
        return "rate" if self.rate is not None else "bhp"

    @property
    def active_bhp(self):
        """The BHP [Pa] the well holds under pressure control: its target, else its limit."""
        return self.bhp if self.bhp is not None else self.bhp_limit

    def validate(self, model, where):
        """Raise ValueError naming ``where`` for an inconsistent or out-of-range well."""
        if self.type not in tuple(WellType):
            raise ValueError(f"{where}.type: {self.type!r} is not valid; valid values: "
                             f"{', '.join(repr(str(t)) for t in WellType)}")
        if (self.rate is None) == (self.bhp is None):
            raise ValueError(f"{where}: give exactly one of 'rate' (a {self.type} at fixed rate) "
                             "or 'bhp' (at fixed bottom-hole pressure)")
        if self.rate is not None:
            check_range(self.rate, f"{where}.rate", None)
            if not self.rate > 0:
                raise ValueError(f"{where}.rate: give the rate as a positive magnitude (the "
                                 f"type {self.type!r} sets the direction), got {self.rate:g} "
                                 "m^3/s; a well with no flow is shut")
        if self.bhp is not None:
            check_range(self.bhp, f"{where}.bhp", 0.0, lower_open=True)
            if self.bhp_limit is not None:
                raise ValueError(f"{where}.bhp_limit: only a rate-controlled well has a BHP "
                                 "limit; this well is controlled by 'bhp'")
        if self.bhp_limit is not None:
            check_range(self.bhp_limit, f"{where}.bhp_limit", 0.0, lower_open=True)
        check_range(self.radius, f"{where}.radius", 0.0, MAX_WELL_RADIUS, lower_open=True)
        check_range(self.skin, f"{where}.skin", None, MAX_SKIN)
        if model.dimension == 3:
            self._validate_path(model, where)
            return
        for key in ("top", "bottom", "trajectory", "datum", "column", "layers", "cells"):
            if getattr(self, key) is not None:
                raise ValueError(f"{where}.{key}: only a well of a 3D model has a {key} (a 2D "
                                 "model's well is vertical through its thickness)")
        position = np.asarray(self.position, dtype=float)
        if position.shape != (model.dimension,):
            raise ValueError(f"{where}.position: expected {model.dimension} coordinates, got "
                             f"{position.tolist()}")
        self._check_inside(position, model, f"{where}.position")

    def completion(self, model):
        """(P, 3) [m] the polyline a 3D well is completed along, from its first point (see the
        class doc); P >= 2, except a point completion (position (x, y, z)): (1, 3)."""
        if self.trajectory is not None:
            return np.asarray(self.trajectory, dtype=float).reshape(-1, 3)
        if self.by_cells:
            return self.grid_completion(model)[0]
        position = np.asarray(self.position, dtype=float)
        if position.size == 3:
            return position.reshape(1, 3)
        top = float(model.geometry.upper[2]) if self.top is None else self.top
        bottom = float(model.geometry.lower[2]) if self.bottom is None else self.bottom
        return np.array([[position[0], position[1], top], [position[0], position[1], bottom]])

    @property
    def by_cells(self):
        """True for a well given by grid cell indices."""
        return self.column is not None or self.layers is not None or self.cells is not None

    def grid_completion(self, model, where="well"):
        """(trajectory (C + 2, 3) [m], particles (C,)) of a well given by grid cells: through
        the cells' centres (:func:`resim.scene.grid_deck.well_cells`)."""
        from .grid_deck import well_cells

        return well_cells(model.grid, self.column, self.layers, self.cells, where)

    def datum_elevation(self, model):
        """z [m] of the BHP datum of a 3D well: ``datum``, else its completion's top."""
        return float(self.completion(model)[:, 2].max()) if self.datum is None else self.datum

    def _validate_path(self, model, where):
        lower, upper = model.geometry.lower, model.geometry.upper
        if self.by_cells:
            others = [key for key in ("position", "top", "bottom", "trajectory")
                      if getattr(self, key) is not None]
            if others:
                raise ValueError(f"{where}.{others[0]}: a well given by grid cells (column / "
                                 "layers or cells) has no position, top, bottom or trajectory")
            if getattr(model, "grid", None) is None:
                raise ValueError(f"{where}: wells by cell indices (column, layers, cells) need "
                                 "a corner-point grid model ([grid] file); give this model's "
                                 "well a position or a trajectory")
            self.grid_completion(model, where)
        elif self.trajectory is not None:
            if self.position is not None or self.top is not None or self.bottom is not None:
                raise ValueError(f"{where}.trajectory: a well along a trajectory has no position, "
                                 "top or bottom (give either position [+ top, bottom] or "
                                 "trajectory)")
            points = np.asarray(self.trajectory, dtype=float)
            if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 2:
                raise ValueError(f"{where}.trajectory: expected a list of at least two points of "
                                 f"3 coordinates [m], got shape {points.shape}")
            if not np.all(np.isfinite(points)):
                raise ValueError(f"{where}.trajectory: the points must be finite")
            if np.any(np.linalg.norm(np.diff(points, axis=0), axis=1) == 0):
                raise ValueError(f"{where}.trajectory: two consecutive points coincide")
            for k, point in enumerate(points):
                self._check_inside(point, model, f"{where}.trajectory[{k}]")
        else:
            if self.position is None:
                raise ValueError(f"{where}: give a 'position' ((x, y) for a vertical well, "
                                 "(x, y, z) for one completed particle) or a 'trajectory'")
            position = np.asarray(self.position, dtype=float)
            if position.size not in (2, 3):
                raise ValueError(f"{where}.position: a 3D well's position is (x, y) (vertical, "
                                 "with top and bottom) or (x, y, z) (one completed particle), got "
                                 f"{position.tolist()}")
            if position.size == 3 and (self.top is not None or self.bottom is not None):
                raise ValueError(f"{where}.position: give (x, y) with top and bottom, or a "
                                 "point (x, y, z) without them")
            inside = np.append(position, lower[2]) if position.size == 2 else position
            self._check_inside(inside, model, f"{where}.position")
            for key in ("top", "bottom"):
                value = getattr(self, key)
                if value is not None and not lower[2] <= value <= upper[2]:
                    raise ValueError(f"{where}.{key}: z = {value:g} m is outside the model's "
                                     f"z range {lower[2]:g} - {upper[2]:g} m")
            path = self.completion(model)
            if path.shape[0] == 2 and not path[0, 2] > path[1, 2]:
                raise ValueError(f"{where}.top: z = {path[0, 2]:g} m must be above bottom "
                                 f"z = {path[1, 2]:g} m")
        if self.datum is not None and not np.isfinite(self.datum):
            raise ValueError(f"{where}.datum: expected a finite elevation [m], got {self.datum}")

    @staticmethod
    def _check_inside(point, model, where):
        if not model.geometry.contains(point):
            raise ValueError(f"{where}: {np.asarray(point).tolist()} m is outside the model box "
                             f"{model.geometry.lower.tolist()} - {model.geometry.upper.tolist()} m")


@dataclass
class FaceBoundary:
    """A condition on one box face ("xmin" ... "zmax"); faces without one are no-flow.

    type "rate": water injected through the face at ``rate`` [m^3/s] in all;
    type "pressure": the face is held at ``pressure`` [Pa] and fluid leaves there.
    """

    face: str
    type: FaceType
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

    def validate(self, dimension, where):
        faces = FACES[:2 * dimension]
        if self.face not in faces:
            raise ValueError(f"{where}.face: {self.face!r} is not valid; valid values: "
                             f"{', '.join(map(repr, faces))}")
        value_key = "rate" if self.type == FaceType.RATE else "pressure"
        other_key = "pressure" if value_key == "rate" else "rate"
        if getattr(self, other_key) is not None:
            raise ValueError(f"{where}.{other_key}: a face of type {value_key!r} takes "
                             f"'{value_key}', not '{other_key}'")
        value = getattr(self, value_key)
        if value is None:
            raise ValueError(f"{where}.{value_key}: missing required key")
        check_range(value, f"{where}.{value_key}", 0.0, lower_open=True)
